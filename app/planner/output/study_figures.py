"""Figures of a study (issue 11): the fleet size against each varied parameter, and the
explored-% curves of each point (the paper's Figs. 3 and 4).

Pure: a :class:`StudyTable` in, a matplotlib :class:`Figure` (to inspect) or SVG/PNG bytes out
(:func:`app.planner.output.figure_style.render`, deterministic). The figures read only the table,
so the service and the command line draw the same figures from the same table.

- ``fleet_size-<key>``: x the key's values (a combined key's first path; numbers on a numeric
  axis, anything else as categories), y the point's fleet size; one line per profile and per
  combination of the other varied keys. A size not proven minimal is a hollow marker; an
  infeasible point (no fleet up to TFS meets the target) is an ``x`` on the dotted line above
  the largest size; points without a plan yet are left out (the subtitle counts them).
- ``curves``: one panel per point, explored % by epoch, one line per fleet size of ``curves``: the
  plan found solid, the proven upper bound thin and dashed where it is above it, ERR dotted.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from pydantic import JsonValue

from app.planner.output.figure_style import (
    FIGURE_FORMATS,
    GRID_COLOUR,
    LABEL_PT,
    LEGEND_PT,
    NOTE_COLOUR,
    PNG_DPI,
    REFERENCE_COLOUR,
    SIZE_IN,
    TICK_PT,
    TITLE_PT,
    new_figure,
    note,
    render,
    series_style,
    style_axes,
)
from app.planner.types.study import PROFILE_KEY, StudyRow, StudyTable, is_number, key_paths

__all__ = [
    "CURVES",
    "FIGURE_FORMATS",
    "FLEET_SIZE_PREFIX",
    "MAX_CURVE_PANELS",
    "curves_figure",
    "fleet_size_figure",
    "render",
    "study_figure",
]

FLEET_SIZE_PREFIX = "fleet_size-"
CURVES = "curves"
MAX_CURVE_PANELS = 36
"""Panels of the curves figure at most (the first points; the table has every curve)."""
PANEL_IN = (4.2, 3.0)
PANEL_TITLE_CHARS = 48
AXIS_LABEL_CHARS = 72
INFEASIBLE_MARKER = "x"
BOUND_STYLE: dict[str, Any] = {"linestyle": (0, (3, 2)), "linewidth": 1.0, "alpha": 0.9}


def study_figure(table: StudyTable, name: str) -> Figure:
    """The figure ``name`` of the study (one of ``table.figures``; KeyError otherwise)."""
    if name not in table.figures:
        raise KeyError(name)
    if name == CURVES:
        return curves_figure(table)
    return fleet_size_figure(table, _key_of(table, name))


def _key_of(table: StudyTable, name: str) -> str:
    first = name.removeprefix(FLEET_SIZE_PREFIX)
    return next(key for key in table.parameters if ".".join(key_paths(key)[0]) == first)


def _axis_value(key: str, value: JsonValue) -> JsonValue:
    return value[0] if len(key_paths(key)) > 1 and isinstance(value, list) else value


def _text(value: JsonValue) -> str:
    if isinstance(value, list):
        return ", ".join(_text(v) for v in value)
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return str(value) if not isinstance(value, dict) else str(value.get("name", value))


def _axis_label(key: str) -> str:
    paths = key.split(",")
    return paths[0] if len(paths) == 1 else f"{paths[0]} (with {', '.join(paths[1:])})"


def _group_label(row: StudyRow, others: Sequence[str], by_profile: bool) -> str:
    parts = [row.profile] if by_profile else []
    parts += [_assigned(key, row.parameters[key]) for key in others]
    return ", ".join(parts) or "fleet size"


ALIASES = {"exploration_rate": "ERR", "target_response_time_s": "TRT [s]", "fleet.available": "TFS"}
"""The paper's names of the parameters most studies vary (legends and panel titles)."""


def _short(key: str) -> str:
    """A key in few words: each path's paper name, else its last field."""
    return ", ".join(ALIASES.get(".".join(path), path[-1]) for path in key_paths(key))


def _title_key(key: str) -> str:
    """A key in a title: its first path, and how many more a combined key sets."""
    paths = key.split(",")
    return paths[0] if len(paths) == 1 else f"{paths[0]} (and {len(paths) - 1} more)"


def _assigned(key: str, value: JsonValue) -> str:
    """``name = value`` of each path the key sets."""
    paths = key_paths(key)
    if len(paths) == 1 or not isinstance(value, list):
        return f"{_short(key)} = {_text(value)}"
    return ", ".join(f"{_short('.'.join(path))} = {_text(v)}" for path, v in zip(paths, value, strict=True))


def fleet_size_figure(table: StudyTable, key: str) -> Figure:
    """Fleet size against ``key`` (see the module docstring)."""
    others = [k for k in table.parameters if k not in (key, PROFILE_KEY)]
    values = _values_in_order(table.rows, key)
    numeric = all(is_number(v) for v in values) and len({float(v) for v in values}) == len(values)  # type: ignore[arg-type]
    position = {_canonical(v): (float(v) if numeric else float(i)) for i, v in enumerate(values)}  # type: ignore[arg-type]
    groups: dict[str, list[StudyRow]] = {}
    for row in table.rows:
        groups.setdefault(_group_label(row, others, by_profile=key != PROFILE_KEY), []).append(row)
    planned = [r for r in table.rows if r.plan_status is not None]
    top = max((r.fleet_size for r in planned if r.fleet_size is not None), default=0) + 1
    figure = new_figure()
    axes = figure.add_subplot()
    style_axes(
        axes,
        title=f"{table.name}: fleet size against {_title_key(key)}",
        subtitle=f"{len(planned)} of {len(table.rows)} points planned; hollow: not proven minimal; "
        f"x: infeasible",
        xlabel=textwrap.fill(_axis_label(key), AXIS_LABEL_CHARS),
        ylabel="fleet size [robots]",
    )
    for i, (label, rows) in enumerate(groups.items()):
        x_of = {row.index: position[_canonical(_axis_value(key, row.parameters[key]))] for row in rows}
        _fleet_size_series(axes, i, label, rows, x_of, top, len(values))
    axes.axhline(top, color=NOTE_COLOUR, linestyle=":", linewidth=0.9, zorder=1.5)
    axes.set_ylim(0, top + 0.6)
    axes.yaxis.set_major_locator(MaxNLocator(integer=True))
    if not numeric:
        axes.set_xticks([position[_canonical(v)] for v in values], [_text(v) for v in values])
        axes.set_xlim(-0.5, len(values) - 0.5)
    _fleet_size_legend(axes, top)
    if not planned:
        note(axes, "no point planned yet")
    return figure


def _fleet_size_series(
    axes: Axes, i: int, label: str, rows: list[StudyRow], x_of: dict[int, float], top: int, points: int
) -> None:
    """One line's points: feasible ones joined (hollow where not proven minimal), infeasible ones
    as an ``x`` at ``top``; points without a plan are left out."""
    # Markers shrink from one line to the next, so that lines with equal values stay visible.
    style = {**series_style(i, points), "markersize": max(4.0, 9.5 - 1.5 * i)}
    done = sorted((r for r in rows if r.plan_status is not None), key=lambda r: x_of[r.index])
    feasible = [r for r in done if r.fleet_size is not None]
    axes.plot(
        [x_of[r.index] for r in feasible],
        [_size(r) for r in feasible],
        label=label,
        gid=f"{label}|feasible",
        **style,
    )
    hollow = [r for r in feasible if not r.fleet_size_proven_minimal]
    axes.plot(
        [x_of[r.index] for r in hollow],
        [_size(r) for r in hollow],
        linestyle="none",
        marker=style["marker"],
        markersize=style["markersize"],
        markerfacecolor="white",
        markeredgecolor=style["color"],
        markeredgewidth=1.4,
        gid=f"{label}|not proven",
        label="_hollow",
    )
    infeasible = [r for r in done if r.fleet_size is None]
    axes.plot(
        [x_of[r.index] for r in infeasible],
        [top] * len(infeasible),
        linestyle="none",
        marker=INFEASIBLE_MARKER,
        markersize=max(5.0, 11.0 - 2 * i),
        markeredgewidth=2,
        color=style["color"],
        gid=f"{label}|infeasible",
        label="_infeasible",
    )


def _fleet_size_legend(axes: Axes, top: int) -> None:
    """The lines, then what a hollow marker and an ``x`` mean, outside the axes on the right."""
    handles, labels = axes.get_legend_handles_labels()
    handles += [
        Line2D([], [], linestyle="none", marker="o", markerfacecolor="white", markeredgecolor=NOTE_COLOUR),
        Line2D([], [], linestyle="none", marker=INFEASIBLE_MARKER, color=NOTE_COLOUR, markeredgewidth=2),
    ]
    labels += ["not proven minimal", f"infeasible (drawn at {top})"]
    axes.legend(
        handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=LEGEND_PT, frameon=False
    )


def _size(row: StudyRow) -> int:
    assert row.fleet_size is not None
    return row.fleet_size


def _canonical(value: JsonValue) -> str:
    return repr(value)


def _values_in_order(rows: Sequence[StudyRow], key: str) -> list[JsonValue]:
    """The key's axis values, each once, in the order of the points (the order of ``vary``)."""
    seen: dict[str, JsonValue] = {}
    for row in rows:
        value = _axis_value(key, row.parameters[key])
        seen.setdefault(_canonical(value), value)
    return list(seen.values())


def _x(position: dict[str, float], key: str, row: StudyRow) -> float:
    return position[_canonical(_axis_value(key, row.parameters[key]))]


def _panel_title(row: StudyRow, parameters: Sequence[str]) -> str:
    """``#index profile`` and the point's other values, wrapped to fit a panel."""
    others = [_assigned(k, row.parameters[k]) for k in parameters if k != PROFILE_KEY]
    return textwrap.fill(", ".join([f"#{row.index} {row.profile}", *others]), PANEL_TITLE_CHARS)


def curves_figure(table: StudyTable) -> Figure:
    """Explored % by epoch at each point with curves (see the module docstring)."""
    rows = [r for r in table.rows if r.curves]
    shown = rows[:MAX_CURVE_PANELS]
    if not shown:
        figure = new_figure()
        axes = figure.add_subplot()
        style_axes(
            axes,
            title=f"{table.name}: explored area by epoch",
            subtitle=f"0 of {len(table.rows)} points have curves",
            xlabel="epochs since deployment",
            ylabel="explored [% of free cells]",
        )
        note(axes, "no curves yet")
        return figure
    cols = 1 if len(shown) == 1 else 2 if len(shown) <= 4 else 3 if len(shown) <= 9 else 4
    grid_rows = math.ceil(len(shown) / cols)
    width = max(SIZE_IN[0], cols * PANEL_IN[0])
    figure = Figure(figsize=(width, grid_rows * PANEL_IN[1] + 1.3), dpi=PNG_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    sizes = table.curve_fleet_sizes or []
    subtitle = f"{len(rows)} of {len(table.rows)} points have curves"
    if len(rows) > len(shown):
        subtitle += f"; the first {len(shown)} are drawn"
    figure.suptitle(
        f"{table.name}: explored area by epoch ({subtitle})", fontsize=TITLE_PT, fontweight="bold"
    )
    axes_grid = figure.subplots(grid_rows, cols, squeeze=False, sharey=True)
    for n, axes in enumerate(axes_grid.flat):
        if n >= len(shown):
            axes.set_visible(False)
            continue
        _curve_panel(axes, shown[n], table.parameters, sizes)
        if n + cols >= len(shown):  # nothing drawn below: label this panel's axis
            axes.set_xlabel("epochs since deployment", fontsize=LABEL_PT - 1)
    figure.supylabel("explored [% of free cells]", fontsize=LABEL_PT)
    handles = [
        Line2D(
            [], [], **{**series_style(j, 2), "linestyle": "-"}, label=f"{size} robot{'s' if size > 1 else ''}"
        )
        for j, size in enumerate(sizes)
    ]
    handles += [
        Line2D([], [], color=NOTE_COLOUR, **BOUND_STYLE, label="proven upper bound (where above)"),
        Line2D([], [], color=REFERENCE_COLOUR, linestyle=":", linewidth=1.0, label="ERR"),
    ]
    figure.legend(
        handles=handles,
        loc="outside lower center",
        ncols=min(len(handles), 6),
        fontsize=LEGEND_PT,
        frameon=False,
    )
    return figure


def _curve_panel(axes: Axes, row: StudyRow, parameters: Sequence[str], sizes: Sequence[int]) -> None:
    assert row.curves is not None
    axes.set_title(_panel_title(row, parameters), fontsize=LEGEND_PT + 0.5)
    axes.tick_params(labelsize=TICK_PT - 1)
    axes.grid(True, color=GRID_COLOUR, linewidth=0.7)
    axes.set_axisbelow(True)
    for side in ("top", "right"):
        axes.spines[side].set_visible(False)
    for curve in row.curves:
        j = sizes.index(curve.fleet_size) if curve.fleet_size in sizes else len(sizes)
        style = {**series_style(j, len(curve.values)), "linestyle": "-"}
        epochs = [v.instant - 1 for v in curve.values]
        found = [v.explored_percent for v in curve.values]
        axes.plot(epochs, found, gid=f"found|{curve.fleet_size}", **style)
        if not curve.proven:
            bound = [v.upper_bound_percent for v in curve.values]
            axes.plot(epochs, bound, color=style["color"], gid=f"bound|{curve.fleet_size}", **BOUND_STYLE)
    if row.exploration_rate is not None:
        axes.axhline(
            row.exploration_rate * 100, color=REFERENCE_COLOUR, linestyle=":", linewidth=1.0, zorder=1.5
        )
    axes.set_ylim(0, 103)
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))
