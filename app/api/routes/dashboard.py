"""The dashboard: its page at ``/`` and its built files under ``/assets/`` (app/web/dist).

Not part of the API document: these are files for a browser, not operations. The page is
revalidated on every load (``no-cache``, so a new release is picked up at once); the assets'
names carry a hash of their content, so they are cached for a year and never revalidated. Both
carry the dashboard's Content-Security-Policy (:func:`app.api.security.dashboard_csp`). The
basemap setting reaches the page in a ``<meta name="sarplan-basemap">`` element.
"""

from __future__ import annotations

import html
import re
from functools import cache
from pathlib import Path

from fastapi import APIRouter, Request, Response

from app.api.deps import SettingsDep
from app.api.http import entity_tag, none_match
from app.api.security import dashboard_csp
from app.services.errors import NotFoundError
from app.web import DIST

router = APIRouter(include_in_schema=False)

IMMUTABLE = "public, max-age=31536000, immutable"
MEDIA_TYPES = {
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".woff2": "font/woff2",
    ".json": "application/json",
}
_ASSET_NAME = re.compile(r"[A-Za-z0-9_.-]+\Z")
_BASEMAP_META = re.compile(rb'<meta name="sarplan-basemap"[^>]*>')


@cache
def _read(path: Path) -> bytes:
    return path.read_bytes()


def _page(settings: SettingsDep) -> bytes:
    meta = (
        f'<meta name="sarplan-basemap" content="{html.escape(settings.basemap_url or "")}" '
        f'data-attribution="{html.escape(settings.basemap_attribution)}">'
    )
    return _BASEMAP_META.sub(meta.encode(), _read(DIST / "index.html"), count=1)


@router.get("/")
def dashboard(request: Request, settings: SettingsDep) -> Response:
    page = _page(settings)
    media_type = "text/html; charset=utf-8"
    headers = {
        "Content-Security-Policy": dashboard_csp(settings.basemap_url),
        "Cache-Control": "no-cache",
        "ETag": entity_tag(media_type, page),
    }
    if none_match(request.headers.get("if-none-match", ""), headers["ETag"]):
        return Response(status_code=304, headers=headers)
    return Response(page, media_type=media_type, headers=headers)


@router.get("/assets/{name}")
def asset(name: str, request: Request, settings: SettingsDep) -> Response:
    path = DIST / "assets" / name
    media_type = MEDIA_TYPES.get(path.suffix)
    if not _ASSET_NAME.match(name) or media_type is None or not path.is_file():
        raise NotFoundError(f"no dashboard file {name!r}")
    content = _read(path)
    headers = {
        "Content-Security-Policy": dashboard_csp(settings.basemap_url),
        "Cache-Control": IMMUTABLE,
        "ETag": entity_tag(media_type, content),
    }
    if none_match(request.headers.get("if-none-match", ""), headers["ETag"]):
        return Response(status_code=304, headers=headers)
    return Response(content, media_type=media_type, headers=headers)
