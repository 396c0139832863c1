"""Re-solve part of a plan with the exact RP model (issue 20): one robot's path planned again by
RP(T, R, kappa) (:mod:`app.planner.exact.robot_model`, eqs. 1-9) with every other robot fixed to
its path in the plan.

The model is the trial's own, without the order between identical robots (a plan's robots
need not respect it), so eq. 8 stays exact for every robot: a robot fixed to its path is
charged for sensing the cells it now explores first, and spared those the re-planned robot now
explores before it. The plan it starts from is a solution (the MIP start), so the optimum
completes no later; any plan it returns is replayed. Each robot's optimum is exact given the
others, and the robots are taken one at a time, the one that explores fewest cells first, so
the count of solves (not the clock) decides the answer; the trial's time limit and the
search's deadline end a solve early, like every solve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from app.planner.compile.bounds import ExplorationBound
from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.compile.solution import Solution
from app.planner.exact.robot_model import build_model, robot_paths, set_start_values
from app.planner.exact.solver import SolveOptions, solve
from app.planner.types.stopping import Stopper


class PinnedModel:
    """RP for a plan's team without the order between identical robots, whose position and
    move variables can be pinned to a plan's paths except where a predicate frees them."""

    def __init__(
        self, instance: Instance, team: tuple[Robot, ...], bound: ExplorationBound, stop: Stopper
    ) -> None:
        self.instance, self.team = instance, team
        self.model = build_model(instance, team, bound, "completion", stop, symmetry=False)
        # Fixed by the build (the start cells): never freed.
        self._fixed_l = {k for k in self.model.L_INDEX if self.model.l[k].fixed}
        self._fixed_x = {k for k in self.model.X_INDEX if self.model.x[k].fixed}

    def pin(self, paths: list[list[int]], free: Callable[[int, int], bool]) -> None:
        """Every variable valued as in ``paths`` (a MIP start), and ``l[r, t, c]`` fixed there
        unless ``free(r, t)``, ``x[r, t, c, c']`` unless ``free(r, t + 1)``."""
        m = self.model
        for k in m.L_INDEX:
            if k not in self._fixed_l:
                m.l[k].unfix()
        for k in m.X_INDEX:
            if k not in self._fixed_x:
                m.x[k].unfix()
        set_start_values(m, self.instance, paths, self.team)
        for k in m.L_INDEX:
            if not free(k[0], k[1]):
                m.l[k].fix()
        for k in m.X_INDEX:
            if not free(k[0], k[1] + 1):
                m.x[k].fix()

    def paths(self) -> list[list[int]]:
        """Each robot's cell at each instant in the model's solution."""
        return robot_paths(self.model, len(self.team), self.instance.instants)


def _only_robot(r: int) -> Callable[[int, int], bool]:
    """Robot r free at every instant, every other robot pinned."""
    return lambda robot, _instant: robot == r


@dataclass(frozen=True)
class Resolved:
    solution: Solution
    """The best plan: the one given, or a re-solved one that completes earlier."""
    solves: int
    improvements: int


def resolve_robots(
    instance: Instance,
    plan: Solution,
    bound: ExplorationBound,
    lower_bound: int,
    options: SolveOptions,
    stop: Stopper,
    max_robots: int,
) -> Resolved:
    """Re-plan up to ``max_robots`` robots of ``plan`` one at a time (fewest cells explored
    first), each by RP with the others fixed, keeping every plan that completes earlier; stop at
    ``lower_bound``. Raises DeadlineReached or StopRequested as the solver does."""
    team = plan.robots
    pinned = PinnedModel(instance, team, bound, stop)
    order = sorted(range(len(team)), key=lambda r: (plan.replay.first_explorations[r], r))
    best, solves, improvements = plan, 0, 0
    for r in order[:max_robots]:
        if best.completion_epochs <= lower_bound:
            break
        stop.check()
        pinned.pin(best.paths, _only_robot(r))
        outcome = solve(pinned.model, options, 0.0, warm_start=True, stop=stop)
        solves += 1
        if not outcome.has_solution:
            continue
        paths = pinned.paths()
        if any(c < 0 for path in paths for c in path):
            continue
        candidate = Solution.replayed(instance, paths, team)
        reached = candidate.replay.explored_by_instant[-1] >= instance.required_cells
        if candidate.battery_ok and reached and candidate.completion_epochs < best.completion_epochs:
            best, improvements = candidate, improvements + 1
    return Resolved(best, solves, improvements)
