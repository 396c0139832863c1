"""The one error hierarchy of sarplan.

Planner errors carry no HTTP code; ``app/api/errors.py`` maps them to RFC 9457 problem documents.
Expected outcomes (a fleet size proven infeasible, a trial stopped by its time limit) are results,
not exceptions; an exception means the request is wrong or something broke.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.planner.types.plan import Trial


class SarplanError(Exception):
    """Root of every error sarplan raises on purpose."""

    title = "sarplan error"

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


@dataclass(frozen=True)
class FieldIssue:
    """One problem with one input field.

    ``loc`` is the path to the field inside the request body, e.g. ``("fleet", "profile")`` or
    ``("obstacles", 2, "width_m")``.
    """

    loc: tuple[str | int, ...]
    message: str

    @property
    def field(self) -> str:
        return ".".join(str(p) for p in self.loc) if self.loc else "(body)"

    @property
    def pointer(self) -> str:
        """RFC 6901 JSON pointer to the field."""
        parts = [str(p).replace("~", "~0").replace("/", "~1") for p in self.loc]
        return "/" + "/".join(parts) if parts else ""


class InvalidScenarioError(SarplanError):
    """The scenario cannot be planned as given; each issue names the field and the reason."""

    title = "Invalid scenario"

    def __init__(self, issues: list[FieldIssue]) -> None:
        self.issues = list(issues)
        detail = "; ".join(f"{i.field}: {i.message}" for i in self.issues)
        super().__init__(detail)

    @classmethod
    def single(cls, loc: tuple[str | int, ...], message: str) -> InvalidScenarioError:
        return cls([FieldIssue(loc, message)])


class LimitExceededError(InvalidScenarioError):
    """The scenario is valid but larger than the configured planning limits."""

    title = "Scenario exceeds the configured limits"

    @classmethod
    def of(cls, loc: tuple[str | int, ...], what: str, limit: int, name: str) -> LimitExceededError:
        """ "<what>; this service's limit is <limit> (<name>)": the value and the limit's name."""
        return cls([FieldIssue(loc, f"{what}; this service's limit is {limit} ({name})")])


class InvalidProfileError(InvalidScenarioError):
    """An energy profile is malformed."""

    title = "Invalid energy profile"


class SolverFailure(SarplanError):
    """The MILP solver crashed or returned something we cannot interpret (not 'infeasible')."""

    title = "Solver failure"


class PlannerError(SarplanError):
    """A planner stage was handed what it does not plan (a bug in the caller, not bad input)."""

    title = "Planner error"


class _SearchStopped(SarplanError):
    """The fleet search ended before its answer; ``trials`` holds what was found so far."""

    def __init__(self, detail: str, trials: Sequence[Trial] = ()) -> None:
        super().__init__(detail)
        self.trials = list(trials)


class PlanningCanceled(_SearchStopped):
    """The caller asked the fleet search to stop; ``trials`` holds what was found so far."""

    title = "Planning canceled"


class PlanningTimeLimit(_SearchStopped):
    """The search's deadline passed before it found any plan; ``trials`` holds what was found
    (the trial in progress ends as "unknown", its reason naming the time budget)."""

    title = "Planning time limit reached"


class GeoreferenceError(SarplanError):
    """GeoJSON was requested for a scenario that has no geographic reference."""

    title = "Scenario is not georeferenced"
