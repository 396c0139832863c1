# mypy: disable-error-code="comparison-overlap"
"""Self-checks of :mod:`tests.planner.oracle_fleet` (mixed fleets, launch points, replanning).

1. On seeded random tiny scenarios a one-entry mix, the single-profile form and a mix of two entries
   of the same robot under two names agree with the existing oracle (:func:`solve_exhaustively`).
2. One launch point (or several in the start's cell) agrees with the existing oracle's start there.
3. A replan at E = 0 of the parent's optimal fleet at the start, full battery, agrees with the parent
   whatever the batteries (it keeps the parent's N instants: a replan never extends the horizon).
4. Hand-derived answers.

Energy of the inline profile ``tiny`` (rx 1 W, tx 1 W, sensing 3 W, idle 1 W, motion 2 W at 1 m/s)
with ``epoch_s = 10`` and speed 1 m/s, per robot and transition (the existing self-check's): fixed
20 J; a stay costs 20 J, a straight move over an explored cell 40 J, a straight exploring move 80 J.
Cells are 10 m, so cell ``c`` of a 1-row corridor has its centre at x = 10 c + 5.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction
from itertools import product
from typing import Any

import pytest

from tests.planner.oracle import (
    Cell,
    build_spec,
    solve_exhaustively,
)
from tests.planner.oracle_fleet import (
    FleetAnswer,
    JointProblem,
    JointSearch,
    Launch,
    Robot,
    most_cells_any_subfleet,
    read_fleet_scenario,
    solve_fleet,
    solve_replan,
)


def tiny(battery_j: float, name: str = "tiny") -> dict[str, Any]:
    return {
        "name": name,
        "rx_w": 1.0,
        "tx_w": 1.0,
        "sensing_w": 3.0,
        "idle_w": 1.0,
        "motion_w_at_mps": [[1.0, 2.0]],
        "battery_j": battery_j,
        "max_speed_mps": 2.0,
    }


# The built-in wheeled profile as an inline document without its name (72 kJ: energy never binds).
WHEELED: dict[str, Any] = {
    "rx_w": 4.0,
    "tx_w": 4.95,
    "sensing_w": 12.0,
    "idle_w": 0.29,
    "motion_w_at_mps": [[1.0, 7.4]],
    "battery_j": 72000.0,
    "max_speed_mps": 2.0,
}


def scenario(
    width: float, height: float, trt: float, err: float, fleet: dict[str, Any], **extra: Any
) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "fleet-selfcheck",
        "area": {"width_m": width, "height_m": height},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "epoch_s": 10,
        "exploration_rate": err,
        "target_response_time_s": trt,
        "fleet": fleet,
        "connectivity": 8,
    }
    data.update(extra)
    return data


def at(col: int, row: int = 0, dx: float = 5.0, dy: float = 5.0) -> dict[str, float]:
    return {"x_m": col * 10 + dx, "y_m": row * 10 + dy}


def random_scenario(seed: int, ample: bool = False) -> tuple[dict[str, Any], tuple[int, int]]:
    """A random tiny single-profile scenario with a start (and the start cell)."""
    rng = random.Random(seed)
    tfs, n, cols, rows = rng.choice(
        [
            (rng.choice([1, 2]), rng.choice([3, 4, 5]), 3, 3),
            (rng.choice([1, 2]), rng.choice([4, 5, 6]), 4, 2),
            (rng.choice([2, 3]), rng.choice([3, 4]), rng.choice([3, 2]), 2),
            (rng.choice([2, 3]), rng.choice([3, 4, 5]), 4, 1),
            (3, rng.choice([2, 3]), 2, 2),
            (3, 3, 3, 2),
        ]
    )
    cells = [(c, r) for r in range(rows) for c in range(cols)]
    start = rng.choice(cells)
    blocked = [list(c) for c in cells if c != start and rng.random() < 0.2]
    battery = 1.0e4 if ample else float(rng.choice([100, 140, 160, 180, 200, 230, 260, 300, 1000]))
    profile: str | dict[str, Any] = "wheeled" if rng.random() < 0.15 else tiny(battery)
    offset = (rng.choice([0.0, 2.5, 5.0, 9.5]), rng.choice([0.0, 5.0, 9.5]))
    data = scenario(
        cols * 10,
        rows * 10,
        n * 10,
        rng.choice([0.5, 0.7, 0.8, 1.0]),
        {"profile": profile, "available": tfs},
        start=at(*start, *offset),
        blocked_cells=blocked,
        connectivity=rng.choice([4, 8]),
    )
    if rng.random() < 0.3:
        data["base_station"] = {"x_m": 0, "y_m": 0, "reference_distance_m": 10}
    return data, start


def same_as_existing(got: FleetAnswer, data: dict[str, Any], cost: Fraction = Fraction(1)) -> None:
    """``got`` (a one-entry fleet) against the existing oracle on the single-profile ``data``."""
    want = solve_exhaustively(data)
    assert got.fleet_size == want.fleet_size
    assert got.completion_epochs == want.completion_epochs
    assert got.max_explored_cells_with_all == want.max_explored_cells_with_all
    assert (got.free_cells, got.required_cells, got.instants) == (
        want.free_cells,
        want.required_cells,
        want.instants,
    )
    if want.fleet_size is None:
        assert got.key is None and got.compositions == frozenset() and got.cost is None
    else:
        assert got.compositions == {(want.fleet_size,)}
        assert got.cost == want.fleet_size * cost


# --- 1. mixed fleets of one robot type against the existing oracle ----------------------------


@pytest.mark.parametrize("seed", range(30))
def test_one_entry_mix_and_single_form_match_the_existing_oracle(seed: int) -> None:
    data, _ = random_scenario(seed)
    same_as_existing(solve_fleet(data), data)
    fleet = data["fleet"]
    rng = random.Random(1000 + seed)
    cost = rng.choice([0.1, 0.3, 1, 2.5])
    objective = rng.choice(["robots", "cost"])
    mix = {**data, "fleet": {"mix": [{**fleet, "cost": cost}], "objective": objective}}
    got = solve_fleet(mix)
    same_as_existing(got, data, Fraction(repr(cost)))
    if got.key is not None:
        r, c = got.fleet_size, got.cost
        assert got.key == (
            (r, c, got.completion_epochs) if objective == "robots" else (c, r, got.completion_epochs)
        )


@pytest.mark.parametrize("seed", range(30, 45))
def test_two_entries_of_the_same_robot_match_the_existing_oracle(seed: int) -> None:
    # The same robot under two names, a1 + a2 = TFS robots at cost 1 each: the fleet size and the
    # completion are the existing oracle's with TFS robots, and every split of R robots between the
    # two entries ties (same key).
    data, _ = random_scenario(seed)
    profile = data["fleet"]["profile"]
    if isinstance(profile, str):
        profile = dict(WHEELED)
    a1 = random.Random(seed).randint(1, 2)
    tfs = a1 + random.Random(seed + 1).randint(1, 2)
    data["fleet"] = {"profile": {**profile, "name": "one"}, "available": tfs}
    mix = {"mix": [{"profile": {**profile, "name": "one"}, "available": a1}]}
    mix["mix"].append({"profile": {**profile, "name": "two"}, "available": tfs - a1})
    got = solve_fleet({**data, "fleet": mix})
    want = solve_exhaustively(data)
    assert (got.fleet_size, got.completion_epochs) == (want.fleet_size, want.completion_epochs)
    assert got.max_explored_cells_with_all == want.max_explored_cells_with_all
    if want.fleet_size is not None:
        r = want.fleet_size
        splits = {(n1, r - n1) for n1 in range(a1 + 1) if 0 <= r - n1 <= tfs - a1}
        assert got.compositions == splits


# --- 2. launch points against the start --------------------------------------------------------


@pytest.mark.parametrize("seed", range(30))
def test_one_launch_point_is_the_start(seed: int) -> None:
    data, start = random_scenario(seed)
    point = data["start"]
    launch = {k: v for k, v in data.items() if k != "start"}
    tfs = data["fleet"]["available"]
    rng = random.Random(2000 + seed)
    one: dict[str, Any] = dict(point)
    if rng.random() < 0.5:
        one["max_robots"] = tfs  # a limit that never binds
    same_as_existing(solve_fleet({**launch, "launch_points": [one]}), data)
    # Two points in the start's cell (another spot inside it), one of them limited to one robot.
    other = at(*start, dx=rng.choice([0.0, 9.9]), dy=rng.choice([0.0, 9.9]))
    two = [{**point, "max_robots": 1, "name": "a"}, {**other, "name": "b"}]
    same_as_existing(solve_fleet({**launch, "launch_points": two}), data)


# --- 3. a replan at E = 0 of the parent's plan is the parent ---------------------------------


def start_state(data: dict[str, Any], robots: int, profile: str, reinforcements: bool) -> dict[str, Any]:
    spec = build_spec(data)
    col, row = spec.grid.start
    active = [
        {
            "robot_id": i + 1,
            "profile": profile,
            "status": "active",
            **at(col, row),
            "battery_j": spec.energy.battery_j,
        }
        for i in range(robots)
    ]
    return {
        "elapsed_s": 0,
        "robots": active,
        "explored_cells": [[col, row]],
        "reinforcements": reinforcements,
    }


def check_replan_at_zero_is_the_parent(data: dict[str, Any]) -> None:
    """A replan at E = 0 with the parent's optimal robots (all of them when it is infeasible) at the
    start, full batteries, explored_cells = [start]: the parent's N instants (the replan keeps the
    parent's horizon), so exactly the parent's answer, whatever the batteries; with reinforcements
    it adds nobody."""
    parent = solve_exhaustively(data)
    spec = build_spec(data)
    name = spec.profile.name
    robots = parent.fleet_size or spec.total_fleet_size
    deployed = {name: robots}
    for reinforcements in (False, True):
        got = solve_replan(data, start_state(data, robots, name, reinforcements), deployed)
        assert got.instants == spec.instants
        assert got.treated_as_lost == frozenset()
        if parent.fleet_size is None:
            assert (got.key, got.added, got.completion_epochs) == (None, frozenset(), None)
            assert got.max_explored_cells == parent.max_explored_cells_with_all
        else:
            assert got.key == (0, 0, parent.completion_epochs)
            assert got.added == {(0,)}
            assert (got.completion_epochs, got.max_explored_cells) == (parent.completion_epochs, None)


@pytest.mark.parametrize("seed", range(20))
def test_replan_at_zero_with_the_parents_fleet_gives_the_parents_completion(seed: int) -> None:
    # Batteries that never bind (1e4 J).
    check_replan_at_zero_is_the_parent(random_scenario(300 + seed, ample=True)[0])


@pytest.mark.parametrize("seed", range(25))
def test_replan_at_zero_is_the_parent_for_any_battery(seed: int) -> None:
    # Any battery (100 J to 1000 J, or the wheeled profile): the same N instants, so the same
    # batteries suffice and the same earliest instant reaches K (under the old rule, one more
    # instant, a tight battery could not last it or a longer horizon could reach K).
    check_replan_at_zero_is_the_parent(random_scenario(600 + seed)[0])


# --- 4. hand-derived answers ---------------------------------------------------------------------


def mixed(objective: str) -> dict[str, Any]:
    return {
        "mix": [
            {"profile": "wheeled", "available": 2, "cost": 0.5},
            {"profile": tiny(140.0, "weak"), "available": 3, "cost": 0.2},
        ],
        "objective": objective,
    }


def test_a_mix_where_the_cheap_robot_cannot_alone_and_the_objectives_differ() -> None:
    # 1 x 5 corridor (cells 0..4), start at the middle cell 2, N = 4 (3 transitions), K = 5: both
    # ends must be explored. Entries: wheeled (by name, 72 kJ: energy never binds, cost 0.5) and
    # "weak" (tiny, 140 J, cost 0.2).
    # - One robot explores one side only: 1 robot is never enough.
    # - A weak robot walking one side alone (2 -> 3 -> 4, or a stay and the same) pays 80 + 80 + 20 =
    #   180 J > 140 J, so it explores one cell. Two weak robots do a side as a relay: W1 2 -> 3 at
    #   t_2 (80 J) then stays (20 + 20) = 120 J; W2 stays (20), 2 -> 3 over the explored cell at t_3
    #   (40), 3 -> 4 at t_4 (80) = 140 J, exactly its battery. So a side takes a wheeled robot or two
    #   weak ones, and the far cell of a weak side is explored at t_4 at the earliest.
    # - Weak only (at most 3): one side by a relay, the other one cell: 4 cells < 5. Infeasible.
    # Objective "robots": 2 robots: (2, 0) cost 1.0 feasible (completion 2: both ends at t_3);
    # (1, 1) cost 0.7 gives 2 + 1 + 1 = 4 cells; (0, 2) likewise. Key (2, 1, 2), {(2, 0)}.
    # Objective "cost": 0.2 (0, 1), 0.4 (0, 2), 0.5 (1, 0), 0.6 (0, 3), 0.7 (1, 1) are infeasible;
    # 0.9 (1, 2) is feasible (wheeled one side, the relay the other): completion 3 (the relay's far
    # cell at t_4). Key (9/10, 3, 3): the float sum 0.5 + 0.2 + 0.2 is 0.8999999999999999.
    corridor = {"start": at(2)}
    by_robots = solve_fleet(scenario(50, 10, 40, 1.0, mixed("robots"), **corridor))
    assert by_robots.key == (2, Fraction(1), 2)
    assert by_robots.compositions == {(2, 0)}
    assert (by_robots.fleet_size, by_robots.cost, by_robots.completion_epochs) == (2, 1, 2)
    by_cost = solve_fleet(scenario(50, 10, 40, 1.0, mixed("cost"), **corridor))
    assert by_cost.key == (Fraction(9, 10), 3, 3)
    assert by_cost.compositions == {(1, 2)}
    assert (by_cost.fleet_size, by_cost.cost, by_cost.completion_epochs) == (3, Fraction(9, 10), 3)
    # The weak robots alone: infeasible, all three explore 4 cells.
    weak_only = {"mix": [mixed("cost")["mix"][1]]}
    alone = solve_fleet(scenario(50, 10, 40, 1.0, weak_only, **corridor))
    assert (alone.key, alone.max_explored_cells_with_all) == (None, 4)
    # With a 180 J weak robot a side is one weak robot (180 J, exactly): both objectives pick
    # (0, 2) at 0.4 (completion 2); 179 J is the relay case again.
    stronger = mixed("robots")
    stronger["mix"][1]["profile"] = tiny(180.0, "weak")
    got = solve_fleet(scenario(50, 10, 40, 1.0, stronger, **corridor))
    assert (got.key, got.compositions) == ((2, Fraction(2, 5), 2), {(0, 2)})
    stronger["objective"] = "cost"
    got = solve_fleet(scenario(50, 10, 40, 1.0, stronger, **corridor))
    assert (got.key, got.compositions) == ((Fraction(2, 5), 2, 2), {(0, 2)})
    stronger["mix"][1]["profile"] = tiny(179.0, "weak")
    assert solve_fleet(scenario(50, 10, 40, 1.0, stronger, **corridor)).key == (Fraction(9, 10), 3, 3)


def test_two_launch_points_at_the_ends_of_a_corridor() -> None:
    # 1 x 6 corridor (cells 0..5), N = 3, K = 6, wheeled (energy never binds), TFS 2. A robot
    # explores at most its launch cell and 2 more by t_3, so one robot cannot. Launch points at
    # cells 0 and 5: one robot from each explores 0, 1, 2 and 5, 4, 3; at t_1 both launch cells are
    # explored (2), t_2 4, t_3 6: fleet 2, completion 2.
    ends = [at(0), at(5, dx=9.0)]
    got = solve_fleet(scenario(60, 10, 30, 1.0, {"profile": "wheeled", "available": 2}, launch_points=ends))
    assert (got.fleet_size, got.completion_epochs, got.compositions) == (2, 2, {(2,)})
    # From cell 0 only (as the start, or as the only launch point) two robots explore 3 cells.
    start = solve_fleet(scenario(60, 10, 30, 1.0, {"profile": "wheeled", "available": 2}, start=at(0)))
    assert (start.key, start.max_explored_cells_with_all) == (None, 3)
    # An unused launch cell is not explored at t_1: K = 4 (err 0.6 of 6) with one robot from either
    # end is 3 cells at t_3, not 4: infeasible with TFS 1, the most is 3.
    one = solve_fleet(scenario(60, 10, 30, 0.6, {"profile": "wheeled", "available": 1}, launch_points=ends))
    assert (one.key, one.max_explored_cells_with_all) == (None, 3)


@pytest.mark.parametrize(
    ("limited", "expected"), [(None, (3, 2, None)), ("M", (None, None, 6)), ("W", (3, 2, None))]
)
def test_max_robots_at_one_launch_point(
    limited: str | None, expected: tuple[int | None, int | None, int | None]
) -> None:
    # 1 x 7 corridor (cells 0..6), launch points W at cell 0 and M at cell 4, N = 3, K = 7, wheeled,
    # TFS 3. By t_3 a robot explores its launch cell and 2 more, so two robots explore at most 6 < 7.
    # Cells 0 and 1 are reachable by t_3 from W only, cell 6 from M only, and from M one robot covers
    # one side (3, 2 or 5, 6). Three robots: 1 at W (0, 1, 2) and 2 at M (3 and 5 at t_2, 6 at t_3):
    # explored {0, 4} at t_1, 5 at t_2, 7 at t_3: fleet 3, completion 2.
    # max_robots 1 at M: 2 at W + 1 at M cover {0, 1, 2}, 4 and one side of M: 6 cells, so no fleet
    # size works and all three robots explore 6. max_robots 1 at W changes nothing.
    points: list[dict[str, Any]] = [at(0), at(4)]
    if limited == "M":
        points[1]["max_robots"] = 1
    elif limited == "W":
        points[0]["max_robots"] = 1
    got = solve_fleet(scenario(70, 10, 30, 1.0, {"profile": "wheeled", "available": 3}, launch_points=points))
    assert (got.fleet_size, got.completion_epochs, got.max_explored_cells_with_all) == expected


def corridor_parent(available: int, battery: float = 200.0, trt: float = 30) -> dict[str, Any]:
    # 1 x 5 corridor (cells 0..4), start at cell 2, K = 5. TRT 30 s: parent N = 3 (t = 0, 10, 20 s),
    # horizon H = 20 s. TRT 40 s: N = 4, H = 30 s.
    return scenario(50, 10, trt, 1.0, {"profile": tiny(battery), "available": available}, start=at(2))


def test_corridor_parent() -> None:
    # The parent: one robot west, one east: 5 cells at t_3, fleet 2, completion 2 (160 J each).
    got = solve_fleet(corridor_parent(3))
    assert (got.fleet_size, got.completion_epochs) == (2, 2)


def state(robots: list[dict[str, Any]], reinforcements: bool, elapsed: float = 10) -> dict[str, Any]:
    explored = [[1, 0], [2, 0], [3, 0]]
    return {
        "elapsed_s": elapsed,
        "robots": robots,
        "explored_cells": explored,
        "reinforcements": reinforcements,
    }


def active(robot_id: int, col: int, battery: float) -> dict[str, Any]:
    return {"robot_id": robot_id, "profile": "tiny", "status": "active", **at(col), "battery_j": battery}


def lost(robot_id: int) -> dict[str, Any]:
    return {"robot_id": robot_id, "profile": "tiny", "status": "lost"}


def test_replan_a_robot_lost_half_way_needs_one_reinforcement() -> None:
    # The parent's two robots after one epoch (E = 10 s): robot 1 at cell 1 (120 J left after its
    # 80 J exploring move), robot 2 (which was at cell 3) lost. Explored {1, 2, 3}.
    # TRT 30 s: the replan keeps the parent's horizon H = 20 s, so N' = floor((20 - 10) / 10) + 1 =
    # 2 instants (10, 20 s), one transition. Robot 1 explores cell 0 at j = 1 (80 J <= 120), but
    # cell 4 is two moves from the start (cell 2) and from robot 1: no reinforcement reaches it by
    # j = 1. The target is out of reach; robot 1 and the unused robot explore 4 cells ({0..3}).
    # (Under the old rule, to TRT, N' was 3 and one reinforcement sufficed: key (1, 1, 2).)
    robots = [active(1, 1, 120.0), lost(2)]
    got = solve_replan(corridor_parent(3), state(robots, True), {"tiny": 2})
    assert (got.key, got.added, got.instants, got.max_explored_cells) == (None, frozenset(), 2, 4)
    assert got.unused == (1,)
    # Without reinforcements, or with none left (TFS 2, all deployed): 4 cells at most, likewise.
    without = solve_replan(corridor_parent(3), state(robots, False), {"tiny": 2})
    assert (without.key, without.max_explored_cells) == (None, 4)
    none_left = solve_replan(corridor_parent(2), state(robots, True), {"tiny": 2})
    assert (none_left.key, none_left.max_explored_cells) == (None, 4)
    # Robot 1 with 90 J: one transition leaves a reserve of 0, so it can pay cell 0 (80 J), active;
    # cell 4 is still out of reach with 2 unused robots: 4 cells.
    weak = [active(1, 1, 90.0), lost(2)]
    got = solve_replan(corridor_parent(4), state(weak, True), {"tiny": 2})
    assert (got.key, got.max_explored_cells, got.treated_as_lost) == (None, 4, frozenset())
    # Launch points instead of the start: cells 0 and 4, one robot each at most. One reinforcement
    # at cell 4 (explored at j = 0: 4 cells) and robot 1 (90 J) explores cell 0 at j = 1: key
    # (1, 1, 1). (Old rule, N' = 3: robot 1 could not pay 80 + 20 J, two were added: (2, 2, 0).)
    ends = {k: v for k, v in corridor_parent(4).items() if k != "start"}
    ends["launch_points"] = [{**at(0), "max_robots": 1}, {**at(4), "max_robots": 1}]
    got = solve_replan(ends, state(weak, True), {"tiny": 2})
    assert (got.key, got.added) == ((1, Fraction(1), 1), {(1,)})
    # The same with robot 1 at 120 J: the same plan, completion 1.
    got = solve_replan(ends, state(robots, True), {"tiny": 2})
    assert (got.key, got.added) == ((1, Fraction(1), 1), {(1,)})


def test_replan_a_robot_lost_half_way_with_two_transitions_left() -> None:
    # The same state under a parent of TRT 40 s (N = 4, H = 30 s): N' = floor((30 - 10) / 10) + 1 =
    # 3 instants (10, 20, 30 s). Robot 1 explores cell 0 at j = 1 (80 + 20 = 100 J <= 120) but
    # cannot reach cell 4. A reinforcement from the start (cell 2, full 200 J): 2 -> 3 (explored,
    # 40 J) at j = 1, 3 -> 4 (80 J) at j = 2. Explored 3, 4, 5 at j = 0, 1, 2: completion 2. One
    # added robot of cost 1: key (1, 1, 2).
    robots = [active(1, 1, 120.0), lost(2)]
    got = solve_replan(corridor_parent(3, trt=40), state(robots, True), {"tiny": 2})
    assert (got.key, got.added, got.instants) == ((1, Fraction(1), 2), {(1,)}, 3)
    assert got.unused == (1,)
    # The active robot's own cell counts as explored at j = 0 even when explored_cells omits it
    # (were cell 1 unexplored, robot 1 could not both explore it and reach cell 0).
    sparse = {**state(robots, True), "explored_cells": [[2, 0], [3, 0]]}
    assert solve_replan(corridor_parent(3, trt=40), sparse, {"tiny": 2}).key == (1, Fraction(1), 2)
    # Without reinforcements, or with none left (TFS 2, all deployed): 4 cells at most.
    without = solve_replan(corridor_parent(3, trt=40), state(robots, False), {"tiny": 2})
    assert (without.key, without.max_explored_cells) == (None, 4)
    none_left = solve_replan(corridor_parent(2, trt=40), state(robots, True), {"tiny": 2})
    assert (none_left.key, none_left.max_explored_cells) == (None, 4)
    # Robot 1 with 90 J can pay its stays (40 J) but not cell 0 (100 J): a second reinforcement
    # goes 2 -> 1 (40 J) -> 0 (80 J) by j = 2. With 2 unused robots: (2, 2, 2).
    weak = [active(1, 1, 90.0), lost(2)]
    got = solve_replan(corridor_parent(4, trt=40), state(weak, True), {"tiny": 2})
    assert (got.key, got.added, got.treated_as_lost) == ((2, Fraction(2), 2), {(2,)}, frozenset())
    # Launch points cells 0 and 4, one robot each at most. Robot 1 (90 J) explores nothing; one
    # reinforcement covers one end only (from 0 or 4 the other end is 4 moves away), two explore
    # both launch cells at j = 0: 5 cells at once, completion 0.
    ends = {k: v for k, v in corridor_parent(4, trt=40).items() if k != "start"}
    ends["launch_points"] = [{**at(0), "max_robots": 1}, {**at(4), "max_robots": 1}]
    got = solve_replan(ends, state(weak, True), {"tiny": 2})
    assert (got.key, got.added) == ((2, Fraction(2), 0), {(2,)})
    # The same with robot 1 at 120 J: one reinforcement at cell 4 (explored at j = 0), robot 1
    # explores cell 0 at j = 1: completion 1.
    got = solve_replan(ends, state(robots, True), {"tiny": 2})
    assert (got.key, got.added) == ((1, Fraction(1), 1), {(1,)})


def test_replan_a_robot_that_cannot_last_is_lost() -> None:
    # TRT 30 s, E = 10 s: N' = floor((20 - 10) / 10) + 1 = 2, one transition left, whose fixed draw
    # is 20 J. Robot 1 at cell 1 with 39 J stays active (under the old rule, N' = 3 and 40 J, it was
    # lost), but can only stay (an explored move is 40 J): cell 0 is out of reach, as it is for a
    # reinforcement from the start (two moves). Robot 2 at cell 3 (120 J) explores cell 4 at j = 1
    # (80 J). The target is out of reach: 4 cells (was key (1, 1, 2) with robot 1 lost).
    robots = [active(1, 1, 39.0), active(2, 3, 120.0)]
    got = solve_replan(corridor_parent(3), state(robots, True), {"tiny": 2})
    assert (got.key, got.max_explored_cells, got.treated_as_lost) == (None, 4, frozenset())
    # At 19 J robot 1 cannot pay the 20 J: treated as lost (its cell 1 is in explored_cells anyway).
    # Without reinforcements the plan still exists without it: 4 cells (had robot 1 been kept, no
    # plan would keep its battery >= 0 and the most would be 0).
    robots[0]["battery_j"] = 19.0
    without = solve_replan(corridor_parent(3), state(robots, False), {"tiny": 2})
    assert (without.key, without.max_explored_cells, without.treated_as_lost) == (None, 4, frozenset({1}))
    # At 100 J robot 1 explores cell 0 at j = 1 itself (80 J), robot 2 cell 4: nothing added,
    # completion 1.
    robots[0]["battery_j"] = 100.0
    got = solve_replan(corridor_parent(3), state(robots, True), {"tiny": 2})
    assert (got.key, got.added) == ((0, 0, 1), {(0,)})
    # At E = 20 s = H: N' = 1 (20 s only, no transition: was 2 under the old rule) and the 39 J robot
    # is active; the explored cells {1, 2, 3}: 3.
    late = solve_replan(corridor_parent(3), state([active(1, 1, 39.0), lost(2)], False, 20), {"tiny": 2})
    assert (late.instants, late.treated_as_lost) == (1, frozenset())
    assert (late.key, late.max_explored_cells) == (None, 3)


def test_replan_a_robot_that_cannot_last_two_transitions_is_lost() -> None:
    # TRT 40 s (H = 30 s), E = 10 s, N' = 3: the 2 remaining transitions cost an active robot at
    # least 2 x 20 = 40 J. Robot 1 at cell 1 has 39 J: treated as lost (its cell 1 is in
    # explored_cells anyway). Robot 2 at cell 3 (120 J) explores cell 4 at j = 1 (100 J). Cell 0
    # needs a reinforcement from the start: 2 -> 1 (explored, 40 J) at j = 1, 1 -> 0 (80 J) at j = 2:
    # key (1, 1, 2).
    parent = corridor_parent(3, trt=40)
    robots = [active(1, 1, 39.0), active(2, 3, 120.0)]
    got = solve_replan(parent, state(robots, True), {"tiny": 2})
    assert (got.key, got.added, got.treated_as_lost) == ((1, Fraction(1), 2), {(1,)}, frozenset({1}))
    # Without reinforcements the plan still exists without robot 1: 4 cells.
    without = solve_replan(parent, state(robots, False), {"tiny": 2})
    assert (without.key, without.max_explored_cells, without.treated_as_lost) == (None, 4, frozenset({1}))
    # At 40 J robot 1 stays active (it can only stay): the same answers, nobody lost.
    robots[0]["battery_j"] = 40.0
    got = solve_replan(parent, state(robots, True), {"tiny": 2})
    assert (got.key, got.treated_as_lost) == ((1, Fraction(1), 2), frozenset())
    # Later (E = 20 s, N' = 2: one transition, 20 J) the 39 J robot is active again.
    late = solve_replan(parent, state([active(1, 1, 39.0), lost(2)], False, 20), {"tiny": 2})
    assert (late.instants, late.treated_as_lost) == (2, frozenset())
    assert (late.key, late.max_explored_cells) == (None, 3)


@pytest.mark.parametrize("trt", [30, 45, 60])
def test_replan_instants_stay_within_the_parents_horizon(trt: float) -> None:
    # N = floor(TRT / 10) instants, H = (N - 1) 10 s (at TRT 45 s: N = 4, H = 30 s < TRT). A replan
    # at E = k epoch_s has N - k instants; at E = H one; just past H (even before TRT) none: an error.
    data = corridor_parent(2, trt=trt)
    n = build_spec(data).instants
    assert n == math.floor(trt / 10)
    for k in range(n):
        got = solve_replan(data, state([], False, 10 * k), {"tiny": 0})
        assert got.instants == n - k
    horizon = 10 * (n - 1)
    assert solve_replan(data, state([], False, horizon), {"tiny": 0}).instants == 1
    assert solve_replan(data, state([], False, horizon - 0.5), {"tiny": 0}).instants == 1
    assert solve_replan(data, state([], False, horizon - 10.5), {"tiny": 0}).instants == 2
    for past in (math.nextafter(horizon, math.inf), horizon + 5, trt):
        with pytest.raises(ValueError, match="after the last instant"):
            solve_replan(data, state([], False, past), {"tiny": 0})
    with pytest.raises(ValueError, match=">= 0"):
        solve_replan(data, state([], False, -0.5), {"tiny": 0})


def test_replan_instants_are_exact() -> None:
    # Cells of 0.1 m at 1 m/s: epoch 0.1 s exactly; TRT 0.4 s: N = 4, H = 0.3 s; E = 0.1 s:
    # (0.3 - 0.1) / 0.1 = 2 exactly, so N' = 3 (the float quotient is 1.9999999999999998, which
    # would give 2).
    data = scenario(
        0.4, 0.1, 0.4, 0.5, {"profile": "wheeled", "available": 1}, start={"x_m": 0.05, "y_m": 0.05}
    )
    data["cell_size_m"] = 0.1
    del data["epoch_s"]
    assert build_spec(data).instants == 4
    assert math.floor((0.3 - 0.1) / 0.1) + 1 == 2
    st = {"elapsed_s": 0.1, "robots": [], "explored_cells": [[0, 0]], "reinforcements": False}
    got = solve_replan(data, st, {"wheeled": 0})
    assert got.instants == 3
    # K = ceil(0.5 * 4) = 2 with nobody in the field: the one explored cell, 1.
    assert (got.key, got.max_explored_cells) == (None, 1)
    # E = 0.15 s: floor(1.5) + 1 = 2 instants; with reinforcements the wheeled robot added at the
    # start explores cell 1 at j = 1: key (1, 1, 1).
    st = {**st, "elapsed_s": 0.15, "reinforcements": True}
    got = solve_replan(data, st, {"wheeled": 0})
    assert (got.instants, got.key) == (2, (1, Fraction(1), 1))
    # E = 0.3 s = H: 1 instant; E = 3 x 0.1 in floats (0.30000000000000004) is after H.
    assert solve_replan(data, {**st, "elapsed_s": 0.3}, {"wheeled": 0}).instants == 1
    with pytest.raises(ValueError, match="after the last instant"):
        solve_replan(data, {**st, "elapsed_s": 3 * 0.1}, {"wheeled": 0})
    # TRT 0.3 s: N = 3 exactly (the float quotient 2.9999999999999996 would give 2), H = 0.2 s, so
    # E = 0.2 s is the last instant (1 instant), not an error.
    data["target_response_time_s"] = 0.3
    data["area"]["width_m"] = 0.3
    assert solve_replan(data, {**st, "elapsed_s": 0.2}, {"wheeled": 0}).instants == 1


def test_infeasible_readings_and_validation() -> None:
    # 1 x 5 corridor, start at cell 2, N = 3, K = 5; a wheeled robot and a "dead" one (tiny, 30 J:
    # it cannot pay the horizon's fixed draw 2 x 20 J). Fleet 1 explores 3 cells, and fleet 2 is
    # only the pair with the dead robot: infeasible. All robots together: no valid plan, so 0 (the
    # existing oracle's reading); the best sub-fleet, the wheeled robot alone, explores 3.
    mix = {"mix": [{"profile": "wheeled", "available": 1}, {"profile": tiny(30.0, "dead"), "available": 1}]}
    data = scenario(50, 10, 30, 1.0, mix, start=at(2))
    got = solve_fleet(data)
    assert (got.key, got.max_explored_cells_with_all) == (None, 0)
    assert most_cells_any_subfleet(data) == 3
    with pytest.raises(ValueError, match="not both"):
        read_fleet_scenario({**data, "launch_points": [at(0)]})
    blocked = {**data, "blocked_cells": [[0, 0]]}
    del blocked["start"]
    with pytest.raises(ValueError, match="not free"):
        read_fleet_scenario({**blocked, "launch_points": [at(0)]})
    twice = {"mix": [{"profile": "wheeled", "available": 1}, {"profile": "wheeled", "available": 2}]}
    with pytest.raises(ValueError, match="twice"):
        read_fleet_scenario({**data, "fleet": twice})
    unknown = {"mix": [{"profile": "hovercraft", "available": 1}]}
    with pytest.raises(ValueError, match="unknown profile"):
        read_fleet_scenario({**data, "fleet": unknown})


def test_compositions_enumerate_every_tie() -> None:
    # Two identical wheeled robots under two names, 1 x 6 corridor with the launch points at its ends
    # (as in the launch-point test): fleet 2; every split (2, 0), (1, 1), (0, 2) ties.
    mix = {"mix": [{"profile": {**WHEELED, "name": n}, "available": 2} for n in ("a", "b")]}
    got = solve_fleet(scenario(60, 10, 30, 1.0, mix, launch_points=[at(0), at(5)]))
    assert got.compositions == {c for c in product(range(3), repeat=2) if sum(c) == 2}
    assert got.key == (2, Fraction(2), 2)


# --- the joint search against a naive enumeration of every joint path ------------------------


def naive(problem: JointProblem, target: int) -> tuple[int | None, int]:
    """(first instant reaching ``target`` or None, most cells at t_N) by enumerating every
    placement at the launch points and every joint path (no pruning, no symmetry, no dominance)."""
    grid, kinds, n = problem.grid, problem.kinds, problem.instants
    moves = {c: [c, *(o for o, _ in grid.neighbours(c))] for c in grid.free}
    launched = [r for r in problem.robots if r.cell is None]
    fixed = [r for r in problem.robots if r.cell is not None]
    best_hit: int | None = None
    best_cells = 0

    def walk(
        t: int, cells: tuple[Cell, ...], bats: tuple[float, ...], seen: frozenset[Cell], hit: int | None
    ) -> None:
        nonlocal best_hit, best_cells
        if hit is None and len(seen) >= target:
            hit = t
        if t == n:
            best_cells = max(best_cells, len(seen))
            if hit is not None and (best_hit is None or hit < best_hit):
                best_hit = hit
            return
        robots = fixed + launched
        for nxt in product(*(moves[c] for c in cells)):
            new_bats = tuple(
                b - kinds[r.kind].energy.transition_j(c, d, d in seen)
                for r, b, c, d in zip(robots, bats, cells, nxt, strict=True)
            )
            if any(b < -kinds[r.kind].eps for r, b in zip(robots, new_bats, strict=True)):
                continue
            walk(t + 1, nxt, new_bats, seen | set(nxt), hit)

    for choice in product(range(len(problem.launches)), repeat=len(launched)):
        counts = [choice.count(p) for p in range(len(problem.launches))]
        if any(
            lp.max_robots is not None and k > lp.max_robots
            for lp, k in zip(problem.launches, counts, strict=True)
        ):
            continue
        cells = tuple(r.cell for r in fixed if r.cell is not None)
        cells += tuple(problem.launches[p].cell for p in choice)
        bats = tuple(r.battery_j for r in fixed + launched)
        if any(b < -kinds[r.kind].eps for r, b in zip(fixed + launched, bats, strict=True)):
            continue
        walk(1, cells, bats, problem.explored | set(cells), None)
    return best_hit, best_cells


def random_problem(seed: int) -> tuple[JointProblem, int]:
    problem, target, _ = random_problem_with_doc(seed)
    return problem, target


def random_problem_with_doc(seed: int) -> tuple[JointProblem, int, dict[str, Any]]:
    """A random joint problem, a target, and the scenario document its grid and kinds are read from."""
    rng = random.Random(seed)
    cols, rows, n, robots = rng.choice([(3, 2, 3, 3), (3, 2, 4, 2), (4, 1, 4, 3), (2, 2, 3, 3), (5, 1, 5, 2)])
    cells = [(c, r) for r in range(rows) for c in range(cols)]
    blocked = [list(c) for c in cells[1:] if rng.random() < 0.15]
    # Kind a: stay 20 J, explored move 40 J, exploring move 80 J. Kind b (sensing 1 W, idle 2 W,
    # motion 6 W): stay 30 J, explored move 90 J, exploring move 110 J.
    a = tiny(float(rng.choice([60, 100, 140, 180, 260, 1000])), "a")
    b = tiny(float(rng.choice([90, 150, 200, 260, 400, 1000])), "b")
    b |= {"sensing_w": 1.0, "idle_w": 2.0, "motion_w_at_mps": [[1.0, 6.0]]}
    mix = {"mix": [{"profile": a, "available": 1}, {"profile": b, "available": 1}]}
    data = scenario(
        cols * 10, rows * 10, n * 10, 1.0, mix, blocked_cells=blocked, connectivity=rng.choice([4, 8])
    )
    setup = read_fleet_scenario(data)
    free = list(setup.grid.free)
    launches = tuple(
        Launch(rng.choice(free), rng.choice([None, 1, 2])) for _ in range(rng.choice([1, 1, 2, 3]))
    )
    members: list[Robot] = []
    for _ in range(robots):
        kind = rng.randrange(2)
        if rng.random() < 0.4:
            full = setup.kinds[kind].energy.battery_j
            members.append(Robot(kind, rng.choice([full, full / 2, 50.0]), rng.choice(free)))
        else:
            members.append(Robot(kind, setup.kinds[kind].energy.battery_j))
    if all(r.cell is not None for r in members) or rng.random() < 0.5:
        explored = frozenset(rng.sample(free, rng.randint(0, 2)))
    else:
        explored = frozenset()
    problem = JointProblem(setup.grid, setup.kinds, tuple(members), launches, explored, n)
    return problem, rng.randint(2, len(free)), data


@pytest.mark.parametrize("seed", range(200))
def test_joint_search_matches_naive_enumeration(seed: int) -> None:
    problem, target = random_problem(seed)
    search = JointSearch(problem)
    assert (search.first_instant_reaching(target), search.max_explored()) == naive(problem, target)
