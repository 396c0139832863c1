"""The solver process: runs the planner for the planning process that started it.

    python -m app.services.solver_process <control fd> <parent pid> <log level> <pdeathsig 0|1>

A planning process (app.services.solver_supervisor) keeps one of these and hands it one job at a
time over the control connection (a socket; pickled messages). The planner runs here, so a
planning process can always stop the CPU work of a mission by killing this process, whatever the
planner is doing (HiGHS cannot be interrupted in its presolve).

Messages, each tagged with the job's number:

- in: ``("job", n, PlanJob)``, ``("stop", n)`` (the planner's ``should_stop`` then says yes);
- out: ``("ready", pid)`` once the planner is imported; ``("progress", n, SearchProgress)``;
  ``("plan", n, Plan)``, ``("error", n, (class, args, attributes))`` for a SarplanError,
  ``("crash", n, name)`` for anything else; then ``("idle", n)`` once no HiGHS run is left.

A stop makes the planner return at once, but a HiGHS run it started goes on in its own thread
until its next callback. When that thread has not ended ``LINGER_S`` after the outcome, this
process exits instead of saying ``idle``: its CPU stops, and the planning process starts another.

This process dies with its parent: the control connection's end of file, a parent pid that
changed, and (when started from the parent's main thread, which the kernel tracks) a
parent-death signal. It ignores SIGINT and SIGTERM: a Ctrl-C or a group-wide SIGTERM is the
planning process's to handle (it gives the mission back), and a SIGKILL of the group takes this
process with the others.
"""

from __future__ import annotations

import ctypes
import logging
import os
import queue
import signal
import sys
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

log = logging.getLogger(__name__)

LINGER_S = 0.3
"""How long a HiGHS run stopped by a cancel may take to reach its next callback."""
_WATCH_S = 0.5
"""How often the control thread checks the parent pid when no message comes."""
_PR_SET_PDEATHSIG = 1
_HIGHS_THREAD = "sarplan-highs"  # the name app.planner.exact.solver gives a HiGHS run's thread


def _die_with_parent(parent_pid: int, pdeathsig: bool) -> None:
    if pdeathsig and sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the signal was asked for
        os._exit(0)


class _Control:
    """The control connection, read by a thread of its own: jobs go to the main thread, a stop
    sets the flag of its job, an end of file or a new parent ends the process."""

    def __init__(self, conn: Connection, parent_pid: int) -> None:
        self.conn = conn
        self.parent_pid = parent_pid
        self.jobs: queue.Queue[tuple[int, Any]] = queue.Queue()
        self.current = -1
        self.stopped = -1
        self._send_lock = threading.Lock()

    def should_stop(self) -> bool:
        return self.stopped == self.current

    def send(self, message: tuple[Any, ...]) -> None:
        with self._send_lock:
            self.conn.send(message)

    def read(self) -> None:
        try:
            while True:
                if not self.conn.poll(_WATCH_S):
                    if os.getppid() != self.parent_pid:
                        os._exit(0)
                    continue
                message = self.conn.recv()
                if message[0] == "job":
                    self.jobs.put((message[1], message[2]))
                elif message[0] == "stop":
                    self.stopped = message[1]
        except (EOFError, OSError):
            pass
        os._exit(0)  # the planning process is gone, or let go of this process


def _outcome(number: int, job: Any, control: _Control) -> tuple[Any, ...]:
    from app.planner import SarplanError
    from app.services.errors import encode_error
    from app.services.solver_job import run_job

    def progress(value: Any) -> None:
        control.send(("progress", number, value))

    try:
        plan = run_job(job, should_stop=control.should_stop, on_progress=progress)
    except SarplanError as exc:
        return ("error", number, encode_error(exc))
    except Exception as exc:
        log.exception("planning crashed")
        return ("crash", number, type(exc).__name__)
    return ("plan", number, plan)


def _highs_left(linger_s: float) -> bool:
    """Whether a HiGHS run is still going after waiting up to ``linger_s`` for it."""
    until = time.monotonic() + linger_s
    for thread in threading.enumerate():
        if thread.name == _HIGHS_THREAD:
            thread.join(max(0.0, until - time.monotonic()))
            if thread.is_alive():
                return True
    return False


def serve(conn: Connection, parent_pid: int) -> None:
    """Run jobs until the control connection closes."""
    import app.planner  # noqa: F401  (the import cost is paid before the first job)

    control = _Control(conn, parent_pid)
    threading.Thread(target=control.read, name="sarplan-control", daemon=True).start()
    control.send(("ready", os.getpid()))
    while True:
        number, job = control.jobs.get()
        control.current = number
        control.send(_outcome(number, job, control))
        if _highs_left(LINGER_S):
            log.info("a stopped HiGHS run did not end within %.1f s; the solver process exits", LINGER_S)
            os._exit(0)
        control.send(("idle", number))


def main(argv: list[str]) -> None:
    fd, parent_pid, level, pdeathsig = int(argv[0]), int(argv[1]), argv[2], argv[3] == "1"
    niceness = int(argv[4]) if len(argv) > 4 else 0
    if niceness > 0:
        os.nice(niceness)  # SARPLAN_PLANNER_NICE: the API's answers come first on a shared host
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent(parent_pid, pdeathsig)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    serve(Connection(fd), parent_pid)


if __name__ == "__main__":
    main(sys.argv[1:])
