"""The oracle checked against hand-computed cases and against a naive enumeration of every joint
path (no pruning, no symmetry, no dominance), so that its answers can be trusted as ground truth.

Energy of the inline profile ``tiny`` used below (rx 1 W, tx 1 W, sensing 3 W, idle 1 W, motion 2 W
at 1 m/s) with ``epoch_s = 10`` and speed 1 m/s, per robot and transition:
fixed (rx + idle) = 20 J; straight move 20 J; diagonal move 20 sqrt(2) = 28.28 J;
entering an unexplored cell (sensing + tx) = 40 J.
So a straight exploring move costs 80 J, a straight move over explored cells 40 J, a stay 20 J,
a diagonal exploring move 88.28 J.
"""

from __future__ import annotations

import math
import random
from functools import cache
from itertools import product
from typing import Any

import pytest

from tests.planner.oracle import (
    ENERGY_HORIZONS,
    EnergyHorizon,
    OracleAnswer,
    Spec,
    _Search,
    build_spec,
    max_explored_cells,
    min_completion_epochs,
    motion_power_w,
    solve_exhaustively,
)


def tiny(battery_j: float) -> dict[str, Any]:
    return {
        "name": "tiny",
        "rx_w": 1.0,
        "tx_w": 1.0,
        "sensing_w": 3.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [[1.0, 2.0]],
        "battery_j": battery_j,
        "max_speed_mps": 2.0,
    }


def scenario(
    width: float,
    height: float,
    trt: float,
    err: float,
    available: int,
    profile: str | dict[str, Any] = "wheeled",
    **extra: Any,
) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "selfcheck",
        "area": {"width_m": width, "height_m": height},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "start": {"x_m": 5, "y_m": 5},
        "exploration_rate": err,
        "target_response_time_s": trt,
        "fleet": {"profile": profile, "available": available},
        "connectivity": 8,
    }
    data.update(extra)
    return data


def answer(
    fleet: int | None, completion: int | None, max_all: int | None, k: int, free: int, n: int
) -> OracleAnswer:
    return OracleAnswer(fleet, completion, max_all, k, free, n)


# --- the specification's arithmetic -----------------------------------------------------------


def test_grid_closed_area_and_closed_obstacles() -> None:
    # 25 x 25 m with 10 m cells: cols = rows = ceil(2.5) = 3; the last column's centre x = 25 lies
    # on the closed area's edge, so it is free. Obstacle [0, 15] x [0, 5]: the centres (5, 5) and
    # (15, 5) lie on its closed boundary -> blocked; (25, 5) is outside. Blocked cell [2, 2] removed.
    # Free: 9 - 2 - 1 = 6; the default start is the free cell with lowest (row, col) = (2, 0).
    data = scenario(
        25,
        25,
        30,
        0.5,
        1,
        obstacles=[{"x_m": 0, "y_m": 0, "width_m": 15, "height_m": 5}],
        blocked_cells=[[2, 2]],
    )
    del data["start"]
    spec = build_spec(data)
    assert (spec.grid.cols, spec.grid.rows) == (3, 3)
    assert spec.grid.free == ((2, 0), (0, 1), (1, 1), (2, 1), (0, 2), (1, 2))
    assert spec.grid.start == (2, 0)
    # K = ceil(0.5 * 6) = 3; N = floor(30 / 10) = 3.
    assert (spec.required_cells, spec.instants) == (3, 3)


def test_required_cells_uses_the_decimal_rate() -> None:
    # 5 x 2 cells = 10 free; 0.7 * 10 is 7.000000000000001 in binary floating point, K is 7.
    spec = build_spec(scenario(50, 20, 30, 0.7, 1))
    assert (len(spec.grid.free), spec.required_cells) == (10, 7)


def test_default_epoch_and_energy_terms_wheeled() -> None:
    # epoch = cell / speed = 10 / 2 = 5 s. Wheeled: fixed (4 + 0.29) * 5 = 21.45 J; motion at 2 m/s
    # extrapolates 7.4 W at 1 m/s through (0, 0): 14.8 W * 5 = 74 J; sensing (12 + 4.95) * 5 = 84.75.
    data = scenario(30, 30, 20, 0.5, 1, speed_mps=2.0)
    del data["epoch_s"]
    spec = build_spec(data)
    assert spec.epoch_s == 5.0
    assert spec.instants == 4
    assert math.isclose(spec.energy.fixed_j, 21.45)
    assert math.isclose(spec.energy.move_j, 74.0)
    assert math.isclose(spec.energy.sense_j[(1, 1)], 84.75)
    # Diagonal exploring move from (0,0) to (1,1): 21.45 + 74 sqrt(2) + 84.75.
    got = spec.energy.transition_j((0, 0), (1, 1), dst_was_explored=False)
    assert math.isclose(got, 21.45 + 74 * math.sqrt(2) + 84.75)
    assert math.isclose(spec.energy.transition_j((0, 0), (0, 0), True), 21.45)


def test_motion_power_piecewise_linear_and_extrapolated() -> None:
    quadruped = [(0.5, 53.26), (1.0, 108.86), (2.0, 211.22)]
    assert math.isclose(motion_power_w(quadruped, 0.25), 26.63)  # half of 53.26 along (0,0)-(0.5,..)
    assert math.isclose(motion_power_w(quadruped, 1.5), 160.04)  # (108.86 + 211.22) / 2
    # Beyond 2 m/s along the last segment, slope 102.36 W per m/s: 211.22 + 102.36 = 313.58.
    assert math.isclose(motion_power_w(quadruped, 3.0), 313.58)
    assert math.isclose(motion_power_w([(1.0, 2.0)], 1.5), 3.0)


def test_base_station_path_loss() -> None:
    # Base station at (5, 5), d0 = 10 m, n = 2. Cell centres at x = 5, 15, 25: d = 0, 10, 20 ->
    # factors 1, 1, 4 -> tx 1, 1, 4 W; sensing + tx times 10 s = 40, 40, 70 J.
    bs = {"x_m": 5, "y_m": 5, "reference_distance_m": 10, "path_loss_exponent": 2}
    spec = build_spec(scenario(30, 10, 30, 1.0, 1, tiny(1000), base_station=bs))
    assert [spec.energy.sense_j[(c, 0)] for c in range(3)] == [40.0, 40.0, 70.0]
    # Default d0 = 50 m: every distance here is below it, so tx stays 1 W.
    spec = build_spec(scenario(30, 10, 30, 1.0, 1, tiny(1000), base_station={"x_m": 5, "y_m": 5}))
    assert [spec.energy.sense_j[(c, 0)] for c in range(3)] == [40.0, 40.0, 40.0]


# --- hand-computed fleet searches -----------------------------------------------------------------


def test_corridor_one_robot_walks_it() -> None:
    # 1 x 3 corridor from the west end, K = 3, N = 3: instants 1, 2, 3 at cells 0, 1, 2, so the
    # third cell is first explored at t_3: completion 2 epochs with 1 robot.
    assert solve_exhaustively(scenario(30, 10, 30, 1.0, 3)) == answer(1, 2, None, 3, 3, 3)


def test_corridor_too_short_horizon_is_infeasible() -> None:
    # N = 2: every robot can only reach cell 1 by t_2, so at most 2 of the 3 cells, whatever TFS.
    assert solve_exhaustively(scenario(30, 10, 20, 1.0, 3)) == answer(None, None, 2, 3, 3, 2)


def test_corridor_from_the_middle_needs_two() -> None:
    # Start in the middle cell; N = 2: one robot explores 2 cells, two robots (west and east) all 3
    # at t_2: fleet 2, completion 1.
    data = scenario(30, 10, 20, 1.0, 3, start={"x_m": 15, "y_m": 5})
    assert solve_exhaustively(data) == answer(2, 1, None, 3, 3, 2)


def test_target_met_at_deployment() -> None:
    # K = ceil(0.3 * 3) = 1: the start cell alone, explored at t_1: completion 0.
    assert solve_exhaustively(scenario(30, 10, 30, 0.3, 2)) == answer(1, 0, None, 1, 3, 3)


@pytest.mark.parametrize(("battery", "expected"), [(320.0, (1, 4, None)), (319.0, (None, None, 4))])
def test_battery_allows_exactly_four_exploring_moves(
    battery: float, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 1 x 5 corridor from the west end, tiny profile, N = 5, K = 5: the east cell is 4 moves away, so
    # the robot that reaches it at t_5 moves every transition and nobody is ahead of it: it pays 4
    # exploring moves = 4 x 80 = 320 J. Battery 320 -> feasible, ending at exactly 0 J, completion
    # 4. Battery 319 -> no fleet size works (TFS = 2); max: 3 exploring moves (80 + 3 x 60 = 260 J
    # <= 319) -> 4 cells.
    data = scenario(50, 10, 50, 1.0, 2, tiny(battery))
    fleet, completion, max_all = expected
    assert solve_exhaustively(data) == answer(fleet, completion, max_all, 5, 5, 5)


@pytest.mark.parametrize(("battery", "expected"), [(160.0, (2, 2, None)), (159.0, (None, None, 3))])
def test_battery_caps_each_robot_from_the_middle(
    battery: float, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 1 x 5 corridor from the middle cell, N = 3, K = 5. Two robots each explore 2 cells (west and
    # east): 2 x 80 = 160 J each. One robot reaches 3 cells at most. Battery 160 -> fleet 2,
    # completion 2. Battery 159: 2 transitions = 40 J fixed, each exploring move adds 60 J, so only
    # one per robot (100 J): 1 + 2 = 3 cells with TFS = 2.
    data = scenario(50, 10, 30, 1.0, 2, tiny(battery), start={"x_m": 25, "y_m": 5})
    fleet, completion, max_all = expected
    assert solve_exhaustively(data) == answer(fleet, completion, max_all, 5, 5, 3)


@pytest.mark.parametrize(("battery", "expected"), [(140.0, (1, 1, None)), (139.0, (None, None, 1))])
def test_battery_must_last_the_whole_horizon(
    battery: float, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 1 x 2 corridor, N = 5, K = 2. Exploring cell 1 at t_2 costs 80 J, then 3 more transitions of at
    # least the fixed 20 J: 140 J. At 139 J the robot may only stay (4 x 20 = 80 J): 1 cell.
    data = scenario(20, 10, 50, 1.0, 1, tiny(battery))
    fleet, completion, max_all = expected
    assert solve_exhaustively(data) == answer(fleet, completion, max_all, 2, 2, 5)


def test_eight_vs_four_connectivity() -> None:
    # 2 x 2 from (0,0), N = 2, K = 4. With 8-connectivity three robots reach (1,0), (0,1) and the
    # diagonal (1,1) at t_2: fleet 3, completion 1. With 4-connectivity (1,1) is 2 moves away:
    # infeasible, and three robots explore at most 3 cells.
    assert solve_exhaustively(scenario(20, 20, 20, 1.0, 3)) == answer(3, 1, None, 4, 4, 2)
    four = scenario(20, 20, 20, 1.0, 3, connectivity=4)
    assert solve_exhaustively(four) == answer(None, None, 3, 4, 4, 2)
    # N = 3, 4-connectivity: (1,0) and (0,1) at t_2, then one goes on to (1,1) at t_3: fleet 2
    # (1 robot: 1 + 2 = 3 < 4 cells), completion 2.
    four_n3 = scenario(20, 20, 30, 1.0, 3, connectivity=4)
    assert solve_exhaustively(four_n3) == answer(2, 2, None, 4, 4, 3)


def test_diagonal_beside_blocked_cells_is_allowed() -> None:
    # 2 x 2 with (1,0) and (0,1) blocked: (1,1) touches (0,0) only by a corner. 8-connectivity
    # allows the move (no corner-cutting rule): fleet 1, completion 1. 4-connectivity: unreachable,
    # K = 2 of 2 free is infeasible and 1 cell is the most.
    blocked = [[1, 0], [0, 1]]
    eight = scenario(20, 20, 20, 1.0, 2, blocked_cells=blocked)
    assert solve_exhaustively(eight) == answer(1, 1, None, 2, 2, 2)
    four = scenario(20, 20, 20, 1.0, 2, blocked_cells=blocked, connectivity=4)
    assert solve_exhaustively(four) == answer(None, None, 1, 2, 2, 2)


@pytest.mark.parametrize(("battery", "expected"), [(89.0, (3, 1, None)), (88.0, (None, None, 3))])
def test_diagonal_move_costs_sqrt_two(
    battery: float, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 2 x 2, N = 2, K = 4 needs three robots, one of them diagonal: 20 + 20 sqrt(2) + 40 = 88.28 J.
    # Battery 89 -> fleet 3, completion 1; battery 88 -> only the straight moves (80 J): 3 cells.
    data = scenario(20, 20, 20, 1.0, 3, tiny(battery))
    fleet, completion, max_all = expected
    assert solve_exhaustively(data) == answer(fleet, completion, max_all, 4, 4, 2)


@pytest.mark.parametrize(("battery", "expected"), [(190.0, (1, 2, None)), (189.0, (None, None, 2))])
def test_base_station_makes_the_far_cell_too_expensive(
    battery: float, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 1 x 3 corridor, N = 3, K = 3, base station at (5, 5) with d0 = 10 m, n = 2: sensing + tx is
    # 40 J at cell 1 and 70 J at cell 2. The walk 0 -> 1 -> 2 costs (20 + 20 + 40) + (20 + 20 + 70)
    # = 190 J, and whoever reaches cell 2 at t_3 walks it. Battery 189 -> infeasible even with
    # TFS = 2 (a second robot cannot get there earlier); 0 -> 1 -> 1 (100 J) gives 2 cells.
    bs = {"x_m": 5, "y_m": 5, "reference_distance_m": 10, "path_loss_exponent": 2}
    data = scenario(30, 10, 30, 1.0, 2, tiny(battery), base_station=bs)
    fleet, completion, max_all = expected
    assert solve_exhaustively(data) == answer(fleet, completion, max_all, 3, 3, 3)
    # Without the base station the walk costs 160 J: feasible at 189 J.
    without = scenario(30, 10, 30, 1.0, 2, tiny(battery))
    assert solve_exhaustively(without) == answer(1, 2, None, 3, 3, 3)


def test_simultaneous_entry_both_pay_sensing() -> None:
    # 1 x 3 corridor from the west end, N = 3, K = 3, TFS = 2, battery 150 J. Whoever is at cell 2 at
    # t_3 moved every transition. Walking alone: 80 + 80 = 160 J > 150. Entering cell 1 together
    # with the other robot does not help: both pay 80 J (were only one charged, the other would pay
    # 40 + 80 = 120 J and fleet 2 would work). So no fleet works; 2 cells is the most.
    data = scenario(30, 10, 30, 1.0, 2, tiny(150))
    assert solve_exhaustively(data) == answer(None, None, 2, 3, 3, 3)
    # At 160 J the lone walk fits: fleet 1, completion 2.
    assert solve_exhaustively(scenario(30, 10, 30, 1.0, 2, tiny(160))) == answer(1, 2, None, 3, 3, 3)


def test_ring_around_an_obstacle() -> None:
    # 3 x 3 with the centre blocked: a ring of 8 from the corner, wheeled (energy never binds),
    # N = 5. K = ceil(0.7 * 8) = 6: one robot explores at most 1 + 4 = 5 -> fleet 2; at t_4 two
    # robots walking opposite ways round the ring have 1 + 2 x 3 = 7 >= 6, at t_3 only 5: completion
    # 3. K = 8: two robots need 1 + 2 x 4 = 9 >= 8 at t_5 (at t_4 only 7): completion 4.
    ob = [{"x_m": 10, "y_m": 10, "width_m": 10, "height_m": 10}]
    assert solve_exhaustively(scenario(30, 30, 50, 0.7, 3, obstacles=ob)) == answer(2, 3, None, 6, 8, 5)
    assert solve_exhaustively(scenario(30, 30, 50, 1.0, 3, obstacles=ob)) == answer(2, 4, None, 8, 8, 5)
    # N = 3, K = 8: the corner (0,0) has only two free neighbours, so at most 2 new cells at t_2
    # and 3 at t_3 (the robots at (1,0) and (0,1) reach (2,0)/(2,1) and (0,2)/(1,2) only, with at
    # most two robots on one side): 1 + 2 + 3 = 6 cells with TFS = 3.
    assert solve_exhaustively(scenario(30, 30, 30, 1.0, 3, obstacles=ob)) == answer(None, None, 6, 8, 8, 3)


def test_min_completion_with_more_robots_than_needed() -> None:
    # 3 x 3 open, K = 9, N = 7. Two robots: 1 + 2 x 4 = 9 at t_5 (completion 4); the corner start
    # lets them split the square. Three robots: 1 + 3 x 3 = 10 >= 9 at t_4 (completion 3).
    data = scenario(30, 30, 70, 1.0, 3)
    assert min_completion_epochs(data, 1) is None
    assert min_completion_epochs(data, 2) == 4
    assert min_completion_epochs(data, 3) == 3


# --- against a naive enumeration of all joint paths ----------------------------------------------


def naive(spec: Spec, robots: int) -> tuple[int | None, int]:
    """(minimal completion or None, most cells explored at t_N when meeting the target does not end
    the mission) by enumerating every joint path (no symmetry, no dominance), under the energy
    horizon. A branch is cut only when some robot has already been charged more than its battery:
    charges are never refunded, and batteries only fall.

    Charging, by the oracle's docstring: "trt" and "completion" charge every transition in full
    ("completion" stops at the completion instant: its plan is the walk up to there, standing still
    after). "last_move" charges moves at once and the fixed draw of a stay only when the robot moves
    again later (``pending``): a robot pays the fixed draw up to its last move and nothing after.
    """
    grid, energy, n, k = spec.grid, spec.energy, spec.instants, spec.required_cells
    mode = spec.energy_horizon
    budget = energy.battery_j + spec.battery_eps
    moves = {c: [c, *(o for o, _ in grid.neighbours(c))] for c in grid.free}
    best_completion: int | None = None
    best_cells = -1

    def walk(
        t: int,
        cells: tuple[Any, ...],
        spent: tuple[float, ...],
        pending: tuple[float, ...],
        seen: frozenset[Any],
        hit: int | None,
    ) -> None:
        nonlocal best_completion, best_cells
        # The target met at t_t ends a "completion" or "last_move" mission here, having drawn
        # ``spent`` (within the batteries); a "trt" plan has to last to t_N.
        ends = t == n or (mode != "trt" and hit == t - 1)
        if ends and hit is not None and (best_completion is None or hit < best_completion):
            best_completion = hit
        if t == n:
            best_cells = max(best_cells, len(seen))
            return
        for nxt in product(*(moves[c] for c in cells)):
            steps = [energy.transition_j(c, d, d in seen) for c, d in zip(cells, nxt, strict=True)]
            if mode == "last_move":
                moved = [d != c for c, d in zip(cells, nxt, strict=True)]
                charged = zip(spent, pending, steps, moved, strict=True)
                new_spent = tuple(s + p + x if m else s for s, p, x, m in charged)
                waiting = zip(pending, steps, moved, strict=True)
                new_pending = tuple(0.0 if m else p + x for p, x, m in waiting)
            else:
                new_spent = tuple(s + x for s, x in zip(spent, steps, strict=True))
                new_pending = pending
            if max(new_spent) > budget:
                continue
            new_seen = seen | set(nxt)
            new_hit = hit if hit is not None or len(new_seen) < k else t
            walk(t + 1, nxt, new_spent, new_pending, new_seen, new_hit)

    start = grid.start
    zeros = (0.0,) * robots
    walk(1, (start,) * robots, zeros, zeros, frozenset({start}), 0 if k <= 1 else None)
    return best_completion, max(best_cells, 0)


# Batteries of the random instances. TIGHT_BATTERIES has as many values, so an instance drawn with
# them is the same instance but for its battery (``rng.choice`` draws the same index): small enough
# that what the energy horizon leaves uncharged decides feasibility more often.
BATTERIES = (100, 140, 160, 180, 200, 230, 260, 300, 350, 1000)
TIGHT_BATTERIES = (60, 80, 100, 120, 140, 150, 160, 180, 200, 220)
FAMILIES = {"drawn": BATTERIES, "tight": TIGHT_BATTERIES}


def random_instance(seed: int, batteries: tuple[int, ...] = BATTERIES) -> tuple[dict[str, Any], int]:
    """A random tiny instance small enough for :func:`naive` (at most ~50k joint paths)."""
    rng = random.Random(seed)
    robots, n, cols, rows = rng.choice(
        [
            (1, rng.choice([3, 4, 5, 6]), 3, 3),
            (1, rng.choice([4, 5, 6]), 4, 2),
            (2, rng.choice([3, 4]), rng.choice([3, 2]), 2),
            (2, rng.choice([3, 4]), 3, 1),
            (3, rng.choice([2, 3]), 2, 2),
            (3, 3, 3, 2),
        ]
    )
    cells = [(c, r) for r in range(rows) for c in range(cols)]
    blocked = [list(c) for c in cells[1:] if rng.random() < 0.2]
    battery = float(rng.choice(batteries))
    data = scenario(
        cols * 10,
        rows * 10,
        n * 10,
        rng.choice([0.5, 0.7, 0.8, 1.0]),
        robots,
        tiny(battery),
        blocked_cells=blocked,
        connectivity=rng.choice([4, 8]),
    )
    if rng.random() < 0.3:
        data["base_station"] = {"x_m": 0, "y_m": 0, "reference_distance_m": 10}
    return data, robots


@cache
def naive_answer(seed: int, family: str, horizon: EnergyHorizon) -> tuple[int | None, int]:
    data, robots = random_instance(seed, FAMILIES[family])
    return naive(build_spec({**data, "energy_horizon": horizon}), robots)


@pytest.mark.parametrize("horizon", ENERGY_HORIZONS)
@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("seed", range(500))
def test_oracle_matches_naive_enumeration(seed: int, family: str, horizon: EnergyHorizon) -> None:
    data, robots = random_instance(seed, FAMILIES[family])
    spec = build_spec({**data, "energy_horizon": horizon})
    search = _Search(spec, robots)
    instant = search.first_instant_reaching(spec.required_cells)
    got_completion = None if instant is None else instant - 1
    want = naive_answer(seed, family, horizon)
    assert (got_completion, max_explored_cells(spec, robots)) == want, f"{family} seed {seed}, {horizon}"


def test_random_instances_tell_the_energy_horizons_apart() -> None:
    """The naive check above has teeth for the new horizons: on enough instances "completion"
    changes trt's minimal completion (or makes it feasible), and "last_move" changes completion's
    answer or most cells; and the answers are ordered as the modes are nested."""
    changed = {"completion": 0, "last_move": 0}
    for family in FAMILIES:
        for seed in range(500):
            trt, completion, last_move = (naive_answer(seed, family, h) for h in ENERGY_HORIZONS)
            changed["completion"] += completion != trt
            changed["last_move"] += last_move != completion
            where = f"{family} seed {seed}"
            steps = [(a if a is not None else math.inf) for a, _ in (trt, completion, last_move)]
            assert steps == sorted(steps, reverse=True), f"{where}: completions {steps}"
            assert last_move[1] >= completion[1], f"{where}: most cells {completion}, {last_move}"
    assert changed["completion"] >= 30 and changed["last_move"] >= 100, changed
