"""Differential tests: the planner against the exhaustive oracle on random tiny scenarios.

Each seed draws a scenario of at most 10 free cells and 8 instants with values that are not binary
fractions: cell sizes and speeds such as 0.1 m and 0.7 m/s (epoch 1/7 s), explicit epochs such as
0.3 s, TRTs that are sometimes an exact multiple of the epoch and sometimes the float nearest to
one (whose decimal is a little above or below it), starts on a cell's south-west corner (where a
float ``x / s`` can round into the cell to the west), ragged area edges, and an obstacle rectangle
whose edge passes exactly through a cell centre. Fleets of 1-3 robots, 4- or 8-connectivity, inline
energy profiles whose battery sometimes allows an exact number of exploring moves (and sometimes a
hair less), now and then a base station or a built-in profile.

For every seed the planner's answer must equal the oracle's (:mod:`tests.planner.oracle`, an
independent exhaustive search written from the specification): the grid's counts, the fleet size,
proven minimal, the minimal completion (proven optimal), or a proven infeasibility with the largest
explorable fraction; and every plan must pass the invariant checks of
:mod:`tests.planner.invariants`. A failure names its seed; the scenario JSON is in the message.
"""

from __future__ import annotations

import json
import math
import os
import random
from fractions import Fraction
from functools import cache
from itertools import pairwise
from typing import Any

import pytest

from app.planner import Plan, parse_scenario, plan_mission
from tests.planner.budgets import proving
from tests.planner.invariants import check_plan, check_trials_monotone
from tests.planner.oracle import Cell, OracleAnswer, build_spec, solve_exhaustively

# 60 seeds by default; for a wider sweep set SARPLAN_DIFFERENTIAL_SEEDS (e.g. 2000).
SEEDS = range(int(os.environ.get("SARPLAN_DIFFERENTIAL_SEEDS", "60")))
FORMULATIONS = ("default", "paper")

CELL_SIZES = (0.1, 0.3, 0.7, 1.1, 2.9, 7.0, 100.0)
SPEEDS = (0.3, 0.6, 0.7, 1.1, 1.3, 1.5, 2.9)
EPOCHS = (0.1, 0.3, 0.7, 1.1, 2.9, 13.3)
RATES = (0.3, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9, 1.0)
MAX_FREE = 10
# Batteries of at least 2 J. The plan rounds batteries and energy_used_j to 1e-6 J each, so
# battery[0] - battery[-1] and energy_used_j may differ by 1e-6 J, which is exactly the invariant
# checks' absolute tolerance 1e-6 x max(1 J, capacity) when the capacity is below 1 J (seed 687 of
# an earlier generator: 0.031034 against 0.031035000000000035).
BATTERY_FLOOR_J = Fraction(2)
MAX_INSTANTS = 8
# (cols, rows) of the bounding grid: at most 12 cells, at most MAX_FREE of them left free.
SHAPES = ((2, 1), (3, 1), (4, 1), (5, 1), (6, 1), (2, 2), (3, 2), (4, 2), (5, 2), (3, 3), (4, 3), (6, 2))


def dec(value: float) -> Fraction:
    return Fraction(repr(value))


def written(value: Fraction) -> float:
    """The float whose decimal (repr) is exactly ``value``."""
    out = float(value)
    assert dec(out) == value, f"{value} cannot be written exactly ({out!r})"
    return out


def _is_decimal(value: Fraction) -> bool:
    d = value.denominator
    for p in (2, 5):
        while d % p == 0:
            d //= p
    return d == 1


def _motion_w(points: list[list[float]], speed: Fraction) -> Fraction:
    """Piecewise linear through (0, 0) and the points, extrapolated along the last segment."""
    pts = [(Fraction(0), Fraction(0)), *sorted((dec(s), dec(p)) for s, p in points)]
    for (s0, p0), (s1, p1) in pairwise(pts):
        if speed <= s1:
            return p0 + (p1 - p0) * (speed - s0) / (s1 - s0)
    (s0, p0), (s1, p1) = pts[-2], pts[-1]
    return p1 + (p1 - p0) * (speed - s1) / (s1 - s0)


def _choose_trt(rng: random.Random, epoch: Fraction, k: int) -> tuple[float, str]:
    """A TRT of about ``k`` epochs, and how it was chosen: exactly k' epochs (k' within one of k)
    when that is a decimal, else the float nearest k epochs (whose decimal may be just below, so
    that N = k - 1), else a point strictly between k and k + 1 epochs."""
    exact_ks = [j for j in (k - 1, k, k + 1) if 2 <= j <= MAX_INSTANTS and _is_decimal(j * epoch)]
    mode = rng.random()
    if exact_ks and mode < 0.5:
        j = rng.choice(exact_ks)
        return written(j * epoch), f"exactly {j} epochs"
    if mode < 0.8:
        return float(k * epoch), f"the float nearest {k} epochs"
    return float((k + Fraction(rng.choice((1, 2, 3)), 4)) * epoch), f"between {k} and {k + 1} epochs"


def _reachable(free: list[Cell], start: Cell, connectivity: int) -> set[Cell]:
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if connectivity == 8:
        steps += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    cells, seen, todo = set(free), {start}, [start]
    while todo:
        c, r = todo.pop()
        for dc, dr in steps:
            nxt = (c + dc, r + dr)
            if nxt in cells and nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def random_scenario(seed: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """A random tiny scenario and what the generator built into it (free cells, N)."""
    rng = random.Random(seed)
    while True:
        cols, rows = rng.choice(SHAPES)
        s_f = rng.choice(CELL_SIZES)
        s = dec(s_f)
        speed_f = rng.choice(SPEEDS)
        epoch_f = rng.choice(EPOCHS) if rng.random() < 0.3 else None
        epoch = dec(epoch_f) if epoch_f is not None else s / dec(speed_f)

        # Area: whole cells, or a ragged east/north edge. (cols - 1/2) s puts the last column's
        # centre on the closed edge (free); (cols - 3/4) s leaves that column outside the area.
        ragged_x = rng.random() < 0.25
        width = (
            (cols - (Fraction(1, 2) if rng.random() < 0.5 else Fraction(3, 4))) * s if ragged_x else cols * s
        )
        height = rows * s if rng.random() < 0.8 else (rows - Fraction(1, 2)) * s
        in_area = {
            (c, r)
            for c in range(cols)
            for r in range(rows)
            if (c + Fraction(1, 2)) * s <= width and (r + Fraction(1, 2)) * s <= height
        }
        cells = sorted(in_area, key=lambda cr: (cr[1], cr[0]))
        # One obstacle rectangle with an edge exactly through a cell's centre, covering that cell.
        obstacles: list[dict[str, float]] = []
        covered: set[tuple[int, int]] = set()
        if len(cells) > 2 and rng.random() < 0.3:
            c, r = rng.choice(cells[1:])
            half = s / 2
            if rng.random() < 0.5:  # [centre, east side] x [south side, centre]
                x0, y0, w, h = (c + Fraction(1, 2)) * s, r * s, half, half
            else:  # [west side, centre] x [centre, north side]
                x0, y0, w, h = c * s, (r + Fraction(1, 2)) * s, half, half
            obstacles.append(
                {"x_m": written(x0), "y_m": written(y0), "width_m": written(w), "height_m": written(h)}
            )
            covered.add((c, r))
        candidates = [cell for cell in cells if cell not in covered]
        blocked = [cell for cell in candidates[1:] if rng.random() < 0.2]
        free = [cell for cell in candidates if cell not in blocked]
        excess = len(free) - MAX_FREE
        if excess > 0:
            extra = rng.sample(free[1:], excess)
            blocked += extra
            free = [cell for cell in free if cell not in extra]
        if len(free) < 2:
            continue

        # The horizon: about what r robots need for K cells (one new cell each per transition at
        # most), so that time decides between fleet sizes.
        err = rng.choice(RATES)
        k_cells = math.ceil(dec(err) * len(free))
        available = rng.randint(1, 3)
        r = available if rng.random() < 0.5 else rng.randint(1, available)
        k = min(MAX_INSTANTS, max(2, 1 + -(-(k_cells - 1) // r) + rng.choice((-1, 0, 1, 1, 2))))
        trt, trt_how = _choose_trt(rng, epoch, k)
        n = math.floor(dec(trt) / epoch)
        if not 2 <= n <= MAX_INSTANTS:
            continue

        # Start: default (lowest (row, col) free cell), or a point in a free cell, often its
        # south-west corner (col s, row s): exactly on the boundary with the cells west and south.
        if rng.random() < 0.25:
            start = None
            start_cell = free[0]
        else:
            start_cell = rng.choice(free)
            fx, fy = rng.choice(((0, 0), (0, 0), (Fraction(1, 2), Fraction(1, 2)), (Fraction(9, 10), 0)))
            start = {
                "x_m": written((start_cell[0] + fx) * s),
                "y_m": written((start_cell[1] + fy) * s),
            }
        # Mostly connected grids: cells the robots cannot reach make the oracle's search for the
        # most explorable cells slow (its counting bound does not see them), so keep a few only.
        connectivity = rng.choice((4, 8))
        if len(_reachable(free, start_cell, connectivity)) < len(free) and rng.random() < 0.8:
            continue
        break

    base_station = None
    if rng.random() < 0.15:
        base_station = {
            "x_m": written(rng.choice((0, cols)) * s),
            "y_m": written(rng.choice((0, rows)) * s),
            "reference_distance_m": written(s),
        }

    profile: str | dict[str, Any]
    if rng.random() < 0.15 and epoch_f is None and speed_f <= 2.0:
        profile = rng.choice(("wheeled", "quadruped"))
        battery_how = "built-in"
    else:
        # Powers of tens of watts: with epochs of 1/29 s the energies are still joules, well
        # above the plan's micro-joule output rounding (see BATTERY_FLOOR_J).
        rx_w, idle_w = rng.choice(((3.3, 0.7), (11.1, 7.3), (2.5, 0.5)))
        tx_w = rng.choice((7.7, 13.3))
        sensing_w = rng.choice((11.1, 29.9, 3.3))
        motion = rng.choice(([[1.0, 9.9]], [[0.5, 7.7], [2.0, 31.1]], [[1.5, 23.3]]))
        fixed = (dec(rx_w) + dec(idle_w)) * epoch
        move = _motion_w(motion, dec(speed_f)) * epoch
        explore = (dec(sensing_w) + dec(tx_w)) * epoch  # without a base station
        mode = rng.random()
        if mode < 0.3:
            battery = 1.0e6
            battery_how = "ample"
        else:
            # Enough for the fixed draw of the whole horizon plus m straight exploring moves,
            # exactly (the battery ends at 0 J), or a hair less, or a little more.
            # m near what a fleet of r robots needs for K cells (at most one new cell each per
            # transition), so that the battery decides between fleet sizes.
            m = min(n - 1, max(min(1, k_cells - 1), -(-(k_cells - 1) // r) + rng.choice((-1, 0, 0, 1))))
            need = fixed * (n - 1) + m * (move + explore)
            tweak = rng.choice(("exact", "exact", "hair less", "quarter move more"))
            if tweak == "hair less":
                need -= need / 10_000
            elif tweak == "quarter move more":
                need += (move + explore) / 4
            battery = float(max(need, BATTERY_FLOOR_J))
            battery_how = f"{m} exploring moves, {tweak}"
        profile = {
            "name": "awkward",
            "rx_w": rx_w,
            "tx_w": tx_w,
            "sensing_w": sensing_w,
            "idle_w": idle_w,
            "motion_w_at_mps": motion,
            "battery_j": battery,
            "max_speed_mps": 3.0,
        }

    data: dict[str, Any] = {
        "name": f"differential-{seed}",
        "area": {"width_m": written(width), "height_m": written(height)},
        "cell_size_m": s_f,
        "speed_mps": speed_f,
        "exploration_rate": err,
        "target_response_time_s": trt,
        "fleet": {"profile": profile, "available": available},
        "connectivity": connectivity,
        "blocked_cells": [list(cell) for cell in blocked],
        "obstacles": obstacles,
        # Generous: the cases end with a proof long before it, so the clock never decides.
        "solver": {"time_limit_s": 300},
    }
    if epoch_f is not None:
        data["epoch_s"] = epoch_f
    if start is not None:
        data["start"] = start
    if base_station is not None:
        data["base_station"] = base_station
    built = {
        "free_cells": len(free),
        "start": start_cell,
        "instants": n,
        "required_cells": math.ceil(dec(err) * len(free)),
        "epoch": epoch,
        "trt": trt_how,
        "battery": battery_how,
    }
    return data, built


def _assert_same_answer(plan: Plan, oracle: OracleAnswer, where: str) -> None:
    got = (plan.grid.free_cells, plan.grid.required_cells, plan.grid.instants)
    want = (oracle.free_cells, oracle.required_cells, oracle.instants)
    assert got == want, f"grid (free, K, N) {got} != oracle {want}\n{where}"
    if oracle.fleet_size is not None:
        assert (plan.status, plan.fleet_size, plan.completion_epochs) == (
            "optimal",
            oracle.fleet_size,
            oracle.completion_epochs,
        ), (
            f"oracle: fleet {oracle.fleet_size}, completion {oracle.completion_epochs}; "
            f"{plan.message}\n{where}"
        )
        assert plan.feasible and plan.optimal and plan.fleet_size_proven_minimal, where
    else:
        assert (plan.status, plan.fleet_size) == ("infeasible", None), (
            f"oracle: infeasible, {oracle.max_explored_cells_with_all} cells at most; {plan.message}\n{where}"
        )
        assert plan.max_explorable_fraction is not None, where
        explorable = round(plan.max_explorable_fraction * oracle.free_cells)
        assert explorable == oracle.max_explored_cells_with_all, (
            f"max explorable {explorable} cells, oracle {oracle.max_explored_cells_with_all}; "
            f"{plan.message}\n{where}"
        )


def test_generator_covers_the_intended_cases() -> None:
    """The seeds do reach the cases this file is for (so a change of the generator shows)."""
    drawn = [random_scenario(seed) for seed in SEEDS]
    hows = [built["trt"] for _, built in drawn]
    assert sum(h.startswith("exactly") for h in hows) >= 5
    assert sum(h.startswith("the float nearest") for h in hows) >= 5
    assert sum(not _is_decimal(built["epoch"]) for _, built in drawn) >= 10
    assert sum("exploring moves" in built["battery"] for _, built in drawn) >= 10
    assert sum(bool(data["obstacles"]) for data, _ in drawn) >= 5
    assert {data["connectivity"] for data, _ in drawn} == {4, 8}
    assert {data["fleet"]["available"] for data, _ in drawn} == {1, 2, 3}
    corner_starts = [
        data
        for data, built in drawn
        if "start" in data
        and dec(data["start"]["x_m"]) == built["start"][0] * dec(data["cell_size_m"])
        and built["start"][0] > 0
    ]
    assert len(corner_starts) >= 5


@cache
def _oracle(seed: int) -> OracleAnswer:
    return solve_exhaustively(random_scenario(seed)[0])


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("seed", SEEDS)
def test_planner_matches_oracle_on_random_tiny_scenarios(seed: int, formulation: str) -> None:
    data, built = random_scenario(seed)
    data["solver"]["formulation"] = formulation
    where = f"seed {seed} ({built['trt']}; battery {built['battery']}), scenario:\n{json.dumps(data)}"
    spec = build_spec(data)
    # The generator's own bookkeeping agrees with the oracle's grid and time base.
    assert (len(spec.grid.free), spec.grid.start, spec.instants, spec.required_cells) == (
        built["free_cells"],
        built["start"],
        built["instants"],
        built["required_cells"],
    ), where
    assert spec.epoch_exact == built["epoch"], where
    oracle = _oracle(seed)
    plan = plan_mission(parse_scenario(proving(data)))
    check_plan(plan, data)
    check_trials_monotone(plan)
    _assert_same_answer(plan, oracle, where)
