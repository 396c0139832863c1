"""The service's errors across a process boundary (app/services/errors.py encode_error /
decode_error): the solver and rendering processes send them as (class, args, attributes), since
several cannot be pickled as they are (a plain pickle calls the class with its args)."""

from __future__ import annotations

import pickle

import pytest

from app.planner import FieldIssue, InvalidScenarioError, LimitExceededError, PlanningTimeLimit, SarplanError
from app.services.errors import InternalError, RetryLater, decode_error, encode_error

ERRORS: list[SarplanError] = [
    InvalidScenarioError([FieldIssue(("area", "width_m"), "must be positive"), FieldIssue(("fleet",), "x")]),
    LimitExceededError([FieldIssue(("fleet", "available"), "150 robots exceed the configured limit of 100")]),
    PlanningTimeLimit("the time budget of the search was reached"),
    RetryLater("busy", retry_after_s=7),
]


def test_the_errors_with_issues_do_not_survive_a_plain_pickle() -> None:
    """Why the codec exists: pickling calls InvalidScenarioError(message), not (issues)."""
    with pytest.raises(Exception):  # noqa: B017 - whatever the class's __init__ raises
        pickle.loads(pickle.dumps(ERRORS[0]))


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: type(e).__name__)
def test_every_error_comes_back_the_same(error: SarplanError) -> None:
    back = decode_error(pickle.loads(pickle.dumps(encode_error(error))), "the test")
    assert type(back) is type(error)
    assert str(back) == str(error)
    assert back.__dict__ == error.__dict__
    if isinstance(error, InvalidScenarioError):
        assert isinstance(back, InvalidScenarioError)
        assert [(i.loc, i.message) for i in back.issues] == [(i.loc, i.message) for i in error.issues]


@pytest.mark.parametrize("value", [(ValueError, ("x",), {}), "not an error", (int, (), {})])
def test_anything_else_is_an_internal_error_naming_its_sender(value: object) -> None:
    back = decode_error(value, "the rendering process")
    assert isinstance(back, InternalError)
    assert "the rendering process answered with" in str(back)
