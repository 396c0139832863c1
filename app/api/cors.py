"""CORS (the Fetch standard) for the origins of ``settings.cors_origins``, and the refusal of
state-changing requests from any other web origin.

A browser attaches ``Origin`` to every cross-origin request and to same-origin POSTs; curl,
SDKs and other services send none. So:

- a preflight (``OPTIONS`` with ``Access-Control-Request-Method``) from a listed origin, for a
  method the path serves and headers we allow, is answered 204 with the CORS headers; any other
  preflight is refused (403 problem, no CORS headers, so the browser does not send the request);
- a request from a listed origin gets ``Access-Control-Allow-Origin`` and exposes the headers
  clients need (Location, Retry-After, ETag, Idempotent-Replayed);
- a POST, PUT, PATCH or DELETE whose ``Origin`` is neither listed nor this service's own is
  refused with 403 before it reaches a route. A form or ``text/plain`` POST needs no preflight,
  so without this a page on any site could cancel missions (cancel reads no body, so the 415 of
  :mod:`app.api.body` does not cover it) while the service runs open on loopback. Safe methods
  from such origins are answered, without CORS headers, so the browser does not let the page
  read them.

No credentials mode: the API authenticates with ``Authorization: Bearer``, which a page must set
itself, never with cookies.
"""

from __future__ import annotations

from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import Headers, MutableHeaders
from starlette.requests import Request
from starlette.responses import Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api.errors import sarplan_error_response
from app.api.routing import SAFE_METHODS, allowed_methods, path_exists
from app.services.errors import ForbiddenError

EXPOSED_HEADERS = ("Location", "Retry-After", "ETag", "Idempotent-Replayed")
ALLOWED_HEADERS = ("Authorization", "Content-Type", "Idempotency-Key", "If-None-Match")
# Headers a browser may name in a preflight although any page can send them (Fetch's
# CORS-safelisted request headers, with values outside the safelist).
_SAFELISTED = frozenset({"accept", "accept-language", "content-language"})
_ALLOWED_LOWER = frozenset(h.lower() for h in ALLOWED_HEADERS) | _SAFELISTED
PREFLIGHT_MAX_AGE_S = 600


def normalise_origin(origin: str) -> str:
    return origin.strip().rstrip("/").lower()


def same_origin(origin: str, host: str | None) -> bool:
    """Whether ``origin`` names the host the request was sent to (its ``Host`` header). The
    scheme is not compared: behind a TLS-terminating proxy the service sees http."""
    return host is not None and urlsplit(origin).netloc.lower() == host.lower()


class Cors:
    def __init__(self, app: ASGIApp, origins: Iterable[str]) -> None:
        self.app = app
        self.origins = frozenset(normalise_origin(o) for o in origins)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        origin = headers.get("origin")
        if origin is None:
            await self.app(scope, receive, self._varied(send))
            return
        listed = normalise_origin(origin) in self.origins
        method = scope["method"]
        if method == "OPTIONS" and "access-control-request-method" in headers:
            await self._preflight(scope, receive, send, origin, listed, headers)
            return
        if not listed and method not in SAFE_METHODS and not same_origin(origin, headers.get("host")):
            refused = ForbiddenError(
                f"{method} from the web origin {origin} is refused: it is not one of the origins "
                "this service allows (SARPLAN_CORS_ORIGINS)"
            )
            await sarplan_error_response(refused, Request(scope))(scope, receive, send)
            return
        await self.app(scope, receive, self._varied(send, origin if listed else None))

    def _varied(self, send: Send, allow_origin: str | None = None) -> Send:
        """``send`` adding ``Vary: Origin`` (when CORS is on, answers differ by origin) and, for
        a listed origin, the CORS response headers."""
        if not self.origins:
            return send

        async def send_cors(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                headers.add_vary_header("Origin")
                if allow_origin is not None:
                    headers["Access-Control-Allow-Origin"] = allow_origin
                    headers["Access-Control-Expose-Headers"] = ", ".join(EXPOSED_HEADERS)
            await send(message)

        return send_cors

    async def _preflight(
        self, scope: Scope, receive: Receive, send: Send, origin: str, listed: bool, headers: Headers
    ) -> None:
        if not path_exists(scope):  # no such resource: the router's 404
            await self.app(scope, receive, send)
            return
        methods = allowed_methods(scope)
        wanted_method = headers["access-control-request-method"].strip()
        requested = headers.get("access-control-request-headers", "").split(",")
        wanted_headers = {h.strip().lower() for h in requested if h.strip()}
        refusal = None
        if not listed:
            refusal = f"the web origin {origin} is not one this service allows (SARPLAN_CORS_ORIGINS)"
        elif wanted_method not in methods:
            refusal = f"{wanted_method} is not served on {scope['path']} (allowed: {', '.join(methods)})"
        elif not wanted_headers <= _ALLOWED_LOWER:
            extra = ", ".join(sorted(wanted_headers - _ALLOWED_LOWER))
            refusal = f"request headers {extra} are not allowed (allowed: {', '.join(ALLOWED_HEADERS)})"
        if refusal is not None:
            await sarplan_error_response(ForbiddenError(refusal), Request(scope))(scope, receive, send)
            return
        response = Response(
            status_code=204,
            headers={
                "Access-Control-Allow-Origin": origin,
                "Access-Control-Allow-Methods": ", ".join(methods),
                "Access-Control-Allow-Headers": ", ".join(ALLOWED_HEADERS),
                "Access-Control-Max-Age": str(PREFLIGHT_MAX_AGE_S),
                "Vary": "Origin, Access-Control-Request-Method, Access-Control-Request-Headers",
            },
        )
        await response(scope, receive, send)
