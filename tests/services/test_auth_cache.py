"""The authenticator remembers answers for its TTL and no longer (a fake clock, no sleeping)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy.engine import Engine

from app.api.cache import FinishedDocuments
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.errors import InvalidKeyError, UnauthorizedError
from app.services.keys import Authenticator, create_key, revoke_key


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
    now[0] = 1.9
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
