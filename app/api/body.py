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
4. Text the database can store (400, :class:`UnstorableTextError`, with a pointer to the
   string or to the object whose member name holds it): JSON's ``\u0000`` and lone-surrogate
   escapes (``\ud800``) decode to strings that PostgreSQL cannot store (``app.db.text``). Raw
   NULs and surrogates cannot reach the parser (control characters must be escaped in JSON, and
   UTF-8 has no surrogates), so only a body with such an escape is walked.

What the document means (a scenario, a profile) is checked afterwards by the planner (422).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from starlette.requests import Request

from app.config import Settings
from app.db.text import unstorable_character
from app.planner import FieldIssue
from app.services.errors import (
    MalformedRequestError,
    PayloadTooLargeError,
    UnstorableTextError,
    UnsupportedMediaTypeError,
)

JSON = "application/json"
# No field of a scenario or profile needs more than an int64 (19 digits); 100 digits keep every
# int -> float conversion finite and stay far below Python's own limit (4,300 digits).
MAX_INTEGER_DIGITS = 100

# A JSON string (escapes included; an unterminated one runs to the end), or one bracket.
_STRING_OR_BRACKET = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]', re.DOTALL)
# A \u escape of NUL or of a surrogate (an escaped backslash before "u" matches too: the walk
# that follows is the check, this only spares it for the bodies that have no such escape).
_UNSTORABLE_ESCAPE = re.compile(r"\\u(?:0000|d[89a-f])", re.IGNORECASE)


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
        document = json.loads(text, parse_constant=_constant, parse_float=_float, parse_int=_int)
    except json.JSONDecodeError as exc:
        raise MalformedRequestError(f"the body is not valid JSON: {exc}") from None
    if _UNSTORABLE_ESCAPE.search(text):
        check_storable(document)
    return document


def _unstorable(loc: tuple[str | int, ...], reason: str) -> UnstorableTextError:
    pointer = FieldIssue(loc, reason).pointer
    return UnstorableTextError(f"{pointer or '(the body)'}: {reason}", reason=reason, pointer=pointer)


def check_storable(document: Any) -> None:
    """Raise :class:`UnstorableTextError` at the first string or member name of ``document`` (in
    document order) that the database cannot store. A member name is reported at the object that
    holds it, so that the pointer itself is always text that can be sent back."""
    stack: list[tuple[tuple[str | int, ...], Any]] = [((), document)]
    while stack:
        loc, node = stack.pop()
        if isinstance(node, str):
            reason = unstorable_character(node)
            if reason is not None:
                raise _unstorable(loc, reason)
        elif isinstance(node, dict):
            for name in node:
                reason = unstorable_character(name)
                if reason is not None:
                    raise _unstorable(loc, f"the member name {name!r}: {reason}")
            stack.extend(((*loc, name), value) for name, value in reversed(node.items()))
        elif isinstance(node, list):
            stack.extend(((*loc, i), value) for i, value in reversed(list(enumerate(node))))


async def read_json_body(request: Request, settings: Settings) -> Any:
    """The request's JSON body, checked in the order of the module docstring (415, 413, 400, 400)."""
    check_json_media_type(request.headers.get("content-type"))
    return parse_json(await read_body(request, settings.max_body_bytes), settings.max_json_depth)
