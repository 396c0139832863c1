"""Known answers for the time base and the grid where the values as written are not binary fractions.

README "Conventions": every count comes from the decimals as written (each float is the decimal its
``repr`` prints), in exact arithmetic: ``N = floor(TRT / epoch_s)`` with ``epoch_s`` defaulting to
``cell_size_m / speed_mps``, ``K = ceil(ERR x F)``, ``cols = ceil(width / s)``, the start cell
``(floor(x / s), floor(y / s))`` and the closed tests of the cell centres ``(col + 1/2) s``. Instant
times and per-epoch energies are computed from the exact epoch and rounded once.

Everything goes through the public API (``parse_scenario`` and ``plan_mission``); each expected value
is a literal or is computed here from :class:`fractions.Fraction`, never by the planner's own code.
Where a float computation would give another answer, the test asserts that too, so that it keeps
testing the trap it was written for.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import pytest

from app.planner import InvalidScenarioError, Plan, parse_scenario, plan_mission
from tests.planner.budgets import proving
from tests.planner.invariants import check_plan, check_trials_monotone

SPEEDS = (0.7, 1.1, 1.3, 2.9)
CELLS = (0.1, 0.3, 7.0, 100.0)
# (speed, cell) where N computed from the rounded epoch misses k for one of k = 1, 2, 3 steps.
LIVE_TRAPS = {(0.7, 0.1), (1.1, 0.1), (1.3, 0.1), (0.7, 0.3), (2.9, 7.0), (0.7, 100.0), (2.9, 100.0)}


def dec(value: float) -> Fraction:
    """The decimal a float is written as, exactly."""
    return Fraction(repr(value))


def written(value: Fraction) -> float:
    """The float written as exactly ``value`` (which must be a short terminating decimal)."""
    out = float(value)
    assert dec(out) == value, f"{value} is not written exactly as a float ({out!r})"
    return out


def rounded_epoch_instants(trt: float, cell: float, speed: float) -> int:
    """The trap of issue 9: N from the float epoch ``cell / speed`` (read as a decimal)."""
    return math.floor(dec(trt) / dec(cell / speed))


def float_instants(trt: float, cell: float, speed: float) -> int:
    """The other trap: N from float division throughout."""
    return math.floor(trt / (cell / speed))


def profile(**powers: Any) -> dict[str, Any]:
    """An inline profile with powers that are not binary fractions and a 3.5 m/s top speed."""
    data: dict[str, Any] = {
        "name": "awkward",
        "rx_w": 0.3,
        "tx_w": 0.7,
        "sensing_w": 1.1,
        "idle_w": 0.1,
        "motion_w_at_mps": [[1.0, 0.9]],
        "battery_j": 1.0e9,
        "max_speed_mps": 3.5,
    }
    data.update(powers)
    return data


def scenario(
    width: float,
    height: float,
    cell: float,
    speed: float,
    trt: float,
    err: float = 0.5,
    available: int = 1,
    fleet_profile: str | dict[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "timebase",
        "area": {"width_m": width, "height_m": height},
        "cell_size_m": cell,
        "speed_mps": speed,
        "exploration_rate": err,
        "target_response_time_s": trt,
        "fleet": {
            "profile": fleet_profile if fleet_profile is not None else profile(),
            "available": available,
        },
        "connectivity": 8,
        "solver": {"time_limit_s": 120},
    }
    data.update(extra)
    return {k: v for k, v in data.items() if v is not None}


def plan_of(data: dict[str, Any]) -> Plan:
    plan = plan_mission(parse_scenario(proving(data)))
    check_plan(plan, data)
    check_trials_monotone(plan)
    return plan


def assert_times(plan: Plan, epoch: Fraction) -> None:
    """epoch_s, horizon_s and every instant's time are the exact values rounded once."""
    n = plan.grid.instants
    assert plan.grid.epoch_s == float(epoch)
    assert plan.grid.horizon_s == float((n - 1) * epoch)
    for robot in plan.robots:
        assert [p.time_s for p in robot.path] == [float(i * epoch) for i in range(n)]
    assert [p.time_s for p in plan.timeline] == [float(i * epoch) for i in range(len(plan.timeline))]


# --- the issue's case ---------------------------------------------------------------------------------


def test_issue_9_three_by_three_at_one_and_a_half_mps_is_nine_instants_and_one_robot() -> None:
    # epoch = 100 / 1.5 = 200/3 s, and 600 s is exactly 9 of them: N = 9. With 3 x 3 = 9 free cells
    # and ERR 1.0, K = 9 = 1 + (N - 1): one wheeled robot walking a Hamiltonian path of the 3 x 3
    # grid (a snake) explores a new cell at every transition, so 1 robot suffices, completion 8.
    # The rounded epoch 66.66666666666667 s read as a decimal gives 600 / 66.66666666666667 =
    # 8.99999999999999955: floored, 8 instants, and 1 + 7 < 9 cells would need 2 robots.
    assert rounded_epoch_instants(600, 100, 1.5) == 8
    epoch = Fraction(200, 3)
    data = scenario(300, 300, 100, 1.5, 600, err=1.0, available=3, fleet_profile="wheeled")
    plan = plan_of(data)
    g = plan.grid
    assert (g.cols, g.rows, g.free_cells, g.required_cells, g.instants) == (3, 3, 9, 9, 9)
    assert_times(plan, epoch)
    assert g.horizon_s == float(Fraction(1600, 3))  # 8 epochs: 533.33... s
    assert plan.feasible and plan.fleet_size == 1
    assert plan.fleet_size_proven_minimal and plan.fleet_size_lower_bound == 1
    assert plan.status == "optimal" and plan.optimal
    assert plan.completion_epochs == 8
    assert plan.completion_s == float(8 * epoch)


def test_tenth_metre_cells_at_three_tenths_mps() -> None:
    # epoch = 0.1 / 0.3 = 1/3 s; TRT 1 s is exactly 3 epochs: N = 3 (float: 0.1 / 0.3 is
    # 0.33333333333333337 and 1 / that floors to 2). A 3 x 1 corridor of 0.1 m cells from the west
    # end, K = 3: one robot walks it, the third cell at t_3: completion 2 epochs = 2/3 s.
    assert math.floor(1.0 / (0.1 / 0.3)) == 2
    epoch = Fraction(1, 3)
    plan = plan_of(scenario(0.3, 0.1, 0.1, 0.3, 1.0, err=1.0, start={"x_m": 0.05, "y_m": 0.05}))
    g = plan.grid
    assert (g.cols, g.rows, g.free_cells, g.required_cells, g.instants) == (3, 1, 3, 3, 3)
    assert_times(plan, epoch)
    assert (plan.status, plan.fleet_size, plan.completion_epochs) == ("optimal", 1, 2)
    assert plan.completion_s == float(2 * epoch)


def test_explicit_epoch_of_a_tenth_with_trt_three_tenths_is_three_instants() -> None:
    # epoch_s 0.1 as written, TRT 0.3: N = floor(3/10 / 1/10) = 3 (float: 0.3 / 0.1 is
    # 2.9999999999999996, which floors to 2).
    assert math.floor(0.3 / 0.1) == 2
    plan = plan_of(scenario(3, 1, 1, 1.0, 0.3, err=1.0, epoch_s=0.1, start={"x_m": 0.5, "y_m": 0.5}))
    g = plan.grid
    assert (g.free_cells, g.required_cells, g.instants) == (3, 3, 3)
    assert_times(plan, Fraction(1, 10))
    assert (plan.status, plan.fleet_size, plan.completion_epochs) == ("optimal", 1, 2)


# --- TRT at and next to k epochs, for awkward speeds and cell sizes ---------------------------------


def _denominator_free_of_2_and_5(value: Fraction) -> int:
    d = value.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    return d


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("speed", SPEEDS)
def test_trt_of_exactly_k_epochs_is_k_instants(speed: float, cell: float) -> None:
    # epoch = cell / speed exactly, e.g. 0.1 / 0.7 = 1/7 s or 100 / 2.9 = 1000/29 s. k epochs is a
    # decimal (so a TRT can be written as exactly k epochs) when k is a multiple of the part of
    # the epoch's denominator prime to 10: 7 for 1/7, 29 for 1000/29. Each such TRT gives exactly
    # N = k instants.
    epoch = dec(cell) / dec(speed)
    step = _denominator_free_of_2_and_5(epoch)
    misses = 0
    for k in (step, 2 * step, 3 * step):
        trt = written(k * epoch)
        plan = plan_of(scenario(2 * cell, cell, cell, speed, trt, start={"x_m": cell / 2, "y_m": cell / 2}))
        assert plan.grid.instants == k, f"TRT {trt!r} s = {k} epochs of {epoch} s"
        assert_times(plan, epoch)
        assert (plan.status, plan.fleet_size, plan.completion_epochs) == ("optimal", 1, 0)
        misses += rounded_epoch_instants(trt, cell, speed) != k or float_instants(trt, cell, speed) != k
    # Where a rounded epoch loses an instant for some k (the traps are live); IEEE arithmetic.
    assert (misses > 0) == ((speed, cell) in LIVE_TRAPS)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("speed", SPEEDS)
def test_trt_written_near_k_epochs(speed: float, cell: float) -> None:
    # TRT written as the float nearest to k epochs (its repr, a decimal a little above or below
    # k * epoch when k epochs is not a decimal): N = floor(TRT as written / epoch) is k or k - 1,
    # computed here exactly. TRTs a quarter epoch beyond give k. A TRT below one epoch is refused.
    epoch = dec(cell) / dec(speed)
    for k in range(1, 13):
        for trt in (float(k * epoch), float((k + Fraction(1, 4)) * epoch)):
            want = math.floor(dec(trt) / epoch)
            assert want in (k - 1, k)
            data = scenario(cell, cell, cell, speed, trt)
            if want == 0:
                with pytest.raises(InvalidScenarioError, match="shorter than one epoch"):
                    parse_scenario(data)
                continue
            plan = plan_of(data)
            assert plan.grid.instants == want, f"TRT {trt!r} s, epoch {epoch} s"
            assert_times(plan, epoch)


# --- the grid: columns, start cell, obstacle edges ----------------------------------------------------


@pytest.mark.parametrize(
    ("width", "cell", "cols", "float_cols"),
    [
        (0.3, 0.1, 3, 3),  # 0.3 / 0.1 = 2.9999999999999996: float's ceil happens to agree
        (2.1, 0.7, 3, 4),  # 2.1 / 0.7 = 3.0000000000000004
        (2.1, 0.3, 7, 8),  # 2.1 / 0.3 = 7.000000000000001
        (4.2, 0.6, 7, 8),  # 4.2 / 0.6 = 7.000000000000001
        (0.25, 0.1, 3, 3),  # ragged: the last column's centre 0.25 lies on the area's edge
    ],
)
def test_columns_are_ceil_of_the_decimal_ratio(width: float, cell: float, cols: int, float_cols: int) -> None:
    assert math.ceil(width / cell) == float_cols
    assert math.ceil(dec(width) / dec(cell)) == cols
    plan = plan_of(
        scenario(width, cell, cell, 1.0, 1.0, epoch_s=1.0, start={"x_m": cell / 2, "y_m": cell / 2})
    )
    g = plan.grid
    # Every column's centre (col + 1/2) * cell lies in the closed [0, width]: all are free.
    assert (g.cols, g.rows, g.free_cells) == (cols, 1, cols)


def test_start_on_a_cell_boundary_is_in_the_cell_east_of_it() -> None:
    # x = 0.3 with 0.1 m cells is column floor(3/10 / 1/10) = 3 (float: 0.3 / 0.1 floors to 2).
    # A 5 x 1 corridor, K = 1: the path's first cell is the start cell.
    assert math.floor(0.3 / 0.1) == 2
    data = scenario(0.5, 0.1, 0.1, 1.0, 3.0, epoch_s=1.0, start={"x_m": 0.3, "y_m": 0.0}, err=0.2)
    plan = plan_of(data)
    assert plan.grid.cols == 5 and plan.grid.instants == 3
    first = plan.robots[0].path[0]
    assert (first.col, first.row) == (3, 0)
    assert first.x_m == pytest.approx(0.35) and first.y_m == pytest.approx(0.05)


def test_start_at_six_and_seven_tenths() -> None:
    # The same trap at x = 0.6 and 0.7 (float 0.6 / 0.1 = 5.999999999999999, 0.7 / 0.1 =
    # 6.999999999999999); y = 0.3 on a 0.1 m grid is row 3 (2.9999999999999996 in floats).
    for x, col in ((0.6, 6), (0.7, 7)):
        assert math.floor(x / 0.1) == col - 1
        data = scenario(0.8, 0.4, 0.1, 1.0, 2.0, epoch_s=1.0, start={"x_m": x, "y_m": 0.3}, err=0.05)
        plan = plan_of(data)
        first = plan.robots[0].path[0]
        assert (first.col, first.row) == (col, 3)


@pytest.mark.parametrize(
    ("obstacle", "covered"),
    [
        # 0.1 m cells: the centre of column 3 is 0.35 (float 3.5 * 0.1 = 0.35000000000000003, just
        # outside an edge at 0.35). An obstacle [0.2, 0.35] x [0, 0.1] covers columns 2 and 3.
        ({"x_m": 0.2, "y_m": 0.0, "width_m": 0.15, "height_m": 0.1}, {2, 3}),
        # Its west edge through the centre 0.15 of column 1 (float 0.15000000000000002): [0.15,
        # 0.2] covers column 1 only.
        ({"x_m": 0.15, "y_m": 0.0, "width_m": 0.05, "height_m": 0.1}, {1}),
        # A north edge through the row's centre y = 0.05: it covers (its y range is [-0.05, 0.05]).
        ({"x_m": 0.4, "y_m": -0.05, "width_m": 0.1, "height_m": 0.1}, {4}),
        # Just short of a centre: [0.36, 0.44] holds no centre (0.35 and 0.45 are outside).
        ({"x_m": 0.36, "y_m": 0.0, "width_m": 0.08, "height_m": 0.1}, set()),
    ],
)
def test_obstacle_edge_through_a_centre_covers_it(obstacle: dict[str, float], covered: set[int]) -> None:
    # A 6 x 1 corridor of 0.1 m cells starting in column 0 (never covered here).
    data = scenario(
        0.6, 0.1, 0.1, 1.0, 2.0, epoch_s=1.0, start={"x_m": 0.05, "y_m": 0.05}, obstacles=[obstacle]
    )
    plan = plan_of(data)
    assert plan.grid.free_cells == 6 - len(covered)


def test_obstacle_west_edge_on_a_centre_float_rounds_below() -> None:
    # 0.3 m cells: the centre of column 1 is 0.45 (float 1.5 * 0.3 = 0.44999999999999996, below an
    # edge at 0.45); of column 4, 1.35 (float 1.3499999999999999). The obstacle [0.45, 1.35] x
    # [0, 0.3] covers columns 1..4 of the 6 x 1 corridor: 2 free cells, K = ceil(0.5 x 2) = 1.
    assert (1.5 * 0.3, 4.5 * 0.3) == (0.44999999999999996, 1.3499999999999999)
    ob = {"x_m": 0.45, "y_m": 0.0, "width_m": 0.9, "height_m": 0.3}
    data = scenario(1.8, 0.3, 0.3, 1.0, 2.0, epoch_s=1.0, start={"x_m": 0.1, "y_m": 0.1}, obstacles=[ob])
    plan = plan_of(data)
    assert (plan.grid.cols, plan.grid.free_cells, plan.grid.required_cells) == (6, 2, 1)


# --- K and the energy per epoch -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("free", "err", "k", "float_k"),
    [
        (10, 0.7, 7, 7),
        (10, 0.29, 3, 3),
        (10, 0.71, 8, 8),
        (10, 1.0, 10, 10),
        (25, 0.28, 7, 8),  # 0.28 * 25 = 7.000000000000001 in floats
        (25, 0.56, 14, 15),  # 14.000000000000002
        (25, 0.04, 1, 1),
    ],
)
def test_required_cells_from_the_decimal_rate(free: int, err: float, k: int, float_k: int) -> None:
    # A corridor of ``free`` 0.1 m cells; K = ceil(ERR x free) of the decimal ERR.
    assert math.ceil(err * free) == float_k
    assert math.ceil(dec(err) * free) == k
    width = written(free * Fraction(1, 10))
    data = scenario(width, 0.1, 0.1, 1.0, 2.0, epoch_s=1.0, err=err, start={"x_m": 0.05, "y_m": 0.05})
    plan = plan_mission(parse_scenario(data))
    assert (plan.grid.free_cells, plan.grid.required_cells) == (free, k)


def test_energy_per_epoch_comes_from_the_exact_epoch() -> None:
    # One 0.1 m cell at 0.3 m/s: epoch 1/3 s, TRT 3 s = 9 instants; the robot can only stay, paying
    # (rx + idle) x epoch = (0.3 + 0.1) / 3 = 2/15 J per transition, 8 of them: 16/15 J in all.
    data = scenario(0.1, 0.1, 0.1, 0.3, 3.0, err=1.0, fleet_profile=profile(battery_j=2.0))
    plan = plan_of(data)
    assert plan.grid.instants == 9
    robot = plan.robots[0]
    want = [float(2 - i * Fraction(2, 15)) for i in range(9)]
    # The plan prints batteries to the micro-joule.
    assert robot.battery_j == pytest.approx(want, rel=0, abs=1e-6)
    assert robot.energy_used_j == pytest.approx(16 / 15, rel=0, abs=1e-6)


@pytest.mark.parametrize(("factor", "fleet"), [(1.0, 1), (1 - 1e-4, None)])
def test_battery_exactly_enough_at_an_awkward_epoch(factor: float, fleet: int | None) -> None:
    # 2 x 1 cells of 0.1 m at 0.3 m/s: epoch 1/3 s; TRT 1 s: N = 3, K = 2. Whoever explores the
    # east cell pays two fixed draws (0.3 + 0.1) W x 2/3 s = 4/15 J, one move at 0.9 W/(m/s) x
    # 0.3 m/s = 0.27 W for 1/3 s = 9/100 J and one entry 1.8 W x 1/3 s = 3/5 J: 287/300 J in all.
    # A battery of exactly that (as a float) suffices; 0.01% less does not, for any fleet (TFS 2).
    need = Fraction(4, 15) + Fraction(9, 100) + Fraction(3, 5)
    assert need == Fraction(287, 300)
    data = scenario(
        0.2,
        0.1,
        0.1,
        0.3,
        1.0,
        err=1.0,
        available=2,
        fleet_profile=profile(battery_j=float(need) * factor),
        start={"x_m": 0.05, "y_m": 0.05},
    )
    plan = plan_of(data)
    assert plan.grid.instants == 3
    assert plan.fleet_size == fleet, plan.message
    if fleet is None:
        assert plan.status == "infeasible", plan.message
        assert plan.max_explorable_fraction == pytest.approx(0.5)
    else:
        assert (plan.status, plan.completion_epochs) == ("optimal", 1), plan.message
