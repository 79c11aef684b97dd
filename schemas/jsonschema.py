"""JSON Schemas in the form Foxglove and Lichtblick accept, derived from the msgspec types.

Their readers want a root `type: object`, a `type` on every field (also beside `enum`/`const`),
`properties` on every nested object, and no `$ref` and no `null`. msgspec's own schema uses
`$ref`/`$defs`, `anyOf` for unions and enums without a type: this module inlines and flattens.
A tagged union becomes one object holding every variant's fields, with `type` an enum of tags.
"""

from __future__ import annotations

from typing import Any

import msgspec


def _merge_objects(variants: list[dict[str, Any]]) -> dict[str, Any]:
    props: dict[str, Any] = {}
    tags: list[str] = []
    for v in variants:
        for k, p in v.get("properties", {}).items():
            if k == "type" and "enum" in p:
                tags.extend(x for x in p["enum"] if x not in tags)
                continue
            props.setdefault(k, p)
    out: dict[str, Any] = {"type": "object", "properties": props}
    if tags:
        out["properties"] = {"type": {"type": "string", "enum": tags}, **props}
    return out


def _json_type(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    return "object"


def _clean(node: Any, defs: dict[str, Any], depth: int = 0) -> Any:
    if depth > 40:
        raise ValueError("schema nested too deeply")
    if not isinstance(node, dict):
        return node
    if "$ref" in node:
        return _clean(defs[node["$ref"].split("/")[-1]], defs, depth + 1)
    for key in ("anyOf", "oneOf"):
        if key in node:
            alts = [_clean(a, defs, depth + 1) for a in node[key]]
            alts = [a for a in alts if a.get("type") != "null"]
            if len(alts) == 1:
                return alts[0]
            if all(a.get("type") == "object" for a in alts):
                return _merge_objects(alts)
            return {"type": alts[0].get("type", "string")}
    out: dict[str, Any] = {}
    for k, v in node.items():
        if k in ("$defs", "$schema", "title", "discriminator", "default", "required"):
            continue
        if k == "properties":
            out[k] = {pk: _clean(pv, defs, depth + 1) for pk, pv in v.items()}
        elif k == "items":
            out[k] = _clean(v, defs, depth + 1)
        elif k == "additionalProperties":
            continue
        else:
            out[k] = v
    if "const" in out and "type" not in out:
        out["type"] = _json_type(out["const"])
    if "enum" in out and "type" not in out:
        out["type"] = _json_type(out["enum"][0])
    if out.get("type") == "object" and "properties" not in out:
        out["properties"] = {}
    if "type" not in out:
        out["type"] = "object"
        out.setdefault("properties", {})
    return out


def foxglove_schema(tp: Any, title: str = "") -> dict[str, Any]:
    """The Foxglove-ready JSON Schema of a Struct type or tagged union."""
    raw = msgspec.json.schema(tp)
    defs = raw.get("$defs", {})
    out: dict[str, Any] = _clean(raw, defs)  # the root is a Struct, so a dict
    if out.get("type") != "object":
        raise ValueError(f"root of {title or tp} is not an object")
    if title:
        out["title"] = title
    return out
