"""Plan exports: ``GET /missions/{mission_id}/plan.{format}`` for each format of the planner's
registry (:data:`app.planner.EXPORT_FORMATS`), thin wrappers around
:func:`app.services.missions.get_plan_export`.

Each format is a route of its own, so that the OpenAPI document gives each its media type and
content negotiation works per format; a last route answers any other ``plan.{format}`` with a 404
that lists the formats. ``plan`` without a suffix stays the JSON plan (:mod:`.missions`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from app.api.deps import EngineDep, SettingsDep, Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.planner import EXPORT_FORMATS, ExportFormat
from app.services import missions as service

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


def _answer(export: service.PlanExport) -> Response:
    return Response(
        export.content,
        media_type=export.media_type,
        headers={"Content-Disposition": f'attachment; filename="{export.filename}"'},
    )


def _endpoint(fmt: ExportFormat) -> Callable[..., Response]:
    def get_plan_export(
        mission_id: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
    ) -> Response:
        return _answer(service.get_plan_export(engine, principal.tenant, mission_id, settings, fmt.name))

    # FastAPI names the operation after the function (get_plan_geojson, get_plan_mf_json, ...).
    get_plan_export.__name__ = "get_plan_" + re.sub(r"\W", "_", fmt.name)
    return get_plan_export


def _route(fmt: ExportFormat) -> None:
    responses: dict[int | str, dict[str, Any]] = {
        200: {"description": fmt.summary, "content": {fmt.media_type_name: {}}}
    }
    router.add_api_route(
        f"/{{mission_id}}/plan.{fmt.extension}",
        _endpoint(fmt),
        methods=["GET"],
        summary=f"The plan as {fmt.title} (409 with Retry-After while it is not ready)",
        response_model=None,
        # JSON formats are also served as application/json when a client asks for it (Accept).
        response_class=JSONResponse if fmt.is_json else Response,
        responses=responses,
    )


for _fmt in EXPORT_FORMATS.values():
    _route(_fmt)


@router.get("/{mission_id}/plan.{fmt}", include_in_schema=False)
def get_plan_in_another_format(
    mission_id: str, fmt: str, engine: EngineDep, settings: SettingsDep, principal: Viewer
) -> Response:
    """Any format the routes above do not serve: a 404 naming the formats."""
    return _answer(service.get_plan_export(engine, principal.tenant, mission_id, settings, fmt))
