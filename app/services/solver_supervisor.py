"""The planning process's side of the solver process (app.services.solver_process).

A planning process claims a mission, heartbeats and records it as before, but the planner runs
in a solver process it supervises, so that a stop always stops the CPU:

- a stop request (cancel, release, lost lease, shutdown; ``should_stop``) is passed on at once,
  and the solver process has ``STOP_GRACE_S`` to answer with the planner's own outcome
  (PlanningCanceled with its trials) and to say that no HiGHS run is left;
- at the mission's deadline the planner ends by itself (the plan so far, or PlanningTimeLimit);
  it has ``DEADLINE_GRACE_S`` past the deadline to do so;
- an exception raised in this process meanwhile (Celery's SoftTimeLimitExceeded at the soft time
  limit, perhaps in the middle of reading a message) kills the solver process at once and is
  raised again.

A solver process that has not answered in time is killed (SIGKILL), and the outcome is made from
the last progress it reported: PlanningCanceled, or PlanningTimeLimit, with its trials. Solver
processes are started on first use and kept between missions (the planner's import costs about
a second); one that was killed or is left above ``worker_max_memory_mb`` of resident memory is
replaced at once, so the next mission finds a ready one (it goes with its planning process when
that is recycled after ``worker_max_tasks_per_child`` missions). With the heartbeat's 1 s poll
(app.services.heartbeat.POLL_S), a cancel stops the
CPU within POLL_S + STOP_GRACE_S of being asked (bench/results/stop_latency.md).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from app.config import Settings
from app.planner import Plan, PlanningCanceled, PlanningTimeLimit, SarplanError, SearchProgress
from app.services.errors import InternalError, decode_error
from app.services.solver_job import PlanJob

log = logging.getLogger(__name__)

STOP_GRACE_S = 0.75
"""A stopped solver process answers within this, or is killed."""
DEADLINE_GRACE_S = 1.5
"""Past the mission's deadline the planner ends by itself within this, or is killed."""
_IDLE_WAIT_S = 5.0
"""After an unstopped outcome, the solver process says it is idle within this (it has nothing
left to do: the planner waited for its HiGHS runs), or is replaced."""
_POLL_S = 0.05
"""How often the stop request and the deadline are looked at while the planner works."""
SOLVER_MODULE = "app.services.solver_process"
"""What ``python -m`` runs (bench/stop_latency.py runs it under a phase probe)."""

PlanOutcome = Plan | SarplanError


@dataclass
class _Run:
    """What one job has come to so far."""

    number: int
    last: SearchProgress | None = None
    outcome: PlanOutcome | None = None
    stopped: str | None = None  # "stop" or "deadline": why the solver process was given a limit
    kill_at: float | None = None
    idle: bool = False
    gone: bool = False


class SolverProcess:
    """One solver process, started at construction, for one job at a time."""

    def __init__(self, log_level: str, nice: int = 0) -> None:
        ours, theirs = multiprocessing.Pipe(duplex=True)
        main = threading.current_thread() is threading.main_thread()
        argv = [
            sys.executable,
            "-m",
            SOLVER_MODULE,
            str(theirs.fileno()),
            str(os.getpid()),
            log_level,
            # The kernel sends a parent-death signal when the *thread* that started the child
            # ends: only the main thread lives as long as the process.
            "1" if main else "0",
            str(nice),
        ]
        self._proc = subprocess.Popen(argv, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn: Connection = ours
        self._jobs = 0
        self.usable = True
        """False once killed, gone, or due for recycling."""

    @property
    def pid(self) -> int:
        return self._proc.pid

    @property
    def jobs(self) -> int:
        return self._jobs

    def alive(self) -> bool:
        return self.usable and self._proc.poll() is None

    def run(
        self,
        job: PlanJob,
        *,
        should_stop: Callable[[], bool],
        on_progress: Callable[[SearchProgress], None],
    ) -> PlanOutcome:
        """The plan of ``job`` or the error that ended it (never raised). The process is unusable
        afterwards when it had to be killed or went away (see :attr:`usable`)."""
        self._jobs += 1
        run = _Run(number=self._jobs)
        self._send(("job", run.number, job))
        try:
            while not (run.idle or run.gone):
                self._step(run, job, should_stop, on_progress)
        except BaseException:
            # Raised in this thread (a soft time limit), maybe in the middle of reading a
            # message: the connection cannot be trusted any more, the solver process is killed.
            self.kill()
            raise
        if run.gone:
            self.usable = False
        return self._result(run)

    def close(self) -> None:
        """Let the process go (it exits at the end of its control connection) and reap it."""
        self.usable = False
        self._conn.close()
        try:
            self._proc.wait(timeout=STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()

    def kill(self) -> None:
        self.usable = False
        self._proc.kill()
        self._proc.wait()
        self._conn.close()

    def resident_mb(self) -> float:
        return resident_mb(self.pid)

    # --- one job ---------------------------------------------------------------------------------

    def _step(
        self,
        run: _Run,
        job: PlanJob,
        should_stop: Callable[[], bool],
        on_progress: Callable[[SearchProgress], None],
    ) -> None:
        now = time.monotonic()
        if run.outcome is None and run.stopped is None:
            if should_stop():
                self._stop(run)
            elif now >= job.deadline:
                run.stopped = "deadline"
                run.kill_at = job.deadline + DEADLINE_GRACE_S
        if run.kill_at is not None and now >= run.kill_at:
            log.warning(
                "the solver process %s did not %s in time; killing it",
                self.pid,
                "stop" if run.outcome is None else "end its HiGHS run",
            )
            self.kill()
            run.gone = True
            return
        wait_s = _POLL_S if run.kill_at is None else max(0.0, min(_POLL_S, run.kill_at - now))
        message = self._receive(wait_s)
        if message is None:
            return
        if message == ("eof",):
            run.gone = True
            return
        kind, number, *rest = message
        if kind == "ready" or number != run.number:  # ("ready", pid): the planner is imported
            return
        if kind == "progress":
            run.last = rest[0]
            on_progress(rest[0])
        elif kind == "idle":
            run.idle = True
        else:
            run.outcome = _decode(kind, rest[0])
            if run.kill_at is None:
                run.kill_at = time.monotonic() + _IDLE_WAIT_S

    def _stop(self, run: _Run) -> None:
        run.stopped = "stop"
        run.kill_at = time.monotonic() + STOP_GRACE_S
        self._send(("stop", run.number))

    def _result(self, run: _Run) -> PlanOutcome:
        if run.outcome is not None:
            return run.outcome
        trials = list(run.last.trials) if run.last is not None else []
        if run.stopped == "stop":
            return PlanningCanceled("planning was canceled", trials=trials)
        if run.stopped == "deadline":
            return PlanningTimeLimit(
                f"the time budget of the search was reached and the solver did not end within "
                f"{DEADLINE_GRACE_S:g} s of it (it was stopped); no plan is kept",
                trials=trials,
            )
        code = self._proc.poll()
        return InternalError(f"the solver process ended unexpectedly (exit code {code})")

    def _send(self, message: tuple[Any, ...]) -> None:
        with contextlib.suppress(OSError):  # gone: the next receive says so
            self._conn.send(message)

    def _receive(self, wait_s: float) -> tuple[Any, ...] | None:
        try:
            if not self._conn.poll(wait_s):
                return None
            message: tuple[Any, ...] = self._conn.recv()
        except (EOFError, OSError):
            return ("eof",)
        return message


def _decode(kind: str, value: Any) -> PlanOutcome:
    if kind == "plan":
        plan: Plan = value
        return plan
    if kind == "error":
        return decode_error(value, "the solver process")
    return InternalError(f"planning failed unexpectedly ({value})")


class SolverPool:
    """This process's solver processes: one per job running at once (one, in a planning
    process), kept between jobs."""

    def __init__(self, *, max_jobs: int | None, max_memory_mb: int, log_level: str, nice: int = 0) -> None:
        self.max_jobs = max_jobs
        """Jobs after which a solver process is replaced; None: never for its count (it goes
        with its planning process, which is recycled itself)."""
        self.max_memory_mb = max_memory_mb
        self.log_level = log_level
        self.nice = nice
        self._idle: list[SolverProcess] = []
        self._lock = threading.Lock()
        self._owner = os.getpid()
        self.busy: dict[int, SolverProcess] = {}
        """Thread id -> the solver process running its job (read by the benchmarks)."""

    @contextmanager
    def acquire(self) -> Iterator[SolverProcess]:
        solver = self._take()
        self.busy[threading.get_ident()] = solver
        try:
            yield solver
        finally:
            self.busy.pop(threading.get_ident(), None)
            self._give_back(solver)

    def close(self) -> None:
        with self._lock:
            idle, self._idle = self._idle, []
        for solver in idle:
            solver.close()

    def _take(self) -> SolverProcess:
        with self._lock:
            while self._idle:
                solver = self._idle.pop()
                if solver.alive():
                    return solver
        return SolverProcess(self.log_level, self.nice)

    def _give_back(self, solver: SolverProcess) -> None:
        if solver.alive() and self.max_jobs is not None and solver.jobs >= self.max_jobs:
            log.info("solver process %s replaced after %d mission(s)", solver.pid, solver.jobs)
            solver.close()
        elif solver.alive() and solver.resident_mb() > self.max_memory_mb:
            log.info("solver process %s replaced at %.0f MB", solver.pid, solver.resident_mb())
            solver.close()
        if not solver.alive():
            # Its replacement imports the planner now, while this mission's outcome is recorded.
            solver = SolverProcess(self.log_level, self.nice)
        with self._lock:
            self._idle.append(solver)


_pools: dict[int, SolverPool] = {}
_pools_lock = threading.Lock()


def solver_pool(settings: Settings) -> SolverPool:
    """This process's pool (a forked process makes its own: processes are not inherited).

    Its solver process is not replaced after a count of missions: the planning process it
    belongs to is (``worker_max_tasks_per_child``), and the solver process dies with it; a
    replacement started at the same count would be killed at once. It is replaced when a
    mission leaves it above ``worker_max_memory_mb``: the planner's memory lives there."""
    with _pools_lock:
        pool = _pools.get(os.getpid())
        if pool is None:
            pool = _pools[os.getpid()] = SolverPool(
                max_jobs=None,
                max_memory_mb=settings.worker_max_memory_mb,
                log_level=settings.log_level,
                nice=settings.planner_nice,
            )
        return pool


def resident_mb(pid: int | str = "self") -> float:
    """A process's resident memory (Linux /proc; 0 where it cannot be read)."""
    try:
        with open(f"/proc/{pid}/statm") as statm:
            pages = int(statm.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
