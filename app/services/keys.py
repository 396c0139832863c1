"""API keys and who a request is: create, list and revoke keys; authenticate a bearer key.

A key is ``sarplan_`` followed by 43 random URL-safe characters (256 bits). Only its sha256 is
stored; its first 16 characters (``prefix``) find its row and name it in listings and logs. The
presented key's hash is compared with the stored one in constant time. 256 random bits need no
slow password hash: nobody can guess a preimage of a stored hash.

With no active key in the database the service runs *open*: every request acts as the tenant
:data:`~app.db.models.DEFAULT_TENANT` with the admin role, but only where the caller allows it
(``open_allowed``: bound to a loopback address, or ``SARPLAN_AUTH=off``).
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy.engine import Engine

from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import DEFAULT_TENANT, ApiKey, Role, utcnow
from app.planner.types.errors import FieldIssue, InvalidScenarioError
from app.services.errors import InvalidKeyError, NotFoundError, UnauthorizedError

KEY_SCHEME = "sarplan_"
PREFIX_LENGTH = 16
TENANT_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
_PREFIX = re.compile(rf"^{KEY_SCHEME}[A-Za-z0-9_-]{{{PREFIX_LENGTH - len(KEY_SCHEME)}}}$")


@dataclass(frozen=True)
class Principal:
    """Who a request acts as."""

    tenant: str
    role: Role
    key_id: int | None
    """None while the service runs open (no key)."""

    def may(self, role: Role) -> bool:
        return self.role.includes(role)

    def bucket(self, client: str) -> str:
        """What the request is counted against (rate, streams): its key, or while the service
        runs open its client's address."""
        return f"key:{self.key_id}" if self.key_id is not None else f"addr:{client}"


@dataclass(frozen=True)
class KeyInfo:
    """A key as listed: everything but the key itself."""

    id: int
    tenant: str
    role: Role
    label: str | None
    prefix: str
    created_at: datetime
    revoked_at: datetime | None

    @classmethod
    def of(cls, row: ApiKey) -> KeyInfo:
        assert row.id is not None
        return cls(row.id, row.tenant, Role(row.role), row.label, row.prefix, row.created_at, row.revoked_at)


@dataclass(frozen=True)
class CreatedKey:
    info: KeyInfo
    key: str
    """The key itself: shown once, never stored."""


def _digest(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def _invalid(field: str, message: str) -> InvalidScenarioError:
    return InvalidScenarioError([FieldIssue((field,), message)])


def create_key(engine: Engine, *, tenant: str, role: str, label: str | None = None) -> CreatedKey:
    """A new key of ``role`` in ``tenant`` (created if new)."""
    if not TENANT_NAME.match(tenant):
        raise _invalid(
            "tenant",
            f"{tenant!r} is not a tenant name: 1-64 characters a-z, 0-9, '_', '.', '-', "
            "starting with a letter or digit",
        )
    try:
        chosen = Role(role)
    except ValueError:
        raise _invalid("role", f"{role!r} is not one of {', '.join(r.value for r in Role)}") from None
    if label is not None and len(label) > 200:
        raise _invalid("label", f"at most 200 characters, got {len(label)}")
    key = KEY_SCHEME + secrets.token_urlsafe(32)
    now = utcnow()
    with session_scope(engine) as session:
        repo.ensure_tenant(session, tenant, now=now)
        row = repo.add_key(
            session,
            ApiKey(
                tenant=tenant,
                role=chosen.value,
                label=label,
                prefix=key[:PREFIX_LENGTH],
                key_hash=_digest(key),
                created_at=now,
            ),
        )
        return CreatedKey(KeyInfo.of(row), key)


def list_keys(engine: Engine, *, tenant: str | None = None) -> list[KeyInfo]:
    """Every key, or the tenant's."""
    with read_scope(engine) as session:
        return [KeyInfo.of(row) for row in repo.list_keys(session, tenant)]


def revoke_key(engine: Engine, key_id: int, *, tenant: str | None = None) -> KeyInfo:
    """Revoke key ``key_id`` (of ``tenant`` when given: another tenant's is not found)."""
    with session_scope(engine) as session:
        row = repo.revoke_key(session, key_id, tenant, now=utcnow())
        if row is None:
            raise NotFoundError(f"no API key with id {key_id}")
        return KeyInfo.of(row)


def keys_active(engine: Engine) -> bool:
    """Whether any key is active (then every request needs one)."""
    with read_scope(engine) as session:
        return repo.any_active_key(session)


def bearer_token(authorization: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header (RFC 6750 sec. 2.1); None when
    there is no header. Any other form is an UnauthorizedError."""
    if authorization is None:
        return None
    scheme, _, token = authorization.strip().partition(" ")
    token = token.strip()
    if scheme.lower() != "bearer" or not token or " " in token:
        raise InvalidKeyError("the Authorization header must be 'Bearer <API key>'")
    return token


def public_prefix(authorization: str | None) -> str | None:
    """The prefix (the part listings show) of the key an Authorization header presents, for the
    log; None when it presents nothing longer than a prefix that looks like a sarplan key. Never
    more of the key, and never characters a key cannot have."""
    try:
        token = bearer_token(authorization)
    except InvalidKeyError:
        return None
    if token is None or len(token) <= PREFIX_LENGTH or not _PREFIX.match(token[:PREFIX_LENGTH]):
        return None
    return token[:PREFIX_LENGTH]


def authenticate(engine: Engine, authorization: str | None, *, open_allowed: bool) -> Principal:
    """The principal of a request carrying ``authorization`` (the header's value, or None).

    A key that is unknown, malformed or revoked is refused even when the service runs open, so
    a client never silently acts as another tenant than its key says.
    """
    token = bearer_token(authorization)
    if token is not None:
        with read_scope(engine) as session:
            row = repo.get_key_by_prefix(session, token[:PREFIX_LENGTH])
        # Compare even when no row matched, so the time taken does not tell which prefixes exist.
        stored = row.key_hash if row is not None else "0" * 64
        matches = hmac.compare_digest(stored, _digest(token))
        if row is None or not matches or not token.startswith(KEY_SCHEME):
            raise InvalidKeyError("the API key is not valid")
        if row.revoked_at is not None:
            raise InvalidKeyError(f"the API key {row.prefix}... was revoked")
        assert row.id is not None
        return Principal(row.tenant, Role(row.role), row.id)
    if keys_active(engine):
        raise UnauthorizedError("an API key is required: send 'Authorization: Bearer <API key>'")
    if not open_allowed:
        raise UnauthorizedError(
            "no API key is active and the service is reachable from other machines, so it does not "
            "run open; create a key with 'sarplan keys create --tenant NAME --role admin'"
        )
    return Principal(DEFAULT_TENANT, Role.admin, None)


class Authenticator:
    """:func:`authenticate` with its answers remembered for ``ttl_s`` seconds, so that a poll
    costs no database query. A key revoked elsewhere (the CLI, another API process) is refused
    within ``ttl_s``; one revoked through this process at once (:meth:`forget`).

    One lookup per header at a time: from half the TTL on, the first request that sees an answer
    ageing renews it while the others are still given the remembered one; only a request that
    finds it expired waits, for the one lookup under way. Without this every request in flight
    when an answer expired asked the database at once (50 polling clients: 50 lookups, and the
    connection pool overflowing, every ``ttl_s``)."""

    def __init__(
        self, engine: Engine, *, open_allowed: bool, ttl_s: float, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self._engine = engine
        self._open_allowed = open_allowed
        self._ttl_s = ttl_s
        self._clock = clock
        self._lock = threading.Lock()
        self._answers: dict[str | None, tuple[float, Principal | UnauthorizedError]] = {}
        self._lookups: dict[str | None, threading.Event] = {}
        self._generation = 0  # bumped by forget: a lookup begun before it is not remembered

    def _fresh(self, authorization: str | None, now: float) -> Principal | UnauthorizedError | None:
        entry = self._answers.get(authorization)
        if entry is None or now - entry[0] >= self._ttl_s:
            return None
        return entry[1]

    def _young(self, authorization: str | None, now: float) -> bool:
        """Whether the remembered answer is younger than half the TTL (not yet to be renewed)."""
        entry = self._answers.get(authorization)
        return entry is not None and now - entry[0] < self._ttl_s / 2

    def cached(self, authorization: str | None) -> Principal | None:
        """The remembered principal of this header; raises the remembered refusal; None when
        nothing fresh is remembered, or when this caller is the one to renew an ageing answer
        (then it calls :meth:`authenticate`)."""
        now = self._clock()
        with self._lock:
            answer = self._fresh(authorization, now)
            if answer is None or (not self._young(authorization, now) and authorization not in self._lookups):
                return None
        return _given(answer)

    def authenticate(self, authorization: str | None) -> Principal:
        """Authenticate from the database and remember the answer; while another thread looks
        this header up, the remembered answer if it is still fresh, else that lookup's."""
        if self._ttl_s <= 0:  # nothing is remembered, so nothing is shared
            return authenticate(self._engine, authorization, open_allowed=self._open_allowed)
        while True:
            with self._lock:
                now = self._clock()
                lookup = self._lookups.get(authorization)
                if lookup is None:
                    if self._young(authorization, now):  # renewed since the caller looked
                        return _given(self._answers[authorization][1])
                    lookup = self._lookups[authorization] = threading.Event()
                    generation = self._generation
                    break
                remembered = self._fresh(authorization, now)
            if remembered is not None:
                return _given(remembered)
            # Wait for that lookup; then its answer is young, or (the database failed it) none is
            # remembered and this thread looks up itself.
            lookup.wait()
        try:
            answer = self._from_database(authorization)
            with self._lock:
                if generation == self._generation:  # no forget() since the lookup began
                    if len(self._answers) >= _MAX_REMEMBERED:
                        self._answers.clear()
                    self._answers[authorization] = (now, answer)
        finally:
            with self._lock:
                del self._lookups[authorization]
            lookup.set()
        return _given(answer)

    def _from_database(self, authorization: str | None) -> Principal | UnauthorizedError:
        try:
            return authenticate(self._engine, authorization, open_allowed=self._open_allowed)
        except UnauthorizedError as exc:
            return exc

    def forget(self) -> None:
        with self._lock:
            self._answers.clear()
            self._generation += 1


def _given(answer: Principal | UnauthorizedError) -> Principal:
    if isinstance(answer, UnauthorizedError):
        raise answer
    return answer


_MAX_REMEMBERED = 10_000
"""Distinct Authorization headers remembered at most (a flood of made-up keys only empties it)."""
