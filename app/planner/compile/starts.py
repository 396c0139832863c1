"""Where each robot of a constructive plan starts, when it may start at several launch points.

A heuristic (the exact models choose starts themselves): each launch point gets a share of the
robots in proportion to its *region*, the free cells nearer to it than to any other launch point
(by moves; ties to the earlier point), then one at a time to the point most short of its share
(then the larger region), within every ``max_robots``. Robots with one
possible start (one launch point, or a robot already in the field) start there.
"""

from __future__ import annotations

from collections import deque

from app.planner.compile.instance import Instance
from app.planner.compile.robots import Robot
from app.planner.types.errors import PlannerError


def launch_regions(instance: Instance) -> list[int]:
    """Free cells nearest to each launch point (multi-source breadth-first search, ties to the
    earlier launch point); cells no launch point reaches belong to none."""
    grid = instance.grid
    owner = [-1] * grid.free_count
    queue: deque[int] = deque()
    for i, point in enumerate(instance.launch):
        if owner[point.cell] < 0:
            owner[point.cell] = i
            queue.append(point.cell)
    while queue:
        c = queue.popleft()
        for j in grid.neighbours[c]:
            if owner[j] < 0:
                owner[j] = owner[c]
                queue.append(j)
    sizes = [0] * len(instance.launch)
    for o in owner:
        if o >= 0:
            sizes[o] += 1
    return sizes


def launch_shares(instance: Instance, robots: int) -> list[int]:
    """How many of ``robots`` robots start at each launch point (see the module docstring)."""
    points = instance.launch
    room = [robots if p.max_robots is None else p.max_robots for p in points]
    if sum(room) < robots:
        raise PlannerError(f"{robots} robots do not fit the launch points' max_robots")
    sizes = launch_regions(instance)
    total = sum(sizes) or 1
    exact = [robots * size / total for size in sizes]
    shares = [min(int(x), r) for x, r in zip(exact, room, strict=True)]
    while sum(shares) < robots:  # one at a time: the most short of its share, then the larger region
        i = max(
            (i for i in range(len(points)) if shares[i] < room[i]),
            key=lambda i: (exact[i] - shares[i], sizes[i], -i),
        )
        shares[i] += 1
    return shares


def assign_starts(instance: Instance, team: tuple[Robot, ...]) -> list[int]:
    """The start cell of each robot of ``team``."""
    launch_cells = {p.cell for p in instance.launch}
    movable = [r for r, robot in enumerate(team) if len(robot.starts) > 1]
    starts = [robot.starts[0] for robot in team]
    if not movable:
        return starts
    if any(set(team[r].starts) != launch_cells for r in movable):
        raise PlannerError("a robot with several starts must be able to start at every launch point")
    shares = launch_shares(instance, len(movable))
    cells = [p.cell for i, p in enumerate(instance.launch) for _ in range(shares[i])]
    # Interleave kinds over the launch points: robot i of the team takes the i-th slot of a
    # round-robin over the points, so that no point gets only one kind.
    slots = sorted(range(len(cells)), key=lambda s: (_rank_in_point(cells, s), s))
    for r, slot in zip(movable, slots, strict=True):
        starts[r] = cells[slot]
    return starts


def _rank_in_point(cells: list[int], slot: int) -> int:
    """How many earlier slots share this slot's launch cell."""
    return sum(1 for s in range(slot) if cells[s] == cells[slot])
