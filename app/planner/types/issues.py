"""Pydantic's validation errors as :class:`FieldIssue` s: one field, one reason in words."""

from __future__ import annotations

from pydantic import ValidationError

from app.planner.types.errors import FieldIssue

_MESSAGES = {"extra_forbidden": "unknown field", "missing": "field required"}


def field_issues(exc: ValidationError, prefix: tuple[str | int, ...] = ()) -> list[FieldIssue]:
    """Each error of ``exc`` at its place in the body (under ``prefix``), without pydantic's
    model and union-branch names in the path, and with "Value error, " dropped."""
    issues = []
    for err in exc.errors():
        message = _MESSAGES.get(err["type"], err["msg"])
        if err["type"] == "value_error":
            message = message.removeprefix("Value error, ")
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and (p[:1].isupper() or "[" in p)))
        issues.append(FieldIssue(prefix + loc, message))
    return issues
