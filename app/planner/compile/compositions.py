"""Compositions of a fleet and the order in which the fleet search tries them (Algorithm 1
over a mixed fleet).

A composition sends n_i robots of fleet entry i (0 <= n_i <= available_i, not all 0). Objective
"robots": fewest robots, then least total cost; "cost": least total cost, then fewest robots.
Completion breaks the remaining ties, so every composition with the answer's key is tried.
Among compositions with one key the search goes in descending lexicographic order of the counts
(more of the earlier entries first): a fixed order, so the answer is the same on every run.

With one entry this is Algorithm 1 itself: 1, 2, ... TFS robots.

Feasibility is monotone: with one more robot (whose kind can pay the fixed draw of the whole
horizon, and within the launch limits) a plan stays a plan, the extra robot staying at its
start. So a composition proven infeasible rules out every composition with at most as many
robots of each kind (:func:`dominated_by`).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from fractions import Fraction

from app.planner.compile.instance import Instance
from app.planner.compile.robots import Composition, composition_cost
from app.planner.types.errors import LimitExceededError

Key = tuple[Fraction, Fraction]
"""(total robots, total cost) or (total cost, total robots), exact."""


def composition_key(instance: Instance, counts: Composition) -> Key:
    robots = Fraction(sum(counts))
    cost = composition_cost(instance.kinds, counts)
    return (cost, robots) if instance.objective == "cost" else (robots, cost)


def count_compositions(instance: Instance) -> int:
    """Compositions the search may try: all but sending nobody, which counts too when
    replanning."""
    total = 1
    for kind in instance.kinds:
        total *= kind.available + 1
    return total if instance.replanning else total - 1


def check_compositions(instance: Instance, max_compositions: int) -> None:
    """A mixed fleet with more compositions than ``max_compositions`` is refused."""
    if len(instance.kinds) == 1:
        return
    n = count_compositions(instance)
    if n > max_compositions:
        raise LimitExceededError.of(
            ("fleet", "mix"),
            f"{n} compositions (the product of each entry's available + 1, less one)",
            max_compositions,
            "max_compositions",
        )


def ordered_compositions(instance: Instance) -> list[Composition]:
    """Every composition, in the search's order."""
    least = 0 if instance.replanning else 1
    if len(instance.kinds) == 1:
        return [(r,) for r in range(least, instance.kinds[0].available + 1)]
    ranges = [range(kind.available + 1) for kind in instance.kinds]
    every = [c for c in itertools.product(*ranges) if any(c) or instance.replanning]
    every.sort(key=lambda c: tuple(-n for n in c))
    every.sort(key=lambda c: composition_key(instance, c))
    return every


def dominated_by(counts: Composition, infeasible: Iterable[Composition]) -> Composition | None:
    """A composition proven infeasible with at least as many robots of each kind, if any."""
    for other in infeasible:
        if all(a <= b for a, b in zip(counts, other, strict=True)):
            return other
    return None
