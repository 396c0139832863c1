"""The service's own errors, in the one hierarchy rooted at :class:`SarplanError`.

They carry no HTTP code either: ``app/api/errors.py`` maps every class to a status.
"""

from __future__ import annotations

import re

from app.planner.types.errors import SarplanError


class NotFoundError(SarplanError):
    title = "Not found"


class ConflictError(SarplanError):
    """The request contradicts the resource's state (read-only profile, profile in use, ...)."""

    title = "Conflict"


class RetryLater(SarplanError):
    """Asking again after ``retry_after_s`` seconds may succeed (sent as Retry-After).

    ``None``: the wait cannot be computed (a dependency is down, work is unfinished), so the
    answer sends the service's one Retry-After for those, ``SARPLAN_RETRY_AFTER_S``."""

    def __init__(self, detail: str, retry_after_s: int | None = None) -> None:
        super().__init__(detail)
        self.retry_after_s = retry_after_s


class NotReadyError(ConflictError, RetryLater):
    """The resource will exist later."""

    title = "Not ready yet"


class IdempotencyKeyReusedError(SarplanError):
    """An Idempotency-Key was sent again with a different request body."""

    title = "Idempotency-Key reused with a different request"


class InputError(SarplanError):
    """An error about one input, which the problem document names in ``errors``: a field of the
    JSON body (``pointer``, RFC 6901) or a path, query or header parameter (``parameter``)."""

    def __init__(
        self, detail: str, *, reason: str, pointer: str | None = None, parameter: str | None = None
    ) -> None:
        super().__init__(detail)
        self.reason = reason
        self.pointer = pointer
        self.parameter = parameter


class InvalidCursorError(InputError):
    """A ``?cursor=`` this service did not issue (or cannot read back)."""

    title = "Invalid cursor"

    def __init__(self, cursor: str, reason: str) -> None:
        super().__init__(
            f"cursor {cursor!r} is not one this service issued: {reason}", reason=reason, parameter="cursor"
        )


class ServiceUnavailableError(RetryLater):
    """A dependency is down for now (sent with the service's Retry-After unless one is given)."""

    title = "Service unavailable"


class DatabaseUnavailableError(ServiceUnavailableError):
    title = "Database unavailable"


class BrokerUnavailableError(ServiceUnavailableError):
    title = "Task broker unavailable"


class UnauthorizedError(SarplanError):
    """No API key, or one that is unknown or revoked (sent with ``WWW-Authenticate: Bearer``)."""

    title = "Unauthorized"


class InvalidKeyError(UnauthorizedError):
    """A key was sent but is malformed, unknown or revoked (RFC 6750 ``error="invalid_token"``)."""


class ForbiddenError(SarplanError):
    """The key is valid but its role may not do this."""

    title = "Forbidden"


class QuotaExceededError(RetryLater):
    """A key's request rate or a tenant's active missions are over their limit."""

    title = "Quota exceeded"


class MalformedRequestError(SarplanError):
    """The body cannot be read as JSON at all (syntax, nesting too deep, a number too long)."""

    title = "Malformed request"


class InvalidHostError(SarplanError):
    """The request has no ``Host``, more than one, or one that is no host name (RFC 9112 sec. 3.2)."""

    title = "Invalid Host header"


class MisdirectedRequestError(SarplanError):
    """The request's ``Host`` is not a name this service answers to (``SARPLAN_ALLOWED_HOSTS``;
    while open, its loopback names): a DNS-rebinding page, or a name to be listed."""

    title = "Misdirected request"


class UnstorableTextError(InputError, MalformedRequestError):
    """Text that the database cannot store (``app.db.text``) in the path, the query, a header or
    the body."""

    title = "Text that cannot be stored"


class PayloadTooLargeError(SarplanError):
    title = "Request body too large"


class UnsupportedMediaTypeError(SarplanError):
    title = "Unsupported media type"


class NotAcceptableError(SarplanError):
    title = "Not acceptable"


class WorkerLostError(SarplanError):
    """A mission's worker died (or hit its hard time limit) on every attempt."""

    title = "Worker lost"


class PlanningTimeLimitError(SarplanError):
    """The fleet search used up the mission's planning budget."""

    title = "Planning time limit exceeded"


class InternalError(SarplanError):
    title = "Internal error"


def problem_type(error: SarplanError) -> str:
    """A stable URI naming the kind of problem, derived from the error's class name:
    ``InvalidScenarioError`` -> ``urn:sarplan:problem:invalid-scenario``."""
    name = type(error).__name__.removesuffix("Error")
    slug = re.sub(r"(?<!^)(?=[A-Z])", "-", name).lower()
    return f"urn:sarplan:problem:{slug}"


def problem_document(error: SarplanError) -> dict[str, object]:
    """The parts of a problem document that do not depend on HTTP (stored on failed missions)."""
    return {"type": problem_type(error), "title": error.title, "detail": error.detail}


EncodedError = tuple[type, tuple[object, ...], dict[str, object]]
"""A SarplanError as (class, args, attributes): what crosses a process boundary (a pickled
exception is rebuilt by calling its class with its args, which several classes do not take)."""


def encode_error(error: SarplanError) -> EncodedError:
    """``error`` for another process (:func:`decode_error` there)."""
    return (type(error), error.args, dict(error.__dict__))


def decode_error(value: object, where: str) -> SarplanError:
    """The error :func:`encode_error` made, rebuilt without calling its class's ``__init__``;
    anything else (not a SarplanError's encoding) is an :class:`InternalError` naming ``where``."""
    if not (isinstance(value, tuple) and len(value) == 3):
        return InternalError(f"{where} answered with {value!r}")
    cls, args, attributes = value
    if not (isinstance(cls, type) and issubclass(cls, SarplanError)):
        return InternalError(f"{where} answered with {cls!r}")
    error: SarplanError = cls.__new__(cls)
    Exception.__init__(error, *args)
    error.__dict__.update(attributes)
    return error
