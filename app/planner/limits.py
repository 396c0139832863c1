"""Planning limits. They are settings (``app.config.Settings``), not constants: the planner takes
them as a value so the service, the CLI and the tests can each choose their own.

The work limits here are counts, never seconds: the same scenario, seed and limits give the same
plan on any machine, loaded or not. Wall-clock budgets belong to the caller (``solver.time_limit_s``
per trial, and the ``deadline`` of ``plan_mission`` for the whole search).
"""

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
    max_grid_cells: int = 250_000
    """Most cells of the bounding grid ceil(width / s) x ceil(height / s), free or not: checked
    from the area's extent before rasterising (``max_cells`` counts free cells, known only after).
    MEASURED_GRID"""
    max_obstacles: int = 1_000
    """Most entries of ``obstacles``. MEASURED_OBSTACLES"""
    max_blocked_cells: int = 100_000
    """Most entries of ``blocked_cells``. MEASURED_BLOCKED"""
    max_polygon_vertices: int = 20_000
    """Most positions of all GeoJSON rings together: the area's rings and every polygon
    obstacle's. MEASURED_VERTICES"""
    max_raster_work: int = 5_000_000
    """Most point-in-polygon tests of the rasterisation: one per cell of the bounding grid (is its
    centre in the area?) plus, for each obstacle, one per grid cell within the obstacle's bounding
    box (is it in the obstacle?). Checked from the extents before rasterising. MEASURED_RASTER"""
    max_model_binaries: int = 100_000
    """Largest MILP (binary variables of one RP trial) the 'paper' formulation will build. Measured
    on a 2-core machine: 65,000 binaries took 17 s to build and 57 s to hand to HiGHS, at 1.3 GB
    resident (about 20 kB each), so this keeps a model within one worker's memory and minutes."""
    max_exact_binaries: int = 60_000
    """Largest MILP the 'default' formulation builds to close a gap the bounds leave open;
    above it the answer rests on bounds and the constructive plan, with the gap reported."""
    max_model_terms: int = 5_000_000
    """Largest model, in constraint terms (nonzeros, counted before the build by
    :mod:`app.planner.model_size`), that either formulation builds. Binaries do not bound it: the
    exploration-count cut grows as N^2 per cell (3 cells over 5,000 instants: 50,000 integer
    variables, 25 million terms). MEASURED_TERMS
    Above it, a 'default' trial rests on the bounds and the constructive plan (its gap reported,
    or "unknown" with this reason); a 'paper' scenario is refused at validation, as for
    ``max_model_binaries``, because that formulation has nothing but the model."""
    construct_restarts: int = 64
    """Most randomised greedy runs of the constructive plan for one fleet size."""
    construct_work: int = 4_000_000
    """Work units of the constructive plan for one fleet size: no greedy run starts once the runs
    so far have used this many (the first run always completes, a started run finishes). A unit
    is one cell looked at: a neighbour ranked as an exploring move, a cell taken off the
    breadth-first queue toward the nearest unexplored cell, or one robot's transition. The
    benchmark machine (2 cores) does 0.5-1 million a second; one run on 100x100 cells, 600
    instants and 35 robots uses about 300,000, so this default gives it about 13 runs, and every
    50x50-cell case of the suite its 64."""
    exhaustive_max_cells: int = 30
    exhaustive_max_robots: int = 4
    """The exact state search is tried up to this many free cells and robots..."""
    exhaustive_max_states: int = 400_000
    """...and gives way to the MILP after this many states (one unit per state expanded and one
    per successor state examined, counted as they are made, so it stops mid-layer). About
    50,000 a second."""
