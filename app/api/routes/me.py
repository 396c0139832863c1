"""Who the caller is: the dashboard asks, to show a viewer no create buttons."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, Field

from app.api.deps import Viewer
from app.api.errors import PROBLEM_RESPONSES
from app.db.models import Role

router = APIRouter(tags=["keys"], responses=PROBLEM_RESPONSES)


class Me(BaseModel):
    tenant: str
    role: Role = Field(description="viewer reads; operator also creates and cancels; admin manages keys.")
    open_mode: bool = Field(description="No API key is active: every request acts as the default admin.")


@router.get("/me", summary="The tenant and role of the caller's key")
async def me(principal: Viewer) -> Me:
    return Me(tenant=principal.tenant, role=principal.role, open_mode=principal.key_id is None)
