"""Figures of a plan: the explored area per epoch against ERR and TRT, and each robot's battery.

Pure: a :class:`Plan` in, a matplotlib :class:`Figure` (to inspect) or SVG/PNG bytes out. The
figures read only what the plan carries. Times are seconds since deployment (README
"Conventions": instant i at (i - 1) epoch_s; a replan's instants start at its ``elapsed_s``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

from app.planner.output.figure_style import (
    FIGURE_FORMATS,
    LEGEND_PT,
    NOTE_COLOUR,
    OKABE_ITO,
    REFERENCE_COLOUR,
    SERIES_COLOURS,
    new_figure,
    note,
    render,
    series_style,
    style_axes,
)
from app.planner.types.plan import Plan
from app.planner.types.profiles import EnergyProfile

__all__ = ["FIGURE_FORMATS", "FIGURE_NAMES", "battery_figure", "explored_figure", "render_figure"]

FIGURE_NAMES = ("explored", "battery")
MANY_ROBOTS = 10
"""Above this many robots the battery figure draws thin lines coloured by profile, and its
legend counts robots per profile instead of naming each."""
TIME_LABEL = "time since deployment [s]"
NO_PLAN = "no plan"
REFERENCE_ZORDER = 1.5
"""Target and capacity lines go under the plan's lines (2), over the grid."""


def _start_s(plan: Plan) -> float:
    """The time of the plan's first instant: 0, or a replan's ``elapsed_s``."""
    return plan.replan.elapsed_s if plan.replan is not None else 0.0


def _scaled(factor: float) -> Callable[[ArrayLike], ArrayLike]:
    return lambda values: np.multiply(values, factor)


def _time_axis(axes: Axes, plan: Plan) -> None:
    """x from the first instant to TRT (or the last instant, if later), with epochs on top."""
    start = _start_s(plan)
    end = max(plan.target_response_time_s, plan.grid.horizon_s, start)
    pad = 0.02 * (end - start) or plan.grid.epoch_s
    axes.set_xlim(start - pad, end + pad)
    epoch = plan.grid.epoch_s
    top = axes.secondary_xaxis("top", functions=(_scaled(1 / epoch), _scaled(epoch)))
    top.xaxis.set_major_locator(MaxNLocator(integer=True))
    top.set_xlabel("epochs since deployment", fontsize=LEGEND_PT, color=NOTE_COLOUR)
    top.tick_params(labelsize=LEGEND_PT, colors=NOTE_COLOUR)


def _trt_line(axes: Axes, plan: Plan, colour: str, linewidth: float) -> None:
    """The vertical TRT line (gid "trt"), under the plan's lines."""
    trt = plan.target_response_time_s
    axes.axvline(
        trt,
        gid="trt",
        label=f"TRT {trt:g} s",
        color=colour,
        linestyle="-.",
        linewidth=linewidth,
        zorder=REFERENCE_ZORDER,
    )


def _robots(count: int) -> str:
    return f"{count} robot" if count == 1 else f"{count} robots"


def _ids(ids: list[int]) -> str:
    return f"robot {ids[0]}" if len(ids) == 1 else f"robots {', '.join(map(str, ids))}"


def _what(plan: Plan) -> str:
    """The plan in a few words: the subtitle of its figures."""
    replan = ""
    epochs = f"{plan.completion_epochs} epochs"
    if plan.replan is not None:
        parts = [f"replan from {plan.replan.elapsed_s:g} s"]
        parts += [
            f"{change} {_ids(ids)}"
            for change, ids in (("lost", plan.replan.lost), ("added", plan.replan.added))
            if ids
        ]
        replan = ", ".join(parts) + ": "
        epochs += " after the replan"
    if plan.feasible:
        what = (
            f"{_robots(plan.fleet_size or len(plan.robots))}, completion {plan.completion_s:g} s "
            f"({epochs}), {plan.status}"
        )
    elif plan.robots:
        what = (
            f"{plan.status}: best effort of {_robots(len(plan.robots))} explores {plan.explored_fraction:.0%}"
        )
        bound = plan.max_explorable_fraction_upper_bound
        if bound is not None and bound > plan.explored_fraction:
            what += f" (at most {bound:.0%} is proven)"
    else:
        what = f"{plan.status}: {NO_PLAN}"
    return replan + what


def explored_figure(plan: Plan) -> Figure:
    """Explored % of the free cells at each instant (``plan.timeline``), a horizontal line at
    ERR, a vertical line at TRT and, for a feasible plan, its completion instant (the first at
    which K = ``grid.required_cells`` cells are explored, eqs. 7 and 9)."""
    figure = new_figure()
    axes = figure.add_subplot()
    style_axes(
        axes,
        title=f"{plan.scenario_name}: explored area",
        subtitle=_what(plan),
        xlabel=TIME_LABEL,
        ylabel="explored [% of free cells]",
    )
    _time_axis(axes, plan)
    axes.set_ylim(-3, 103)
    axes.set_yticks(range(0, 101, 20))
    times = [point.time_s for point in plan.timeline]
    percents = [100 * point.explored_fraction for point in plan.timeline]
    if plan.timeline:
        label = "explored" if plan.feasible else "explored (best effort)"
        axes.plot(times, percents, gid="explored", label=label, **series_style(0, len(times)))
    else:
        note(axes, NO_PLAN)
    err = 100 * plan.exploration_rate
    axes.axhline(
        err,
        gid="err",
        label=f"ERR {err:g}%",
        color=REFERENCE_COLOUR,
        linestyle="--",
        linewidth=1.2,
        zorder=REFERENCE_ZORDER,
    )
    _trt_line(axes, plan, REFERENCE_COLOUR, 1.2)
    reached = [p for p in plan.timeline if p.explored_cells >= plan.grid.required_cells]
    if plan.feasible and plan.completion_s is not None and reached:
        axes.plot(
            [plan.completion_s],
            [100 * reached[0].explored_fraction],
            gid="completion",
            label=f"completion {plan.completion_s:g} s",
            linestyle="none",
            marker="*",
            markersize=15,
            color=OKABE_ITO["vermillion"],
            markeredgecolor=REFERENCE_COLOUR,
            markeredgewidth=0.8,
            zorder=3,
        )
    axes.legend(loc="best", fontsize=LEGEND_PT, framealpha=0.95)
    return figure


def _profiles(plan: Plan) -> dict[str, EnergyProfile]:
    """The plan's profiles by name (plans stored before mixed fleets carry only ``profile``)."""
    profiles = {p.name: p for p in plan.profiles}
    if plan.profile is not None:
        profiles.setdefault(plan.profile.name, plan.profile)
    return profiles


def _robot_profile(plan: Plan, profile: str | None) -> str:
    """A robot's profile name (absent from plans stored before mixes: the fleet's one)."""
    if profile is not None:
        return profile
    return plan.profile.name if plan.profile is not None else plan.profiles[0].name


def _lowest_battery(plan: Plan, robot_profiles: list[str]) -> str:
    """Which robot's battery gets lowest, and how low (a battery only drains: eq. 8)."""
    profiles = _profiles(plan)
    joules, robot_id, profile = min(
        (min(robot.battery_j), robot.robot_id, name)
        for robot, name in zip(plan.robots, robot_profiles, strict=True)
    )
    share = joules / profiles[profile].battery_j
    amount = f"{joules / 1000:.3g} kJ" if joules >= 1000 else f"{joules:.3g} J"
    percent = "<0.1%" if 0 < share < 0.001 else f"{share:.1%}"
    return f"lowest battery {amount} ({percent} of capacity), robot {robot_id}"


def _robot_lines(axes: Axes, plan: Plan, robot_profiles: list[str], shown: list[str]) -> None:
    """One line per robot: its own style and name up to :data:`MANY_ROBOTS`, beyond that thin
    lines in its profile's colour, the legend counting the robots of each profile."""
    many = len(plan.robots) > MANY_ROBOTS
    counts = Counter(robot_profiles)
    labelled: set[str] = set()
    for index, (robot, profile) in enumerate(zip(plan.robots, robot_profiles, strict=True)):
        times = [point.time_s for point in robot.path]
        kilojoules = [b / 1000 for b in robot.battery_j]
        if many:
            colour = SERIES_COLOURS[shown.index(profile) % len(SERIES_COLOURS)]
            label = f"{counts[profile]} robots ({profile})" if profile not in labelled else "_nolegend_"
            labelled.add(profile)
            style: dict[str, Any] = {"color": colour, "linewidth": 0.8, "alpha": 0.7}
        else:
            label = f"robot {robot.robot_id} ({profile})"
            style = series_style(index, len(times))
        axes.plot(times, kilojoules, gid=f"robot-{robot.robot_id}", label=label, **style)


CAPACITY_DASHES = ((0, (6, 3)), (0, (2, 2)), (0, (8, 2, 2, 2)))


def battery_figure(plan: Plan) -> Figure:
    """Each robot's battery [kJ] at each instant of its path (eq. 8), a dashed line at the
    capacity of each profile the robots have (every profile of the fleet when none is sent) and
    a vertical line at TRT."""
    figure = new_figure()
    axes = figure.add_subplot()
    profiles = _profiles(plan)
    robot_profiles = [_robot_profile(plan, robot.profile) for robot in plan.robots]
    shown = [name for name in profiles if name in robot_profiles] or list(profiles)
    subtitle = _what(plan)
    if plan.robots:
        subtitle += "\n" + _lowest_battery(plan, robot_profiles)
    style_axes(
        axes,
        title=f"{plan.scenario_name}: battery per robot",
        subtitle=subtitle,
        xlabel=TIME_LABEL,
        ylabel="battery [kJ]",
    )
    _time_axis(axes, plan)
    _robot_lines(axes, plan, robot_profiles, shown)
    for index, name in enumerate(shown):
        capacity_kj = profiles[name].battery_j / 1000
        axes.axhline(
            capacity_kj,
            gid=f"capacity-{name}",
            label=f"{name} capacity {capacity_kj:g} kJ",
            color=REFERENCE_COLOUR,
            linestyle=CAPACITY_DASHES[index % len(CAPACITY_DASHES)],
            linewidth=1.2,
            zorder=REFERENCE_ZORDER,
        )
    _trt_line(axes, plan, NOTE_COLOUR, 1.0)
    axes.set_ylim(0, 1.08 * max((profiles[name].battery_j for name in shown), default=1000.0) / 1000)
    if not plan.robots:
        note(axes, NO_PLAN)
    entries = len(axes.get_legend_handles_labels()[1])
    axes.legend(loc="best", fontsize=LEGEND_PT, framealpha=0.95, ncols=1 if entries <= 6 else 2)
    return figure


_FIGURES: dict[str, Callable[[Plan], Figure]] = {"explored": explored_figure, "battery": battery_figure}


def render_figure(plan: Plan, name: str, fmt: str) -> bytes:
    """Figure ``name`` (one of :data:`FIGURE_NAMES`) of the plan, as ``fmt`` (a key of
    :data:`FIGURE_FORMATS`): the same bytes for the same plan."""
    if name not in _FIGURES:
        raise ValueError(f"unknown figure {name!r}; the figures are {', '.join(FIGURE_NAMES)}")
    figure = _FIGURES[name](plan)
    return render(figure, fmt)
