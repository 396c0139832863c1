"""Execution routes (issue 21): thin wrappers around :mod:`app.services.executions`."""

from __future__ import annotations

import base64
import binascii
import json
from typing import Annotated, cast

from fastapi import APIRouter, Path, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.body import read_json_body
from app.api.deps import EngineDep, Operator, Robot, SettingsDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.api.examples import REPORTS_EXAMPLES
from app.api.execution_schemas import (
    AlertPublic,
    ExecutionDetail,
    ExecutionPublic,
    ReportPage,
    ReportPublic,
    ReportsStored,
)
from app.api.openapi import LIVE
from app.planner.execution.trails import trails_csv, trails_geojson
from app.services import executions as service
from app.services.errors import InvalidCursorError
from app.services.notify import LocalNotifier, execution_channel

router = APIRouter(tags=["executions"], responses=PROBLEM_RESPONSES)

ID_MAX = 2**31 - 1
"""The largest robot or alert id: their columns are INTEGER (PostgreSQL's int4); a larger number
in a query or path is a 422 naming it, not a database error."""
_START_BODY = {
    "requestBody": {
        "required": False,
        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/StartRequest"}}},
    }
}
_REPORTS_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"$ref": "#/components/schemas/ReportBatch"},
                "examples": REPORTS_EXAMPLES,
            }
        },
    }
}
_ADOPT_BODY = {
    "requestBody": {
        "required": True,
        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/AdoptRequest"}}},
    }
}


async def _optional_body(request: Request, settings: SettingsDep) -> object:
    if not await request.body():
        return None
    return await read_json_body(request, settings)


@router.post(
    "/missions/{mission_id}/executions",
    status_code=201,
    summary="Start executing a succeeded plan: records the deployment time t0",
    openapi_extra=_START_BODY,
)
async def start_execution(
    mission_id: str,
    request: Request,
    response: Response,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Operator,
) -> ExecutionPublic:
    body = await _optional_body(request, settings)
    execution = await run_in_threadpool(service.start_execution, engine, principal.tenant, mission_id, body)
    response.headers["Location"] = f"/executions/{execution.id}"
    return ExecutionPublic.of(execution)


@router.get("/missions/{mission_id}/executions", summary="A mission's executions, oldest first")
def list_executions(mission_id: str, engine: EngineDep, principal: Viewer) -> list[ExecutionPublic]:
    return [ExecutionPublic.of(e) for e in service.list_executions(engine, principal.tenant, mission_id)]


@router.get(
    "/executions/{execution_id}",
    summary="The execution now: each robot and the mission against the plan, and the alerts",
    openapi_extra={LIVE: True},
)
def get_execution(
    execution_id: str, response: Response, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> ExecutionDetail:
    """Live: report ages and projections move with the clock, so the answer is never stored and
    has no ETag (``Cache-Control: no-store``)."""
    response.headers["Cache-Control"] = "no-store"
    return ExecutionDetail.of_view(service.get_execution(engine, settings, principal.tenant, execution_id))


@router.post(
    "/executions/{execution_id}/reports",
    summary="Robots' reports: a batch stored all or none (422 names each bad report's field)",
    openapi_extra=_REPORTS_BODY,
)
async def post_reports(
    execution_id: str, request: Request, engine: EngineDep, settings: SettingsDep, principal: Robot
) -> ReportsStored:
    body = await read_json_body(request, settings)
    stored = await run_in_threadpool(
        service.post_reports, engine, settings, principal.tenant, execution_id, body
    )
    _changed(request, execution_id)
    return ReportsStored.of(stored)


@router.post(
    "/executions/{execution_id}/connection",
    summary="A robot's connection state (VDA 5050): OFFLINE or CONNECTIONBROKEN raises its silent alert",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ConnectionReport"}}},
        }
    },
)
async def post_connection(
    execution_id: str, request: Request, engine: EngineDep, settings: SettingsDep, principal: Robot
) -> list[AlertPublic]:
    body = await read_json_body(request, settings)
    execution, raised = await run_in_threadpool(
        service.report_connection, engine, settings, principal.tenant, execution_id, body
    )
    _changed(request, execution_id)
    return [AlertPublic.of(a, execution) for a in raised]


def _changed(request: Request, execution_id: str) -> None:
    """Wake the execution's event streams (:mod:`app.services.notify`)."""
    cast(LocalNotifier, request.app.state.notifier).publish(execution_channel(execution_id))


def _encode(key: tuple[float, int]) -> str:
    return base64.urlsafe_b64encode(json.dumps(list(key)).encode()).decode().rstrip("=")


def _decode(cursor: str) -> tuple[float, int]:
    try:
        t_s, id_ = json.loads(base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)))
        if not isinstance(t_s, int | float) or not isinstance(id_, int) or isinstance(id_, bool):
            raise TypeError("not a time and an id")
        return float(t_s), id_
    except (ValueError, TypeError, binascii.Error) as exc:
        raise InvalidCursorError(cursor, str(exc)) from None


@router.get("/executions/{execution_id}/reports", summary="Reports in time order (a robot's with ?robot=)")
def list_reports(
    execution_id: str,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
    robot: Annotated[int | None, Query(ge=1, le=ID_MAX, description="Only this robot's reports.")] = None,
    since: Annotated[
        float | None, Query(ge=0, description="Only reports from this time on, seconds since t0.")
    ] = None,
    limit: Annotated[int | None, Query(ge=1)] = None,
    cursor: Annotated[str | None, Query(max_length=200)] = None,
) -> ReportPage:
    size = min(limit or 500, 5_000)
    after = _decode(cursor) if cursor is not None else None
    execution, rows = service.list_reports(
        engine, principal.tenant, execution_id, robot=robot, since_s=since, after=after, limit=size + 1
    )
    more = len(rows) > size
    rows = rows[:size]
    next_cursor = _encode((rows[-1].t_s, rows[-1].id or 0)) if more and rows else None
    return ReportPage(items=[ReportPublic.of(r, execution) for r in rows], next_cursor=next_cursor)


@router.post("/executions/{execution_id}/alerts/{alert_id}/ack", summary="Acknowledge an alert")
def acknowledge_alert(
    execution_id: str,
    alert_id: Annotated[int, Path(ge=1, le=ID_MAX)],
    request: Request,
    engine: EngineDep,
    principal: Operator,
) -> AlertPublic:
    by = f"key {principal.key_id}" if principal.key_id is not None else "open"
    execution, alert = service.acknowledge(engine, principal.tenant, execution_id, alert_id, by)
    _changed(request, execution_id)
    return AlertPublic.of(alert, execution)


@router.post(
    "/executions/{execution_id}/adopt",
    summary="Follow a succeeded replan of the plan followed now",
    openapi_extra=_ADOPT_BODY,
)
async def adopt_replan(
    execution_id: str, request: Request, engine: EngineDep, settings: SettingsDep, principal: Operator
) -> ExecutionPublic:
    body = await read_json_body(request, settings)
    adopted = await run_in_threadpool(service.adopt_replan, engine, principal.tenant, execution_id, body)
    _changed(request, execution_id)
    return ExecutionPublic.of(adopted)


@router.post("/executions/{execution_id}/end", summary="End the execution (reports are refused after it)")
def end_execution(
    execution_id: str, request: Request, engine: EngineDep, principal: Operator
) -> ExecutionPublic:
    ended = service.end_execution(engine, principal.tenant, execution_id)
    _changed(request, execution_id)
    return ExecutionPublic.of(ended)


@router.get(
    "/executions/{execution_id}/trails.geojson",
    summary="The as-run trails as GeoJSON (a georeferenced area)",
    response_class=Response,
    responses={200: {"content": {"application/geo+json": {}}}},
)
def get_trails_geojson(
    execution_id: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    trails = service.trails(engine, settings, principal.tenant, execution_id)
    document = trails_geojson(trails.reports, trails.frame, trails.started_at)
    return Response(json.dumps(document), media_type="application/geo+json")


@router.get(
    "/executions/{execution_id}/trails.csv",
    summary="The as-run trails as CSV, one row per report",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}}},
)
def get_trails_csv(
    execution_id: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    trails = service.trails(engine, settings, principal.tenant, execution_id)
    return Response(
        trails_csv(trails.reports, trails.frame, trails.started_at),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="trails-{execution_id[:8]}.csv"'},
    )
