"""Planning limits. They are settings (``app.config.Settings``), not constants: the planner takes
them as a value so the service, the CLI and the tests can each choose their own.

This class is their one declaration: each field's default, bounds (``ge``) and ``description``
are those of the service's setting ``SARPLAN_<FIELD>`` (the README's settings table lists them).

The work limits here are counts, never seconds: the same scenario, seed and limits give the same
plan on any machine, loaded or not. Wall-clock budgets belong to the caller (``solver.time_limit_s``
per trial, and the ``deadline`` of ``plan_mission`` for the whole search).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class PlannerLimits(BaseModel):
    """The planner's size and work limits, validated and immutable."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_cells: int = Field(default=10_000, ge=1, description="Most free grid cells of a scenario.")
    max_instants: int = Field(default=5_000, ge=1, description="Most instants N = floor(TRT/epoch).")
    max_fleet_size: int = Field(default=100, ge=1, description="Largest fleet.available (TFS).")
    max_study_points: int = Field(
        default=100, ge=1, description="Most points of a study (the product of its varied values' counts)."
    )
    """Most points of a study: each is a mission of its own, validated when the study is accepted
    (rasterising its area included); their work together is bounded by ``max_validation_work``."""
    max_curve_fleet_sizes: int = Field(
        default=10, ge=1, description="Most fleet sizes a study's coverage curves may list."
    )
    """Most fleet sizes of a study's ``curves``: each is a coverage search at every point."""
    max_compositions: int = Field(
        default=5_000,
        ge=1,
        description="Most compositions of a mixed fleet (the product of each entry's available + 1).",
    )
    """Most compositions of a mixed fleet: the search may try each, and orders them all first.
    Two types of 20 robots each are 440; three of 16 are 4,912."""
    max_grid_cells: int = Field(
        default=250_000,
        ge=1,
        description="Most cells of a scenario's bounding grid, free or not (checked before rasterising).",
    )
    """Most cells of the bounding grid ceil(width / s) x ceil(height / s), free or not: checked
    from the area's extent before rasterising (``max_cells`` counts free cells, known only after).
    A 500 x 500 grid's centre tests take about 0.08 s here (about 0.3 us a point test, 2 cores);
    validating one with 10,000 free cells (the rest under one obstacle) took 0.25-0.57 s."""
    max_obstacles: int = Field(default=1_000, ge=0, description="Most entries of a scenario's obstacles.")
    """Most entries of ``obstacles``. A far obstacle costs no point test (its window is
    empty): 1,000 of them on a 250,000-cell grid validated (up to the free-cells check) in 0.53 s."""
    max_blocked_cells: int = Field(
        default=100_000, ge=0, description="Most entries of a scenario's blocked_cells."
    )
    """Most entries of ``blocked_cells``. 100,000 pairs are about 1 MB of JSON (the service's body
    limit): json.loads 0.4 s, parsing 0.1-0.4 s, the grid 0.14 s here."""
    max_polygon_vertices: int = Field(
        default=20_000,
        ge=4,
        description="Most GeoJSON positions of a scenario: area and obstacle rings together.",
    )
    """Most positions of all GeoJSON rings together: the area's rings and every polygon
    obstacle's. 20,000 positions (0.8 MB of JSON)
    are projected and checked for validity in 0.26 s; a 20,000-position circle at 5 m cells
    (9,800 free cells) validated in 0.8 s. Each position is written again in plan.geojson."""
    max_raster_work: int = Field(
        default=2_000_000,
        ge=1,
        description=(
            "Most point tests of rasterising a scenario: its grid cells plus, per obstacle, "
            "the cells of its bounding box."
        ),
    )
    """Most point-in-polygon tests of the rasterisation: one per cell of the bounding grid (is its
    centre in the area?) plus, for each obstacle, one per grid cell within the obstacle's bounding
    box (is it in the obstacle?). Checked from the extents before rasterising. About 0.3 us a test here
    (shapely, prepared geometries), so at most about 0.6 s: a 500 x 500 grid with 7 obstacles
    covering it, the worst input this admits, validated in 0.65 s."""
    max_validation_work: int = Field(
        default=12_000_000,
        ge=1,
        description=(
            "Most validation work of one request (a study's points together), in point tests: "
            "rasterising plus the free cells, positions, blocked cells and obstacles, each weighted."
        ),
    )
    """Most work of validating one request, counted before rasterising
    (:mod:`app.planner.compile.work`): a mission's, or the sum of a study's points (a study is
    refused before any point is rasterised, and its points are counted as they are parsed, so a
    study far above it stops early). Every scenario within the other limits counts under about
    8.1 million (at about 0.07 us a unit, 0.6 s), so no mission the other limits admit is refused
    by it; this default admits a study of two of the worst such points, about 1 s of CPU here
    (``bench/results/validation_cost.md``)."""
    max_model_binaries: int = Field(
        default=100_000,
        ge=1,
        description=(
            "Largest MILP (binary variables of one trial) the 'paper' formulation builds "
            "(about 20 kB and 1 ms each to build and hand to HiGHS)."
        ),
    )
    """Largest MILP (binary variables of one RP trial) the 'paper' formulation will build. Measured
    on a 2-core machine: 65,000 binaries took 17 s to build and 57 s to hand to HiGHS, at 1.3 GB
    resident (about 20 kB each), so this keeps a model within one worker's memory and minutes."""
    max_exact_binaries: int = Field(
        default=60_000,
        ge=0,
        description="Largest exact model the 'default' formulation builds to close a gap.",
    )
    """Largest MILP the 'default' formulation builds to close a gap the bounds leave open;
    above it the answer rests on bounds and the constructive plan, with the gap reported."""
    max_model_terms: int = Field(
        default=2_000_000,
        ge=1,
        description="Largest model (constraint terms, counted before the build) either formulation builds.",
    )
    """Largest model, in constraint terms (nonzeros, counted before the build by
    :mod:`app.planner.exact.model_size`), that either formulation builds. Binaries do not bound it: the
    exploration-count cut grows as N^2 per cell (3 cells over 5,000 instants: 50,000 integer
    variables, 25 million terms).
    Measured (bench/results/model_size_limits.md, 2 cores): 1.1 million terms take 20-50 s to
    build and hand to HiGHS at 270-380 MB, 2.4 million 67 s at 430 MB, 4.2 million 159 s at
    680 MB; so one build at this default takes about a minute and well under 1 GB.
    Above it, a 'default' trial rests on the bounds and the constructive plan (its gap reported,
    or "unknown" with this reason); a 'paper' scenario is refused at validation, as for
    ``max_model_binaries``, because that formulation has nothing but the model."""
    construct_restarts: int = Field(
        default=64,
        ge=1,
        description="Most greedy runs of the constructive plan for one fleet size (a work limit).",
    )
    """Most randomised greedy runs of the constructive plan for one fleet size."""
    construct_work: int = Field(
        default=4_000_000,
        ge=1,
        description="Work units (cells looked at) of the constructive plan for one fleet size.",
    )
    """Work units of the constructive plan for one fleet size: no greedy run starts once the runs
    so far have used this many (the first run always completes, a started run finishes). A unit
    is one cell looked at: a neighbour ranked as an exploring move, a cell taken off the
    breadth-first queue toward the nearest unexplored cell, or one robot's transition. The
    benchmark machine (2 cores) does 0.5-1 million a second; one run on 100x100 cells, 600
    instants and 35 robots uses about 300,000, so this default gives it about 13 runs, and every
    50x50-cell case of the suite its 64."""
    improve_work: int = Field(
        default=30_000_000,
        ge=0,
        description="Work units of each step of the improvement phase after the fleet search (0: off).",
    )
    """Work units of each step of the improvement phase (:meth:`_Search.improve_answer` and
    ``improve_unanswered`` in :mod:`app.planner.fleet.search`, by :mod:`app.planner.heuristics.improve`):
    one per cell looked at while re-routing a robot and one per robot transition replayed. The
    benchmark machine does about 3 million a second (50 x 50 cells, 180 instants, 19 robots:
    about 10 s a step); 0 turns the phase off."""
    routing_iterations: int = Field(
        default=60_000,
        ge=0,
        description=(
            "PyVRP iterations of the routing step, when the improvement phase's plan misses the "
            "exploration target (0: off)."
        ),
    )
    """Iterations of PyVRP's iterated local search in the routing step
    (:mod:`app.planner.heuristics.routing`), run when re-routing leaves a plan short of K (a
    tight fleet); an iteration count, not a time, so the same input gives the same plan. Measured
    on 50 x 50 cells and 19 robots (bench/results/frontier.md): about 1,000-2,000 iterations a
    second; 0 turns the step off."""
    routing_max_cells: int = Field(
        default=4_000,
        ge=0,
        description="Most free cells of a scenario the routing step is tried on (its distance matrix).",
    )
    """The routing model holds two (cells + 1)^2 matrices of 64-bit integers, and PyVRP a copy of
    each: at 4,000 cells that is about 0.5 GB by arithmetic (not measured); above this the step
    is skipped."""
    exhaustive_max_cells: int = Field(
        default=30, ge=0, description="Most free cells of a scenario the exact state search is tried on."
    )
    exhaustive_max_robots: int = Field(
        default=4, ge=0, description="Most robots of a trial the exact state search is tried on."
    )
    """The exact state search is tried only up to this many free cells and robots, and gives way
    to the MILP after ``exhaustive_max_states`` states."""
    exhaustive_max_states: int = Field(
        default=400_000,
        ge=0,
        description="States the exact state search may examine before giving way to the MILP.",
    )
    """One unit per state expanded and one per successor state examined, counted as they are made,
    so the search stops mid-layer. About 50,000 a second."""
