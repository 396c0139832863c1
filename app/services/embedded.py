"""Embedded mode: the same ``run_mission`` in child processes of the API process.

Used when no broker is configured (a laptop, no servers). Missions are durable in the database
before they are sent here, and each child process follows the workers' rules: it claims with a
compare-and-set, renews its lease with a heartbeat, and is replaced after
``worker_max_tasks_per_child`` missions or when a mission leaves it above
``worker_max_memory_mb``. A child that crashes or is killed (out of memory) takes only its own
mission with it; the API process keeps serving, a new child is started, and the reconciler gives
the mission back to the queue once its lease expires. Children are started with ``spawn``: the
API process has threads (uvicorn, the reconciler), which a fork would copy half-locked.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue
import signal
import socket
import threading
from multiprocessing.context import SpawnProcess
from typing import Any

from sqlalchemy.engine import Engine

from app.config import Settings
from app.db.engine import make_engine
from app.services.parent_watch import die_with_parent
from app.services.runner import run_mission
from app.services.solver_supervisor import resident_mb

log = logging.getLogger(__name__)

_SUPERVISE_S = 0.5
_CHILD_POLL_S = 1.0
_STOP_WAIT_S = 30.0


class EmbeddedDispatcher:
    """A :class:`~app.services.queue.Dispatcher` backed by a pool of planning processes."""

    def __init__(self, engine: Engine, settings: Settings) -> None:
        self._settings = settings
        self._context = multiprocessing.get_context("spawn")
        self._tasks: multiprocessing.Queue[str | None] = self._context.Queue()
        self._events: multiprocessing.Queue[tuple[str, int, str]] = self._context.Queue()
        self._shutdown = self._context.Event()
        self._lock = threading.Lock()
        self._draining = threading.Lock()
        self._waiting = 0  # sends no child has taken yet
        self._running: dict[int, str] = {}  # child pid -> the mission its delivery names
        self._children: list[SpawnProcess] = []
        self._closing = threading.Event()
        self._started = False
        self._supervisor = threading.Thread(target=self._supervise, name="sarplan-children", daemon=True)

    # --- Dispatcher ------------------------------------------------------------------------------

    def send(self, mission_id: str) -> None:
        if self._closing.is_set():
            # The mission stays queued in the database; another process or the next start runs it.
            log.info("not running mission %s: shutting down", mission_id)
            return
        with self._lock:
            self._waiting += 1
            if not self._started:
                # Started with the first mission: a process that never plans never pays for them.
                self._started = True
                for _ in range(self._settings.embedded_workers):
                    self._spawn()
                self._supervisor.start()
        self._tasks.put(mission_id)

    def ping(self) -> None:
        if self._closing.is_set():
            raise RuntimeError("the embedded planning processes are shutting down")

    def waiting(self) -> int:
        """Sends in this process's queue that no child has taken (a child that takes one
        claims the mission the fair share picks, not necessarily the one the send names)."""
        self._drain_events()
        with self._lock:
            return self._waiting

    # --- pool ------------------------------------------------------------------------------------

    def child_pids(self) -> list[int]:
        return [child.pid for child in self._children if child.pid is not None and child.is_alive()]

    def close(self) -> None:
        """Stop running searches (their missions go back to ``queued``) and wait for the children."""
        self._closing.set()
        self._shutdown.set()
        if self._supervisor.is_alive():
            self._supervisor.join(timeout=_STOP_WAIT_S)
        for _ in self._children:
            self._tasks.put(None)
        for child in self._children:
            child.join(timeout=_STOP_WAIT_S)
            if child.is_alive():
                log.warning("planning process %s did not stop; killing it", child.pid)
                child.kill()
                child.join()
        self._tasks.cancel_join_thread()
        self._events.cancel_join_thread()

    def _spawn(self) -> None:
        child = self._context.Process(
            target=child_main,
            args=(self._settings.model_dump(mode="json"), self._tasks, self._events, self._shutdown),
            name="sarplan-planner",
            daemon=False,
        )
        child.start()
        self._children.append(child)
        log.info("planning process %s started", child.pid)

    def _supervise(self) -> None:
        while not self._closing.wait(_SUPERVISE_S):
            self._drain_events()
            for child in list(self._children):
                if child.is_alive():
                    continue
                child.join()
                self._children.remove(child)
                with self._lock:
                    lost = self._running.pop(child.pid or -1, None)
                if child.exitcode:
                    log.error(
                        "planning process %s died (exit code %s)%s",
                        child.pid,
                        child.exitcode,
                        f" running the delivery for mission {lost}; its mission is given back once its "
                        "lease expires"
                        if lost
                        else "",
                    )
                if not self._closing.is_set():
                    self._spawn()

    def _drain_events(self) -> None:
        """Read the children's events (the supervisor and the reconciler both do, in order)."""
        with self._draining:
            while True:
                try:
                    kind, pid, mission_id = self._events.get_nowait()
                except queue.Empty:
                    return
                self._record(kind, pid, mission_id)

    def _record(self, kind: str, pid: int, mission_id: str) -> None:
        with self._lock:
            if kind == "start":
                self._waiting = max(0, self._waiting - 1)
                self._running[pid] = mission_id
            elif self._running.get(pid) == mission_id:
                del self._running[pid]


def child_main(
    settings_data: dict[str, Any],
    tasks: multiprocessing.Queue[str | None],
    events: multiprocessing.Queue[tuple[str, int, str]],
    shutdown: Any,
) -> None:
    """A planning process: run missions from ``tasks`` until told to stop or due for recycling."""
    # Ctrl-C in a terminal reaches the whole process group; the API process decides, not us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    die_with_parent(parent.pid if parent is not None else None)
    settings = Settings.model_validate(settings_data)
    logging.basicConfig(level=settings.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    engine = make_engine(settings.database_url)
    pid = os.getpid()
    worker = f"embedded@{socket.gethostname()}:{pid}"
    runs = 0
    try:
        while not shutdown.is_set():
            try:
                mission_id = tasks.get(timeout=_CHILD_POLL_S)
            except queue.Empty:
                continue
            if mission_id is None:
                return
            events.put(("start", pid, mission_id))
            try:
                run_mission(engine, mission_id, settings, worker=worker, shutdown=shutdown)
            except Exception:
                # The database stayed unreachable past db_retry_s: the mission keeps its state
                # in the database and a reconciler sends it again.
                log.exception("embedded run of mission %s failed", mission_id)
            events.put(("done", pid, mission_id))
            runs += 1
            if runs >= settings.worker_max_tasks_per_child or resident_mb() > settings.worker_max_memory_mb:
                log.info(
                    "planning process %s recycled after %d mission(s), %.0f MB", pid, runs, resident_mb()
                )
                return
    finally:
        engine.dispose()
