"""Every registry channel's JSON Schema follows Foxglove's rules and accepts real payloads."""

from __future__ import annotations

import typing
from typing import Any

import jsonschema
import msgspec
import msgspec.inspect as mi
import pytest
from harpia.replay.schemarules import schema_violations
from harpia.replay.writer import registry_schema
from harpia.schemas.jsonschema import foxglove_schema
from harpia.schemas.topics import TOPICS, Topic, encode

IDS = [t.name for t in TOPICS]


@pytest.mark.parametrize("t", TOPICS, ids=IDS)
def test_registry_schema_satisfies_the_foxglove_rules(t: Topic) -> None:
    assert schema_violations(registry_schema(t)) == []


@pytest.mark.parametrize(
    ("schema", "fault"),
    [
        ({"type": "array", "items": {"type": "string"}}, "root is not"),
        ({"type": "object", "properties": {"a": {"$ref": "#/$defs/A"}}}, "$.a: has `$ref`"),
        ({"type": "object", "properties": {"a": {"enum": ["x"]}}}, "$.a: no `type`"),
        ({"type": "object", "properties": {"a": {"type": "string", "enum": [1]}}}, "values do not match"),
        ({"type": "object", "properties": {"a": {"type": "integer", "const": True}}}, "values do not match"),
        ({"type": "object", "properties": {"a": {"type": "null"}}}, "`null` type"),
        ({"type": "object", "properties": {"a": {"type": ["string", "null"]}}}, "not one type name"),
        ({"type": "object", "properties": {"a": {"type": "object"}}}, "object without `properties`"),
        ({"type": "object", "properties": {"a": {"type": "array"}}}, "array without `items`"),
        ({"type": "object", "properties": {"a": {"type": "array", "items": {"anyOf": []}}}}, "$.a[]: has `anyOf`"),
    ],
)
def test_the_rules_catch_each_fault(schema: dict[str, Any], fault: str) -> None:
    assert any(fault in v for v in schema_violations(schema)), schema_violations(schema)


@pytest.mark.parametrize("t", TOPICS, ids=IDS)
def test_union_variants_agree_on_shared_fields(t: Topic) -> None:
    """A tagged union's schema merges every variant's fields into one object: a field name two
    variants type differently would be described wrongly for one of them."""
    variants = typing.get_args(t.type) or (t.type,)
    seen: dict[str, tuple[str, Any]] = {}
    for v in variants:
        for k, p in foxglove_schema(v)["properties"].items():
            if k == "type":
                continue
            if k in seen:
                assert seen[k][1] == p, f"{t.name}.{k}: {seen[k][0]} and {v.__name__} differ"
            else:
                seen[k] = (v.__name__, p)


# --- sample payloads of every variant, built from the types themselves --------------------------


def _number(c: Any, integer: bool) -> float | int:
    lo = c.ge if c.ge is not None else (c.gt + 1 if c.gt is not None else None)
    hi = c.le if c.le is not None else (c.lt - 1 if c.lt is not None else None)
    v: float = 1 if lo is None else lo
    if hi is not None and v > hi:
        v = hi if c.lt is None else (lo + c.lt) / 2 if lo is not None else c.lt - 1
    if c.gt is not None and v <= c.gt:
        v = (c.gt + (hi if hi is not None else c.gt + 2)) / 2
    return int(v) if integer else float(v)


def sample(ti: mi.Type, depth: int = 0) -> Any:
    if isinstance(ti, mi.StructType):
        return {f.encode_name: sample(f.type, depth + 1) for f in ti.fields} | (
            {ti.tag_field: ti.tag} if ti.tag_field else {}
        )
    if isinstance(ti, mi.UnionType):
        return sample(ti.types[0], depth)
    if isinstance(ti, mi.LiteralType):
        return ti.values[0]
    if isinstance(ti, mi.BoolType):
        return True
    if isinstance(ti, mi.IntType):
        return _number(ti, True)
    if isinstance(ti, mi.FloatType):
        return _number(ti, False)
    if isinstance(ti, mi.StrType):
        if ti.pattern:
            return "uav1"
        return "x" * max(1, ti.min_length or 0)
    if isinstance(ti, mi.ListType | mi.FrozenSetType | mi.SetType | mi.VarTupleType):
        return [sample(ti.item_type, depth + 1)] if depth < 6 else []
    if isinstance(ti, mi.DictType):
        return {}
    if isinstance(ti, mi.AnyType):
        return "x"
    raise AssertionError(f"no sample for {ti}")


def variants_of(t: Topic) -> list[Any]:
    return list(typing.get_args(t.type) or (t.type,))


@pytest.mark.parametrize("t", TOPICS, ids=IDS)
def test_real_payloads_of_every_variant_validate_against_the_channel_schema(t: Topic) -> None:
    schema = registry_schema(t)
    jsonschema.validators.validator_for(schema).check_schema(schema)
    for v in variants_of(t):
        msg = msgspec.convert(sample(mi.type_info(v)), v)  # the constraints hold: a valid message
        jsonschema.validate(msgspec.json.decode(encode(msg)), schema)


def test_the_payload_check_can_fail() -> None:
    t = TOPICS[0]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"lon": "not a number"}, registry_schema(t))
