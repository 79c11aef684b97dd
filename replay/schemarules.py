"""The rules a channel's JSON Schema must follow for Foxglove's and Lichtblick's JSON readers.

Root `type: object`; a `type` on every field, also beside every `enum`/`const`; `properties` on
every object; no `$ref` (nor `$defs`), no `null` type, no `anyOf`/`oneOf` (they leave fields
without a type). `schema_violations` names the path of every breach, so a test can print them.
"""

from __future__ import annotations

from typing import Any

_JSON_TYPES = {"object", "array", "string", "number", "integer", "boolean"}
_PY_OF: dict[str, type | tuple[type, ...]] = {"string": str, "integer": int, "number": (int, float), "boolean": bool}


def schema_violations(schema: Any) -> list[str]:
    out: list[str] = []
    if not isinstance(schema, dict) or schema.get("type") != "object":
        return ["$: root is not `type: object`"]
    _walk(schema, "$", out)
    return out


def _walk(node: Any, path: str, out: list[str]) -> None:
    if not isinstance(node, dict):
        out.append(f"{path}: not a schema object")
        return
    for bad in ("$ref", "$defs", "anyOf", "oneOf", "allOf"):
        if bad in node:
            out.append(f"{path}: has `{bad}`")
    t = node.get("type")
    if t is None:
        out.append(f"{path}: no `type`")
    elif not isinstance(t, str):
        out.append(f"{path}: `type` {t!r} is not one type name")
    elif t == "null":
        out.append(f"{path}: `null` type")
    elif t not in _JSON_TYPES:
        out.append(f"{path}: unknown type {t!r}")
    for key in ("enum", "const"):
        if key in node:
            values = node[key] if key == "enum" else [node[key]]
            py = _PY_OF.get(t) if isinstance(t, str) else None
            if any(v is None for v in values):
                out.append(f"{path}: `{key}` holds null")
            elif py is not None and not all(
                isinstance(v, py) and not (py is int and isinstance(v, bool)) for v in values
            ):
                out.append(f"{path}: `{key}` values do not match type {t!r}")
    if t == "object":
        props = node.get("properties")
        if not isinstance(props, dict):
            out.append(f"{path}: object without `properties`")
        else:
            for k, v in props.items():
                _walk(v, f"{path}.{k}", out)
    if t == "array":
        if "items" not in node:
            out.append(f"{path}: array without `items`")
        else:
            _walk(node["items"], f"{path}[]", out)
