"""The HTTP connections of ``sarplan serve``: a time limit on a request's head, and a cap on open
connections (README "Connections").

uvicorn (0.57, h11 and httptools alike) times out only an idle keep-alive connection after a
complete response: its timer starts when a response ends and stops at the next byte received.
A connection that never sends a complete request line and headers (a fresh connection that sends
nothing, or half a request sent slowly, "slowloris") is held open forever, one file descriptor
each. :class:`GuardedH11Protocol` adds the missing timer, and refuses connections beyond a cap
at once, so that a flood costs at most the cap's descriptors for at most the head timeout.
uvicorn's own ``limit_concurrency`` is not that cap: it still accepts and holds every connection
and only answers its requests 503.
"""

from __future__ import annotations

import asyncio
import json
import logging
import resource
import time
from http import HTTPStatus
from typing import Any, ClassVar

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from app.config import Settings

log = logging.getLogger(__name__)

FD_RESERVE = 256
"""Descriptors kept for everything but client connections: database and broker connections,
log files, the embedded pool's pipes."""

_WARN_EVERY_S = 10.0


def _problem(status: HTTPStatus, detail: str, extra_headers: tuple[tuple[str, str], ...] = ()) -> bytes:
    """A whole HTTP/1.1 answer, problem+json (RFC 9457), that closes the connection; written to
    the transport directly because no request was parsed that h11 could answer."""
    body = json.dumps(
        {"type": "about:blank", "title": status.phrase, "status": int(status), "detail": detail}
    ).encode()
    headers = [
        ("Content-Type", "application/problem+json"),
        ("Content-Length", str(len(body))),
        ("Connection", "close"),
        ("Cache-Control", "no-store"),
        *extra_headers,
    ]
    head = f"HTTP/1.1 {int(status)} {status.phrase}\r\n" + "".join(f"{k}: {v}\r\n" for k, v in headers)
    return head.encode("latin-1") + b"\r\n" + body


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with a request-head timer and a connection cap.

    The head timer runs while the connection waits for a complete request line and headers:
    from the connection's start, and from the first byte of each later request (the idle time
    between requests is uvicorn's keep-alive timer). When it fires, a connection that had sent
    part of a request is answered 408, one that had sent nothing is just closed. The subclass
    made by :func:`guarded_protocol` sets the class variables."""

    header_timeout_s: ClassVar[float] = 10.0
    max_connections: ClassVar[int] = 1024
    retry_after_s: ClassVar[int] = 2
    _last_warning: ClassVar[float] = float("-inf")

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._head_timer: asyncio.TimerHandle | None = None
        self._head_started = False

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        if len(self.connections) > self.max_connections:
            self._refuse()
            return
        self._arm_head_timer()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_head_timer()
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        if self.conn.their_state is h11.IDLE:
            self._head_started = True
            self._arm_head_timer()  # no-op while it runs: the head's time counts from its first byte
        super().data_received(data)
        self._head_parsed_or_not()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._head_parsed_or_not()  # a pipelined request may have been parsed just now

    def _head_parsed_or_not(self) -> None:
        if self.conn.their_state is not h11.IDLE:
            self._cancel_head_timer()
            self._head_started = False

    def _arm_head_timer(self) -> None:
        if self._head_timer is None:
            self._head_timer = self.loop.call_later(self.header_timeout_s, self._head_timed_out)

    def _cancel_head_timer(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_timed_out(self) -> None:
        self._head_timer = None
        if self.transport.is_closing() or self.conn.their_state is not h11.IDLE:
            return
        if self._head_started:
            detail = f"the request line and headers did not arrive within {self.header_timeout_s:g} s"
            self.transport.write(_problem(HTTPStatus.REQUEST_TIMEOUT, detail))
        self.transport.close()

    def _refuse(self) -> None:
        now = time.monotonic()
        if now - GuardedH11Protocol._last_warning >= _WARN_EVERY_S:
            GuardedH11Protocol._last_warning = now
            log.warning("connection limit reached (%d open): new connections get 503", self.max_connections)
        detail = f"this server holds {self.max_connections} connections already; try again shortly"
        retry = (("Retry-After", str(self.retry_after_s)),)
        self.transport.write(_problem(HTTPStatus.SERVICE_UNAVAILABLE, detail, retry))
        self.transport.close()


def guarded_protocol(settings: Settings, max_connections: int) -> type[GuardedH11Protocol]:
    """The protocol class ``sarplan serve`` hands uvicorn (``http=``), with these limits."""

    class Protocol(GuardedH11Protocol):
        pass

    Protocol.header_timeout_s = settings.header_timeout_s
    Protocol.max_connections = max_connections
    Protocol.retry_after_s = settings.retry_after_s
    return Protocol


def accept_backlog(max_connections: int) -> int:
    """The listen backlog: asyncio accepts up to this many connections at a time before any of
    them is refused, so it bounds the burst above ``max_connections`` (uvicorn's default 2048 at
    most)."""
    return min(2048, max_connections)


def _descriptors(max_connections: int) -> int:
    return max_connections + accept_backlog(max_connections) + FD_RESERVE


def connection_budget(wanted: int) -> int:
    """Raise this process's open-file limit (soft, up to the hard one) so that ``wanted`` client
    connections, a burst of as many being refused (:func:`accept_backlog`) and
    :data:`FD_RESERVE` fit; the connections that fit (``wanted``, or fewer when the hard limit
    is lower, with a warning)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    needed = _descriptors(wanted)
    if soft != resource.RLIM_INFINITY and soft < needed:
        target = needed if hard == resource.RLIM_INFINITY else min(needed, hard)
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError) as exc:
            log.warning("could not raise the open-file limit from %d to %d: %s", soft, target, exc)
    if soft == resource.RLIM_INFINITY or soft >= needed:
        return wanted
    spare = soft - FD_RESERVE  # for connections and the burst: fits + min(2048, fits) <= spare
    fits = max(1, spare - 2048 if spare >= 2 * 2048 else spare // 2)
    log.warning(
        "SARPLAN_MAX_CONNECTIONS=%d does not fit the open-file limit %d; at most %d connections",
        wanted,
        soft,
        fits,
    )
    return fits
