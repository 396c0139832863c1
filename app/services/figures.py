"""A mission's figures: their names and media types (drawn once and stored by
:mod:`app.services.documents`)."""

from __future__ import annotations

# Not re-exported by app.planner: importing matplotlib costs every planner import half a second.
from app.planner.output.figures import FIGURE_FORMATS, FIGURE_NAMES
from app.services.errors import NotFoundError

FIGURE_FILES = tuple(f"{name}.{fmt}" for name in FIGURE_NAMES for fmt in FIGURE_FORMATS)
"""Every figure a mission has, as the file name its URL ends with."""


def figure_media_type(filename: str) -> str:
    """The media type of figure ``filename`` (``explored.svg``); NotFoundError naming the
    figures there are if it is none of them."""
    name, _, fmt = filename.rpartition(".")
    if name not in FIGURE_NAMES or fmt not in FIGURE_FORMATS:
        raise NotFoundError(
            f"no figure {filename!r}; a mission's figures are {', '.join(FIGURE_FILES[:-1])} "
            f"and {FIGURE_FILES[-1]}"
        )
    return FIGURE_FORMATS[fmt]
