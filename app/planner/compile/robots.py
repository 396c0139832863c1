"""Who can be sent and where they start: robot kinds, launch points, and the robots of a trial.

A scenario's fleet compiles to one or more *kinds* (an energy profile, how many may be sent, the
cost of each); its ``start`` or ``launch_points`` compile to *launch points* (a cell, a name, at
most how many robots may start there). The paper's single-profile, single-start fleet is one
kind and one launch point without a limit.

A trial decides a *composition*: how many robots of each kind are sent. Its robots are
:class:`Robot` values, kind by kind in the order of the fleet's entries; each starts at one of its
kind's launch cells with a full battery. A robot already in the field (replanning) has one
start cell, its reported battery and its id, and is in every trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from app.planner.compile.energy import EnergyModel
from app.planner.types.profiles import EnergyProfile

Composition = tuple[int, ...]
"""Robots sent of each kind, in the order of the fleet's entries."""


@dataclass(frozen=True)
class RobotKind:
    """One entry of the fleet."""

    profile: EnergyProfile
    energy: EnergyModel
    available: int
    cost: Fraction
    """The cost of one robot, exact (as written in the scenario)."""
    loc: tuple[str | int, ...]
    """Where the entry is in the scenario (for error messages): ("fleet",) or ("fleet", "mix", i)."""

    @property
    def name(self) -> str:
        return self.profile.name


@dataclass(frozen=True)
class LaunchPoint:
    cell: int
    name: str | None
    max_robots: int | None
    """Most robots that may start here (None: no limit)."""


@dataclass(frozen=True)
class Robot:
    """One robot of a trial."""

    kind: int
    """Index into ``Instance.kinds``."""
    starts: tuple[int, ...]
    """Cells it may start at (a launch point's cell each)."""
    battery_j: float
    """Its battery at the first instant."""
    robot_id: int | None = None
    """A robot already in the field (replanning): its id in the mission it continues."""


def sent_composition(kinds: int, robots: tuple[Robot, ...]) -> Composition:
    """How many robots of each of ``kinds`` kinds a trial sends (robots in the field are not sent)."""
    counts = [0] * kinds
    for robot in robots:
        if robot.robot_id is None:
            counts[robot.kind] += 1
    return tuple(counts)


def composition_cost(kinds: tuple[RobotKind, ...], counts: Composition) -> Fraction:
    return sum((k.cost * n for k, n in zip(kinds, counts, strict=True)), Fraction(0))
