"""The study's table: one row per point from its outcome (a plan, an error, or not finished), so
that the service and the command line show the same table."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from app.planner.study.grid import Study, figure_names
from app.planner.types.curve import CoverageCurve
from app.planner.types.errors import SarplanError
from app.planner.types.plan import Plan, PlanStatus
from app.planner.types.study import (
    CurveValue,
    PointError,
    PointStatus,
    StudyCurve,
    StudyProgress,
    StudyRow,
    StudyStatus,
    StudyTable,
)


@dataclass(frozen=True)
class PointPlan:
    """What the table shows of a point's plan (the service reads these fields, not the whole plan)."""

    status: PlanStatus
    feasible: bool
    fleet_size: int | None
    fleet_size_proven_minimal: bool
    fleet_size_lower_bound: int
    exploration_rate: float
    completion_s: float | None
    explored_fraction: float
    time_limit_reached: bool
    curves: list[StudyCurve] | None = None

    @classmethod
    def of(cls, plan: Plan) -> PointPlan:
        return cls(
            status=plan.status,
            feasible=plan.feasible,
            fleet_size=plan.fleet_size,
            fleet_size_proven_minimal=plan.fleet_size_proven_minimal,
            fleet_size_lower_bound=plan.fleet_size_lower_bound,
            exploration_rate=plan.exploration_rate,
            completion_s=plan.completion_s,
            explored_fraction=plan.explored_fraction,
            time_limit_reached=plan.time_limit_reached,
            curves=[study_curve(curve) for curve in plan.curves] if plan.curves is not None else None,
        )


def study_curve(curve: CoverageCurve) -> StudyCurve:
    """A coverage curve as the study shows it: percentages, without the paths (the point's plan
    has them)."""
    return StudyCurve(
        fleet_size=curve.fleet_size,
        profile=curve.profile,
        proven=curve.proven,
        time_limit_reached=curve.time_limit_reached,
        message=curve.message,
        values=[
            CurveValue(
                instant=p.instant,
                time_s=p.time_s,
                explored_cells=p.explored_cells,
                explored_percent=round(p.explored_fraction * 100, 4),
                upper_bound_cells=p.upper_bound_cells,
                upper_bound_percent=round(p.upper_bound_fraction * 100, 4),
            )
            for p in curve.points
        ],
    )


@dataclass(frozen=True)
class PointOutcome:
    """How a point stands: its status, and its plan's summary or its error once it ended."""

    status: PointStatus
    plan: PointPlan | None = None
    error: PointError | None = None

    @classmethod
    def planned(cls, plan: Plan) -> PointOutcome:
        return cls("succeeded", PointPlan.of(plan))

    @classmethod
    def failed(cls, error: SarplanError) -> PointOutcome:
        return cls("failed", error=PointError(title=error.title, detail=error.detail))


def study_row(study: Study, index: int, outcome: PointOutcome) -> StudyRow:
    point = study.points[index]
    plan = outcome.plan
    return StudyRow(
        index=point.index,
        parameters=point.parameters,
        profile=point.profile,
        status=outcome.status,
        plan_status=plan.status if plan else None,
        feasible=plan.feasible if plan else None,
        fleet_size=plan.fleet_size if plan else None,
        fleet_size_proven_minimal=plan.fleet_size_proven_minimal if plan else None,
        fleet_size_lower_bound=plan.fleet_size_lower_bound if plan else None,
        exploration_rate=plan.exploration_rate if plan else None,
        completion_s=plan.completion_s if plan else None,
        explored_percent=round(plan.explored_fraction * 100, 4) if plan else None,
        time_limit_reached=plan.time_limit_reached if plan else None,
        error=outcome.error,
        curves=plan.curves if plan else None,
    )


_FINISHED = frozenset({"succeeded", "failed", "canceled"})


def study_progress(statuses: Mapping[str, int]) -> StudyProgress:
    """Progress from the number of points in each status."""
    return StudyProgress(
        total=sum(statuses.values()),
        finished=sum(n for s, n in statuses.items() if s in _FINISHED),
        succeeded=statuses.get("succeeded", 0),
        failed=statuses.get("failed", 0),
        canceled=statuses.get("canceled", 0),
        running=statuses.get("running", 0) + statuses.get("canceling", 0),
        queued=statuses.get("queued", 0),
    )


def study_status(progress: StudyProgress, *, canceled: bool) -> StudyStatus:
    """Derived from the points (see :data:`app.planner.types.study.StudyStatus`)."""
    if progress.finished == progress.total:
        return "canceled" if canceled else "succeeded"
    if canceled:
        return "canceling"
    return "queued" if progress.queued == progress.total else "running"


def study_table(study: Study, outcomes: Sequence[PointOutcome], *, canceled: bool = False) -> StudyTable:
    """The table of ``study`` from each point's outcome, in point order; ``canceled``: a cancel
    of the study was asked."""
    if len(outcomes) != len(study.points):
        raise ValueError(f"{len(outcomes)} outcomes for {len(study.points)} points")
    rows = [study_row(study, i, outcome) for i, outcome in enumerate(outcomes)]
    progress = study_progress(Counter(row.status for row in rows))
    return StudyTable(
        name=study.name,
        parameters=[key.name for key in study.keys],
        curve_fleet_sizes=study.curve_fleet_sizes,
        status=study_status(progress, canceled=canceled),
        progress=progress,
        rows=rows,
        figures=figure_names(study),
    )
