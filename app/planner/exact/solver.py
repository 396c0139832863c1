"""Run HiGHS on a Pyomo model and translate the outcome into our own terms.

The model is translated into a HiGHS instance here (:func:`_translate`, rows from Pyomo's
standard representation); this module then drives that instance directly, which Pyomo's
interface cannot do: hand HiGHS a MIP start, and interrupt a running solve (and the translation)
when the caller asks. No Pyomo or HiGHS object leaves this module:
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
from pyomo.common.numeric_types import native_numeric_types
from pyomo.core.expr.visitor import identify_variables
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
    presolve: bool = True
    """HiGHS presolve (off for a model most of whose variables are fixed: on a 10 x 10-cell RP
    model of 5 robots with 4 fixed, presolve took 26 s; without it, such one-robot solves took
    2.5-3.4 s; and a presolve cannot be interrupted)."""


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
    model build, so a cancel or the deadline stops it within a fraction of a second.

    The instance is the one Pyomo's persistent HiGHS interface made (bench/results/column_order.md):
    rows in the order of the model's constraints, columns in the order their variables are first
    met walking the constraints' expressions, then the objective's. A fixed variable met there has
    a column too, fixed at its value and with no coefficients (the rows' bounds take its terms);
    unfixed variables that no row or the objective uses come last. HiGHS's branch and bound is
    sensitive to the instance: with the columns in the model's declaration order and no fixed
    columns, the paper formulation's 500x500 m quadruped proof took 1,824 nodes and 452 s instead
    of 100 nodes and 60 s (and first-appearance order without the fixed columns 1,613 nodes).
    """
    inf = highspy.kHighsInf
    highs = highspy.Highs()  # type: ignore[no-untyped-call]
    highs.setOptionValue("output_flag", False)
    columns = _Columns()
    rows = _Rows()
    for count, con in enumerate(model.component_data_objects(pyo.Constraint, active=True), start=1):
        if count % RULE_POLL_EVERY == 0:
            stop.check()
        shift, cols, coefs = _linear_form(con.body, con.expr, columns, con)
        lo = -inf if con.lower is None else float(pyo.value(con.lower)) - shift
        hi = inf if con.upper is None else float(pyo.value(con.upper)) - shift
        rows.add(lo, hi, cols, coefs)
        if len(rows.lower) >= _ROWS_PER_BATCH:
            columns.flush(highs)  # a row's columns exist before the row
            rows.flush(highs)
    columns.flush(highs)
    rows.flush(highs)
    objective = _the_objective(model)
    offset, cols, coefs = _linear_form(objective.expr, objective.expr, columns, objective)
    for count, var in enumerate(model.component_data_objects(pyo.Var, active=True), start=1):
        if count % RULE_POLL_EVERY == 0:
            stop.check()
        if not var.fixed:
            columns.meet((var,))
    columns.flush(highs)
    columns.integrality(highs)
    n = len(columns.pairs)
    cost = np.zeros(n, dtype=np.float64)
    for col, coef in zip(cols, coefs, strict=True):
        cost[col] += float(coef)
    highs.changeColsCost(n, np.arange(n, dtype=np.int32), cost)
    highs.changeObjectiveOffset(offset)
    if objective.sense == pyo.maximize:
        highs.changeObjectiveSense(highspy.ObjSense.kMaximize)
    return highs, columns.pairs


def _linear_form(body: Any, expr: Any, columns: _Columns, owner: Any) -> tuple[float, list[int], Any]:
    """The constant, the columns and the coefficients of the linear ``body`` (of ``expr``, the
    whole constraint or objective); the variables met for the first time get their columns.

    They are numbered in the order a walk of ``expr`` meets them, fixed ones included. The
    representation is made without computing values, so a fixed variable (or a mutable
    parameter) stays an expression in its constant or coefficients: only such rows need that walk
    (the others number their variables in the representation's order, which is the same)."""
    repn = generate_standard_repn(body, compute_values=False, quadratic=False)
    if not repn.is_linear():
        kind = "objective" if owner.ctype is pyo.Objective else "constraint"
        raise SolverFailure(f"{kind} {owner.name} is not linear")
    constant, coefs, variables = repn.constant, repn.linear_coefs, repn.linear_vars
    if type(constant) in native_numeric_types and all(type(c) in native_numeric_types for c in coefs):
        return float(constant), columns.of(variables), coefs
    columns.meet(identify_variables(expr, include_fixed=True))
    terms = [(var, float(pyo.value(coef)), coef) for var, coef in zip(variables, coefs, strict=True)]
    # A coefficient that is an expression and comes to 0 is left out (a constant 0 is kept).
    kept = [(var, value) for var, value, coef in terms if value != 0 or type(coef) in native_numeric_types]
    return float(pyo.value(constant)), columns.of(var for var, _ in kept), [value for _, value in kept]


def _the_objective(model: pyo.ConcreteModel) -> Any:
    objectives = list(model.component_data_objects(pyo.Objective, active=True))
    if len(objectives) != 1:
        raise SolverFailure(f"the model has {len(objectives)} active objectives, not one")
    return objectives[0]


class _Columns:
    """Columns numbered in the order their variables are first met, with their bounds (a fixed
    variable's are its value) and integrality; those not yet handed to HiGHS wait here."""

    def __init__(self) -> None:
        self.index: dict[int, int] = {}
        """id(var) -> column."""
        self.pairs: list[tuple[Any, int]] = []
        self.integers: list[int] = []
        self._lower: list[float] = []
        self._upper: list[float] = []

    def meet(self, variables: Any) -> None:
        """Number those of ``variables`` that have no column yet."""
        index = self.index
        for var in variables:
            if id(var) not in index:
                self._add(var)

    def of(self, variables: Any) -> list[int]:
        """The columns of ``variables`` (numbering any not met yet)."""
        index = self.index
        return [index[id(var)] if id(var) in index else self._add(var) for var in variables]

    def _add(self, var: Any) -> int:
        col = len(self.pairs)
        self.index[id(var)] = col
        self.pairs.append((var, col))
        if var.fixed:
            if var.value is None:
                raise SolverFailure(f"variable {var.name} is fixed without a value")
            lb = ub = float(var.value)
        else:
            lb = -highspy.kHighsInf if var.lb is None else float(var.lb)
            ub = highspy.kHighsInf if var.ub is None else float(var.ub)
        self._lower.append(lb)
        self._upper.append(ub)
        if var.is_integer():
            self.integers.append(col)
        return col

    def flush(self, highs: Any) -> None:
        """Hand HiGHS the columns numbered since the last flush."""
        if not self._lower:
            return
        lower = np.asarray(self._lower, dtype=np.float64)
        upper = np.asarray(self._upper, dtype=np.float64)
        highs.addVars(len(lower), lower, upper)
        self._lower, self._upper = [], []

    def integrality(self, highs: Any) -> None:
        if self.integers:
            kinds = np.full(len(self.integers), highspy.HighsVarType.kInteger.value, dtype=np.uint8)
            highs.changeColsIntegrality(len(self.integers), np.asarray(self.integers, dtype=np.int32), kinds)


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
    if not options.presolve:
        highs.setOptionValue("presolve", "off")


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
