"""The API's rendering process: a child that draws a plan's documents (exports, figures, map)
and compresses them, one at a time, so that the API process never spends its interpreter on it
(CPU-bound Python holds the GIL: status polls would wait) and a render nobody waits for any more
can be stopped by killing the child.

:meth:`RenderProcess.render` blocks (call it from a thread); it returns the stored variants, or
raises :class:`RenderCanceled` when ``canceled`` was set before the render finished (the child is
killed and the next render starts a new one). One render at a time: a flood of first requests
costs at most one core, and the same document is never drawn twice at once (the API's single
flight, :mod:`app.api.documents`, makes concurrent requests of one document wait for one render).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
from multiprocessing.connection import Connection
from multiprocessing.context import SpawnProcess
from typing import Any

from app.config import Settings
from app.planner import SarplanError
from app.services.documents import Variant
from app.services.errors import decode_error, encode_error
from app.services.parent_watch import die_with_parent

log = logging.getLogger(__name__)

_POLL_S = 0.05
"""How often a waiting render looks whether it was canceled."""


class RenderCanceled(Exception):
    """Nobody waits for this render any more; it was stopped."""


class RenderProcess:
    def __init__(self, settings: Settings) -> None:
        self._settings = settings
        self._context = multiprocessing.get_context("spawn")
        self._lock = threading.Lock()
        self._child: SpawnProcess | None = None
        self._conn: Connection | None = None
        self.renders = 0
        """Renders sent to a child (the tests count them)."""
        self.killed = 0
        """Renders stopped because nobody waited for them any more."""
        self._closed = False

    def render(self, mission_id: str, name: str, canceled: threading.Event) -> list[Variant]:
        with self._lock:
            if canceled.is_set():
                raise RenderCanceled(name)
            conn = self._connection()
            self.renders += 1
            conn.send((mission_id, name))
            while not conn.poll(_POLL_S):
                if canceled.is_set():
                    self.killed += 1
                    self._stop()
                    raise RenderCanceled(name)
                if self._child is not None and not self._child.is_alive():
                    self._stop()
                    raise RuntimeError(f"the rendering process died rendering {name} of {mission_id}")
            kind, value = conn.recv()
        if kind == "ok":
            return list(value)
        if kind == "error":
            raise decode_error(value, "the rendering process")
        raise RuntimeError(f"rendering {name} of mission {mission_id} failed: {value}")

    def _connection(self) -> Connection:
        if self._closed:
            raise RuntimeError("the rendering process is closed: the service is shutting down")
        if self._child is None or not self._child.is_alive() or self._conn is None:
            self._stop()
            parent_end, child_end = self._context.Pipe()
            child = self._context.Process(
                target=child_main,
                args=(self._settings.model_dump(mode="json"), child_end),
                name="sarplan-render",
                daemon=True,
            )
            child.start()
            child_end.close()
            self._child, self._conn = child, parent_end
            log.info("rendering process %s started", child.pid)
        return self._conn

    def _stop(self) -> None:
        child, conn = self._child, self._conn
        self._child = self._conn = None
        if conn is not None:
            conn.close()
        if child is not None and child.is_alive():
            child.kill()
            child.join()

    def close(self) -> None:
        """Kill the child now, even mid-render (that render's request gets an error): a shutdown
        does not wait for a drawing."""
        self._closed = True
        child = self._child
        if child is not None and child.is_alive():
            child.kill()
        with self._lock:
            self._stop()


def child_main(settings_data: dict[str, Any], conn: Connection) -> None:
    """Render what the API sends, until it closes the pipe or dies."""
    from app.db.engine import make_engine
    from app.services.documents import render_and_store

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the API process decides, not a Ctrl-C
    settings = Settings.model_validate(settings_data)
    if settings.planner_nice > 0:
        os.nice(settings.planner_nice)  # a render gives way to the API's answers
    parent = multiprocessing.parent_process()
    # Started from a request's thread: the parent's death ends it even in the middle of a render.
    die_with_parent(parent.pid if parent is not None else None)
    engine = make_engine(settings.database_url)
    try:
        while True:
            try:
                mission_id, name = conn.recv()
            except EOFError:
                return
            try:
                reply: tuple[str, Any] = ("ok", render_and_store(engine, settings, mission_id, name))
            except SarplanError as exc:
                # The service's own errors (a lon/lat format of a scenario without origin, a
                # stored scenario above a limit lowered since, ...) go back as errors, encoded:
                # several of them do not survive pickling as they are.
                reply = ("error", encode_error(exc))
            except Exception as exc:
                log.exception("rendering %s of mission %s failed", name, mission_id)
                reply = ("crash", repr(exc))
            try:
                conn.send(reply)
            except (BrokenPipeError, OSError):
                return
    finally:
        engine.dispose()
