"""Joint paths replayed against the model: eqs. 3-6 (moves, exploration) and 8 (energy).

Every number a plan reports is recomputed here from the paths, never read from solver
variables, and paths that break the model's rules (a jump, a start elsewhere, a battery below
zero) are rejected as a solver failure.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.planner.compile.energy import EnergyModel, battery_tolerance_j
from app.planner.compile.grid import Grid
from app.planner.compile.instance import Instance
from app.planner.types.errors import SolverFailure

_BATTERY_TOL_J = 1e-6
"""Slack for paths from a MILP (HiGHS's feasibility tolerance), on top of the rounding slack."""


@dataclass(frozen=True)
class Replay:
    """The energy model and exploration applied to joint paths (our check on every solve)."""

    explored_by_instant: list[int]
    battery_j: list[list[float]]
    """battery_j[r][t]"""
    first_explorations: list[int]
    """Per robot: cells it entered while unexplored (sensing paid)."""


def explored_sets(paths: list[list[int]]) -> list[set[int]]:
    """Cells explored by each instant (eqs. 4-6): the union of all visits up to it."""
    sets: list[set[int]] = []
    seen: set[int] = set()
    for t in range(len(paths[0])):
        seen |= {path[t] for path in paths}
        sets.append(set(seen))
    return sets


def replay(grid: Grid, energy: EnergyModel, paths: list[list[int]]) -> Replay:
    """Apply eqs. 4-6 and 8 to joint paths (paths[r][t] = cell index at instant t)."""
    n = len(paths[0])
    explored = {paths[0][0]}
    counts = [len(explored)]
    battery = [[energy.battery_j] for _ in paths]
    firsts = [0] * len(paths)
    for t in range(n - 1):
        entered: set[int] = set()
        for r, path in enumerate(paths):
            c, c2 = path[t], path[t + 1]
            explores = c2 not in explored
            cost = energy.transition_j(grid, c, c2, explores)
            firsts[r] += explores
            entered.add(c2)
            battery[r].append(battery[r][-1] - cost)
        explored |= entered
        counts.append(len(explored))
    return Replay(counts, battery, firsts)


@dataclass(frozen=True)
class Solution:
    paths: list[list[int]]
    replay: Replay
    completion_epochs: int
    """sum_t d_t: instants with fewer than K cells explored (N when never reached)."""

    battery_ok: bool
    """Every battery stays at or above zero (within the rounding and solver slack)."""

    @classmethod
    def replayed(cls, instance: Instance, paths: list[list[int]]) -> Solution:
        """Replay ``paths``; whether they respect the batteries is in ``battery_ok``.

        Paths that start elsewhere or jump are not paths of the model at all: SolverFailure."""
        grid = instance.grid
        for r, path in enumerate(paths):
            if path[0] != instance.start:
                raise SolverFailure(f"robot {r + 1} does not start at the start cell")
            for t in range(len(path) - 1):
                if path[t + 1] != path[t] and path[t + 1] not in grid.neighbours[path[t]]:
                    raise SolverFailure(f"robot {r + 1} jumps between instants {t + 1} and {t + 2}")
        rep = replay(grid, instance.energy, paths)
        tol = _BATTERY_TOL_J + battery_tolerance_j(instance.energy)
        battery_ok = all(min(series) >= -tol for series in rep.battery_j)
        k = instance.required_cells
        completion = sum(1 for n in rep.explored_by_instant if n < k)
        return cls(paths, rep, completion, battery_ok)

    @classmethod
    def from_paths(cls, instance: Instance, paths: list[list[int]]) -> Solution:
        """Replay paths that must be a plan (from a method that keeps the batteries): a battery
        below zero is a failure of that method (SolverFailure)."""
        solution = cls.replayed(instance, paths)
        if not solution.battery_ok:
            raise SolverFailure("a robot's battery drops below zero in the solver's plan")
        return solution
