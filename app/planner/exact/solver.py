"""Run HiGHS on a Pyomo model and translate the outcome into our own terms.

Pyomo translates the model into a HiGHS instance (its persistent interface); this module then
drives that instance directly, which the Pyomo interface cannot do: hand HiGHS a MIP start, and
interrupt a running solve when the caller asks. No Pyomo or HiGHS object leaves this module:
callers get :class:`SolveOutcome`, and the best solution is loaded back into the model's
variables. "Infeasible" and "stopped at a limit" (time, nodes, the search's deadline) are
outcomes; a solver crash raises :class:`SolverFailure`.

Stopping: the deadline and the stop request are checked before the translation, HiGHS's
``time_limit`` is the smaller of the trial's and the deadline's remaining time, and its MIP
interrupt callback polls both. An exception raised inside the callback (a stop request, or one
a signal handler raises there, such as Celery's SoftTimeLimitExceeded) would make HiGHS end with
"Solve error": the callback keeps it, interrupts HiGHS, and it is raised again after the run.

Threads: HiGHS keeps one thread scheduler per process, sized by the first solve; a later solve
asking another thread count ends "Not Set". The scheduler is reset whenever the thread count
differs from the previous solve in this process.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import highspy
import numpy as np
import pyomo.environ as pyo
from pyomo.repn.standard_repn import generate_standard_repn

from app.planner.types.errors import SolverFailure
from app.planner.types.plan import SolverStats, SolveStatus, StopReason
from app.planner.types.stopping import RULE_POLL_EVERY, Stopper, StopRequested

_FEASIBLE = 2  # HiGHS kSolutionStatusFeasible
_POLL_S = 0.05
"""How often the callback asks the caller to stop, and the waiting thread wakes up."""
_MIN_TIME_LIMIT_S = 1e-3
"""HiGHS needs a positive time limit; a deadline closer than this is as good as passed."""


@dataclass(frozen=True)
class SolveOptions:
    time_limit_s: float
    mip_rel_gap: float = 0.0
    threads: int = 1
    max_nodes: int | None = None
    """HiGHS mip_max_nodes (None: no node limit)."""


@dataclass(frozen=True)
class SolveOutcome:
    stats: SolverStats
    has_solution: bool
    """Values of the best solution are loaded into the model's variables."""

    @property
    def status(self) -> SolveStatus:
        return self.stats.status

    @property
    def stopped_by(self) -> StopReason | None:
        """Which limit ended the solve before a proof (None when it ended with one)."""
        return self.stats.stopped_by


class _SchedulerState:
    """The thread count of the last solve in this process (HiGHS's scheduler is global)."""

    threads: int | None = None

    @classmethod
    def prepare(cls, threads: int) -> None:
        if cls.threads is not None and cls.threads != threads:
            highspy.Highs.resetGlobalScheduler(True)
        cls.threads = threads


class _Interrupt:
    """HiGHS's interrupt callback (MIP, simplex and IPM): polls the stop request and the
    deadline. Whatever it raises, and whatever the waiting thread catches, is kept (raised in
    HiGHS's thread it would end the solve with "Solve error") and raised again after the run."""

    def __init__(self, stop: Stopper) -> None:
        self.stop = stop
        self.error: BaseException | None = None
        self.deadline = False
        self._polled = -math.inf

    def keep(self, error: BaseException) -> None:
        if self.error is None:
            self.error = error

    def __call__(self, event: Any) -> None:
        try:
            now = time.monotonic()
            # The simplex calls back very often: poll the caller at most every _POLL_S.
            if self.error is None and not self.deadline and now - self._polled >= _POLL_S:
                self._polled = now
                self.deadline = self.stop.expired()
        except BaseException as exc:  # kept, and raised again after the run
            self.keep(exc)
        if self.error is not None or self.deadline:
            event.interrupt()


def _run_highs(highs: Any, interrupt: _Interrupt) -> None:
    """``highs.run()`` in a thread of its own while this thread waits.

    Python runs signal handlers in the main thread only: an exception a handler raises (Celery's
    SoftTimeLimitExceeded, KeyboardInterrupt) then lands in the wait below, never inside HiGHS,
    and is kept for after the run; the callback interrupts HiGHS at its next call."""
    done = threading.Event()
    failure: list[BaseException] = []

    def target() -> None:
        try:
            highs.run()
        except BaseException as exc:  # reported by the waiting thread
            failure.append(exc)
        finally:
            done.set()

    threading.Thread(target=target, name="sarplan-highs", daemon=True).start()
    while True:
        try:
            while not done.wait(_POLL_S):
                if interrupt.stop.should_stop is not None and interrupt.stop.should_stop():
                    # HiGHS calls back only now and then (never in presolve): a cancel does not
                    # wait for it. The callback interrupts the run at its next call.
                    interrupt.keep(StopRequested())
                    raise StopRequested
            break
        except StopRequested:
            raise
        except BaseException as exc:  # kept, and raised again after the run
            interrupt.keep(exc)
    if failure:
        error = failure[0]
        raise SolverFailure(f"HiGHS failed: {type(error).__name__}: {error}") from error


def _size(model: pyo.ConcreteModel) -> tuple[int, int, int]:
    variables = binaries = 0
    for var in model.component_data_objects(pyo.Var, active=True):
        if var.fixed:
            continue
        variables += 1
        if var.is_binary():
            binaries += 1
    constraints = sum(1 for _ in model.component_data_objects(pyo.Constraint, active=True))
    return variables, binaries, constraints


_ROWS_PER_BATCH = 5000
"""Rows handed to HiGHS at a time; the stop request and the deadline are polled between batches
and every ``RULE_POLL_EVERY`` rows (the translation takes seconds on the largest models)."""


def _translate(model: pyo.ConcreteModel, stop: Stopper) -> tuple[Any, list[tuple[Any, int]]]:
    """The HiGHS instance of the linear ``model`` and the (variable, column) pairs.

    Our own translation rather than Pyomo's persistent interface, which cannot be interrupted:
    each constraint's linear form (Pyomo's standard representation) becomes a row, polled like a
    model build, so a cancel or the deadline stops it within a fraction of a second."""
    inf = highspy.kHighsInf
    pairs: list[tuple[Any, int]] = []
    columns: dict[int, int] = {}
    lower: list[float] = []
    upper: list[float] = []
    integers: list[int] = []
    for var in model.component_data_objects(pyo.Var, active=True):
        if var.fixed:
            continue
        index = len(pairs)
        columns[id(var)] = index
        pairs.append((var, index))
        lower.append(-inf if var.lb is None else float(var.lb))
        upper.append(inf if var.ub is None else float(var.ub))
        if var.is_integer():
            integers.append(index)
    highs = highspy.Highs()  # type: ignore[no-untyped-call]
    highs.setOptionValue("output_flag", False)
    n = len(pairs)
    highs.addVars(n, np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64))
    if integers:
        kinds = np.full(len(integers), highspy.HighsVarType.kInteger.value, dtype=np.uint8)
        highs.changeColsIntegrality(len(integers), np.asarray(integers, dtype=np.int32), kinds)
    _objective(highs, model, columns, n)
    rows = _Rows()
    for count, con in enumerate(model.component_data_objects(pyo.Constraint, active=True), start=1):
        if count % RULE_POLL_EVERY == 0:
            stop.check()
        repn = generate_standard_repn(con.body, compute_values=True, quadratic=False)
        if not repn.is_linear():
            raise SolverFailure(f"constraint {con.name} is not linear")
        shift = float(repn.constant)
        lo = -inf if con.lower is None else float(pyo.value(con.lower)) - shift
        hi = inf if con.upper is None else float(pyo.value(con.upper)) - shift
        rows.add(lo, hi, [columns[id(v)] for v in repn.linear_vars], repn.linear_coefs)
        if len(rows.lower) >= _ROWS_PER_BATCH:
            rows.flush(highs)
    rows.flush(highs)
    return highs, pairs


def _objective(highs: Any, model: pyo.ConcreteModel, columns: dict[int, int], n: int) -> None:
    objectives = list(model.component_data_objects(pyo.Objective, active=True))
    if len(objectives) != 1:
        raise SolverFailure(f"the model has {len(objectives)} active objectives, not one")
    objective = objectives[0]
    repn = generate_standard_repn(objective.expr, compute_values=True, quadratic=False)
    costs = np.zeros(n, dtype=np.float64)
    for var, coef in zip(repn.linear_vars, repn.linear_coefs, strict=True):
        costs[columns[id(var)]] += float(coef)
    highs.changeColsCost(n, np.arange(n, dtype=np.int32), costs)
    highs.changeObjectiveOffset(float(repn.constant))
    if objective.sense == pyo.maximize:
        highs.changeObjectiveSense(highspy.ObjSense.kMaximize)


class _Rows:
    """Rows waiting to be handed to HiGHS, in compressed sparse row form."""

    def __init__(self) -> None:
        self.lower: list[float] = []
        self.upper: list[float] = []
        self.starts: list[int] = []
        self.index: list[int] = []
        self.value: list[float] = []

    def add(self, lo: float, hi: float, cols: list[int], coefs: Any) -> None:
        self.lower.append(lo)
        self.upper.append(hi)
        self.starts.append(len(self.index))
        self.index.extend(cols)
        self.value.extend(float(c) for c in coefs)

    def flush(self, highs: Any) -> None:
        if not self.lower:
            return
        highs.addRows(
            len(self.lower),
            np.asarray(self.lower, dtype=np.float64),
            np.asarray(self.upper, dtype=np.float64),
            len(self.index),
            np.asarray(self.starts, dtype=np.int32),
            np.asarray(self.index, dtype=np.int32),
            np.asarray(self.value, dtype=np.float64),
        )
        self.__init__()  # type: ignore[misc]


def _set_mip_start(highs: Any, pairs: list[tuple[Any, int]]) -> None:
    index = [col for var, col in pairs if var.value is not None]
    values = [float(var.value) for var, _ in pairs if var.value is not None]
    highs.setSolution(len(index), np.asarray(index, dtype=np.int32), np.asarray(values, dtype=np.float64))


def _configure(highs: Any, options: SolveOptions, time_limit_s: float) -> None:
    highs.setOptionValue("output_flag", False)
    highs.setOptionValue("time_limit", float(time_limit_s))
    highs.setOptionValue("threads", int(options.threads))
    highs.setOptionValue("mip_rel_gap", float(options.mip_rel_gap))
    highs.setOptionValue("mip_abs_gap", 1e-6)
    if options.max_nodes is not None:
        highs.setOptionValue("mip_max_nodes", int(options.max_nodes))


def _time_limit_s(options: SolveOptions, stop: Stopper) -> tuple[float, bool]:
    """HiGHS's time limit, and whether it is the deadline's (closer than the trial's)."""
    remaining = stop.remaining_s()
    if remaining is None or remaining >= options.time_limit_s:
        return options.time_limit_s, False
    return max(_MIN_TIME_LIMIT_S, remaining), True


def _run(
    model: pyo.ConcreteModel, options: SolveOptions, warm_start: bool, stop: Stopper
) -> tuple[Any, Any, bool]:
    """Translate and run; (HiGHS instance, pairs, whether the deadline stopped it).

    Raises DeadlineReached or StopRequested before the translation, and again whatever the
    interrupt callback or the wait kept."""
    stop.check()  # the translation can take as long as the build: do not start it late
    highs, pairs = _translate(model, stop)
    time_limit_s, deadline_bound = _time_limit_s(options, stop)
    _configure(highs, options, time_limit_s)
    if warm_start:
        _set_mip_start(highs, pairs)
    interrupt = _Interrupt(stop)
    for callback in (highs.cbMipInterrupt, highs.cbSimplexInterrupt, highs.cbIpmInterrupt):
        callback.subscribe(interrupt)
    _SchedulerState.prepare(options.threads)
    _run_highs(highs, interrupt)
    if interrupt.error is not None:
        raise interrupt.error
    timed_out = deadline_bound and highs.getModelStatus() == highspy.HighsModelStatus.kTimeLimit
    return highs, pairs, interrupt.deadline or timed_out


def _status(
    highs: Any, has_solution: bool, options: SolveOptions, deadline: bool
) -> tuple[SolveStatus, bool, StopReason | None]:
    """Our status, whether there is a solution, and which limit stopped the solve."""
    ms = highspy.HighsModelStatus
    model_status = highs.getModelStatus()
    if model_status == ms.kOptimal and has_solution:
        return "optimal", True, None
    if model_status in (ms.kInfeasible, ms.kUnboundedOrInfeasible):
        return "infeasible", False, None
    reason: StopReason
    if deadline:
        reason = "deadline"  # whatever HiGHS says once interrupted, never a failure
    elif model_status == ms.kTimeLimit:
        reason = "time_limit"
    elif model_status == ms.kIterationLimit:
        reason = "iteration_limit"
    elif model_status == ms.kSolutionLimit:
        # HiGHS ends a search stopped by mip_max_nodes with its "solution limit" status.
        reason = "node_limit" if options.max_nodes is not None else "solution_limit"
    else:
        raise SolverFailure(f"HiGHS ended with {highs.modelStatusToString(model_status)}")
    return ("stopped_feasible" if has_solution else "stopped_no_solution"), has_solution, reason


def solve(
    model: pyo.ConcreteModel,
    options: SolveOptions,
    build_time_s: float,
    *,
    warm_start: bool = False,
    stop: Stopper | None = None,
) -> SolveOutcome:
    """Solve ``model`` with HiGHS within ``options``; load the incumbent if there is one.

    With ``warm_start`` the variables' current values are given to HiGHS as a MIP start.
    ``stop`` is checked before the translation (raising DeadlineReached or StopRequested) and
    polled during the branch and bound: a stop request raises StopRequested after the run; the
    deadline ends the solve with what it has (``stopped_by == "deadline"``)."""
    stop = stop or Stopper()
    variables, binaries, constraints = _size(model)
    started = time.perf_counter()
    highs, pairs, deadline = _run(model, options, warm_start, stop)
    wall = time.perf_counter() - started
    info = highs.getInfo()
    status, has_solution, stopped_by = _status(
        highs, info.primal_solution_status == _FEASIBLE, options, deadline
    )
    objective = bound = gap = None
    if has_solution:
        values = highs.getSolution().col_value
        for var, col in pairs:
            if not var.fixed:
                var.set_value(float(values[col]), skip_validation=True)
        objective = _finite(info.objective_function_value)
    if binaries:
        bound = _finite(info.mip_dual_bound)
    elif objective is not None:
        bound = objective
    if objective is not None and bound is not None:
        gap = 0.0 if abs(objective - bound) < 1e-9 else abs(objective - bound) / max(abs(objective), 1e-10)
    stats = SolverStats(
        status=status,
        stopped_by=stopped_by,
        objective=objective,
        best_bound=bound,
        gap=gap,
        wall_time_s=round(wall, 4),
        build_time_s=round(build_time_s, 4),
        variables=variables,
        binaries=binaries,
        constraints=constraints,
    )
    return SolveOutcome(stats=stats, has_solution=has_solution)


def _finite(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return float(value)
