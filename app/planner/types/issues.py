"""Pydantic's validation errors as :class:`FieldIssue` s: one field, one reason in words."""

from __future__ import annotations

from collections.abc import Callable

from pydantic import ValidationError

from app.planner.types.errors import FieldIssue

_MESSAGES = {"extra_forbidden": "unknown field", "missing": "field required"}


def body_loc(raw: tuple[int | str, ...]) -> tuple[str | int, ...]:
    """Pydantic's location without its model and union-branch names (``Scenario``, ``int[...]``)."""
    return tuple(p for p in raw if not (isinstance(p, str) and (p[:1].isupper() or "[" in p)))


def field_issues(
    exc: ValidationError, loc: Callable[[tuple[int | str, ...]], tuple[str | int, ...]] = body_loc
) -> list[FieldIssue]:
    """Each error of ``exc`` at its place in the body (``loc`` of pydantic's location), with
    "unknown field", "field required", and value errors without pydantic's "Value error, "."""
    issues = []
    for err in exc.errors():
        message = _MESSAGES.get(err["type"], err["msg"])
        if err["type"] == "value_error":
            message = message.removeprefix("Value error, ")
        issues.append(FieldIssue(loc(err["loc"]), message))
    return issues
