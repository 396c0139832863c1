"""The plan: what the Mission Planner answers (JSON-serialisable value types).

Conventions (see README "Conventions"): instants are numbered 1..N, instant 1 is deployment
(time 0 s), instant i is at (i - 1) * epoch_s seconds. Completion is the number of epochs before
the K-th cell is explored, i.e. sum_t d_t of eqs. 7 and 9. With the scenario's ``start_time`` every
instant also has its absolute ``time`` (start_time + time_s, ISO 8601 in UTC); a replan's times
count from its parent's deployment, so the same start_time keeps them right.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from app.planner.types.curve import CoverageCurve
from app.planner.types.paths import CLOCK_DESCRIPTION, PathPoint, RobotPlan
from app.planner.types.profiles import EnergyProfile
from app.planner.types.scenario import EnergyHorizon

__all__ = [
    "BestSoFar",
    "CellPoint",
    "CompositionEntry",
    "CoverageCurve",
    "GridSummary",
    "Infeasibility",
    "LaunchPointPlan",
    "PathPoint",
    "Plan",
    "PlanStatus",
    "ReplanSummary",
    "Resource",
    "RobotPlan",
    "SolverStats",
    "TimelinePoint",
    "Trial",
]

TrialOutcome = Literal[
    "infeasible_by_bound",  # ruled out by a counting bound before any solve
    "infeasible",  # the solver proved RP(T, R, kappa) infeasible
    "optimal",  # feasible, completion time proven optimal (within mip_rel_gap)
    "feasible",  # feasible, stopped at the time limit with an incumbent (gap reported)
    "unknown",  # stopped at the time limit with neither a solution nor a proof
]

PlanStatus = Literal[
    "optimal",  # minimal fleet size proven and completion time proven optimal
    "feasible",  # a plan meets ERR and TRT but minimality or optimality is not proven
    "infeasible",  # proven: no fleet of at most TFS robots meets ERR within TRT
    "unknown",  # no plan found and infeasibility not proven for every fleet size
]


class _Value(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


SolveStatus = Literal["optimal", "infeasible", "stopped_feasible", "stopped_no_solution"]
"""How one MILP solve ended: proven optimal, proven infeasible, or stopped by a limit
(``SolverStats.stopped_by``) with or without a solution."""

StopReason = Literal["time_limit", "node_limit", "iteration_limit", "solution_limit", "deadline"]
"""The limit that stopped a solve before its proof: the trial's time limit, HiGHS's node,
iteration or solution limit, or the deadline of the whole search."""

_STATUS_BEFORE_ISSUE_9 = {
    "time_limit_feasible": "stopped_feasible",
    "time_limit_no_solution": "stopped_no_solution",
}


def _stored_status(value: object) -> object:
    """Plans stored before issue 9 named every stop a time limit."""
    return _STATUS_BEFORE_ISSUE_9.get(value, value) if isinstance(value, str) else value


class SolverStats(_Value):
    """One MILP solve, in our own terms (no solver object leaves ``app.planner.exact.solver``)."""

    status: Annotated[SolveStatus, BeforeValidator(_stored_status)]
    stopped_by: StopReason | None = Field(
        default=None, description="The limit that stopped the solve before a proof (None: it ended with one)."
    )
    objective: float | None = None
    best_bound: float | None = None
    gap: float | None = Field(default=None, description="Relative MIP gap at the end.")
    wall_time_s: float
    build_time_s: float
    variables: int
    binaries: int
    constraints: int


class Trial(_Value):
    """One fleet size (or, for a mixed fleet, one composition) tried by Algorithm 1 (the curves of
    the paper's Figs. 3 and 4)."""

    fleet_size: int
    composition: list[int] | None = Field(
        default=None, description="Mixed fleets: robots of each fleet.mix entry, in its order."
    )
    cost: float | None = Field(default=None, description="Mixed fleets: the composition's total cost.")
    outcome: TrialOutcome
    reason: str = Field(description="Why this outcome, in words (the bound, the proof, the limit).")
    completion_epochs: int | None = None
    completion_s: float | None = None
    completion_lower_bound_epochs: int | None = None
    explored_fraction_by_instant: list[float] | None = None
    solve_time_s: float = 0.0
    solver: SolverStats | None = None


class BestSoFar(_Value):
    """The best plan the search has found so far, while it goes on (an anytime answer)."""

    fleet_size: int = Field(description="Robots of the best plan so far.")
    composition: list[int] | None = Field(
        default=None, description="Mixed fleets: robots of each fleet.mix entry in that plan."
    )
    fleet_size_lower_bound: int = Field(description="Smallest fleet size not yet ruled out.")
    completion_epochs: int
    completion_s: float
    completion_lower_bound_epochs: int | None = Field(
        description="Proven lower bound on the completion of ``fleet_size`` robots."
    )


class GridSummary(_Value):
    cols: int
    rows: int
    cell_size_m: float
    free_cells: int
    required_cells: int = Field(description="K = ceil(ERR * free_cells) (eq. 1).")
    instants: int = Field(description="N = floor(TRT / epoch_s) instants t_1..t_N.")
    epoch_s: float
    horizon_s: float = Field(description="(N - 1) * epoch_s: time of the last instant.")


class CellPoint(_Value):
    """A grid cell and its centre in the local frame."""

    col: int
    row: int
    x_m: float = Field(description="Cell centre, local frame.")
    y_m: float


class CompositionEntry(_Value):
    """How many robots of one fleet.mix entry the plan sends."""

    profile: str
    count: int
    available: int
    cost_each: float


class LaunchPointPlan(_Value):
    """A launch point and the robots the plan starts there."""

    name: str
    col: int
    row: int
    x_m: float = Field(description="Cell centre, local frame.")
    y_m: float
    max_robots: int | None
    robots: int = Field(description="Robots of the plan shown that start here.")


class ReplanSummary(_Value):
    """What a replan continued from: the field's report and what became of each robot."""

    elapsed_s: float = Field(description="Time of the replan's first instant since deployment [s].")
    continuing: list[int] = Field(description="Ids of the robots that continue from where they are.")
    added: list[int] = Field(description="Ids of the robots sent from the launch points.")
    lost: list[int] = Field(description="Ids reported lost.")
    cannot_last: list[int] = Field(
        description="Ids reported active whose battery cannot last the remaining horizon (planned as lost)."
    )
    explored_before: int = Field(description="Cells explored at the replan's first instant.")
    reinforcements: bool
    deployed: dict[str, int] = Field(
        default_factory=dict,
        description="Robots of each profile deployed so far (parent and earlier plans, lost ones "
        "included, and those this replan adds): a replan of this plan sends only the rest.",
    )


Resource = Literal["time", "energy", "reach"]


class Infeasibility(_Value):
    """Why no fleet within TFS meets ERR within TRT, and what would (issue 11).

    Each figure is either proven (a bound or an exact proof says so) or found (a plan shows it)
    with a proven bound beside it; the ``*_proven`` flags say which."""

    binding_resource: Resource = Field(
        description="What is short: time (more time alone would do), energy (the batteries) or reach "
        "(too few cells are within TRT of the launch points)."
    )
    binding_resource_proven: bool = Field(
        description="A bound on that resource alone rules the target out, or a plan shows that more "
        "time alone meets it (time), or a proof that no TRT does (energy)."
    )
    binding_reason: str
    shortest_trt_s: float | None = Field(
        description="Smallest TRT (a whole number of epochs: N = TRT / epoch_s instants) at which a plan "
        "found of the fleet (all TFS robots, within the launch limits) meets ERR; None when none was found."
    )
    shortest_trt_lower_bound_s: float | None = Field(
        description="No TRT below this meets ERR (proven); None when it is proven that no TRT does."
    )
    shortest_trt_proven: bool = Field(description="shortest_trt_s is the smallest (or: no TRT does).")
    shortest_trt_completion_s: float | None = Field(
        description="When the plan at shortest_trt_s explores the K-th cell: (N - 1) * epoch_s."
    )
    no_trt_suffices: bool = Field(description="Proven: no TRT, however long, meets ERR with this fleet.")
    largest_err: float = Field(description="The largest ERR reachable within TRT: max_explorable_fraction.")
    largest_err_upper_bound: float
    largest_err_proven: bool
    trt_search_limit_s: float | None = Field(
        default=None,
        description="The longest TRT the search for shortest_trt_s looked at, when it found none.",
    )


class TimelinePoint(_Value):
    instant: int
    time_s: float
    time: str | None = Field(
        default=None, description=CLOCK_DESCRIPTION, json_schema_extra={"format": "date-time"}
    )
    explored_cells: int
    explored_fraction: float


class Plan(_Value):
    """The Mission Planner's answer."""

    scenario_name: str
    status: PlanStatus
    feasible: bool = Field(description="A plan meeting ERR within TRT was found.")
    fleet_size: int | None = Field(description="Robots to send (None when none is feasible).")
    fleet_size_proven_minimal: bool
    fleet_size_lower_bound: int = Field(description="Smallest fleet size not proven infeasible.")
    optimal: bool = Field(description="Fleet size minimal and completion time proven optimal.")
    total_fleet_size: int
    profile: EnergyProfile | None = Field(
        description="The fleet's energy profile (None for a mixed fleet: see profiles and composition)."
    )
    profiles: list[EnergyProfile] = Field(
        default_factory=list,
        description="Each fleet entry's profile, in the fleet's order (one for a single-profile fleet).",
    )
    objective: Literal["robots", "cost"] = Field(
        default="robots", description="The order in which compositions were searched (mixed fleets)."
    )
    composition: list[CompositionEntry] | None = Field(
        default=None,
        description="Mixed fleets: robots of each entry in the answer (or in the best-effort plan).",
    )
    total_cost: float | None = Field(default=None, description="Mixed fleets: the composition's cost.")
    grid: GridSummary
    start: CellPoint | None = Field(
        default=None,
        description="The start cell (every robot's first position), when the scenario gives one "
        "start. Absent with launch points and from plans stored before this field existed.",
    )
    launch_points: list[LaunchPointPlan] | None = Field(
        default=None, description="With launch_points: each point and the robots starting there."
    )
    exploration_rate: float
    target_response_time_s: float
    energy_horizon: EnergyHorizon = Field(
        default="trt",
        description=(
            'Until when the batteries pay the fixed draw (the scenario\'s energy_horizon): "trt" to '
            'the last instant of TRT, "completion" to the completion instant, "last_move" to '
            "each robot's own last move; with the last two every robot stays after completion."
        ),
    )
    start_time: datetime | None = Field(
        default=None, description="The scenario's deployment time t_1 (None when it gives none)."
    )
    completion_epochs: int | None
    completion_s: float | None
    completion_lower_bound_epochs: int | None
    explored_cells: int = Field(
        description="Cells explored by the last instant t_N in the plan shown (0 when there is none)."
    )
    explored_area_m2: float
    explored_fraction: float
    max_explorable_fraction: float | None = Field(
        default=None,
        description="When infeasible: the largest fraction all TFS robots can explore by t_N.",
    )
    max_explorable_fraction_upper_bound: float | None = None
    timeline: list[TimelinePoint] = Field(
        description="Explored cells at each instant of the plan shown (empty when there is none)."
    )
    robots: list[RobotPlan]
    trials: list[Trial]
    infeasibility: Infeasibility | None = Field(
        default=None,
        description="When no fleet meets the target: the binding resource, the shortest TRT and the "
        "largest ERR that the fleet can meet (absent from replans and from plans stored before it).",
    )
    curves: list[CoverageCurve] | None = Field(
        default=None,
        description="A study's point: the coverage curve of each fleet size the study asks for.",
    )
    replan: ReplanSummary | None = Field(
        default=None, description="A replan's report: which robots continue, are added, were lost."
    )
    scenario: dict[str, Any] | None = Field(
        default=None,
        description="The scenario this plan answers, as validated (absent from plans stored before it was "
        "kept): what a replan of the plan starts from.",
    )
    message: str = Field(description="The answer in one or two sentences.")
    time_limit_reached: bool = Field(
        default=False,
        description=(
            "The search's time budget (the deadline of the whole search) stopped some of its work: "
            "what is not proven might have been improved with more time."
        ),
    )
    wall_time_s: float
