"""Joint paths replayed against the model: eqs. 3-6 (moves, exploration) and 8 (energy).

Every number a plan reports is recomputed here from the paths, never read from solver
variables, and paths that break the model's rules (a jump, a start elsewhere, a battery below
zero) are rejected as a solver failure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from app.planner.compile.energy import EnergyModel, battery_tolerance_j
from app.planner.compile.grid import Grid
from app.planner.compile.horizon import charged_transitions, end_at_completion
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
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
    charged_transitions: list[int]
    """Per robot: the transitions on which it paid the fixed draw (:mod:`app.planner.compile.horizon`)."""


def explored_sets(paths: list[list[int]], before: frozenset[int] = frozenset()) -> list[set[int]]:
    """Cells explored by each instant (eqs. 4-6): the union of all visits up to it, and the
    cells explored ``before`` the first instant."""
    sets: list[set[int]] = []
    seen: set[int] = set(before)
    for t in range(len(paths[0])):
        seen |= {path[t] for path in paths}
        sets.append(set(seen))
    return sets


def replay(
    grid: Grid,
    energies: Sequence[EnergyModel],
    paths: list[list[int]],
    batteries_j: Sequence[float] | None = None,
    explored_at_start: frozenset[int] = frozenset(),
    instants: int | None = None,
    charged: Sequence[int] | None = None,
) -> Replay:
    """Apply eqs. 4-6 and 8 to joint paths (paths[r][t] = cell index at instant t); robot r
    draws on ``energies[r]`` (one model for all robots when one is given) from
    ``batteries_j[r]`` (default: each model's full battery); ``explored_at_start`` is explored
    at the first instant besides the robots' cells (replanning). Robot r pays the fixed draw on
    its first ``charged[r]`` transitions (default all: the paper's energy horizon; see
    :mod:`app.planner.compile.horizon`)."""
    n = len(paths[0]) if paths else (instants or 1)
    models = list(energies) if len(energies) == len(paths) else [energies[0]] * len(paths)
    start_j = list(batteries_j) if batteries_j is not None else [e.battery_j for e in models]
    explored = {path[0] for path in paths} | explored_at_start
    counts = [len(explored)]
    battery = [[b] for b in start_j]
    firsts = [0] * len(paths)
    ends = list(charged) if charged is not None else [n - 1] * len(paths)
    # EnergyModel.transition_j's sum, term for term in its order, with its terms looked up once
    # (the replay runs for every plan the improvement phase tries; test_solution checks that the
    # two agree to the bit).
    fixed = [m.fixed_j for m in models]
    straight = [m.move_straight_j for m in models]
    diagonal = [m.move_diagonal_j for m in models]
    explore = [m.explore_j for m in models]
    cells = grid.cells
    for t in range(n - 1):
        entered: set[int] = set()
        for r, path in enumerate(paths):
            c, c2 = path[t], path[t + 1]
            if c == c2:
                move = 0.0
            else:
                (x0, y0), (x1, y1) = cells[c], cells[c2]
                move = diagonal[r] if x0 != x1 and y0 != y1 else straight[r]
            cost = (fixed[r] if t < ends[r] else 0.0) + move
            if c2 not in explored:
                cost += explore[r][c2]
                firsts[r] += 1
            entered.add(c2)
            battery[r].append(battery[r][-1] - cost)
        explored |= entered
        counts.append(len(explored))
    return Replay(counts, battery, firsts, ends)


@dataclass(frozen=True)
class Solution:
    paths: list[list[int]]
    robots: tuple[Robot, ...]
    """paths[r] is robot r's (its kind, its possible starts, its first battery)."""
    replay: Replay
    completion_epochs: int
    """sum_t d_t: instants with fewer than K cells explored (N when never reached)."""

    battery_ok: bool
    """Every battery stays at or above zero (within the rounding and solver slack)."""

    @classmethod
    def replayed(
        cls, instance: Instance, paths: list[list[int]], robots: tuple[Robot, ...] | None = None
    ) -> Solution:
        """Replay ``paths`` of ``robots`` (default: as many robots of the fleet's one kind, from
        its one start); whether they respect the batteries is in ``battery_ok``.

        Under an energy horizon that ends the mission at completion, the paths are first cut
        there (every robot stays after tau), and each robot pays the fixed draw on its charged
        transitions only (:mod:`app.planner.compile.horizon`).

        Paths that start where their robot may not, overfill a launch point or jump are not
        paths of the model at all: SolverFailure."""
        grid = instance.grid
        if robots is None:
            robots = instance.robots((len(paths),))
        if len(robots) != len(paths):
            raise SolverFailure(f"{len(paths)} paths for {len(robots)} robots")
        for r, path in enumerate(paths):
            if path[0] not in robots[r].starts:
                raise SolverFailure(f"robot {r + 1} does not start at one of its start cells")
            for t in range(len(path) - 1):
                if path[t + 1] != path[t] and path[t + 1] not in grid.neighbours[path[t]]:
                    raise SolverFailure(f"robot {r + 1} jumps between instants {t + 1} and {t + 2}")
        _check_launch_limits(instance, paths, robots)
        energies = [instance.kinds[robot.kind].energy for robot in robots]
        starts_j = [robot.battery_j for robot in robots]
        horizon = instance.energy_horizon
        charged = None
        if horizon != "trt" and paths:
            tau = _first_reaching(paths, instance.explored_at_start, instance.required_cells)
            paths = end_at_completion(paths, tau)
            charged = charged_transitions(horizon, paths, tau)
        rep = replay(grid, energies, paths, starts_j, instance.explored_at_start, instance.instants, charged)
        battery_ok = all(
            min(series) >= -(_BATTERY_TOL_J + battery_tolerance_j(energy))
            for series, energy in zip(rep.battery_j, energies, strict=True)
        )
        k = instance.required_cells
        completion = sum(1 for n in rep.explored_by_instant if n < k)
        return cls(paths, robots, rep, completion, battery_ok)

    @classmethod
    def from_paths(
        cls, instance: Instance, paths: list[list[int]], robots: tuple[Robot, ...] | None = None
    ) -> Solution:
        """Replay paths that must be a plan (from a method that keeps the batteries): a battery
        below zero is a failure of that method (SolverFailure)."""
        solution = cls.replayed(instance, paths, robots)
        if not solution.battery_ok:
            raise SolverFailure("a robot's battery drops below zero in the solver's plan")
        return solution


def _first_reaching(paths: list[list[int]], before: frozenset[int], required: int) -> int:
    """tau (:func:`app.planner.compile.horizon.completion_instant`) of ``paths``, counted as
    they go, without the explored set of every instant."""
    seen = set(before)
    for t in range(len(paths[0])):
        seen.update(path[t] for path in paths)
        if len(seen) >= required:
            return t
    return len(paths[0]) - 1


def _check_launch_limits(instance: Instance, paths: list[list[int]], robots: tuple[Robot, ...]) -> None:
    """At most max_robots of the robots sent start at each launch point (robots in the field
    are not sent from one)."""
    sent = [path for path, robot in zip(paths, robots, strict=True) if robot.robot_id is None]
    for point in instance.launch:
        if point.max_robots is None:
            continue
        starting = sum(1 for path in sent if path[0] == point.cell)
        if starting > point.max_robots:
            where = point.name or f"cell {point.cell}"
            raise SolverFailure(f"{starting} robots start at {where}, at most {point.max_robots} may")
