"""Refusing, for the whole API at once, text the database cannot store (``app.db.text``) in a
request's path, query and headers; :func:`app.api.body.read_json_body` refuses it in the body.

``GET /missions/a%00b`` reaches the route as ``a\\x00b``, and PostgreSQL fails on the query
with it (a 500). This pure ASGI middleware answers such a request with a 400
(:class:`UnstorableTextError`) before any route runs, naming where the text was: the path
parameter (``mission_id``) by the OpenAPI path that matches, else "the path"; the query
parameter (by its name; a bad name is "the query"); the header (by its name). Servers refuse a
raw NUL in a header (h11 and httptools do), but one reaching the app otherwise is refused too.
"""

from __future__ import annotations

from starlette.datastructures import QueryParams
from starlette.requests import Request
from starlette.types import ASGIApp, Receive, Scope, Send

from app.api.errors import sarplan_error_response
from app.api.routing import operations_of, route_path
from app.db.text import unstorable_character
from app.services.errors import UnstorableTextError


def _path_parameters(scope: Scope) -> dict[str, str]:
    """The path parameters of the request's path by the OpenAPI document (asked only for
    a path that holds such text)."""
    if scope.get("app") is None:
        return {}
    return operations_of(scope).path_parameters(route_path(scope))


def _in_path(scope: Scope) -> UnstorableTextError | None:
    path: str = scope["path"]
    reason = unstorable_character(path)
    if reason is None:
        return None
    for name, value in _path_parameters(scope).items():
        in_value = unstorable_character(value)
        if in_value is not None:
            return UnstorableTextError(f"path parameter {name}: {in_value}", reason=in_value, parameter=name)
    return UnstorableTextError(f"the path: {reason}", reason=reason)


def _in_query(scope: Scope) -> UnstorableTextError | None:
    query: bytes = scope.get("query_string", b"")
    if not query:
        return None
    for name, value in QueryParams(query).multi_items():
        reason = unstorable_character(name)
        if reason is not None:
            return UnstorableTextError(f"the query: a parameter's name: {reason}", reason=reason)
        reason = unstorable_character(value)
        if reason is not None:
            return UnstorableTextError(f"query parameter {name}: {reason}", reason=reason, parameter=name)
    return None


def _in_headers(scope: Scope) -> UnstorableTextError | None:
    for raw_name, raw_value in scope.get("headers", []):
        if b"\x00" in raw_name or b"\x00" in raw_value:
            # Header bytes are Latin-1 (RFC 9110 sec. 5.5): NUL is the one character they can
            # hold that the database cannot.
            name = raw_name.decode("latin-1").lower()
            where = unstorable_character(name)
            if where is not None:
                return UnstorableTextError(f"a header's name: {where}", reason=where)
            reason = unstorable_character(raw_value.decode("latin-1")) or ""
            return UnstorableTextError(f"header {name}: {reason}", reason=reason, parameter=name)
    return None


class RefuseUnstorableText:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            error = _in_path(scope) or _in_query(scope) or _in_headers(scope)
            if error is not None:
                await sarplan_error_response(error, Request(scope))(scope, receive, send)
                return
        await self.app(scope, receive, send)
