"""The house look of sarplan's figures, and their deterministic rendering.

Any figure module (the plan's figures in :mod:`app.planner.output.figures`, later ones too)
builds on this: one size, a colour-blind-safe palette (Okabe & Ito) with a line style and a
marker per series so that series stay apart in greyscale, black for reference lines (targets,
limits), font sizes readable in the PNG as served.

Figures are built with matplotlib's object-oriented API on an Agg canvas, never with pyplot:
pyplot keeps global state and the service renders in threads. Rendering reads two global
rcParams (the SVG id salt and font type); :func:`render` sets them under one lock, so the same
figure gives the same bytes whatever else renders at the time.
"""

from __future__ import annotations

import io
import threading
from typing import Any

import matplotlib
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

FIGURE_FORMATS: dict[str, str] = {"svg": "image/svg+xml", "png": "image/png"}
"""Each format a figure is rendered in, with its media type."""

SIZE_IN = (8.0, 4.5)
PNG_DPI = 150
"""Every figure is 8 x 4.5 in; as PNG, 1200 x 675 pixels."""

OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky blue": "#56B4E9",
    "bluish green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
}
SERIES_COLOURS = tuple(
    OKABE_ITO[name] for name in ("blue", "vermillion", "bluish green", "reddish purple", "orange", "sky blue")
)
"""Series colours, in order: Okabe-Ito without black (kept for reference lines) and yellow (too
light on white for a line)."""
LINE_STYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
REFERENCE_COLOUR = OKABE_ITO["black"]
GRID_COLOUR = "0.88"
NOTE_COLOUR = "0.35"

TITLE_PT = 13.0
SUBTITLE_PT = 10.0
LABEL_PT = 11.0
TICK_PT = 10.0
LEGEND_PT = 9.0
MAX_MARKERS = 20
"""Markers per line at most (a marker every few points on long series)."""

_SVG_SALT = "sarplan"
_RENDER_LOCK = threading.Lock()


def series_style(index: int, points: int) -> dict[str, Any]:
    """Line keywords of the ``index``-th series of ``points`` points: colour, line style and
    marker each cycle at their own length, so the first 24 series differ in all three."""
    return {
        "color": SERIES_COLOURS[index % len(SERIES_COLOURS)],
        "linestyle": LINE_STYLES[index % len(LINE_STYLES)],
        "marker": MARKERS[index % len(MARKERS)],
        "markersize": 5.0,
        "markevery": max(1, -(-points // MAX_MARKERS)),
        "linewidth": 1.8,
    }


def new_figure() -> Figure:
    """An empty figure of the house size on its own Agg canvas (constrained layout, so titles,
    labels and an outside legend fit without clipping at a fixed pixel size)."""
    figure = Figure(figsize=SIZE_IN, dpi=PNG_DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def style_axes(axes: Axes, *, title: str, subtitle: str, xlabel: str, ylabel: str) -> None:
    """Title (the figure's), subtitle (above the axes), labels, grid and spines of the house."""
    figure = axes.get_figure()
    assert isinstance(figure, Figure)
    figure.suptitle(title, fontsize=TITLE_PT, fontweight="bold")
    axes.set_title(subtitle, fontsize=SUBTITLE_PT, color=NOTE_COLOUR)
    axes.set_xlabel(xlabel, fontsize=LABEL_PT)
    axes.set_ylabel(ylabel, fontsize=LABEL_PT)
    axes.tick_params(labelsize=TICK_PT)
    axes.grid(True, color=GRID_COLOUR, linewidth=0.7)
    axes.set_axisbelow(True)
    for side in ("top", "right"):
        axes.spines[side].set_visible(False)


def note(axes: Axes, text: str) -> None:
    """A note in the middle of the axes (``no plan``)."""
    axes.text(
        0.5,
        0.5,
        text,
        transform=axes.transAxes,
        ha="center",
        va="center",
        fontsize=LABEL_PT + 3,
        color=NOTE_COLOUR,
        gid="note",
    )


def render(figure: Figure, fmt: str) -> bytes:
    """The figure as ``fmt`` bytes (a key of :data:`FIGURE_FORMATS`), the same bytes for the
    same figure: no date in the SVG and a fixed salt for its ids, no software tag in the PNG."""
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; the formats are {', '.join(FIGURE_FORMATS)}")
    title = figure.get_suptitle()
    metadata: dict[str, str | None] = (
        {"Date": None, "Title": title} if fmt == "svg" else {"Software": None, "Title": title}
    )
    buffer = io.BytesIO()
    with _RENDER_LOCK, matplotlib.rc_context({"svg.hashsalt": _SVG_SALT, "svg.fonttype": "path"}):
        figure.savefig(buffer, format=fmt, dpi=PNG_DPI, metadata=metadata)
    return buffer.getvalue()
