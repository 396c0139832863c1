"""Plan exports: ``GET /missions/{mission_id}/plan.{format}`` for each format of the planner's
registry (:data:`app.planner.EXPORT_FORMATS`), served as stored bytes rendered once
(:mod:`app.api.documents`).

Each format is a route of its own, so that the OpenAPI document gives each its media type and
content negotiation works per format; a last route answers any other ``plan.{format}`` with a 404
that lists the formats. ``plan`` without a suffix stays the JSON plan (:mod:`.missions`).
"""

from __future__ import annotations

import re
from collections.abc import Awaitable, Callable
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse

from app.api.deps import EngineDep, Viewer
from app.api.documents import stored_documents
from app.api.errors import PROBLEM_RESPONSES
from app.planner import EXPORT_FORMATS, ExportFormat
from app.services import missions as service
from app.services.documents import export_document

router = APIRouter(prefix="/missions", tags=["missions"], responses=PROBLEM_RESPONSES)


async def _answer(request: Request, engine: EngineDep, tenant: str, mission_id: str, fmt: str) -> Response:
    name = export_document(fmt)  # an unknown format is a 404 before anything is looked up
    return await stored_documents(request).serve(
        request,
        tenant,
        mission_id,
        name,
        lambda: service.check_plan_ready(engine, tenant, mission_id),
    )


def _endpoint(fmt: ExportFormat) -> Callable[..., Awaitable[Response]]:
    async def get_plan_export(
        mission_id: str, request: Request, engine: EngineDep, principal: Viewer
    ) -> Response:
        return await _answer(request, engine, principal.tenant, mission_id, fmt.name)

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
async def get_plan_in_another_format(
    mission_id: str, fmt: str, request: Request, engine: EngineDep, principal: Viewer
) -> Response:
    """Any format the routes above do not serve: a 404 naming the formats."""
    return await _answer(request, engine, principal.tenant, mission_id, fmt)
