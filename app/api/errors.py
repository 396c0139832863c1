"""RFC 9457 problem details for every error the API returns, and the one place that maps the
error hierarchy (:class:`SarplanError`) to HTTP status codes.

Handlers cover our errors, FastAPI's request validation, Starlette's HTTP errors (404 for an
unknown route, 405 with every method of the path in ``Allow``) and anything unexpected (500,
logged, no stack trace in the response). Every problem carries the security headers and
``Cache-Control: no-store`` itself, so that a 500 (sent by Starlette's outermost middleware,
outside ours) has them too.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from http import HTTPStatus
from typing import Any

import sqlalchemy as sa
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.api.routing import allowed_methods
from app.api.security import SECURITY_HEADERS
from app.config import Settings
from app.db.engine import is_unavailable
from app.planner import (
    FieldIssue,
    GeoreferenceError,
    InvalidScenarioError,
    SarplanError,
    SolverFailure,
)
from app.services.errors import (
    ConflictError,
    DatabaseUnavailableError,
    ForbiddenError,
    IdempotencyKeyReusedError,
    InputError,
    InvalidCursorError,
    InvalidHostError,
    InvalidKeyError,
    MalformedRequestError,
    MisdirectedRequestError,
    NotAcceptableError,
    NotFoundError,
    NotReadyError,
    PayloadTooLargeError,
    QuotaExceededError,
    RetryLater,
    ServiceUnavailableError,
    UnauthorizedError,
    UnsupportedMediaTypeError,
    problem_document,
)

log = logging.getLogger(__name__)

PROBLEM_JSON = "application/problem+json"
ORIGINAL_METHOD = "sarplan.original_method"
"""Scope key under which the HEAD middleware keeps the method it rewrote to GET."""
JSON_BODY_TYPE = "application/json"
"""The one media type request bodies may have (``app.api.body``); sent in ``Accept`` with a 415."""

# Most specific class first; the first match wins.
STATUS_OF: tuple[tuple[type[SarplanError], HTTPStatus], ...] = (
    (InvalidScenarioError, HTTPStatus.UNPROCESSABLE_ENTITY),
    (IdempotencyKeyReusedError, HTTPStatus.UNPROCESSABLE_ENTITY),
    (InvalidCursorError, HTTPStatus.BAD_REQUEST),
    (MalformedRequestError, HTTPStatus.BAD_REQUEST),
    (InvalidHostError, HTTPStatus.BAD_REQUEST),
    (MisdirectedRequestError, HTTPStatus.MISDIRECTED_REQUEST),
    (UnauthorizedError, HTTPStatus.UNAUTHORIZED),
    (ForbiddenError, HTTPStatus.FORBIDDEN),
    (NotFoundError, HTTPStatus.NOT_FOUND),
    (NotAcceptableError, HTTPStatus.NOT_ACCEPTABLE),
    (PayloadTooLargeError, HTTPStatus.REQUEST_ENTITY_TOO_LARGE),
    (UnsupportedMediaTypeError, HTTPStatus.UNSUPPORTED_MEDIA_TYPE),
    (QuotaExceededError, HTTPStatus.TOO_MANY_REQUESTS),
    (NotReadyError, HTTPStatus.CONFLICT),
    (ConflictError, HTTPStatus.CONFLICT),
    (GeoreferenceError, HTTPStatus.CONFLICT),
    (ServiceUnavailableError, HTTPStatus.SERVICE_UNAVAILABLE),
    (SolverFailure, HTTPStatus.INTERNAL_SERVER_ERROR),
)


class InvalidParam(BaseModel):
    """One bad input: ``pointer`` (RFC 6901, into the body) or ``parameter`` (query/header/path)."""

    detail: str
    pointer: str | None = None
    parameter: str | None = None


class Problem(BaseModel):
    """An RFC 9457 problem document."""

    type: str = Field(examples=["urn:sarplan:problem:invalid-scenario"])
    title: str
    status: int
    detail: str
    instance: str | None = None
    errors: list[InvalidParam] | None = None


def status_of(error: SarplanError) -> HTTPStatus:
    for cls, status in STATUS_OF:
        if isinstance(error, cls):
            return status
    return HTTPStatus.INTERNAL_SERVER_ERROR


def _issues(issues: Sequence[FieldIssue]) -> list[InvalidParam]:
    return [InvalidParam(pointer=issue.pointer, detail=issue.message) for issue in issues]


def problem_response(
    status: int,
    *,
    type_: str,
    title: str,
    detail: str,
    request: Request | None = None,
    errors: list[InvalidParam] | None = None,
    headers: dict[str, str] | None = None,
) -> JSONResponse:
    problem = Problem(
        type=type_,
        title=title,
        status=status,
        detail=detail,
        instance=request.url.path if request is not None else None,
        errors=errors,
    )
    return JSONResponse(
        problem.model_dump(exclude_none=True),
        status_code=status,
        media_type=PROBLEM_JSON,
        headers={**SECURITY_HEADERS, "Cache-Control": "no-store", **(headers or {})},
    )


def www_authenticate(error: UnauthorizedError) -> str:
    """RFC 6750 sec. 3: no error code when no key was sent, ``invalid_token`` for a bad one."""
    if isinstance(error, InvalidKeyError):
        return 'Bearer realm="sarplan", error="invalid_token"'
    return 'Bearer realm="sarplan"'


def retry_after_s(error: RetryLater, settings: Settings | None) -> int:
    """The Retry-After policy (README "Retry-After"): a wait the service can compute (a quota's
    window) is sent as computed; any other "come back later" (a dependency down, work unfinished)
    sends ``SARPLAN_RETRY_AFTER_S``, whichever dependency or resource it is."""
    if error.retry_after_s is not None:
        return error.retry_after_s
    if settings is None:
        return int(Settings.model_fields["retry_after_s"].default)
    return settings.retry_after_s


def _settings_of(request: Request | None) -> Settings | None:
    app = request.scope.get("app") if request is not None else None
    settings = getattr(getattr(app, "state", None), "settings", None)
    return settings if isinstance(settings, Settings) else None


def error_headers(error: SarplanError, settings: Settings | None = None) -> dict[str, str]:
    """The headers a problem of this class is sent with (RFC 9110 and RFC 6750)."""
    headers: dict[str, str] = {}
    if isinstance(error, RetryLater):
        headers["Retry-After"] = str(retry_after_s(error, settings))
    if isinstance(error, UnauthorizedError):
        headers["WWW-Authenticate"] = www_authenticate(error)
    if isinstance(error, UnsupportedMediaTypeError):
        headers["Accept"] = JSON_BODY_TYPE  # RFC 9110 sec. 15.5.16
    return headers


def sarplan_error_response(error: SarplanError, request: Request | None = None) -> JSONResponse:
    doc = problem_document(error)
    headers = error_headers(error, _settings_of(request))
    errors: list[InvalidParam] | None = None
    if isinstance(error, InvalidScenarioError):
        errors = _issues(error.issues)
    elif isinstance(error, InputError):
        errors = [InvalidParam(pointer=error.pointer, parameter=error.parameter, detail=error.reason)]
    return problem_response(
        status_of(error),
        type_=str(doc["type"]),
        title=error.title,
        detail=error.detail,
        request=request,
        errors=errors,
        headers=headers,
    )


def _http_problem(status: int, detail: str, request: Request, **extra: Any) -> JSONResponse:
    return problem_response(
        status,
        type_="about:blank",
        title=HTTPStatus(status).phrase,
        detail=detail,
        request=request,
        **extra,
    )


async def _on_sarplan_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, SarplanError)
    return sarplan_error_response(exc, request)


async def _on_validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors: list[InvalidParam] = []
    for err in exc.errors():
        where, *loc = err["loc"]
        if where == "body":
            errors.append(InvalidParam(pointer=FieldIssue(tuple(loc), "").pointer, detail=err["msg"]))
        else:
            errors.append(InvalidParam(parameter=".".join(str(p) for p in loc), detail=err["msg"]))
    detail = "; ".join(f"{e.pointer or e.parameter}: {e.detail}" for e in errors)
    return problem_response(
        HTTPStatus.UNPROCESSABLE_ENTITY,
        type_="urn:sarplan:problem:invalid-request",
        title="Invalid request",
        detail=detail,
        request=request,
        errors=errors,
    )


async def _on_http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).description
    if exc.status_code == HTTPStatus.NOT_FOUND and exc.detail == "Not Found":
        detail = f"no route matches {request.url.path}"
    headers = dict(exc.headers or {})
    if exc.status_code == HTTPStatus.METHOD_NOT_ALLOWED:
        # Starlette names the methods of the first route that matched the path; Allow lists
        # every method of the path (RFC 9110 sec. 15.5.6).
        methods = allowed_methods(request.scope)
        headers["Allow"] = ", ".join(methods)
        method = request.scope.get(ORIGINAL_METHOD, request.method)
        detail = f"{method} is not allowed on {request.url.path}"
    return _http_problem(exc.status_code, detail, request, headers=headers)


async def _on_database_error(request: Request, exc: Exception) -> JSONResponse:
    """An outage (connection refused or lost, pool exhausted, SQLite busy) is a 503 the client
    may retry; any other database error is a bug (500)."""
    if not is_unavailable(exc):
        return await _on_unexpected(request, exc)
    reason = str(getattr(exc, "orig", None) or exc).strip().splitlines()
    log.warning(
        "database unavailable on %s %s: %s (%s)",
        request.method,
        request.url.path,
        type(exc).__name__,
        reason[0][:200] if reason else "no message",
    )
    down = DatabaseUnavailableError("the database cannot be reached right now; try again shortly")
    return sarplan_error_response(down, request)


async def _on_unexpected(request: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error on %s %s", request.method, request.url.path)
    return _http_problem(
        HTTPStatus.INTERNAL_SERVER_ERROR,
        "the server failed to handle this request; the error is logged",
        request,
    )


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(SarplanError, _on_sarplan_error)
    app.add_exception_handler(RequestValidationError, _on_validation_error)
    app.add_exception_handler(StarletteHTTPException, _on_http_error)
    app.add_exception_handler(sa.exc.DBAPIError, _on_database_error)
    app.add_exception_handler(sa.exc.TimeoutError, _on_database_error)
    app.add_exception_handler(Exception, _on_unexpected)


PROBLEM_RESPONSES: dict[int | str, dict[str, Any]] = {}
"""Routers pass this to FastAPI; it is empty because :mod:`app.api.openapi` documents each
operation's problems (status by status, with their headers) from what the service can send."""
