"""How a caller stops a running search: ``should_stop`` (cancel, shutdown) and a deadline.

Both are polled at a fine grain by every stage: the greedy (per restart and every few
transitions), the state search (every ~1000 successor states), the model builders (per family
and per chunk of a family's loop), before the translation to HiGHS, and inside HiGHS (its
``time_limit`` and its interrupt callback).

- ``should_stop`` returning True raises :class:`StopRequested` wherever it is seen; the fleet
  search turns it into ``PlanningCanceled`` with the trials so far.
- A passed deadline is sticky (:attr:`Stopper.reached`). Work that can end with what it has
  (greedy, state search, a HiGHS solve) does so; work that cannot (building a model) raises
  :class:`DeadlineReached`, which the trial in progress catches to end with its best plan.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

StopCallback = Callable[[], bool]


class StopRequested(Exception):
    """``should_stop`` said so (internal; the fleet search raises ``PlanningCanceled``)."""


class DeadlineReached(Exception):
    """The deadline passed inside work that has no partial result (internal to the planner)."""


RETURN_RESERVE_S = 0.5
"""Of a search's deadline, the time kept to assemble and return the plan after the work stops
(or a tenth of the time left, when that is less). Measured on the frontier's 50 x 50-cell
blocks: without it, a search that ran to its deadline returned 0.07-0.17 s after it."""


def work_deadline(deadline: float | None) -> float | None:
    """The instant a search's work stops, so that its plan is returned by ``deadline`` (a
    ``time.monotonic()`` instant; None: no deadline)."""
    if deadline is None:
        return None
    left = max(0.0, deadline - time.monotonic())
    return deadline - min(RETURN_RESERVE_S, left / 10)


@dataclass
class Stopper:
    """The caller's stop request and deadline (a ``time.monotonic()`` instant), polled as one."""

    should_stop: StopCallback | None = None
    deadline: float | None = None
    reached: bool = False
    """The deadline was seen passed by some check (the plan then says time_limit_reached)."""

    def deadline_passed(self) -> bool:
        if not self.reached and self.deadline is not None and time.monotonic() >= self.deadline:
            self.reached = True
        return self.reached

    def check_cancel(self) -> None:
        if self.should_stop is not None and self.should_stop():
            raise StopRequested

    def expired(self) -> bool:
        """Raise StopRequested on a stop request; True once the deadline has passed."""
        self.check_cancel()
        return self.deadline_passed()

    def check(self) -> None:
        """For work without a partial result: raise StopRequested or DeadlineReached."""
        if self.expired():
            raise DeadlineReached

    def remaining_s(self) -> float | None:
        """Seconds to the deadline (None without one; 0 once passed)."""
        if self.deadline is None:
            return None
        return max(0.0, self.deadline - time.monotonic())


RULE_POLL_EVERY = 1000
"""Rule calls (one per constraint built) between two polls while a model is built."""


def polled(stop: Stopper, rule: Callable[..., Any], every: int = RULE_POLL_EVERY) -> Callable[..., Any]:
    """``rule`` (a Pyomo constraint rule), checking ``stop`` every ``every`` calls: a family
    with a million constraints is interrupted within a thousand of them."""
    calls = 0

    def checked(*args: Any) -> Any:
        nonlocal calls
        calls += 1
        if calls % every == 0:
            stop.check()
        return rule(*args)

    return checked
