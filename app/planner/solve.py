"""Run HiGHS on a Pyomo model and translate the outcome into our own terms.

No Pyomo or HiGHS object leaves this module: callers get :class:`SolveOutcome`. "Infeasible" and
"stopped at the time limit" are outcomes; a solver crash raises :class:`SolverFailure`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pyomo.environ as pyo
from pyomo.contrib.solver.common.results import SolutionStatus, TerminationCondition
from pyomo.contrib.solver.solvers.highs import Highs

from app.planner.errors import SolverFailure
from app.planner.plan import SolverStats

SolveStatus = Literal["optimal", "infeasible", "time_limit_feasible", "time_limit_no_solution"]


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


def _set_mip_start(solver: Highs, model: pyo.ConcreteModel) -> None:
    """Hand the variables' current values to HiGHS as a MIP start.

    The Pyomo interface has no warm-start option, so this reaches into its persistent instance:
    the column of each variable is in its variable map."""
    solver.set_instance(model)
    columns = solver._pyomo_var_to_solver_var_map
    index: list[int] = []
    values: list[float] = []
    for var in model.component_data_objects(pyo.Var, active=True):
        col = columns.get(id(var))
        if col is not None and var.value is not None:
            index.append(col)
            values.append(float(var.value))
    solver._solver_model.setSolution(
        len(index), np.asarray(index, dtype=np.int32), np.asarray(values, dtype=np.float64)
    )


def solve(
    model: pyo.ConcreteModel, options: SolveOptions, build_time_s: float, *, warm_start: bool = False
) -> SolveOutcome:
    """Solve ``model`` with HiGHS within ``options``; load the incumbent if there is one.

    With ``warm_start`` the variables' current values are given to HiGHS as a MIP start."""
    variables, binaries, constraints = _size(model)
    solver = Highs()
    started = time.perf_counter()
    try:
        if warm_start:
            _set_mip_start(solver, model)
        results = solver.solve(
            model,
            time_limit=options.time_limit_s,
            threads=options.threads,
            rel_gap=options.mip_rel_gap,
            load_solutions=False,
            raise_exception_on_nonoptimal_result=False,
            solver_options={"output_flag": False, "mip_abs_gap": 1e-6},
        )
    except Exception as exc:  # the solver broke: not an outcome
        raise SolverFailure(f"HiGHS failed: {type(exc).__name__}: {exc}") from exc
    wall = time.perf_counter() - started
    tc = results.termination_condition
    has_solution = results.solution_status in (SolutionStatus.optimal, SolutionStatus.feasible)
    status: SolveStatus
    if tc == TerminationCondition.convergenceCriteriaSatisfied and has_solution:
        status = "optimal"
    elif tc in (TerminationCondition.provenInfeasible, TerminationCondition.infeasibleOrUnbounded):
        status = "infeasible"
        has_solution = False
    elif tc in (
        TerminationCondition.maxTimeLimit,
        TerminationCondition.iterationLimit,
        TerminationCondition.interrupted,
    ):
        status = "time_limit_feasible" if has_solution else "time_limit_no_solution"
    else:
        raise SolverFailure(f"HiGHS ended with {tc.name} ({results.solution_status.name})")
    if has_solution:
        results.solution_loader.load_vars()
    objective = _finite(results.incumbent_objective) if has_solution else None
    bound = _finite(results.objective_bound)
    gap = None
    if objective is not None and bound is not None:
        gap = abs(objective - bound) / max(abs(objective), 1e-10) if objective != bound else 0.0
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
    return SolveOutcome(stats=stats, has_solution=has_solution)


def _finite(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return float(value)
