"""Robots in the field, simulated from a plan: what each one would report at a time, with the
faults an exercise asks for (``sarplan simulate``, issue 21).

A robot follows its path: between two instants it moves in a straight line from one cell
centre to the next, and its charge goes linearly between the plan's (eq. 8, joules) at the
two. Faults and noise:

- **lost at T**: one report with state "lost" at T, then nothing;
- **silent from T**: nothing from T on;
- **drain factor f**: it uses f times the plan's energy: charge = capacity - f * (capacity -
  planned charge), never below 0 (1.3: 30 % faster);
- **noise**: a Gaussian error of ``position_noise_m`` on each coordinate and of
  ``battery_noise`` times the capacity on the charge (within 0 and the capacity), from a seeded
  generator, so a run can be repeated.

When the execution adopts a replan, the robots follow the replan's paths from its first instant
(a robot keeps its id; one the replan adds starts at its launch point).
"""

from __future__ import annotations

import bisect
import itertools
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan


@dataclass(frozen=True)
class Faults:
    lost_at_s: Mapping[int, float] = field(default_factory=dict)
    silent_from_s: Mapping[int, float] = field(default_factory=dict)
    drain_factor: Mapping[int, float] = field(default_factory=dict)
    position_noise_m: float = 0.0
    battery_noise: float = 0.0
    """Standard deviation of the charge's error, as a share of the capacity."""


def _interpolate(times: list[float], values: list[float], t: float) -> float:
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    k = bisect.bisect_right(times, t) - 1
    span = times[k + 1] - times[k]
    w = (t - times[k]) / span if span > 0 else 0.0
    return values[k] + w * (values[k + 1] - values[k])


@dataclass(frozen=True)
class _Track:
    """A robot's path as the series it is interpolated on (built once per path)."""

    robot: RobotPlan
    times: list[float]
    xs: list[float]
    ys: list[float]
    charges: list[float]
    last_arrival_s: float
    """When its last move arrives (it is "exploring" before, "idle" after)."""

    @classmethod
    def of(cls, robot: RobotPlan) -> _Track:
        path = robot.path
        moves = [b.time_s for a, b in itertools.pairwise(path) if (a.col, a.row) != (b.col, b.row)]
        return cls(
            robot=robot,
            times=[p.time_s for p in path],
            xs=[p.x_m for p in path],
            ys=[p.y_m for p in path],
            charges=list(robot.battery_j),
            last_arrival_s=max(moves, default=float("-inf")),
        )


@dataclass
class SimulatedFleet:
    """The fleet of a plan (then of each replan adopted) and its faults."""

    plan: Plan
    capacities_j: Mapping[int, float]
    faults: Faults
    seed: int = 0
    _rng: random.Random = field(init=False)
    _gone: set[int] = field(init=False, default_factory=set)
    _tracks: dict[int, _Track] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    def follow(self, plan: Plan) -> None:
        """Follow an adopted replan from now on."""
        self.plan = plan

    @property
    def end_s(self) -> float:
        """The last instant of the plan followed."""
        return max((r.path[-1].time_s for r in self.plan.robots if r.path), default=0.0)

    def reports_at(self, t_s: float, seq: int) -> list[dict[str, Any]]:
        """Every robot's report at ``t_s`` (with report number ``seq``), as the reports API takes them."""
        out = []
        for robot in self.plan.robots:
            rid = robot.robot_id
            if rid in self._gone or not robot.path or t_s < robot.path[0].time_s - 1e-9:
                continue
            if t_s >= self.faults.silent_from_s.get(rid, float("inf")):
                continue
            lost_at = self.faults.lost_at_s.get(rid)
            report = self._report(robot, t_s, seq)
            if lost_at is not None and t_s >= lost_at:
                self._gone.add(rid)
                report["state"] = "lost"
            out.append(report)
        return out

    def _track(self, robot: RobotPlan) -> _Track:
        track = self._tracks.get(robot.robot_id)
        if track is None or track.robot is not robot:
            track = self._tracks[robot.robot_id] = _Track.of(robot)
        return track

    def _report(self, robot: RobotPlan, t_s: float, seq: int) -> dict[str, Any]:
        track = self._track(robot)
        x = _interpolate(track.times, track.xs, t_s)
        y = _interpolate(track.times, track.ys, t_s)
        planned_j = _interpolate(track.times, track.charges, t_s)
        capacity = self.capacities_j.get(robot.robot_id, max(robot.battery_j))
        factor = self.faults.drain_factor.get(robot.robot_id, 1.0)
        charge = capacity - factor * (capacity - planned_j)
        rng, faults = self._rng, self.faults
        if faults.position_noise_m > 0:
            x += rng.gauss(0.0, faults.position_noise_m)
            y += rng.gauss(0.0, faults.position_noise_m)
        if faults.battery_noise > 0:
            charge += rng.gauss(0.0, faults.battery_noise * capacity)
        charge = min(max(charge, 0.0), capacity)
        moving = t_s < track.last_arrival_s
        return {
            "robot_id": robot.robot_id,
            "seq": seq,
            "t_s": round(t_s, 6),
            "x_m": round(x, 3),
            "y_m": round(y, 3),
            "battery": {"charge_j": math.floor(charge * 1000) / 1000},  # never above the capacity
            "state": "exploring" if moving else "idle",
        }
