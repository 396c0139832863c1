"""Security headers of every response and the Content-Security-Policy of the HTML docs pages.

API responses are JSON that no browser should render, frame or run: their policy allows
nothing. ``/docs`` (Swagger UI) and ``/redoc`` are HTML that load their code from jsDelivr and
run one inline script; their policy allows exactly those, the inline scripts by hash (computed
from the page as served, so a FastAPI upgrade that changes the script cannot break it). The
dashboard (``/`` and ``/assets/``) runs only its own files: :func:`dashboard_csp`.
"""

from __future__ import annotations

import base64
import hashlib
import re

API_CSP = "default-src 'none'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"

SECURITY_HEADERS: dict[str, str] = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": API_CSP,
}

_CDN = "https://cdn.jsdelivr.net"
_INLINE_SCRIPT = re.compile(rb"<script>(.*?)</script>", re.DOTALL)


def docs_csp(html: bytes) -> str:
    """The policy of an HTML docs page: its CDN code, its own inline scripts (by hash), fetches
    to this origin only (Swagger UI's "Try it out" and the OpenAPI document), never framed."""
    hashes = " ".join(
        f"'sha256-{base64.b64encode(hashlib.sha256(script).digest()).decode()}'"
        for script in _INLINE_SCRIPT.findall(html)
    )
    return "; ".join(
        (
            "default-src 'none'",
            f"script-src {_CDN} {hashes}".strip(),
            # Swagger UI and ReDoc set style attributes, which hashes cannot allow.
            f"style-src {_CDN} https://fonts.googleapis.com 'unsafe-inline'",
            f"img-src 'self' data: {_CDN} https://fastapi.tiangolo.com",
            "font-src https://fonts.gstatic.com",
            "connect-src 'self'",
            "worker-src blob:",  # ReDoc parses the document in a worker
            "frame-ancestors 'none'",
            "base-uri 'none'",
            "form-action 'self'",
        )
    )


def basemap_origin(url_template: str) -> str:
    """The CSP source of a tile URL template: its scheme and host, ``{s}`` subdomains as ``*``."""
    scheme, _, rest = url_template.partition("://")
    host = rest.split("/", 1)[0].replace("{s}", "*")
    return f"{scheme}://{host}"


def dashboard_csp(basemap_url: str | None) -> str:
    """The dashboard's policy: scripts and styles from this origin only (no inline script, no
    eval; the map and chart libraries set styles through the CSSOM, which style-src does not
    govern), images from here, data: and blob: (canvas exports) and the basemap's host, fetches
    to this origin only, never framed."""
    images = "img-src 'self' data: blob:" + (f" {basemap_origin(basemap_url)}" if basemap_url else "")
    return "; ".join(
        (
            "default-src 'none'",
            "script-src 'self'",
            "style-src 'self'",
            images,
            "font-src 'self'",
            "connect-src 'self'",
            "manifest-src 'self'",
            "frame-ancestors 'none'",
            "base-uri 'none'",
            "form-action 'none'",
        )
    )


def cache_control(method: str, status: int) -> str:
    """Errors and anything that changes state are never stored; a successful read may be kept
    but is revalidated every time (with its ETag, cheaply)."""
    if status >= 400 or method not in ("GET", "HEAD"):
        return "no-store"
    return "no-cache"
