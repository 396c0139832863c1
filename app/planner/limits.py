"""Planning limits. They are settings (``app.config.Settings``), not constants: the planner takes
them as a value so the service, the CLI and the tests can each choose their own."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PlannerLimits:
    max_cells: int = 10_000
    """Most free grid cells a scenario may have."""
    max_instants: int = 5_000
    """Most time instants N = floor(TRT / epoch_s)."""
    max_fleet_size: int = 100
    """Largest total fleet size TFS."""
    max_model_binaries: int = 3_000_000
    """Largest MILP (binary variables of one RP trial) the 'paper' formulation will build."""
    max_exact_binaries: int = 60_000
    """Largest MILP the 'default' formulation builds to close a gap the bounds leave open;
    above it the answer rests on bounds and the constructive plan, with the gap reported."""
    construct_time_s: float = 5.0
    """Time budget of the randomised constructive plan for one fleet size."""
    exhaustive_max_cells: int = 30
    exhaustive_max_robots: int = 4
    """The exact state search is tried up to this many free cells and robots..."""
    exhaustive_time_s: float = 10.0
    """...and for at most this long (it then gives way to the MILP)."""
