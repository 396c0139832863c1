"""A mission's figures: its stored plan, rendered by the planner (the plan's own rules: ready or
not as ``GET /missions/{id}/plan``, another tenant's mission unknown)."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy.engine import Engine

from app.config import Settings
from app.planner import Plan

# Not re-exported by app.planner: importing matplotlib costs every planner import half a second.
from app.planner.output.figures import FIGURE_FORMATS, FIGURE_NAMES, render_figure
from app.services.errors import NotFoundError
from app.services.missions import get_plan

FIGURE_FILES = tuple(f"{name}.{fmt}" for name in FIGURE_NAMES for fmt in FIGURE_FORMATS)
"""Every figure a mission has, as the file name its URL ends with."""


@dataclass(frozen=True)
class RenderedFigure:
    content: bytes
    media_type: str


def figure_media_type(filename: str) -> str:
    """The media type of figure ``filename`` (``explored.svg``); NotFoundError naming the
    figures there are if it is none of them."""
    name, _, fmt = filename.rpartition(".")
    if name not in FIGURE_NAMES or fmt not in FIGURE_FORMATS:
        raise NotFoundError(
            f"no figure {filename!r}; a mission's figures are {', '.join(FIGURE_FILES[:-1])} "
            f"and {FIGURE_FILES[-1]}"
        )
    return FIGURE_FORMATS[fmt]


def get_plan_figure(
    engine: Engine, tenant: str, mission_id: str, filename: str, settings: Settings
) -> RenderedFigure:
    """Figure ``filename`` of the mission's plan (NotReadyError while it plans, ConflictError if
    it ended without a plan, NotFoundError for an unknown figure or mission)."""
    media_type = figure_media_type(filename)
    plan = Plan.model_validate(get_plan(engine, tenant, mission_id, settings))
    name, _, fmt = filename.rpartition(".")
    return RenderedFigure(render_figure(plan, name, fmt), media_type)
