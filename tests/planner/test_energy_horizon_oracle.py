"""The oracle and the battery invariant under the energy horizons, on answers worked by hand.

Instants are 1-based here, as in the oracle (t_1 is deployment; completion c - 1 epochs means the
target is first met at t_c). The profile ``tiny`` of :mod:`tests.planner.test_oracle_selfcheck`
(epoch 10 s, speed 1 m/s) draws per robot and transition: fixed 20 J, a straight move 20 J,
sensing + tx 40 J without a base station; so an exploring move costs 80 J, a move over an explored
cell 40 J and a stay 20 J.

The planner's answers to the same scenarios are in
:mod:`tests.planner.test_energy_horizon_differential`.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.planner.invariants import battery_series, completion_index
from tests.planner.oracle import ENERGY_HORIZONS, EnergyHorizon, OracleAnswer, build_spec, solve_exhaustively
from tests.planner.test_oracle_selfcheck import answer, scenario, tiny

Expected = tuple[int | None, int | None, int | None]  # (fleet, completion epochs, most cells)


def solve(data: dict[str, Any], horizon: EnergyHorizon) -> OracleAnswer:
    return solve_exhaustively({**data, "energy_horizon": horizon})


def corridor_from_west(battery: float, trt: float, err: float = 1.0, available: int = 1) -> dict[str, Any]:
    """1 x 3 corridor, the start in the west cell 0."""
    return scenario(30, 10, trt, err, available, tiny(battery))


def x_corridor(battery: float, available: int) -> dict[str, Any]:
    """1 x 4 corridor of cells 0 (X), 1 (the start), 2 (Y1), 3 (Y2), TRT 40 s (N = 4), K = 4, with a
    base station at the centre of Y2 (35, 5), d0 = 10 m, n = 2: tx = (d / 10)^2 W for d >= 10 m,
    so sensing + tx is (3 + 9) x 10 = 120 J at X (d = 30 m), 40 J at Y1 (d = 10) and at Y2
    (d = 0 < d0). Entering X costs 20 + 20 + 120 = 160 J; Y1 then Y2, 80 + 80 = 160 J."""
    bs = {"x_m": 35, "y_m": 5, "reference_distance_m": 10, "path_loss_exponent": 2}
    return scenario(40, 10, 40, 1.0, available, tiny(battery), start={"x_m": 15, "y_m": 5}, base_station=bs)


def test_the_horizon_is_read_from_the_scenario() -> None:
    data = corridor_from_west(170, 100)
    assert build_spec(data).energy_horizon == "trt"  # the default
    for horizon in ENERGY_HORIZONS:
        assert build_spec({**data, "energy_horizon": horizon}).energy_horizon == horizon


@pytest.mark.parametrize(
    ("horizon", "expected"),
    [("trt", (None, None, 0)), ("completion", (1, 2, None)), ("last_move", (1, 2, None))],
)
def test_battery_pays_the_fixed_draw_to_completion_not_to_trt(
    horizon: EnergyHorizon, expected: Expected
) -> None:
    # Corridor from the west, K = 3, TRT 100 s: N = 10, 9 transitions. Battery 170 J.
    # trt: staying put all along already costs 9 x 20 = 180 J > 170: no plan at all, whatever the
    # fleet size or the cells, so the most cells is 0.
    # completion: walk 0 -> 1 -> 2, two exploring moves (160 J), target met at t_3 (completion 2
    # epochs); nothing is drawn after t_3. 160 <= 170: one robot, completion 2 (the earliest: the
    # east cell is two moves away).
    # last_move: the same walk; the robot's last move is the one that meets the target, so it is
    # charged exactly as under completion: one robot, completion 2.
    fleet, completion, most = expected
    assert solve(corridor_from_west(170, 100), horizon) == answer(fleet, completion, most, 3, 3, 10)


@pytest.mark.parametrize(
    ("horizon", "expected"),
    [("trt", (None, None, 0)), ("completion", (None, None, 0)), ("last_move", (None, None, 2))],
)
def test_the_most_cells_when_nothing_reaches_the_target(horizon: EnergyHorizon, expected: Expected) -> None:
    # The same corridor with 159 J: the walk's 160 J is too much under every horizon, so the
    # target is never met and the mission runs to t_10. completion then charges every transition,
    # as trt does: 180 J of fixed draw > 159, so 0 cells. last_move: one exploring move (80 J) and
    # power down: 2 cells; a second exploring move would make 160 J.
    fleet, completion, most = expected
    assert solve(corridor_from_west(159, 100), horizon) == answer(fleet, completion, most, 3, 3, 10)


@pytest.mark.parametrize(
    ("horizon", "expected"),
    [("trt", (None, None, 0)), ("completion", (1, 0, None)), ("last_move", (1, 0, None))],
)
def test_target_met_at_deployment(horizon: EnergyHorizon, expected: Expected) -> None:
    # ERR 0.3: K = ceil(0.9) = 1, the start cell, met at t_1. trt still charges the 9 transitions
    # (180 J > 170): infeasible. completion and last_move charge nothing: one robot, completion 0.
    fleet, completion, most = expected
    assert solve(corridor_from_west(170, 100, err=0.3), horizon) == answer(fleet, completion, most, 1, 3, 10)


@pytest.mark.parametrize(
    ("battery", "expected"),
    [
        (159.0, {"trt": (None, None, 2), "completion": (2, 3, None), "last_move": (2, 3, None)}),
        (160.0, {"trt": (2, 3, None), "completion": (1, 2, None), "last_move": (1, 2, None)}),
    ],
)
def test_a_second_robot_that_waits(battery: float, expected: dict[EnergyHorizon, Expected]) -> None:
    # Corridor from the west, K = 3, TRT 50 s: N = 5 (4 transitions), TFS = 2. Whoever stands on
    # the east cell 2 first either explored cell 1 itself (two exploring moves, 160 J, at t_3 at the
    # earliest) or entered cell 1 after the other robot explored it (then it waited one epoch: a
    # stay 20 J, a move over explored cell 1 40 J, the exploring move 80 J: 140 J, at t_4).
    # trt adds the remaining transitions' fixed draw: the walk alone 160 + 2 x 20 = 200 J; the
    # waiting robot 140 + 20 = 160 J (the other: 80 + 3 x 20 = 140 J).
    #   159 J: neither (most cells: the first robot explores cell 1, 80 + 60 = 140 J: 2 cells).
    #   160 J: two robots, completion 3 (t_4).
    # completion and last_move stop at t_c: the walk alone is 160 J, the waiting robot 140 J (the
    # other 80 + 2 x 20 = 120 J under completion, 80 J under last_move).
    #   159 J: one robot cannot; two robots, completion 3 (t_3 would need the walk alone).
    #   160 J: one robot, completion 2.
    data = corridor_from_west(battery, 50, available=2)
    for horizon in ENERGY_HORIZONS:
        fleet, completion, most = expected[horizon]
        assert solve(data, horizon) == answer(fleet, completion, most, 3, 3, 5), horizon


# Entering X unexplored costs 160 J in that transition, and t_c >= t_3 (Y2 is two moves away).
# - trt: the robot entering X pays 160 J and the fixed draw of the 2 other transitions: >= 200 J.
# - completion: it pays the fixed draw of all c - 1 >= 2 transitions to t_c, and motion and
#   sensing once: >= 2 x 20 + 20 + 120 = 180 J.
# - last_move: it enters X at t_2 and powers down: 160 J.
# The other robot walks to Y1 and Y2 (160 J, t_3), plus 20 J under trt; one robot alone would need
# 4 moves, more than the 3 transitions. Without X (the most cells), trt and completion reserve
# 3 x 20 = 60 J: one robot explores Y1 (80 + 2 x 20 = 120 J) but not Y2 too (160 + 20 = 180 J >
# 179); a second robot waits, crosses Y1 (explored, 40 J) and explores Y2 (80 J): 140 J, so 3
# cells with two robots.
X_CORRIDOR = [
    (159.0, {"trt": (None, None, 3), "completion": (None, None, 3), "last_move": (None, None, 3)}),
    (160.0, {"trt": (None, None, 3), "completion": (None, None, 3), "last_move": (2, 2, None)}),
    (179.0, {"trt": (None, None, 3), "completion": (None, None, 3), "last_move": (2, 2, None)}),
    (180.0, {"trt": (None, None, 3), "completion": (2, 2, None), "last_move": (2, 2, None)}),
    (199.0, {"trt": (None, None, 3), "completion": (2, 2, None), "last_move": (2, 2, None)}),
    (200.0, {"trt": (2, 2, None), "completion": (2, 2, None), "last_move": (2, 2, None)}),
]


@pytest.mark.parametrize(("battery", "expected"), X_CORRIDOR)
def test_a_robot_that_stops_early_saves_the_fixed_draw(
    battery: float, expected: dict[EnergyHorizon, Expected]
) -> None:
    data = x_corridor(battery, 2)
    assert build_spec(data).energy.sense_j == {(0, 0): 120.0, (1, 0): 70.0, (2, 0): 40.0, (3, 0): 40.0}
    for horizon in ENERGY_HORIZONS:
        fleet, completion, most = expected[horizon]
        assert solve(data, horizon) == answer(fleet, completion, most, 4, 4, 4), horizon


@pytest.mark.parametrize(("horizon", "most"), [("trt", 2), ("completion", 2), ("last_move", 3)])
def test_one_robot_that_powers_down_explores_more(horizon: EnergyHorizon, most: int) -> None:
    # The X corridor with 170 J and TFS = 1: nobody meets K = 4. trt and completion: Y1 only (2
    # cells, see above). last_move: Y1 and Y2 (160 J) and power down: 3 cells.
    assert solve(x_corridor(170, 1), horizon) == answer(None, None, most, 4, 4, 4)


def test_battery_series_of_the_x_corridor_plan() -> None:
    # The last_move plan of the X corridor at 170 J: robot A enters X at t_2 and stays, robot B
    # walks to Y1 (t_2) and Y2 (t_3), meeting K = 4 at t_3 (position 2).
    energy = build_spec(x_corridor(170, 2)).energy
    paths = [[(1, 0), (0, 0), (0, 0), (0, 0)], [(1, 0), (2, 0), (3, 0), (3, 0)]]
    assert completion_index(paths, 4) == 2
    series = {h: battery_series([energy, energy], paths, 4, h) for h in ENERGY_HORIZONS}
    # trt: A 160 then 20 + 20; B 80, 80, 20.
    assert series["trt"] == [[170.0, 10.0, -10.0, -30.0], [170.0, 90.0, 10.0, -10.0]]
    # completion: A pays the fixed draw to t_3 (160, 20), B its two moves; nothing after t_3.
    assert series["completion"] == [[170.0, 10.0, -10.0, -10.0], [170.0, 90.0, 10.0, 10.0]]
    # last_move: A's last move is the one into X (e_A = 2): 160 J, nothing after t_2.
    assert series["last_move"] == [[170.0, 10.0, 10.0, 10.0], [170.0, 90.0, 10.0, 10.0]]


def test_battery_series_when_the_target_is_never_met() -> None:
    # Corridor from the west (K = 3, N = 5), one robot moving to cell 1 and staying: the target
    # is never met, so the completion position is the last (4). completion charges all 4
    # transitions as trt does; last_move stops after the move (e = 1).
    energy = build_spec(corridor_from_west(170, 50)).energy
    paths = [[(0, 0), (1, 0), (1, 0), (1, 0), (1, 0)]]
    assert completion_index(paths, 3) == 4
    trt = [[170.0, 90.0, 70.0, 50.0, 30.0]]
    assert battery_series([energy], paths, 3, "trt") == trt
    assert battery_series([energy], paths, 3, "completion") == trt
    assert battery_series([energy], paths, 3, "last_move") == [[170.0, 90.0, 90.0, 90.0, 90.0]]
    # A stay before a later move is charged under last_move: stay, move to 1, stay.
    late = [[(0, 0), (0, 0), (1, 0), (1, 0), (1, 0)]]
    assert battery_series([energy], late, 3, "last_move") == [[170.0, 150.0, 70.0, 70.0, 70.0]]
