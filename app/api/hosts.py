"""The ``Host`` check of every request (DNS rebinding), as pure ASGI middleware.

A web page that rebinds its name to 127.0.0.1 is same-origin for the browser with a service on
loopback: it passes the Origin check of :mod:`app.api.cors` and, while the service runs open,
could read and change everything. Its requests still name the attacker's host, so:

- ``SARPLAN_ALLOWED_HOSTS`` set: every request's ``Host`` must match it (open or not);
- unset, while the service runs open (no active key; decided per request, from the
  authenticator's remembered answer, since the first key created with the CLI or the last
  revoked changes it): ``Host`` must be one of the loopback names with the service's port, or the
  address it is bound to (see :func:`app.services.hosts.loopback_patterns`). The port is the one
  ``sarplan serve`` binds, else the port of the socket the request came in on;
- unset, with keys on (or closed): any ``Host``; the key is what protects the service.

Any other ``Host`` is a 421 problem, a missing (HTTP/1.1), repeated or malformed one a 400
(RFC 9112 sec. 3.2). HTTP/1.0 has no Host requirement: a request without one is let through (no
browser sends such a request). For HTTP/2, uvicorn and hypercorn put ``:authority`` in ``host``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.types import ASGIApp, Receive, Scope, Send

from app.api.errors import sarplan_error_response
from app.services.errors import InvalidHostError, MisdirectedRequestError, UnauthorizedError
from app.services.hosts import (
    DEFAULT_PORTS,
    HostName,
    HostPattern,
    HostSyntaxError,
    admitted,
    loopback_patterns,
    parse_host,
    parse_patterns,
)
from app.services.keys import Authenticator

_LONGEST_HOST = 260
"""A DNS name (253 characters, 254 with the root's dot), a colon and a port (6): no Host is longer."""


class HostCheck:
    def __init__(
        self, app: ASGIApp, allowed: Sequence[str] | None, *, port: int | None, bind_host: str | None
    ) -> None:
        self.app = app
        self.allowed = parse_patterns(allowed) if allowed is not None else None
        self.port = port or None  # --port 0: the kernel's choice, known from each request's socket
        self.bind_host = bind_host

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        refusal = await self._refusal(scope)
        if refusal is not None:
            await sarplan_error_response(refusal, Request(scope))(scope, receive, send)
            return
        await self.app(scope, receive, send)

    async def _refusal(self, scope: Scope) -> InvalidHostError | MisdirectedRequestError | None:
        values = [value for name, value in scope["headers"] if name.lower() == b"host"]
        if len(values) > 1:
            return InvalidHostError("the request has more than one Host header")
        if not values:
            if scope.get("http_version") in ("1.0", "0.9"):
                return None
            return InvalidHostError("the request has no Host header (HTTP/1.1 requires one)")
        raw = values[0].decode("latin-1")
        if len(raw) > _LONGEST_HOST:
            return InvalidHostError(f"the Host header is longer than {_LONGEST_HOST} characters")
        try:
            host = parse_host(raw)
        except HostSyntaxError as exc:
            return InvalidHostError(f"the Host header is not name[:port]: {exc}")
        patterns = await self._patterns(scope)
        if patterns is None or admitted(host, patterns, DEFAULT_PORTS.get(scope.get("scheme", "http"))):
            return None
        return MisdirectedRequestError(self._why(host, patterns))

    async def _patterns(self, scope: Scope) -> tuple[HostPattern, ...] | None:
        """The names this request may use, or None when any will do."""
        if self.allowed is not None:
            return self.allowed
        if not await _runs_open(scope):
            return None
        server = scope.get("server")
        port = self.port or (server[1] if server and server[1] else DEFAULT_PORTS["http"])
        return loopback_patterns(port, self.bind_host)

    def _why(self, host: HostName, patterns: tuple[HostPattern, ...]) -> str:
        named = f"{host.name}:{host.port}" if host.port is not None else host.name
        listed = ", ".join(str(p) for p in patterns) or "none"
        if self.allowed is not None:
            return f"this service does not answer to the host {named} (SARPLAN_ALLOWED_HOSTS: {listed})"
        return (
            f"this service runs open (no API key is active), so it answers only to its own "
            f"names ({listed}), not to {named}; list the names clients use in SARPLAN_ALLOWED_HOSTS"
        )


async def _runs_open(scope: Scope) -> bool:
    """Whether a request without a key is served right now. The authenticator's remembered
    answer costs nothing; else it asks the database (and remembers). A service that may never
    run open (a non-loopback address without SARPLAN_AUTH=off) asks nothing. When the answer
    cannot be had (no authenticator yet, the database down) a service that may run open is taken
    to be open: the check errs on the side of refusing a name."""
    state = scope["app"].state
    if getattr(state, "open_allowed", True) is False:
        # Bound to a non-loopback address without SARPLAN_AUTH=off: it never runs open, so the
        # database need not be asked (and its outage is answered 503, not 421).
        return False
    authenticator = cast(Authenticator | None, getattr(state, "authenticator", None))
    if authenticator is None:
        return True
    try:
        principal = authenticator.cached(None)
        if principal is None:
            principal = await run_in_threadpool(authenticator.authenticate, None)
    except UnauthorizedError:
        return False
    except Exception:
        return True
    return principal.key_id is None
