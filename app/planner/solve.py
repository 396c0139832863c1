"""Run HiGHS on a Pyomo model and translate the outcome into our own terms.

Pyomo translates the model into a HiGHS instance (its persistent interface); this module then
drives that instance directly, which the Pyomo interface cannot do: hand HiGHS a MIP start, and
interrupt a running solve when the caller asks. No Pyomo or HiGHS object leaves this module:
callers get :class:`SolveOutcome`, and the best solution is loaded back into the model's
variables. "Infeasible" and "stopped at the time limit" are outcomes; a solver crash raises
:class:`SolverFailure`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import highspy
import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.solvers.highs import Highs

from app.planner.errors import SolverFailure
from app.planner.plan import SolverStats

SolveStatus = Literal["optimal", "infeasible", "time_limit_feasible", "time_limit_no_solution"]

_FEASIBLE = 2  # HiGHS kSolutionStatusFeasible


@dataclass(frozen=True)
class SolveOptions:
    time_limit_s: float
    mip_rel_gap: float = 0.0
    threads: int = 1


@dataclass(frozen=True)
class SolveOutcome:
    stats: SolverStats
    has_solution: bool
    """Values of the best solution are loaded into the model's variables."""
    interrupted: bool = False

    @property
    def status(self) -> SolveStatus:
        return self.stats.status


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


def _translate(model: pyo.ConcreteModel) -> tuple[Any, list[tuple[Any, int]]]:
    """The HiGHS instance of ``model`` and the (variable, column) pairs."""
    interface = Highs()
    interface.set_instance(model)
    columns: dict[int, int] = interface._pyomo_var_to_solver_var_map
    pairs = [
        (var, columns[id(var)])
        for var in model.component_data_objects(pyo.Var, active=True)
        if id(var) in columns
    ]
    return interface._solver_model, pairs


def _set_mip_start(highs: Any, pairs: list[tuple[Any, int]]) -> None:
    index = [col for var, col in pairs if var.value is not None]
    values = [float(var.value) for var, _ in pairs if var.value is not None]
    highs.setSolution(len(index), np.asarray(index, dtype=np.int32), np.asarray(values, dtype=np.float64))


def solve(
    model: pyo.ConcreteModel,
    options: SolveOptions,
    build_time_s: float,
    *,
    warm_start: bool = False,
    should_stop: Callable[[], bool] | None = None,
) -> SolveOutcome:
    """Solve ``model`` with HiGHS within ``options``; load the incumbent if there is one.

    With ``warm_start`` the variables' current values are given to HiGHS as a MIP start.
    ``should_stop`` is polled during the branch and bound; when it says so the solve stops and
    the outcome is reported as at a time limit, with ``interrupted`` set."""
    variables, binaries, constraints = _size(model)
    started = time.perf_counter()
    try:
        highs, pairs = _translate(model)
        highs.setOptionValue("output_flag", False)
        highs.setOptionValue("time_limit", float(options.time_limit_s))
        highs.setOptionValue("threads", int(options.threads))
        highs.setOptionValue("mip_rel_gap", float(options.mip_rel_gap))
        highs.setOptionValue("mip_abs_gap", 1e-6)
        if warm_start:
            _set_mip_start(highs, pairs)
        interrupted = False
        if should_stop is not None:

            def poll(event: Any) -> None:
                nonlocal interrupted
                if should_stop():
                    interrupted = True
                    event.interrupt()

            highs.cbMipInterrupt.subscribe(poll)
        highs.run()
        model_status = highs.getModelStatus()
        info = highs.getInfo()
    except Exception as exc:  # the solver broke: not an outcome
        raise SolverFailure(f"HiGHS failed: {type(exc).__name__}: {exc}") from exc
    wall = time.perf_counter() - started
    ms = highspy.HighsModelStatus
    has_solution = info.primal_solution_status == _FEASIBLE
    status: SolveStatus
    if model_status == ms.kOptimal and has_solution:
        status = "optimal"
    elif model_status in (ms.kInfeasible, ms.kUnboundedOrInfeasible):
        status = "infeasible"
        has_solution = False
    elif model_status in (
        ms.kTimeLimit,
        ms.kIterationLimit,
        ms.kInterrupt,
        ms.kSolutionLimit,
    ):
        status = "time_limit_feasible" if has_solution else "time_limit_no_solution"
    else:
        raise SolverFailure(f"HiGHS ended with {highs.modelStatusToString(model_status)}")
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
        objective=objective,
        best_bound=bound,
        gap=gap,
        wall_time_s=round(wall, 4),
        build_time_s=round(build_time_s, 4),
        variables=variables,
        binaries=binaries,
        constraints=constraints,
    )
    return SolveOutcome(stats=stats, has_solution=has_solution, interrupted=interrupted)


def _finite(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return float(value)
