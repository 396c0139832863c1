"""Figure responses (SVG and PNG) shared by the mission and study figure routes.

A figure is drawn from a finished plan or study, which never changes: it may be kept a day
(``private``: it is the tenant's), across releases that might draw it differently. Its strong
ETag and the 304 on ``If-None-Match`` come from :class:`app.api.http.ConditionalGet`, as for
every 200 GET.
"""

from __future__ import annotations

from fastapi import Response

IMAGE_MEDIA_TYPES = {"svg": "image/svg+xml", "png": "image/png"}
"""The figure formats (as the planner's figure_style.FIGURE_FORMATS; the routes do not import
matplotlib)."""
IMMUTABLE = "private, max-age=86400, immutable"


def image(content: bytes, fmt: str) -> Response:
    return Response(content, media_type=IMAGE_MEDIA_TYPES[fmt], headers={"Cache-Control": IMMUTABLE})


def image_responses(fmt: str) -> dict[int | str, dict[str, object]]:
    """The OpenAPI 200 of a figure route in ``fmt``."""
    schema = {"type": "string"} if fmt == "svg" else {"type": "string", "format": "binary"}
    return {
        200: {
            "description": f"The figure as {fmt.upper()}",
            "content": {IMAGE_MEDIA_TYPES[fmt]: {"schema": schema}},
        }
    }
