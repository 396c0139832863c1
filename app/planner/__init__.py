"""The Mission Planner (paper Sec. IV): a pure library, scenario in, plan out.

No web, queue or database code lives here (enforced by import-linter contracts).
"""

from app.planner.compile.grid import scenario_work
from app.planner.compile.work import ValidationWork, check_replan_work
from app.planner.fleet.curves import coverage_curve, plan_with_curves
from app.planner.fleet.search import (
    SearchProgress,
    plan_mission,
    replan_mission,
    validate_replan,
    validate_scenario,
)
from app.planner.output.exports import FORMATS as EXPORT_FORMATS
from app.planner.output.exports import ExportFormat
from app.planner.output.geojson import plan_to_geojson
from app.planner.study.grid import (
    MAX_FAILING_POINTS,
    Study,
    StudyPoint,
    check_points,
    expand_study,
    figure_names,
    figure_names_of,
    locate_issues,
    parse_study,
)
from app.planner.study.table import (
    PointOutcome,
    PointPlan,
    study_curve,
    study_progress,
    study_status,
    study_table,
)
from app.planner.types.curve import CoverageCurve, CurvePoint
from app.planner.types.errors import (
    FieldIssue,
    GeoreferenceError,
    InvalidProfileError,
    InvalidScenarioError,
    LimitExceededError,
    PlanningCanceled,
    PlanningTimeLimit,
    SarplanError,
    SolverFailure,
)
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import BestSoFar, Plan, Trial
from app.planner.types.profiles import EnergyProfile, builtin_profiles, parse_profile
from app.planner.types.replan import ReplanRequest, parse_replan
from app.planner.types.scenario import MixedFleet, Scenario, parse_scenario
from app.planner.types.study import (
    InvalidStudyError,
    PointError,
    PointStatus,
    StudyProgress,
    StudyRequest,
    StudyRow,
    StudyStatus,
    StudyTable,
)

__all__ = [
    "EXPORT_FORMATS",
    "MAX_FAILING_POINTS",
    "BestSoFar",
    "CoverageCurve",
    "CurvePoint",
    "EnergyProfile",
    "ExportFormat",
    "FieldIssue",
    "GeoreferenceError",
    "InvalidProfileError",
    "InvalidScenarioError",
    "InvalidStudyError",
    "LimitExceededError",
    "MixedFleet",
    "Plan",
    "PlannerLimits",
    "PlanningCanceled",
    "PlanningTimeLimit",
    "PointError",
    "PointOutcome",
    "PointPlan",
    "PointStatus",
    "ReplanRequest",
    "SarplanError",
    "Scenario",
    "SearchProgress",
    "SolverFailure",
    "Study",
    "StudyPoint",
    "StudyProgress",
    "StudyRequest",
    "StudyRow",
    "StudyStatus",
    "StudyTable",
    "Trial",
    "ValidationWork",
    "builtin_profiles",
    "check_points",
    "check_replan_work",
    "coverage_curve",
    "expand_study",
    "figure_names",
    "figure_names_of",
    "locate_issues",
    "parse_profile",
    "parse_replan",
    "parse_scenario",
    "parse_study",
    "plan_mission",
    "plan_to_geojson",
    "plan_with_curves",
    "replan_mission",
    "scenario_work",
    "study_curve",
    "study_progress",
    "study_status",
    "study_table",
    "validate_replan",
    "validate_scenario",
]
