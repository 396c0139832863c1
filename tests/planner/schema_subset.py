"""A JSON Schema (2020-12) checker for the keywords pydantic emits for our models, so the tests can
ask "does the published schema admit this document?" without a validator dependency. It raises on
a keyword it does not know, so a schema that grows past it fails loudly instead of passing."""

from __future__ import annotations

import re
from typing import Any

_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    # JSON Schema: an integer is any number with a zero fractional part (1.0 included).
    "integer": lambda v: (
        (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
    ),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
    "boolean": lambda v: isinstance(v, bool),
    "null": lambda v: v is None,
}
_IGNORED = {"title", "description", "default", "$defs", "examples"}
# RFC 3339 sec. 5.6 date-time ("T" and "Z" in either case), with its numeric ranges.
_RFC3339 = re.compile(
    r"\d{4}-(0[1-9]|1[0-2])-(0[1-9]|[12]\d|3[01])[Tt]([01]\d|2[0-3]):[0-5]\d:([0-5]\d|60)(\.\d+)?"
    r"([Zz]|[+-]([01]\d|2[0-3]):[0-5]\d)"
)


def admits(schema: dict[str, Any], value: Any, root: dict[str, Any] | None = None) -> bool:
    """True when ``value`` is valid against ``schema``."""
    root = root if root is not None else schema
    for key, rule in schema.items():
        if key in _IGNORED or key in ("then", "else"):
            continue
        if not _check(key, rule, schema, value, root):
            return False
    return True


def _check(key: str, rule: Any, schema: dict[str, Any], value: Any, root: dict[str, Any]) -> bool:
    if key == "$ref":
        target: Any = root
        for part in rule.removeprefix("#/").split("/"):
            target = target[part]
        return admits(target, value, root)
    if key == "type":
        return any(_TYPES[t](value) for t in ([rule] if isinstance(rule, str) else rule))
    if key in ("anyOf", "oneOf", "allOf"):
        hits = sum(admits(s, value, root) for s in rule)
        return {"anyOf": hits >= 1, "oneOf": hits == 1, "allOf": hits == len(rule)}[key]
    if key == "not":
        return not admits(rule, value, root)
    if key == "if":
        branch = "then" if admits(rule, value, root) else "else"
        return admits(schema.get(branch, {}), value, root)
    if key == "enum":
        return value in rule
    if key == "const":
        return bool(value == rule)
    return _keyword(key, rule, schema, value, root)


def _keyword(key: str, rule: Any, schema: dict[str, Any], value: Any, root: dict[str, Any]) -> bool:
    number = _TYPES["number"](value)
    if key in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        if not number:
            return True
        return {
            "minimum": value >= rule,
            "maximum": value <= rule,
            "exclusiveMinimum": value > rule,
            "exclusiveMaximum": value < rule,
        }[key]
    if key == "format":
        if rule != "date-time":
            raise AssertionError(f"format {rule!r} is not understood by this checker")
        return not isinstance(value, str) or _RFC3339.fullmatch(value) is not None
    if key in ("minLength", "maxLength", "pattern"):
        if not isinstance(value, str):
            return True
        if key == "pattern":
            return re.search(rule, value) is not None
        return len(value) >= rule if key == "minLength" else len(value) <= rule
    if key in ("minItems", "maxItems", "items", "prefixItems"):
        if not isinstance(value, list):
            return True
        if key == "minItems":
            return len(value) >= rule
        if key == "maxItems":
            return len(value) <= rule
        if key == "prefixItems":
            return all(admits(s, v, root) for s, v in zip(rule, value, strict=False))
        rest = value[len(schema.get("prefixItems", [])) :]
        return all(admits(rule, v, root) for v in rest)
    if key in ("properties", "required", "additionalProperties"):
        if not isinstance(value, dict):
            return True
        if key == "required":
            return all(name in value for name in rule)
        if key == "properties":
            return all(admits(rule[name], v, root) for name, v in value.items() if name in rule)
        extra = [name for name in value if name not in schema.get("properties", {})]
        return not extra if rule is False else all(admits(rule, value[n], root) for n in extra)
    raise AssertionError(f"schema keyword {key!r} is not understood by this checker")
