"""The size of a model before it is built: its constraint terms (nonzeros), counted from the grid.

Binary counts (``PlannerLimits.max_model_binaries`` and ``max_exact_binaries``) do not bound a
model's size: the exploration-count cut (``constraints.add_exploration_count_cut``, shared by the
per-robot and the flow model) writes, for every instant t, every sensing variable of the instants
up to t, so its terms grow as N^2 per cell. A corridor of 3 cells over 5,000 instants is a flow
model of 50,000 integer variables (below ``max_exact_binaries``) and 25 million terms. The counts
here follow the families of both builders term by term (fixed variables included, so they are at
most a few terms per family above what Pyomo keeps), in O(cells) from the distance map.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.planner.compile.instance import Instance, paper_model_binaries
from app.planner.exact.flow_model import flow_model_size
from app.planner.types.errors import FieldIssue, LimitExceededError
from app.planner.types.limits import PlannerLimits


@dataclass(frozen=True)
class _Reach:
    """Per reachable cell c (0 <= d_c < N), the instant counts the families are indexed by."""

    n: int
    cells: list[int]
    t_count: dict[int, int]
    """T_c: instants t >= 1 with c reachable (explored_upper, visit, sensing rows)."""
    p_count: dict[int, int]
    """P_c = N - 1 - d_c: instants t >= 1 with c reachable at t - 1 (and conservation rows)."""
    in_terms: dict[int, int]
    """I_c: sum over t >= 1 of the arcs into (t, c)."""
    in_terms_cons: dict[int, int]
    """The same over t <= N - 2 (the conservation rows)."""
    closed: dict[int, int]
    """|{c} U N(c)|: arcs out of c."""


def _reach(instance: Instance) -> _Reach:
    n, dist, grid = instance.instants, instance.distance, instance.grid
    cells = [c for c, d in enumerate(dist) if 0 <= d < n]
    t_count, p_count, in_terms, in_cons, closed = {}, {}, {}, {}, {}
    for c in cells:
        d = dist[c]
        t_count[c] = n - max(1, d)
        p_count[c] = n - 1 - d
        nbhd = [c, *grid.neighbours[c]]
        closed[c] = len(nbhd)
        lows = [max(1, d, dist[j] + 1) for j in nbhd if 0 <= dist[j] < n]
        in_terms[c] = sum(max(0, n - lo) for lo in lows)
        in_cons[c] = sum(max(0, n - 1 - lo) for lo in lows)
    return _Reach(n, cells, t_count, p_count, in_terms, in_cons, closed)


def _fixed_start(instance: Instance) -> int:
    """The one start cell, never sensed; -1 with several launch points (each may be sensed)."""
    return instance.launch[0].cell if len(instance.launch) == 1 else -1


def _shared_terms(rc: _Reach, start: int, copies: int) -> int:
    """Terms of the families both models share: the exploration-count cut (``copies`` sensing
    variables per cell and instant) and the completion objective's rows (eqs. 1, 7, 9)."""
    n = rc.n
    reach_sum = sum(rc.p_count[c] + 1 for c in rc.cells)  # sum_t |reach(t)| = sum_c (N - d_c)
    cut = (
        reach_sum - 1 + copies * sum(rc.t_count[c] * (rc.t_count[c] + 1) // 2 for c in rc.cells if c != start)
    )
    objective = 2 * reach_sum + n + 2 * (n - 1)  # target, completion rows, d monotone (upper)
    return cut + objective


def flow_model_terms(instance: Instance) -> int:
    """Constraint terms of :func:`app.planner.exact.flow_model.build_flow_model` (any robot count)."""
    rc = _reach(instance)
    start = instance.start
    grid = instance.grid
    t, p, i, k = rc.t_count, rc.p_count, rc.in_terms, rc.closed
    others = [c for c in rc.cells if c != start]
    sense = sum(t[c] for c in others)
    moves = sum(p[c] * len(grid.neighbours[c]) for c in rc.cells)
    terms = sum(p[c] * k[c] + rc.in_terms_cons[c] for c in rc.cells)  # conservation
    terms += sum(t[c] + p[c] + i[c] for c in rc.cells)  # explored_upper
    terms += sum(2 * p[c] + t[c] + i[c] for c in rc.cells)  # explored_monotone, explored_visit
    terms += sum((t[c] + i[c] + p[c]) + (2 * t[c] + p[c]) + (t[c] + i[c]) for c in others)  # s families
    terms += 2 * sense + moves  # exploring_cap, fleet_energy
    terms += sum(p[c] + 1 for c in rc.cells)  # frontier
    return terms + _shared_terms(rc, start, 1)


def robot_model_terms(instance: Instance, robots: int) -> int:
    """Constraint terms of :func:`app.planner.exact.robot_model.build_model` for ``robots`` robots."""
    rc = _reach(instance)
    start, grid, n = _fixed_start(instance), instance.grid, rc.n
    t, p, i, k = rc.t_count, rc.p_count, rc.in_terms, rc.closed
    others = [c for c in rc.cells if c != start]
    sense = sum(t[c] for c in others)
    moves = sum(p[c] * len(grid.neighbours[c]) for c in rc.cells)
    reach_sum = sum(p[c] + 1 for c in rc.cells)
    per_robot = reach_sum  # one_place
    per_robot += sum(p[c] * (k[c] + 1) + i[c] + t[c] for c in rc.cells)  # flow_out, flow_in
    per_robot += sum(2 * t[c] for c in rc.cells)  # explored_visit
    per_robot += sum(2 * t[c] + p[c] + 2 * t[c] + 2 * p[c] for c in others)  # sensing envelope
    per_robot += 2 * (n - 1) + moves + sense  # battery
    per_robot += sense  # energy_cap
    shared = sum(t[c] + p[c] for c in rc.cells) + 2 * sum(p[c] for c in rc.cells)  # explored_upper, monotone
    shared += sum(t[c] for c in rc.cells) * robots  # explored_upper's sum over robots
    symmetry = 2 * (robots - 1) * sense
    return robots * per_robot + shared + symmetry + _shared_terms(rc, start, robots)


def check_model_size(instance: Instance, limits: PlannerLimits) -> None:
    """The 'paper' formulation's model for all TFS robots, against the binaries and terms limits
    (its trials have nothing but that model, so a scenario above them is refused)."""
    robots, n, cells = instance.fleet_available, instance.instants, instance.grid.free_count
    size = paper_model_binaries(instance, robots)
    if size > limits.max_model_binaries:
        raise LimitExceededError(
            [
                FieldIssue(
                    ("fleet", "available"),
                    f"the model for {robots} robots over {n} instants and {cells} cells has "
                    f"{size} binaries, above the configured limit of {limits.max_model_binaries}",
                )
            ]
        )
    terms = robot_model_terms(instance, robots)
    if terms > limits.max_model_terms:
        what = (
            f"the model for {robots} robots over {n} instants and {cells} cells has {terms} "
            "constraint terms (use a shorter target_response_time_s or the 'default' formulation)"
        )
        raise LimitExceededError.of(
            ("target_response_time_s",), what, limits.max_model_terms, "max_model_terms"
        )


def flow_model_too_large(instance: Instance, limits: PlannerLimits) -> str | None:
    """Why the 'default' formulation does not build its flow relaxation (None when it may)."""
    size = flow_model_size(instance)
    if size > limits.max_exact_binaries:
        return f"the exact model ({size} integer variables) is above the limit {limits.max_exact_binaries}"
    terms = flow_model_terms(instance)
    if terms > limits.max_model_terms:
        return f"the exact model ({terms} constraint terms) is above the limit {limits.max_model_terms}"
    return None


def robot_model_too_large(instance: Instance, robots: int, limits: PlannerLimits) -> bool:
    """True when the 'default' formulation does not build the per-robot model for ``robots``."""
    return robot_model_size_limit(instance, robots, limits) is not None


def robot_model_size_limit(instance: Instance, robots: int, limits: PlannerLimits) -> str | None:
    """Why the 'default' formulation does not build the per-robot model (None when it may)."""
    size = paper_model_binaries(instance, robots)
    if size > limits.max_exact_binaries:
        return f"the exact model ({size} binaries) is above the limit {limits.max_exact_binaries}"
    terms = robot_model_terms(instance, robots)
    if terms > limits.max_model_terms:
        return f"the exact model ({terms} constraint terms) is above the limit {limits.max_model_terms}"
    return None
