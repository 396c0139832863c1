"""The energy model of eq. 8, in joules.

The paper's eq. 8 subtracts powers (watts) once per epoch; sarplan multiplies each by the epoch
length ``epoch_s``. For robot r and transition t -> t+1 from cell c to cell c':

    b[r, t+1] = b[r, t] - (P_RX + P_idle) * epoch_s
                        - [c' != c] * P_motion(v) * epoch_s * (sqrt(2) if diagonal else 1)
                        - [c' not explored at t] * (P_SEN + P_TX(c')) * epoch_s

P_TX(c') = P_TX * (max(d, d0) / d0) ** n, d the distance from the cell centre to the base
station, when a base station is given; otherwise P_TX. Battery starts at B_max, stays >= 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.planner.grid import Grid
from app.planner.profiles import EnergyProfile


@dataclass(frozen=True)
class EnergyModel:
    battery_j: float
    fixed_j: float
    """(P_RX + P_idle) * epoch_s, drawn on every transition."""
    move_straight_j: float
    """P_motion(v) * epoch_s for a move to a side neighbour."""
    explore_j: list[float]
    """(P_SEN + P_TX(c')) * epoch_s for entering unexplored cell c' (by cell index)."""

    @property
    def move_diagonal_j(self) -> float:
        return self.move_straight_j * math.sqrt(2.0)

    def move_j(self, grid: Grid, i: int, j: int) -> float:
        if i == j:
            return 0.0
        return self.move_diagonal_j if grid.is_diagonal(i, j) else self.move_straight_j


def tx_power_w(
    profile: EnergyProfile,
    centre_m: tuple[float, float],
    base_station_m: tuple[float, float] | None,
    reference_distance_m: float,
    path_loss_exponent: float,
) -> float:
    """P_TX at a cell: constant, or growing with distance to the base station."""
    if base_station_m is None:
        return profile.tx_w
    d = math.dist(centre_m, base_station_m)
    ratio: float = max(d, reference_distance_m) / reference_distance_m
    return profile.tx_w * math.pow(ratio, path_loss_exponent)


def build_energy_model(
    profile: EnergyProfile,
    grid: Grid,
    speed_mps: float,
    epoch_s: float,
    base_station_m: tuple[float, float] | None,
    reference_distance_m: float = 50.0,
    path_loss_exponent: float = 2.0,
) -> EnergyModel:
    explore = [
        (
            profile.sensing_w
            + tx_power_w(profile, grid.centre_m(i), base_station_m, reference_distance_m, path_loss_exponent)
        )
        * epoch_s
        for i in range(grid.free_count)
    ]
    return EnergyModel(
        battery_j=profile.battery_j,
        fixed_j=(profile.rx_w + profile.idle_w) * epoch_s,
        move_straight_j=profile.motion_w(speed_mps) * epoch_s,
        explore_j=explore,
    )


@dataclass(frozen=True)
class Replay:
    """The energy model and exploration applied to joint paths (our check on every solve)."""

    explored_by_instant: list[int]
    battery_j: list[list[float]]
    """battery_j[r][t]"""
    first_explorations: list[int]
    """Per robot: cells it entered while unexplored (sensing paid)."""


def explored_sets(paths: list[list[int]]) -> list[set[int]]:
    """Cells explored by each instant (eqs. 4-6): the union of all visits up to it."""
    sets: list[set[int]] = []
    seen: set[int] = set()
    for t in range(len(paths[0])):
        seen |= {path[t] for path in paths}
        sets.append(set(seen))
    return sets


def replay(grid: Grid, energy: EnergyModel, paths: list[list[int]]) -> Replay:
    """Apply eqs. 4-6 and 8 to joint paths (paths[r][t] = cell index at instant t)."""
    n = len(paths[0])
    explored = {paths[0][0]}
    counts = [len(explored)]
    battery = [[energy.battery_j] for _ in paths]
    firsts = [0] * len(paths)
    for t in range(n - 1):
        entered: set[int] = set()
        for r, path in enumerate(paths):
            c, c2 = path[t], path[t + 1]
            cost = energy.fixed_j + energy.move_j(grid, c, c2)
            if c2 not in explored:
                cost += energy.explore_j[c2]
                firsts[r] += 1
            entered.add(c2)
            battery[r].append(battery[r][-1] - cost)
        explored |= entered
        counts.append(len(explored))
    return Replay(counts, battery, firsts)
