"""HTTP semantics the routes do not handle themselves (RFC 9110, 9111), as pure ASGI middleware
(no BaseHTTPMiddleware: request bodies stream through untouched).

Outermost first, as :func:`install_http_middleware` stacks them:

- :class:`SecurityHeaders`: nosniff, no-referrer, no framing, a Content-Security-Policy (the
  docs pages get one that lets them run; a route that sets its own, the dashboard's, keeps it)
  and ``Cache-Control`` on every response.
- :class:`app.api.hosts.HostCheck`: 421 for a ``Host`` the service does not answer to (DNS
  rebinding), 400 for a missing or malformed one.
- :class:`app.api.cors.Cors`: CORS for ``settings.cors_origins``; state-changing requests from
  any other origin are refused.
- :class:`HeadAsGet`: HEAD on every GET route, with GET's headers and no body.
- :class:`ConditionalGet`: a strong ``ETag`` on every 200 answer to a GET (JSON and the plan's
  exports alike; not an event stream, which never ends, nor an answer marked ``no-store``,
  which changes with the clock), and 304 for a matching
  ``If-None-Match``. An answer that carries its own
  ``ETag`` (a plan's stored documents, :mod:`app.api.documents`) is left alone: its route
  validated it without rendering or hashing anything.
- :class:`ContentNegotiation`: 406 when ``Accept`` admits none of the media types the operation
  documents (errors are problem+json whatever ``Accept`` says, as RFC 9110 sec. 15.5.7 allows).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

from fastapi import FastAPI
from starlette.datastructures import Headers, MutableHeaders
from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api.cors import Cors
from app.api.errors import ORIGINAL_METHOD, sarplan_error_response
from app.api.hosts import HostCheck
from app.api.routing import Operation, operations_of, route_path
from app.api.security import SECURITY_HEADERS, cache_control, docs_csp
from app.config import Settings
from app.services.errors import NotAcceptableError


def _media_type(content_type: str | None) -> str:
    return (content_type or "").split(";", 1)[0].strip().lower()


def _joined(messages: list[Message]) -> bytes:
    return b"".join(m.get("body", b"") for m in messages)


class SecurityHeaders:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = scope["method"]
        start: Message | None = None
        body: list[Message] = []

        async def send_with_headers(message: Message) -> None:
            nonlocal start
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                own_policy = "content-security-policy" in headers  # the dashboard's pages
                for name, value in SECURITY_HEADERS.items():
                    headers.setdefault(name, value)
                headers.setdefault("Cache-Control", cache_control(method, message["status"]))
                if _media_type(headers.get("content-type")) == "text/html" and not own_policy:
                    start = message  # its policy depends on the page's inline scripts
                    return
            elif start is not None:
                body.append(message)
                if message.get("more_body", False):
                    return
                page = _joined(body)
                MutableHeaders(scope=start)["Content-Security-Policy"] = docs_csp(page)
                await send(start)
                message = {"type": "http.response.body", "body": page, "more_body": False}
            await send(message)

        await self.app(scope, receive, send_with_headers)


class HeadAsGet:
    """HEAD is GET without the body (RFC 9110 sec. 9.3.2): the route runs as for GET, the headers
    (Content-Length and ETag included) are sent, the body is dropped."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "HEAD":
            await self.app(scope, receive, send)
            return

        async def send_headers_only(message: Message) -> None:
            if message["type"] == "http.response.body":
                if message.get("more_body", False):
                    return
                message = {"type": "http.response.body", "body": b"", "more_body": False}
            await send(message)

        await self.app({**scope, "method": "GET", ORIGINAL_METHOD: "HEAD"}, receive, send_headers_only)


def entity_tag(content_type: str, body: bytes) -> str:
    """A strong validator: the same bytes in the same media type give the same tag."""
    digest = hashlib.sha256(content_type.encode() + b"\n" + body).hexdigest()[:32]
    return f'"{digest}"'


def none_match(if_none_match: str, etag: str) -> bool:
    """Whether ``If-None-Match`` matches ``etag`` (weak comparison, RFC 9110 sec. 13.1.2)."""
    if if_none_match.strip() == "*":
        return True
    tags = (tag.strip().removeprefix("W/") for tag in if_none_match.split(","))
    return etag in tags


# Headers a 304 keeps (RFC 9110 sec. 15.4.5), and Retry-After so that a poller still knows when
# to look again.
_NOT_MODIFIED_KEEPS = frozenset(
    {"cache-control", "content-location", "date", "etag", "expires", "vary", "retry-after"}
)


def not_modified_headers(headers: list[tuple[bytes, bytes]]) -> list[tuple[bytes, bytes]]:
    """The headers of a 200 answer that its 304 keeps."""
    return [(k, v) for k, v in headers if k.decode().lower() in _NOT_MODIFIED_KEEPS]


class ConditionalGet:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "GET":
            await self.app(scope, receive, send)
            return
        if_none_match = Headers(scope=scope).get("if-none-match")
        start: Message | None = None
        body: list[Message] = []

        async def send_tagged(message: Message) -> None:
            nonlocal start
            if message["type"] == "http.response.start":
                headers = Headers(raw=message["headers"])
                streamed = headers.get("content-type", "").startswith("text/event-stream")
                live = "no-store" in headers.get("cache-control", "")
                if message["status"] == 200 and "etag" not in headers and not streamed and not live:
                    start = message
                    return
            elif start is not None:
                body.append(message)
                if message.get("more_body", False):
                    return
                payload = _joined(body)
                headers = MutableHeaders(scope=start)
                etag = entity_tag(headers.get("content-type", ""), payload)
                headers["ETag"] = etag
                if if_none_match is not None and none_match(if_none_match, etag):
                    kept = not_modified_headers(start["headers"])
                    await send({"type": "http.response.start", "status": 304, "headers": kept})
                    await send({"type": "http.response.body", "body": b"", "more_body": False})
                    return
                await send(start)
                message = {"type": "http.response.body", "body": payload, "more_body": False}
            await send(message)

        await self.app(scope, receive, send_tagged)


def weighted(header: str) -> list[tuple[str, float]]:
    """The members of an ``Accept``-style header with their q (RFC 9110 sec. 12.4.2), lower
    case; 1 where no q is given, 0 for a q that is not a number."""
    members = []
    for part in header.split(","):
        token, *params = (p.strip() for p in part.split(";"))
        q = 1.0
        for param in params:
            name, _, value = param.partition("=")
            if name.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        if token:
            members.append((token.lower(), q))
    return members


def accept_ranges(accept: str) -> list[tuple[str, float]]:
    """The media ranges of ``Accept`` with their q."""
    return [(media_range, q) for media_range, q in weighted(accept) if "/" in media_range]


def quality(media_type: str, ranges: Sequence[tuple[str, float]]) -> float:
    """The q the most specific matching range gives ``media_type`` (RFC 9110 sec. 12.5.1)."""
    kind = media_type.split("/", 1)[0]
    for candidate in (media_type, f"{kind}/*", "*/*"):
        qs = [q for media_range, q in ranges if media_range == candidate]
        if qs:
            return max(qs)
    return 0.0


def documented_media_types(operation: Operation) -> list[str]:
    """The media types of the operation's documented 2xx answers (its OpenAPI document is the
    one truth about what it produces)."""
    types: list[str] = []
    for status, response in operation.spec.get("responses", {}).items():
        if str(status).startswith("2"):
            types += [t for t in response.get("content", {}) if t not in types]
    return types


class ContentNegotiation:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    def _produced(self, scope: Scope) -> list[str]:
        if scope["type"] != "http":
            return []
        operation = operations_of(scope).find(route_path(scope), scope["method"])
        return documented_media_types(operation) if operation is not None else []

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        produced = self._produced(scope)
        if not produced:
            await self.app(scope, receive, send)
            return
        accept = Headers(scope=scope).get("accept")
        ranges = accept_ranges(accept) if accept else [("*/*", 1.0)]
        best = max(produced, key=lambda t: quality(t, ranges))  # the first of equals
        if quality(best, ranges) == 0:
            error = NotAcceptableError(
                f"this resource is available as {', '.join(produced)}; Accept admits none of them"
            )
            await sarplan_error_response(error, Request(scope))(scope, receive, send)
            return

        async def send_negotiated(message: Message) -> None:
            if message["type"] == "http.response.start" and message["status"] == 304:
                # A 304 sends the Vary its 200 would have (RFC 9110 sec. 15.4.5), also when the
                # route answered it from a stored ETag without a body.
                if len(produced) > 1:
                    MutableHeaders(scope=message).add_vary_header("Accept")
            elif message["type"] == "http.response.start" and 200 <= message["status"] < 300:
                headers = MutableHeaders(scope=message)
                if len(produced) > 1:
                    headers.add_vary_header("Accept")
                sent = _media_type(headers.get("content-type"))
                # The route's own type unless the client prefers another it documents.
                if sent and quality(sent, ranges) < quality(best, ranges):
                    headers["Content-Type"] = best
            await send(message)

        await self.app(scope, receive, send_negotiated)


def install_http_middleware(
    app: FastAPI, settings: Settings, *, port: int | None = None, bind_host: str | None = None
) -> None:
    """Stack the middleware of this module; the last added runs first (outermost). ``port`` and
    ``bind_host`` are where the service listens (the Host check's defaults)."""
    app.add_middleware(ContentNegotiation)
    app.add_middleware(ConditionalGet)
    app.add_middleware(HeadAsGet)
    app.add_middleware(Cors, origins=settings.cors_origins)
    app.add_middleware(HostCheck, allowed=settings.allowed_hosts, port=port, bind_host=bind_host)
    app.add_middleware(SecurityHeaders)
