"""Reading a JSON request body: the one function every route that takes a body calls.

In order, each failure a problem document of its own:

1. ``Content-Type`` must be ``application/json`` (415). Parameters are allowed, but a charset
   other than UTF-8 is not (RFC 8259 sec. 8.1: JSON exchanged between systems is UTF-8). The
   structured-syntax suffix ``application/*+json`` is refused too: such a type names a format
   with its own meaning (``merge-patch+json`` is a patch, ``problem+json`` an error), and our
   bodies are plain scenario and profile documents, so accepting those would claim semantics we
   do not implement. Forms and ``text/plain`` (what a foreign web page can send without a CORS
   preflight) are refused here.
2. At most ``settings.max_body_bytes`` (413): a ``Content-Length`` above it is refused before a
   byte is read, and the stream is counted as it arrives, so a body without (or lying about) its
   length is dropped as soon as it passes the limit, never buffered whole.
3. Well-formed JSON (400, :class:`MalformedRequestError`): UTF-8, syntax, nesting no deeper than
   ``settings.max_json_depth`` (counted before parsing, so ``json`` never recurses deeply),
   integers of at most :data:`MAX_INTEGER_DIGITS` digits and finite numbers only (``NaN``,
   ``Infinity`` and ``1e999`` are not JSON numbers a scenario can use).

What the document means (a scenario, a profile) is checked afterwards by the planner (422).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from starlette.requests import Request

from app.config import Settings
from app.services.errors import MalformedRequestError, PayloadTooLargeError, UnsupportedMediaTypeError

JSON = "application/json"
# No field of a scenario or profile needs more than an int64 (19 digits); 100 digits keep every
# int -> float conversion finite and stay far below Python's own limit (4,300 digits).
MAX_INTEGER_DIGITS = 100

# A JSON string (escapes included; an unterminated one runs to the end), or one bracket.
_STRING_OR_BRACKET = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]', re.DOTALL)


def check_json_media_type(content_type: str | None) -> None:
    """Raise :class:`UnsupportedMediaTypeError` unless ``content_type`` is JSON in UTF-8."""
    if not content_type:
        raise UnsupportedMediaTypeError(f"send the body as {JSON} (no Content-Type was given)")
    media_type, *params = (part.strip() for part in content_type.split(";"))
    if media_type.lower() != JSON:
        raise UnsupportedMediaTypeError(f"send the body as {JSON}, not {media_type or '(empty)'}")
    for param in params:
        name, _, value = param.partition("=")
        charset = value.strip().strip('"').lower()
        if name.strip().lower() == "charset" and charset not in ("utf-8", "utf8"):
            raise UnsupportedMediaTypeError(f"send the body in UTF-8, not charset {charset or '(empty)'}")


async def read_body(request: Request, max_bytes: int) -> bytes:
    """The raw body, at most ``max_bytes`` of it (else :class:`PayloadTooLargeError`)."""
    too_large = PayloadTooLargeError(f"the body exceeds this service's limit of {max_bytes} bytes")
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > max_bytes:
        raise too_large
    chunks: list[bytes] = []
    received = 0
    async for chunk in request.stream():
        received += len(chunk)
        if received > max_bytes:
            raise too_large
        chunks.append(chunk)
    return b"".join(chunks)


def json_depth_exceeds(text: str, max_depth: int) -> bool:
    """Whether arrays and objects nest deeper than ``max_depth`` (brackets inside strings do not
    count). Linear in the text, no recursion, and it stops at the first bracket too deep."""
    depth = 0
    for match in _STRING_OR_BRACKET.finditer(text):
        token = match.group()
        if token in "[{":
            depth += 1
            if depth > max_depth:
                return True
        elif token in "]}":
            depth -= 1
    return False


def _constant(name: str) -> Any:
    raise MalformedRequestError(f"the body is not valid JSON: {name} is not a JSON number")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise MalformedRequestError(f"the body is not valid JSON: the number {text} is out of range")
    return value


def _int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INTEGER_DIGITS:
        raise MalformedRequestError(
            f"the body is not valid JSON: an integer of {len(text.lstrip('-'))} digits is longer "
            f"than the {MAX_INTEGER_DIGITS} digits accepted"
        )
    return int(text)


def parse_json(raw: bytes, max_depth: int) -> Any:
    """Parse ``raw`` as strict JSON (see the module docstring), or raise :class:`MalformedRequestError`."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MalformedRequestError(f"the body is not UTF-8: {exc.reason} at byte {exc.start}") from None
    if json_depth_exceeds(text, max_depth):
        raise MalformedRequestError(
            f"the body nests arrays and objects deeper than the {max_depth} levels accepted"
        )
    try:
        return json.loads(text, parse_constant=_constant, parse_float=_float, parse_int=_int)
    except json.JSONDecodeError as exc:
        raise MalformedRequestError(f"the body is not valid JSON: {exc}") from None


async def read_json_body(request: Request, settings: Settings) -> Any:
    """The request's JSON body, checked in the order of the module docstring (415, 413, 400)."""
    check_json_media_type(request.headers.get("content-type"))
    return parse_json(await read_body(request, settings.max_body_bytes), settings.max_json_depth)
