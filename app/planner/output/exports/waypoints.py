"""The plan as waypoints for a ROS 2 Nav2 waypoint follower (YAML): per robot, its poses in the
form of the ``nav2_msgs/action/FollowWaypoints`` goal (``geometry_msgs/PoseStamped[] poses``).

Frame ``map`` is the plan's local frame (README "Conventions"): metres, origin at the area's
south-west corner (for a polygon area, the south-west corner of its bounding box in the
azimuthal-equidistant projection centred on it), x east, y north, z up (0: the plan is 2D). With
a georeferenced area the document gives that origin's lon/lat.

There is a pose per instant, at the centre of the robot's cell, so the poses line up with
``times_s`` (and ``times`` with a start_time); a robot that waits repeats its pose. Each pose
faces the next waypoint the robot moves to (a yaw about z as a unit quaternion); after its last
move it keeps the heading of that move, and a robot that never moves faces east (yaw 0).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import yaml

from app.planner.compile.grid import local_geometry
from app.planner.output.geojson import profile_name
from app.planner.types.paths import RobotPlan
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario
from app.planner.types.timebase import iso8601

FRAME_ID = "map"
_HEADER = """\
# sarplan: Nav2 waypoints (nav2_msgs/action/FollowWaypoints goal poses), one list per robot.
# frame_id "map" is the plan's local frame: metres, origin at the area's south-west corner,
# x east, y north, z up; one pose per instant (times_s), each facing the next waypoint.
"""


def headings(robot: RobotPlan) -> list[float]:
    """The yaw [rad, counterclockwise from east] of each pose (see the module docstring)."""
    points = [(p.x_m, p.y_m) for p in robot.path]
    moves = [
        math.atan2(y2 - y, x2 - x) if (x2, y2) != (x, y) else None
        for (x, y), (x2, y2) in itertools.pairwise(points)
    ]
    ahead: list[float | None] = [None] * len(points)
    following: float | None = None
    for i in range(len(moves) - 1, -1, -1):
        following = moves[i] if moves[i] is not None else following
        ahead[i] = following
    yaws = []
    last_move = 0.0
    for i, next_move in enumerate(ahead):
        arrival = moves[i - 1] if i > 0 else None
        last_move = arrival if arrival is not None else last_move
        yaws.append(next_move if next_move is not None else last_move)
    return yaws


def _pose(x: float, y: float, yaw: float) -> dict[str, Any]:
    # A yaw about z as a unit quaternion (cos(pi/2) is written 0, not 6e-17).
    z, w = (0.0 if abs(v) < 1e-12 else v for v in (math.sin(yaw / 2), math.cos(yaw / 2)))
    return {
        "header": {"frame_id": FRAME_ID},
        "pose": {"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": z, "w": w}},
    }


def _robot(plan: Plan, robot: RobotPlan) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "robot_id": robot.robot_id,
        "profile": robot.profile or profile_name(plan),
        "launch_point": robot.launch_point,
        "times_s": [p.time_s for p in robot.path],
    }
    if plan.start_time is not None:
        entry["times"] = [p.time for p in robot.path]
    entry["poses"] = [_pose(p.x_m, p.y_m, yaw) for p, yaw in zip(robot.path, headings(robot), strict=True)]
    return entry


def render(plan: Plan, scenario: Scenario) -> str:
    """The YAML document (any scenario: the poses are in the local frame)."""
    _, _, frame = local_geometry(scenario)
    origin = None
    if frame is not None:
        lon, lat = frame.to_lonlat(0.0, 0.0)
        origin = {"lon": lon, "lat": lat}
    document = {
        "scenario": plan.scenario_name,
        "frame_id": FRAME_ID,
        "frame": "local, in metres: origin at the south-west corner of the area, x east, y north, z up",
        "origin": origin,
        "start_time": iso8601(plan.start_time) if plan.start_time is not None else None,
        "epoch_s": plan.grid.epoch_s,
        "robots": [_robot(plan, robot) for robot in plan.robots],
    }
    return _HEADER + yaml.safe_dump(
        document, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100
    )
