"""The frontier benchmark of issue 9: scenario documents generated from fixed seeds.

Five families, each with its own target (checked by ``bench/frontier.py``, never by a test):

- T1 "small": 40 random instances with at most 40 free cells and at most 20 instants.
- T2 "10x10": 20 instances of 10 x 10 cells and 20 instants.
- T3 "50x50-300": 8 instances of 50 x 50 cells and 300 instants.
- T4 "energy-bound": 8 instances of 50 x 50 cells of 10 m and 180 instants (TRT 1800 s at 1 m/s,
  ``epoch_s`` left to its default cell / speed = 10 s), quadrupeds or small batteries; among them
  the issue's own 500 x 500 m quadruped case, with and without obstacles.
- TT "tight fleets" (issue 20): every T3 and T4 instance with a solution, ``available`` set to
  the smallest fleet known to work (:data:`KNOWN_FLEETS`, with where each size is known from).

Every instance is a scenario document like ``bench.instances.grid_scenario``: a rectangle area of
10 m cells, obstacles as ``blocked_cells`` (the start cell is never blocked), the start cell given.
Free cells are counted as the planner counts them (every cell not blocked, reachable from the start
or not); :func:`reachable_cells` gives the ones a robot can reach, which the runner reports too.
The same code gives the same documents on every machine (``random.Random`` with fixed seeds).
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from typing import Any

CELL_M = 10
EPOCH_S = 10  # cell / speed at 1 m/s

# The small-battery profile of bench/instances.py (a Jackal with less battery), whose battery is
# set per instance below.
_WHEELED_POWERS: dict[str, Any] = {
    "rx_w": 4.0,
    "tx_w": 4.95,
    "sensing_w": 12.0,
    "idle_w": 0.29,
    "motion_w_at_mps": [[1.0, 7.4]],
    "max_speed_mps": 2.0,
}
_FIXED_J_PER_EPOCH = (4.0 + 0.29) * EPOCH_S  # P_RX + P_idle, drawn at every transition
_EXPLORING_MOVE_J = (7.4 + 12.0 + 4.95) * EPOCH_S  # one side move into an unexplored cell


@dataclass(frozen=True)
class Family:
    code: str
    label: str
    budget_s: float
    """The default deadline of the whole search (``plan_mission(deadline=...)``)."""
    target: str


FAMILIES: dict[str, Family] = {
    "T1": Family(
        "T1",
        "small",
        30.0,
        "minimal fleet and optimal completion proven (status optimal or infeasible) within 2 s CPU",
    ),
    "T2": Family("T2", "10x10", 30.0, "proven (status optimal or infeasible) within 10 s CPU"),
    "T3": Family(
        "T3",
        "50x50-300",
        60.0,
        "fleet proven minimal (or infeasible); completion optimal or <= 1.01 x its lower bound; "
        "wall < 60 s; peak RSS < 4 GB",
    ),
    "T4": Family(
        "T4",
        "energy-bound",
        60.0,
        "fleet proven minimal or <= its lower bound + 1; completion <= 1.05 x its lower bound; wall < 60 s",
    ),
    "TT": Family(
        "TT",
        "tight fleets",
        60.0,
        "a feasible plan within 60 s when exactly the smallest fleet known to work is available",
    ),
    "K1": Family(
        "K1",
        "1 km at 10 m",
        300.0,
        "a plan within 5 minutes and 4 GB, fleet at most 1 above its bound, completion within 5 %",
    ),
    "EH": Family(
        "EH",
        "energy horizons",
        60.0,
        "under energy_horizon completion or last_move: a plan within 60 s, its fleet within 1 of its bound",
    ),
}


@dataclass(frozen=True)
class Case:
    family: str
    name: str
    scenario: dict[str, Any]
    note: str = ""


def small_battery(moves: int, instants: int, *, name: str | None = None) -> dict[str, Any]:
    """The small-battery profile (same fields and powers as ``bench.instances.SMALL_BATTERY``) with a
    battery that covers the fixed draw of the whole horizon, ``(P_RX + P_idle) epoch (N - 1)``, plus
    ``moves`` side moves into unexplored cells (and less than one more move of any kind), at 1 m/s
    and 10 s epochs."""
    battery = math.ceil(_FIXED_J_PER_EPOCH * (instants - 1) + moves * _EXPLORING_MOVE_J) + 10
    return {
        "name": name or f"small-m{moves}-n{instants}",
        "description": f"Wheeled powers; battery for the fixed draw of {instants} instants and {moves} "
        "exploring side moves.",
        **_WHEELED_POWERS,
        "battery_j": float(battery),
    }


def small_battery_j(battery_j: float) -> dict[str, Any]:
    """The small-battery profile with a given battery (like the suite's 40 kJ variant)."""
    return {
        "name": f"small-{round(battery_j / 1000)}kJ",
        "description": f"Wheeled powers, {battery_j / 1000:g} kJ battery: energy binds.",
        **_WHEELED_POWERS,
        "battery_j": float(battery_j),
    }


def random_blocked(
    cols: int, rows: int, fraction: float, start: tuple[int, int], rng: random.Random
) -> list[list[int]]:
    """Each cell but the start blocked with probability ``fraction`` (as grid_scenario does)."""
    return [
        [c, r]
        for r in range(rows)
        for c in range(cols)
        if (c, r) != start and fraction > 0 and rng.random() < fraction
    ]


def scenario(
    name: str,
    cols: int,
    rows: int,
    *,
    instants: int,
    start: tuple[int, int],
    blocked: list[list[int]],
    profile: str | dict[str, Any],
    exploration_rate: float,
    available: int,
    connectivity: int = 8,
    epoch_given: bool = True,
    description: str | None = None,
) -> dict[str, Any]:
    """A rectangle of ``cols`` x ``rows`` 10 m cells at 1 m/s with ``instants`` instants."""
    doc: dict[str, Any] = {
        "name": name,
        "area": {"width_m": CELL_M * cols, "height_m": CELL_M * rows},
        "cell_size_m": CELL_M,
        "speed_mps": 1.0,
        "start": {"x_m": CELL_M * start[0] + CELL_M / 2, "y_m": CELL_M * start[1] + CELL_M / 2},
        "blocked_cells": blocked,
        "exploration_rate": exploration_rate,
        "target_response_time_s": EPOCH_S * instants,
        "fleet": {"profile": profile, "available": available},
        "connectivity": connectivity,
    }
    if epoch_given:
        doc["epoch_s"] = EPOCH_S
    if description:
        doc["description"] = description
    return doc


def free_cells(doc: dict[str, Any]) -> set[tuple[int, int]]:
    """The free cells of a document of this module (a rectangle with blocked cells only)."""
    cols = math.ceil(doc["area"]["width_m"] / doc["cell_size_m"])
    rows = math.ceil(doc["area"]["height_m"] / doc["cell_size_m"])
    blocked = {(c, r) for c, r in doc["blocked_cells"]}
    return {(c, r) for r in range(rows) for c in range(cols) if (c, r) not in blocked}


def start_cells(doc: dict[str, Any]) -> set[tuple[int, int]]:
    """The cell of ``start``, or of each of ``launch_points``."""
    s = doc["cell_size_m"]
    points = doc["launch_points"] if "launch_points" in doc else [doc["start"]]
    return {(math.floor(p["x_m"] / s), math.floor(p["y_m"] / s)) for p in points}


def neighbours(cell: tuple[int, int], connectivity: int) -> list[tuple[int, int]]:
    c, r = cell
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    return [(c + dc, r + dr) for dc, dr in steps]


def reachable_cells(doc: dict[str, Any]) -> int:
    """Free cells a robot can reach from a start (breadth-first search over the moves)."""
    free = free_cells(doc)
    seen = start_cells(doc)
    queue = deque(seen)
    while queue:
        cell = queue.popleft()
        for n in neighbours(cell, doc.get("connectivity", 8)):
            if n in free and n not in seen:
                seen.add(n)
                queue.append(n)
    return len(seen)


def _t1(index: int) -> Case:
    rng = random.Random(9_100 + index)
    cols, rows = rng.randint(3, 7), rng.randint(3, 7)
    fraction = rng.choice([0.0, 0.1, 0.2, 0.3])
    start = (rng.randrange(cols), rng.randrange(rows))
    blocked = random_blocked(cols, rows, fraction, start, rng)
    blocked_set = {(c, r) for c, r in blocked}
    free = [(c, r) for r in range(rows) for c in range(cols) if (c, r) not in blocked_set and (c, r) != start]
    extra = max(0, len(free) + 1 - 40)  # at most 40 free cells: block more at random
    blocked += [[c, r] for c, r in rng.sample(free, extra)]
    blocked.sort(key=lambda cr: (cr[1], cr[0]))
    connectivity = rng.choice([4, 8])
    err = rng.choice([0.5, 0.7, 0.9, 1.0])
    available = rng.randint(1, 6)
    instants = rng.randint(4, 20)
    kind = rng.choice(["hard", "hard", "tight", "tight", "wheeled", "quadruped"])
    profile: str | dict[str, Any] = kind
    label = kind
    if kind in ("hard", "tight"):
        moves = rng.randint(1, 3) if kind == "hard" else rng.randint(4, 10)
        profile, label = small_battery(moves, instants), f"m{moves}"
    name = f"t1-{index:02d}-{cols}x{rows}-c{connectivity}-err{round(err * 100)}-R{available}-n{instants}"
    name += f"-{label}"
    doc = scenario(
        name,
        cols,
        rows,
        instants=instants,
        start=start,
        blocked=blocked,
        profile=profile,
        exploration_rate=err,
        available=available,
        connectivity=connectivity,
    )
    return Case("T1", name, doc, f"{round(fraction * 100)}% obstacles drawn, start {start}")


def family_t1() -> list[Case]:
    return [_t1(i) for i in range(40)]


def family_t2() -> list[Case]:
    cases = []
    batteries: list[tuple[str, str | dict[str, Any]]] = [
        ("m3", small_battery(3, 20)),
        ("m6", small_battery(6, 20)),
        ("m12", small_battery(12, 20)),
        ("wheeled", "wheeled"),
        ("quadruped", "quadruped"),
    ]
    for index in range(20):
        rng = random.Random(9_200 + index)
        label, profile = batteries[index // 4]
        fraction = [0.0, 0.1, 0.2, 0.3][index % 4]
        where = rng.choice(["corner", "centre"])
        start = rng.choice([(0, 0), (9, 0), (0, 9), (9, 9)]) if where == "corner" else (5, 5)
        connectivity = rng.choice([4, 8])
        err = rng.choice([0.5, 0.7, 0.9])
        available = rng.randint(4, 12)
        name = (
            f"t2-{index:02d}-{round(fraction * 100)}pct-{where}-c{connectivity}-err{round(err * 100)}"
            f"-R{available}-{label}"
        )
        doc = scenario(
            name,
            10,
            10,
            instants=20,
            start=start,
            blocked=random_blocked(10, 10, fraction, start, rng),
            profile=profile,
            exploration_rate=err,
            available=available,
            connectivity=connectivity,
        )
        cases.append(Case("T2", name, doc, f"start {start}"))
    return cases


def family_t3() -> list[Case]:
    specs: list[tuple[str, str | dict[str, Any], float, float, int]] = [
        # (label, profile, obstacle fraction, ERR, TFS)
        ("wheeled", "wheeled", 0.0, 0.7, 20),
        ("wheeled", "wheeled", 0.1, 0.7, 20),
        ("wheeled", "wheeled", 0.2, 0.7, 20),
        ("quadruped-err20", "quadruped", 0.0, 0.2, 30),
        ("quadruped-err20", "quadruped", 0.1, 0.2, 30),
        ("quadruped", "quadruped", 0.2, 0.7, 20),  # energy makes TFS 20 too few: a proof of that
        ("40kJ", small_battery_j(40_000), 0.0, 0.7, 30),
        ("40kJ", small_battery_j(40_000), 0.2, 0.7, 30),
    ]
    cases = []
    for index, (label, profile, fraction, err, available) in enumerate(specs):
        rng = random.Random(9_300 + index)
        name = f"t3-{index}-50x50-{round(fraction * 100)}pct-{label}-R{available}"
        doc = scenario(
            name,
            50,
            50,
            instants=300,
            start=(0, 0),
            blocked=random_blocked(50, 50, fraction, (0, 0), rng),
            profile=profile,
            exploration_rate=err,
            available=available,
        )
        cases.append(Case("T3", name, doc))
    return cases


ISSUE_OBSTACLE_SEED = 137
"""Seed of the issue's 10%-obstacle case: its layout is not known, so this seed is one whose draw
(as in grid_scenario: each cell but the start blocked with probability 0.1) leaves the issue's
2,244 free cells."""


def family_t4() -> list[Case]:
    specs: list[tuple[str, str | dict[str, Any], float, float, int | None, str]] = [
        # (label, profile, obstacle fraction, ERR, seed or None for 9_400 + index, note)
        ("quadruped", "quadruped", 0.1, 0.7, ISSUE_OBSTACLE_SEED, "issue 9's case (10% obstacles)"),
        ("quadruped", "quadruped", 0.0, 0.7, None, "issue 9's case without obstacles"),
        ("quadruped", "quadruped", 0.1, 0.2, None, ""),
        ("quadruped", "quadruped", 0.0, 0.2, None, ""),
        ("40kJ", small_battery_j(40_000), 0.1, 0.7, None, ""),
        ("40kJ", small_battery_j(40_000), 0.0, 0.7, None, ""),
        ("20kJ", small_battery_j(20_000), 0.1, 0.7, None, ""),
        ("20kJ", small_battery_j(20_000), 0.0, 0.2, None, ""),
    ]
    cases = []
    for index, (label, profile, fraction, err, seed, note) in enumerate(specs):
        rng = random.Random(9_400 + index if seed is None else seed)
        name = f"t4-{index}-500m-{round(fraction * 100)}pct-{label}-err{round(err * 100)}"
        doc = scenario(
            name,
            50,
            50,
            instants=180,
            start=(0, 0),
            blocked=random_blocked(50, 50, fraction, (0, 0), rng),
            profile=profile,
            exploration_rate=err,
            available=40,
            epoch_given=False,
            description=note or None,
        )
        cases.append(Case("T4", name, doc, note))
    return cases


KNOWN_FLEETS: dict[str, tuple[int, str]] = {
    # T3/T4 instance: (the smallest fleet known to work, where that is known from). "proven": the
    # frontier run of 2026-12-17 proved it minimal; "found": the fewest robots any plan of that run
    # used (its lower bound is smaller, so fewer may work); t4-0's is the issue 20 report's.
    "t3-0-50x50-0pct-wheeled-R20": (8, "proven"),
    "t3-1-50x50-10pct-wheeled-R20": (7, "proven"),
    "t3-2-50x50-20pct-wheeled-R20": (6, "proven"),
    "t3-3-50x50-0pct-quadruped-err20-R30": (19, "found (bound 17)"),
    "t3-4-50x50-10pct-quadruped-err20-R30": (18, "found (bound 16)"),
    "t3-6-50x50-0pct-40kJ-R30": (17, "found (bound 16)"),
    "t3-7-50x50-20pct-40kJ-R30": (14, "found (bound 13)"),
    "t4-0-500m-10pct-quadruped-err70": (19, "an independent heuristic's plan; also its bound (issue 20)"),
    "t4-1-500m-0pct-quadruped-err70": (22, "found (bound 21)"),
    "t4-2-500m-10pct-quadruped-err20": (6, "proven"),
    "t4-3-500m-0pct-quadruped-err20": (6, "proven"),
    "t4-4-500m-10pct-40kJ-err70": (13, "found (bound 12)"),
    "t4-5-500m-0pct-40kJ-err70": (14, "proven"),
    "t4-6-500m-10pct-20kJ-err70": (37, "found (bound 33)"),
    "t4-7-500m-0pct-20kJ-err20": (11, "proven"),
}
"""t3-5 is left out: no fleet of at most its 20 available robots works (proven)."""


def family_tight() -> list[Case]:
    """Every T3 and T4 instance with ``available`` set to the smallest fleet known to work
    (issue 20, target 1): the user who has exactly the minimum fleet."""
    tight = []
    for case in family_t3() + family_t4():
        if case.name not in KNOWN_FLEETS:
            continue
        size, known = KNOWN_FLEETS[case.name]
        doc = {**case.scenario, "fleet": {**case.scenario["fleet"], "available": size}}
        doc["name"] = f"tt-{case.name}-avail{size}"
        tight.append(Case("TT", doc["name"], doc, f"available {size}: {known}"))
    return tight


EH_SOURCES = ("t4-0-", "t4-4-", "t4-6-")
"""The energy-bound T4 instances the EH family plans under the other energy horizons."""


def family_energy_horizon() -> list[Case]:
    """T4's energy-bound instances (quadrupeds, 40 kJ and 20 kJ wheeled, 10 % obstacles) with
    robots recalled at completion or powered down after their last move (issue 20's energy
    horizon), at their TRT of 1800 s and, for the quadrupeds, at 3600 s, where the paper's
    convention leaves no plan for any fleet."""
    out = []
    for case in family_t4():
        if not case.name.startswith(EH_SOURCES):
            continue
        trts = (1800, 3600) if case.name.startswith("t4-0-") else (1800,)
        for trt in trts:
            for horizon in ("completion", "last_move"):
                name = f"eh-{case.name}-trt{trt}-{horizon}"
                doc = {
                    **case.scenario,
                    "name": name,
                    "target_response_time_s": trt,
                    "energy_horizon": horizon,
                }
                out.append(Case("EH", name, doc, f"{case.name} at TRT {trt} s, energy_horizon {horizon}"))
    return out


K1_SEED = 10_000
"""The obstacle draw of the 1 km cases (10 % of the cells, as T4's)."""


def family_1km() -> list[Case]:
    """Issue 20's target 5: 1 km x 1 km at 10 m cells (100 x 100, 10 % blocked, about 9,000 free
    cells). Quadrupeds, TRT 1800 s, ERR 0.7, from the south-west corner and from the four corners;
    wheeled robots with a 40 kJ battery, TRT 3600 s, ERR 0.5, from the corner."""
    corners = [(0, 0), (99, 0), (0, 99), (99, 99)]
    specs: list[tuple[str, str | dict[str, Any], int, float, list[tuple[int, int]]]] = [
        ("quadruped-corner", "quadruped", 180, 0.7, corners[:1]),
        ("quadruped-4-corners", "quadruped", 180, 0.7, corners),
        ("40kJ-corner", small_battery_j(40_000), 360, 0.5, corners[:1]),
    ]
    out = []
    for label, profile, instants, err, starts in specs:
        rng = random.Random(K1_SEED)
        blocked = [b for b in random_blocked(100, 100, 0.1, (0, 0), rng) if tuple(b) not in starts]
        name = f"k1-1km-10pct-{label}"
        doc = scenario(
            name,
            100,
            100,
            instants=instants,
            start=starts[0],
            blocked=blocked,
            profile=profile,
            exploration_rate=err,
            available=100,
            epoch_given=False,
        )
        if len(starts) > 1:
            del doc["start"]
            doc["launch_points"] = [
                {"x_m": CELL_M * c + CELL_M / 2, "y_m": CELL_M * r + CELL_M / 2, "name": f"corner {i + 1}"}
                for i, (c, r) in enumerate(starts)
            ]
        out.append(Case("K1", name, doc, ""))
    return out


def cases() -> list[Case]:
    return (
        family_t1()
        + family_t2()
        + family_t3()
        + family_t4()
        + family_tight()
        + family_energy_horizon()
        + family_1km()
    )
