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

    def transition_j(self, grid: Grid, i: int, j: int, explores: bool, fixed: bool = True) -> float:
        """Eq. 8: the energy of one transition from cell i to cell j, which ``explores`` (j was
        not explored at the previous instant): the fixed draw (unless not ``fixed``: past the
        robot's energy horizon, :mod:`app.planner.compile.horizon`), the motion, the sensing and
        transmission. The one place the sum of eq. 8 is written."""
        cost = (self.fixed_j if fixed else 0.0) + self.move_j(grid, i, j)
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
    power of the exact squared ratio is taken in floating point. The definition, one cell at a
    time; :func:`tx_ratios` computes the same for every cell at once."""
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


@dataclass(frozen=True)
class TxRatios:
    """(max(d, d0) / d0) ** n of every free cell, exact, as integers: cell c's ratio is
    ``numerators[c] / denominators[c]`` (the factor of P_TX in :func:`tx_power_w`)."""

    numerators: list[int]
    denominators: list[int]


def tx_ratios(
    grid: Grid, base_station_m: tuple[float, float], reference_distance_m: float, path_loss_exponent: float
) -> TxRatios:
    """The ratios of :func:`tx_power_w` for every free cell, once for every fleet entry.

    The same exact values in integer arithmetic: every coordinate is a multiple of 1 / L, L the
    least common denominator of the cell size, the base station's position and d0, so squared
    distances are integers over one denominator L^2 and an even n's ratio is an integer over
    one denominator. (Fractions cell by cell took about 50 us a cell, 4 s for 10,000 cells and
    8 fleet entries.)"""
    s = exact(grid.cell_size_m)
    bx, by = (exact(v) for v in base_station_m)
    d0 = exact(reference_distance_m)
    scale = math.lcm(2 * s.denominator, bx.denominator, by.denominator, d0.denominator)

    def scaled(value: Fraction) -> int:
        return value.numerator * (scale // value.denominator)

    # Centre (i + 1/2) s of column or row i, less the station's coordinate, times L.
    step, bxs, bys = scaled(s / 2), scaled(bx), scaled(by)
    dx2 = {c: ((2 * c + 1) * step - bxs) ** 2 for c in {c for c, _ in grid.cells}}
    dy2 = {r: ((2 * r + 1) * step - bys) ** 2 for r in {r for _, r in grid.cells}}
    d0_2 = scaled(d0) ** 2
    half = exact(path_loss_exponent) / 2
    if half.denominator == 1:
        k = int(half)
        denominator = d0_2**k
        numerators = [max(dx2[c] + dy2[r], d0_2) ** k for c, r in grid.cells]
        return TxRatios(numerators, [denominator] * len(numerators))
    powers = [exact(math.pow(max(dx2[c] + dy2[r], d0_2) / d0_2, float(half))) for c, r in grid.cells]
    return TxRatios([p.numerator for p in powers], [p.denominator for p in powers])


def build_energy_model(
    profile: EnergyProfile,
    grid: Grid,
    speed_mps: float,
    epoch: Fraction,
    ratios: TxRatios | None,
) -> EnergyModel:
    """Per-epoch energies [J] from Table I's powers [W] and the exact epoch (each rounded once).

    Entering cell c costs (P_SEN + P_TX * ratio_c) * epoch_s = a + b * ratio_c, with a and b
    exact and ratio_c from ``ratios`` (None: no base station, ratio 1); the sum is exact and
    rounded once (Python's int / int is correctly rounded, as ``float(Fraction)`` is)."""
    a = exact(profile.sensing_w) * epoch
    b = exact(profile.tx_w) * epoch
    if ratios is None:
        explore = [float(a + b)] * grid.free_count
    else:
        an, ad, bn, bd = a.numerator, a.denominator, b.numerator, b.denominator
        explore = [
            (an * bd * den + bn * ad * num) / (ad * bd * den)
            for num, den in zip(ratios.numerators, ratios.denominators, strict=True)
        ]
    return EnergyModel(
        battery_j=profile.battery_j,
        fixed_j=float((exact(profile.rx_w) + exact(profile.idle_w)) * epoch),
        move_straight_j=joules(profile.motion_w(speed_mps), epoch),
        explore_j=explore,
    )
