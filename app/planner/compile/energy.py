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
from fractions import Fraction

from app.planner.compile.grid import Grid
from app.planner.types.profiles import EnergyProfile
from app.planner.types.timebase import exact, joules

BATTERY_REL_TOL = 1e-9
"""A battery within this fraction of its capacity below zero counts as zero: float rounding only
(the energies are exact decimals rounded once each; sums of them are not exact)."""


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
        """P_motion(v) * epoch_s for a move from i to j (times sqrt(2) if diagonal; 0 to stay)."""
        if i == j:
            return 0.0
        return self.move_diagonal_j if grid.is_diagonal(i, j) else self.move_straight_j

    def transition_j(self, grid: Grid, i: int, j: int, explores: bool) -> float:
        """Eq. 8: the energy of one transition from cell i to cell j, which ``explores`` (j was
        not explored at the previous instant): the fixed draw, the motion, the sensing and
        transmission. The one place the sum of eq. 8 is written."""
        cost = self.fixed_j + self.move_j(grid, i, j)
        if explores:
            cost += self.explore_j[j]
        return cost


def battery_tolerance_j(energy: EnergyModel) -> float:
    """The rounding slack of every battery check [J] (see ``BATTERY_REL_TOL``)."""
    return BATTERY_REL_TOL * energy.battery_j


def tx_power_w(
    profile: EnergyProfile,
    centre_m: tuple[Fraction, Fraction],
    base_station_m: tuple[float, float] | None,
    reference_distance_m: float,
    path_loss_exponent: float,
) -> Fraction:
    """P_TX at a cell [W]: constant, or growing with distance d to the base station,
    P_TX * (max(d, d0) / d0) ** n = P_TX * (max(d^2, d0^2) / d0^2) ** (n / 2).

    Exact when n is even (the squared distance of exact positions is exact); otherwise the
    power of the exact squared ratio is taken in floating point."""
    tx = exact(profile.tx_w)
    if base_station_m is None:
        return tx
    bx, by = (exact(v) for v in base_station_m)
    d0 = exact(reference_distance_m)
    d2 = (centre_m[0] - bx) ** 2 + (centre_m[1] - by) ** 2
    ratio_sq = max(d2, d0 * d0) / (d0 * d0)
    half = exact(path_loss_exponent) / 2
    if half.denominator == 1:
        return tx * ratio_sq ** int(half)
    return tx * exact(math.pow(float(ratio_sq), float(half)))


def build_energy_model(
    profile: EnergyProfile,
    grid: Grid,
    speed_mps: float,
    epoch: Fraction,
    base_station_m: tuple[float, float] | None,
    reference_distance_m: float = 50.0,
    path_loss_exponent: float = 2.0,
) -> EnergyModel:
    """Per-epoch energies [J] from Table I's powers [W] and the exact epoch (each rounded once)."""
    sensing = exact(profile.sensing_w)
    s = exact(grid.cell_size_m)
    half = Fraction(1, 2)
    if base_station_m is None:
        explore = [float((sensing + exact(profile.tx_w)) * epoch)] * grid.free_count
    else:
        explore = [
            float(
                (
                    sensing
                    + tx_power_w(
                        profile,
                        ((c + half) * s, (r + half) * s),
                        base_station_m,
                        reference_distance_m,
                        path_loss_exponent,
                    )
                )
                * epoch
            )
            for c, r in grid.cells
        ]
    return EnergyModel(
        battery_j=profile.battery_j,
        fixed_j=float((exact(profile.rx_w) + exact(profile.idle_w)) * epoch),
        move_straight_j=joules(profile.motion_w(speed_mps), epoch),
        explore_j=explore,
    )
