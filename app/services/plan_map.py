"""A mission's plan as the dashboard's map draws it: the stored plan and the scenario it
carries, laid out by the planner (the plan's own rules: ready or not as ``GET
/missions/{id}/plan``, another tenant's mission unknown)."""

from __future__ import annotations

from sqlalchemy.engine import Engine

from app.config import Settings
from app.planner import Plan, parse_scenario
from app.planner.output.site_map import MapFrame, PlanMap, plan_map
from app.services.errors import ConflictError
from app.services.missions import get_plan


def get_plan_map(
    engine: Engine, tenant: str, mission_id: str, settings: Settings, frame: MapFrame
) -> PlanMap:
    plan = Plan.model_validate(get_plan(engine, tenant, mission_id, settings))
    if plan.scenario is None:
        raise ConflictError(f"mission {mission_id}'s plan was stored before plans carried their scenario")
    scenario = parse_scenario(plan.scenario, settings.planner_limits)
    return plan_map(plan, scenario, settings.planner_limits, frame)
