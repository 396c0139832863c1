"""The documents of a succeeded mission's plan as the API serves them: the JSON plan, each export
format, each figure and the map, each rendered once (a finished plan never changes) in every
content coding the API offers, and stored with a strong ETag per coding
(:class:`app.db.models.RenderedDocument`).

Rendering happens at a document's first request, in a child process of the API
(:mod:`app.services.render_process`): only what someone asks for is drawn; plans stored before
this table existed are served the same way; the planner's workers spend their time planning; and
the API process keeps its interpreter (and its GIL) for answering. :func:`render_and_store` is
what that child runs.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import brotli
from sqlalchemy.engine import Engine

from app.config import Settings
from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import Mission, RenderedDocument
from app.planner import EXPORT_FORMATS, Plan, parse_scenario
from app.services.errors import ConflictError, NotFoundError

CODINGS = ("br", "gzip", "identity")
"""The content codings a document is stored in, most compact first."""
UNCOMPRESSED_MEDIA_TYPES = frozenset({"image/png"})
"""Media types stored only as identity: already compressed."""
GZIP_LEVEL = 6
BROTLI_QUALITY = 9
"""Once per document: near brotli's best ratio for a fraction of quality 11's time."""

PLAN = "plan"
MAP_FRAMES = ("local", "lonlat")


def export_document(fmt: str) -> str:
    """The document name of export format ``fmt`` (NotFoundError listing the formats)."""
    if fmt not in EXPORT_FORMATS:
        raise NotFoundError(f"no plan format {fmt!r}; the formats are {', '.join(EXPORT_FORMATS)}")
    return f"plan.{fmt}"


def figure_document(filename: str) -> str:
    """The document name of figure ``filename`` (``battery.png``); the caller checked the name."""
    return f"figures/{filename}"


def map_document(frame: str) -> str:
    return "map" if frame == "local" else f"map.{frame}"


def strong_etag(media_type: str, coding: str, content: bytes) -> str:
    """A strong validator: distinct bytes, media type or coding give distinct tags."""
    digest = hashlib.sha256(f"{media_type}\n{coding}\n".encode() + content).hexdigest()[:32]
    return f'"{digest}"'


def json_bytes(document: Any) -> bytes:
    """JSON as the API's JSONResponse writes it (compact, UTF-8, no NaN)."""
    return json.dumps(document, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()


@dataclass(frozen=True)
class Rendered:
    """One document before it is encoded."""

    content: bytes
    media_type: str
    filename: str | None = None


@dataclass(frozen=True)
class Variant:
    """One stored coding of one document, as served."""

    coding: str
    media_type: str
    filename: str | None
    etag: str
    content: bytes


Renderer = Callable[[Mission, dict[str, Any], Settings], Rendered]


def _plan(mission: Mission, document: dict[str, Any], settings: Settings) -> Rendered:
    return Rendered(json_bytes(document), "application/json")


def _export(fmt: str) -> Renderer:
    export = EXPORT_FORMATS[fmt]

    def render(mission: Mission, document: dict[str, Any], settings: Settings) -> Rendered:
        scenario = parse_scenario(mission.scenario, settings.planner_limits)
        text = export.render(Plan.model_validate(document), scenario)
        return Rendered(text.encode(), export.media_type, f"{mission.id}.{export.extension}")

    return render


def _figure(filename: str) -> Renderer:
    name, _, fmt = filename.rpartition(".")

    def render(mission: Mission, document: dict[str, Any], settings: Settings) -> Rendered:
        # matplotlib is imported by the process that draws, not by every one that serves the API.
        from app.planner.output.figures import FIGURE_FORMATS, render_figure

        return Rendered(render_figure(Plan.model_validate(document), name, fmt), FIGURE_FORMATS[fmt])

    return render


def _map(frame: str) -> Renderer:
    def render(mission: Mission, document: dict[str, Any], settings: Settings) -> Rendered:
        from app.planner.output.site_map import plan_map

        plan = Plan.model_validate(document)
        if plan.scenario is None:
            raise ConflictError(f"mission {mission.id}'s plan was stored before plans carried their scenario")
        scenario = parse_scenario(plan.scenario, settings.planner_limits)
        laid_out = plan_map(plan, scenario, settings.planner_limits, frame)  # type: ignore[arg-type]
        return Rendered(json_bytes(laid_out.model_dump(mode="json")), "application/json")

    return render


def _renderers() -> dict[str, Renderer]:
    from app.planner.output.figure_style import FIGURE_FORMATS
    from app.planner.output.figures import FIGURE_NAMES

    out: dict[str, Renderer] = {PLAN: _plan}
    out |= {export_document(fmt): _export(fmt) for fmt in EXPORT_FORMATS}
    out |= {
        figure_document(f"{name}.{fmt}"): _figure(f"{name}.{fmt}")
        for name in FIGURE_NAMES
        for fmt in FIGURE_FORMATS
    }
    out |= {map_document(frame): _map(frame) for frame in MAP_FRAMES}
    return out


def render(name: str, mission: Mission, document: dict[str, Any], settings: Settings) -> Rendered:
    """Document ``name`` of the mission's plan ``document``, freshly rendered."""
    renderer = _renderers().get(name)
    if renderer is None:
        raise NotFoundError(f"no document {name!r}")
    return renderer(mission, document, settings)


def encode(rendered: Rendered) -> list[Variant]:
    """Every coding of a rendered document, each with its own strong ETag."""
    codings = ["identity"] if rendered.media_type in UNCOMPRESSED_MEDIA_TYPES else list(CODINGS)
    variants = []
    for coding in codings:
        if coding == "br":
            content = brotli.compress(rendered.content, quality=BROTLI_QUALITY)
        elif coding == "gzip":
            content = gzip.compress(rendered.content, compresslevel=GZIP_LEVEL, mtime=0)
        else:
            content = rendered.content
        etag = strong_etag(rendered.media_type, coding, content)
        variants.append(Variant(coding, rendered.media_type, rendered.filename, etag, content))
    return variants


def render_and_store(engine: Engine, settings: Settings, mission_id: str, name: str) -> list[Variant]:
    """Render document ``name`` of succeeded mission ``mission_id`` in every coding and store it
    (a copy another process stored first is kept); the variants rendered."""
    with read_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        plan = repo.get_plan(session, mission_id)
        if mission is None or plan is None:
            raise NotFoundError(f"mission {mission_id!r} has no plan")
        document = plan.document
        session.expunge(mission)
    variants = encode(render(name, mission, document, settings))
    rows = [
        RenderedDocument(
            mission_id=mission_id,
            name=name,
            coding=v.coding,
            media_type=v.media_type,
            filename=v.filename,
            etag=v.etag,
            size_bytes=len(v.content),
            content=v.content,
        )
        for v in variants
    ]
    with session_scope(engine) as session:
        repo.add_rendered(session, rows)
    return variants
