"""Server-Sent Events (issue 21): ``GET /missions/{id}/events`` and
``GET /executions/{id}/events``, with the authorisation of the resource's GET.

Everything a stream sends is read from the database (the one record of what happened); a
notification (:mod:`app.services.notify`) only makes it look at once instead of at its next poll.

- **A mission's stream** sends ``mission`` events: the status document (as ``GET /missions/{id}``
  sends it) whenever it changes (status, progress, best plan so far). Its id is a digest of the
  document, so a client resuming with ``Last-Event-ID`` gets the document only if it changed.
- **An execution's stream** sends ``report`` events (each stored report, in the order stored),
  ``alert`` events (each alert when raised, and again when acknowledged), and ``execution``
  events (the execution now, as ``GET /executions/{id}`` sends it) after each change and at
  least every ``SARPLAN_STREAM_STATE_S`` (ages and projections move with time). An event's id
  is the id of the last report sent: resuming with it sends every report after it, then every
  alert (a handful, which the client knows by their ids) and the execution now.
- Heartbeats (a comment line) every ``SARPLAN_STREAM_HEARTBEAT_S`` keep proxies from closing an
  idle stream; one key (or one address while the service runs open) may hold
  ``SARPLAN_STREAM_MAX_PER_KEY`` streams per API process (429 beyond).
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections import Counter
from collections.abc import AsyncIterator, Callable
from typing import Annotated, Any, cast

from fastapi import APIRouter, Header, Request
from fastapi.responses import Response, StreamingResponse
from starlette.concurrency import run_in_threadpool
from starlette.types import Receive, Scope, Send

from app.api.deps import EngineDep, SettingsDep, Viewer
from app.api.errors import ORIGINAL_METHOD, PROBLEM_RESPONSES
from app.api.execution_schemas import AlertPublic, ExecutionDetail, ReportPublic
from app.api.schemas import MissionPublic
from app.services import executions as execution_service
from app.services import missions as mission_service
from app.services.errors import QuotaExceededError
from app.services.keys import Principal
from app.services.notify import LocalNotifier, execution_channel, mission_channel

router = APIRouter(tags=["events"], responses=PROBLEM_RESPONSES)

STREAM_HEADERS = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
_EVENT_STREAM: dict[int | str, dict[str, Any]] = {
    200: {"description": "text/event-stream", "content": {"text/event-stream": {}}}
}
REPORTS_PER_READ = 500
"""Reports one database read of a stream takes; a backlog is sent in such steps."""


class StreamSlots:
    """Open streams per key (or address) in this process."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._open: Counter[str] = Counter()

    def take(self, who: str, limit: int) -> None:
        with self._lock:
            if self._open[who] >= limit:
                raise QuotaExceededError(
                    f"this key holds {limit} open event streams (SARPLAN_STREAM_MAX_PER_KEY): close one",
                    retry_after_s=5,
                )
            self._open[who] += 1

    def give(self, who: str) -> None:
        with self._lock:
            self._open[who] -= 1
            if self._open[who] <= 0:
                del self._open[who]


def _event(kind: str, data: str, event_id: str | None = None) -> bytes:
    lines = [f"event: {kind}"]
    if event_id is not None:
        lines.append(f"id: {event_id}")
    lines += [f"data: {line}" for line in data.splitlines() or [""]]
    return ("\n".join(lines) + "\n\n").encode()


class _HeldStream(StreamingResponse):
    """A stream that gives its key's slot back when the answer ends, however it ends (the
    client gone before the first event included: a generator that never started runs no
    ``finally``)."""

    def __init__(self, body: AsyncIterator[bytes], release: Callable[[], None]) -> None:
        super().__init__(body, media_type="text/event-stream", headers=STREAM_HEADERS)
        self._release = release

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            self._release()


def _stream(
    request: Request,
    principal: Principal,
    settings: SettingsDep,
    produce: Callable[[], AsyncIterator[bytes]],
) -> Response:
    """The streaming answer of ``produce``, holding one of the key's stream slots while it runs."""
    if request.scope.get(ORIGINAL_METHOD) == "HEAD":
        return Response(media_type="text/event-stream", headers=STREAM_HEADERS)
    slots = cast(StreamSlots, request.app.state.stream_slots)
    who = principal.bucket(request.client.host if request.client else "unknown")
    slots.take(who, settings.stream_max_per_key)
    released = threading.Event()

    def release() -> None:
        if not released.is_set():
            released.set()
            slots.give(who)

    async def body() -> AsyncIterator[bytes]:
        yield f"retry: {int(settings.stream_retry_ms)}\n\n".encode()
        async for chunk in produce():
            yield chunk

    return _HeldStream(body(), release)


async def _wait(request: Request, channel: str, timeout_s: float) -> bool:
    """Until ``channel`` is published or ``timeout_s`` passes; True when it was published."""
    notifier = cast(LocalNotifier, request.app.state.notifier)
    return await notifier.wait(channel, timeout_s)


LastEventId = Annotated[
    str | None, Header(alias="Last-Event-ID", max_length=200, description="Resume after this event.")
]


@router.get(
    "/missions/{mission_id}/events",
    summary="A mission's status and progress as Server-Sent Events",
    response_class=StreamingResponse,
    responses=_EVENT_STREAM,
)
async def mission_events(
    mission_id: str,
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
    last_event_id: LastEventId = None,
) -> Response:
    tenant = principal.tenant
    await run_in_threadpool(mission_service.get_mission, engine, tenant, mission_id)  # 404 before the stream

    async def produce() -> AsyncIterator[bytes]:
        sent = last_event_id
        beat = time.monotonic()
        while True:
            record = await run_in_threadpool(mission_service.get_mission, engine, tenant, mission_id)
            document = MissionPublic.of(record).model_dump_json()
            digest = hashlib.sha256(document.encode()).hexdigest()[:24]
            if digest != sent:
                sent = digest
                beat = time.monotonic()
                yield _event("mission", document, digest)
            elif time.monotonic() - beat >= settings.stream_heartbeat_s:
                beat = time.monotonic()
                yield b": heartbeat\n\n"
            poll = settings.stream_poll_s if not record.status.finished else settings.stream_heartbeat_s
            await _wait(request, mission_channel(mission_id), min(poll, settings.stream_heartbeat_s))

    return _stream(request, principal, settings, produce)


def _resume_point(last_event_id: str | None) -> int:
    """The last report id of an execution stream's event id; 0 when none."""
    try:
        return max(0, int(last_event_id or 0))
    except ValueError:
        return 0


@router.get(
    "/executions/{execution_id}/events",
    summary="An execution's reports, alerts and state as Server-Sent Events",
    response_class=StreamingResponse,
    responses=_EVENT_STREAM,
)
async def execution_events(
    execution_id: str,
    request: Request,
    engine: EngineDep,
    settings: SettingsDep,
    principal: Viewer,
    last_event_id: LastEventId = None,
) -> Response:
    tenant = principal.tenant
    execution = await run_in_threadpool(execution_service.get_row, engine, tenant, execution_id)
    channel = execution_channel(execution_id)

    async def produce() -> AsyncIterator[bytes]:
        report_id = _resume_point(last_event_id)
        alerts_sent: dict[int, object] = {}
        state_at = beat = time.monotonic()
        changed = True
        while True:
            reports = await run_in_threadpool(
                execution_service.reports_after, engine, tenant, execution_id, report_id, REPORTS_PER_READ
            )
            for row in reports:
                report_id = row.id or report_id
                yield _event("report", ReportPublic.of(row, execution).model_dump_json(), str(report_id))
            if len(reports) >= REPORTS_PER_READ:
                changed = True
                continue  # a backlog (a stream resumed far back): the next step at once, the state after it
            now = time.monotonic()
            if changed or reports or now - state_at >= settings.stream_state_s:
                view = await run_in_threadpool(
                    execution_service.get_execution, engine, settings, tenant, execution_id
                )
                for alert in view.alerts:
                    assert alert.id is not None
                    if alerts_sent.get(alert.id, False) != alert.acknowledged_at:
                        alerts_sent[alert.id] = alert.acknowledged_at
                        yield _event(
                            "alert", AlertPublic.of(alert, execution).model_dump_json(), str(report_id)
                        )
                yield _event("execution", ExecutionDetail.of_view(view).model_dump_json(), str(report_id))
                state_at = beat = now
                changed = False
            elif now - beat >= settings.stream_heartbeat_s:
                beat = now
                yield b": heartbeat\n\n"
            changed = await _wait(request, channel, min(settings.stream_state_s, settings.stream_heartbeat_s))

    return _stream(request, principal, settings, produce)
