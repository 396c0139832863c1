"""The authenticator remembers answers for its TTL and no longer (a fake clock, no sleeping)."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import sqlalchemy as sa
from sqlalchemy.engine import Engine

from app.api.cache import FinishedDocuments
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services import keys
from app.services.errors import InvalidKeyError, UnauthorizedError
from app.services.keys import Authenticator, Principal, create_key, revoke_key


@pytest.fixture
def engine(tmp_path: Path) -> Iterator[Engine]:
    url = f"sqlite:///{tmp_path / 'keys.db'}"
    upgrade(url)
    engine = make_engine(url)
    yield engine
    engine.dispose()


def test_answers_are_remembered_for_the_ttl_only(engine: Engine) -> None:
    now = [0.0]
    auth = Authenticator(engine, open_allowed=True, ttl_s=2.0, clock=lambda: now[0])
    assert auth.cached(None) is None
    assert auth.authenticate(None).key_id is None  # open: no key is active
    created = create_key(engine, tenant="alpha", role="viewer")
    header = f"Bearer {created.key}"
    now[0] = 0.9
    assert auth.cached(None) is not None  # still open for this process, within the TTL
    now[0] = 2.0
    assert auth.cached(None) is None
    with pytest.raises(UnauthorizedError):
        auth.authenticate(None)  # a key is active now
    with pytest.raises(UnauthorizedError):
        auth.cached(None)  # and the refusal is remembered too
    assert auth.authenticate(header).tenant == "alpha"
    revoke_key(engine, created.info.id)
    assert auth.cached(header) is not None  # revoked elsewhere: refused once the TTL has passed
    now[0] = 4.0
    assert auth.cached(header) is None
    with pytest.raises(InvalidKeyError, match="revoked"):
        auth.authenticate(header)


def _key_lookups(engine: Engine) -> list[str]:
    """The statements that read api_keys, as they are run."""
    statements: list[str] = []

    @sa.event.listens_for(engine, "before_cursor_execute")
    def _count(_conn: object, _cursor: object, statement: str, *_args: object) -> None:
        if "api_keys" in statement:
            statements.append(statement)

    return statements


def _held_lookups(monkeypatch: pytest.MonkeyPatch) -> tuple[threading.Event, threading.Event]:
    """Database lookups that wait for the second event once they have set the first."""
    started, release = threading.Event(), threading.Event()
    real = keys.authenticate

    def held(*args: object, **kwargs: object) -> Principal:
        started.set()
        release.wait(10)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(keys, "authenticate", held)
    return started, release


def test_an_ageing_answer_is_renewed_by_one_request_while_the_others_keep_it(
    engine: Engine, monkeypatch: pytest.MonkeyPatch
) -> None:
    now = [0.0]
    auth = Authenticator(engine, open_allowed=True, ttl_s=2.0, clock=lambda: now[0])
    lookups = _key_lookups(engine)
    auth.authenticate(None)
    assert len(lookups) == 1
    now[0] = 1.0  # half the TTL: the first caller is told to renew it...
    assert auth.cached(None) is None
    started, release = _held_lookups(monkeypatch)
    try:
        renewal = threading.Thread(target=auth.authenticate, args=(None,))
        renewal.start()
        assert started.wait(10)
        # ...and while it renews, everyone else is answered from memory, without a lookup.
        assert auth.cached(None) is not None
        assert auth.authenticate(None).key_id is None
        release.set()
        renewal.join(10)
    finally:
        monkeypatch.undo()
    assert not renewal.is_alive()
    now[0] = 1.5
    assert auth.cached(None) is not None  # renewed at 1.0


def test_an_expired_answer_is_looked_up_once_however_many_ask(engine: Engine) -> None:
    now = [0.0]
    auth = Authenticator(engine, open_allowed=True, ttl_s=2.0, clock=lambda: now[0])
    created = create_key(engine, tenant="alpha", role="viewer")
    header = f"Bearer {created.key}"
    lookups = _key_lookups(engine)
    auth.authenticate(header)
    now[0] = 5.0  # expired
    gate = threading.Barrier(20)
    answers: list[str] = []

    def ask() -> None:  # as the API asks: the remembered answer, else a lookup
        gate.wait(10)
        answers.append((auth.cached(header) or auth.authenticate(header)).tenant)

    threads = [threading.Thread(target=ask) for _ in range(20)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(10)
    assert answers == ["alpha"] * 20
    # One lookup before and one after: the others waited for it, or found its answer remembered.
    assert len(lookups) == 2, lookups


def test_a_lookup_begun_before_forget_is_not_remembered(
    engine: Engine, monkeypatch: pytest.MonkeyPatch
) -> None:
    auth = Authenticator(engine, open_allowed=True, ttl_s=60.0)
    started, release = _held_lookups(monkeypatch)
    try:
        lookup = threading.Thread(target=auth.authenticate, args=(None,))
        lookup.start()
        assert started.wait(10)
        auth.forget()  # a key was revoked through this process meanwhile
        release.set()
        lookup.join(10)
    finally:
        monkeypatch.undo()
    assert auth.cached(None) is None


def test_forget_and_a_zero_ttl(engine: Engine) -> None:
    auth = Authenticator(engine, open_allowed=True, ttl_s=60.0)
    auth.authenticate(None)
    auth.forget()
    assert auth.cached(None) is None
    never = Authenticator(engine, open_allowed=True, ttl_s=0.0)
    never.authenticate(None)
    assert never.cached(None) is None


def test_finished_documents_keep_the_most_recently_used() -> None:
    cache = FinishedDocuments(2)
    cache.put("a", "1", b"one")
    cache.put("a", "2", b"two")
    assert cache.get("a", "1") == b"one"  # now the most recent
    cache.put("a", "3", b"three")
    assert cache.get("a", "2") is None
    assert cache.get("a", "1") == b"one" and cache.get("a", "3") == b"three"
    assert cache.get("b", "1") is None  # another tenant's key
