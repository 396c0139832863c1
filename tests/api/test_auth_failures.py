"""The limit of failed authentications per client address, in front of the key lookup, and the
log of each failure. Every clock here is a test's own: no verdict depends on a minute boundary."""

from __future__ import annotations

import logging
import secrets
import uuid
from collections.abc import Iterator
from typing import Any

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.db.engine import make_engine
from app.services.access import failed_authentications
from app.services.auth_failures import FailedAuthentications
from app.services.errors import InvalidKeyError, QuotaExceededError
from app.services.keys import create_key
from app.services.ratelimit import MemoryCounter, RateLimiter, RedisCounter

LIMIT = 5
LOGGER = "app.services.auth_failures"


class Clock:
    def __init__(self, now: float) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


class KeyLookups:
    """Statements the app's engine sends that look a key up by its prefix (not the cheap "is any
    key active" query, which the authenticator remembers)."""

    def __init__(self, engine: Engine) -> None:
        self.count = 0
        sa.event.listen(engine, "before_cursor_execute", self._seen)

    def _seen(self, conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        if "api_keys.prefix =" in statement:
            self.count += 1


def _bad() -> dict[str, str]:
    return {"Authorization": f"Bearer sarplan_{secrets.token_urlsafe(32)}"}


@pytest.fixture
def clock() -> Clock:
    return Clock(1_000_000 * 60 + 5.0)  # 5 s into a minute window


@pytest.fixture
def client(embedded_settings: Settings, clock: Clock) -> Iterator[TestClient]:
    settings = embedded_settings.model_copy(update={"auth_failures_per_minute": LIMIT})
    with TestClient(create_app(settings)) as client:
        limiter = RateLimiter(MemoryCounter(), settings.auth_failures_per_minute, clock=clock)
        client.app.state.auth_failures = FailedAuthentications(limiter, clock=clock)  # type: ignore[attr-defined]
        yield client


@pytest.fixture
def engine(embedded_settings: Settings) -> Iterator[Engine]:
    engine = make_engine(embedded_settings.database_url)
    yield engine
    engine.dispose()


def test_bad_keys_from_one_address_get_429_without_a_lookup(
    client: TestClient, engine: Engine, clock: Clock
) -> None:
    valid = {"Authorization": f"Bearer {create_key(engine, tenant='alpha', role='viewer').key}"}
    assert client.get("/missions", headers=valid).status_code == 200
    lookups = KeyLookups(client.app.state.engine)  # type: ignore[attr-defined]
    for _ in range(LIMIT):
        assert client.get("/missions", headers=_bad()).status_code == 401
    assert lookups.count == LIMIT  # each made-up key cost one lookup
    for _ in range(20):
        over = client.get("/missions", headers=_bad())
        assert over.status_code == 429, over.text
        assert over.headers["content-type"] == "application/problem+json"
        assert over.headers["retry-after"] == "55"
        assert "SARPLAN_AUTH_FAILURES_PER_MINUTE" in over.json()["detail"]
    assert lookups.count == LIMIT  # refused before the key was looked at
    # The valid key of the same address waits too (its check would cost the same lookup)...
    assert client.get("/missions", headers=valid).status_code == 429
    # ...a request without a key is not counted here (keys are on: 401, no lookup of a key).
    assert client.get("/missions").status_code == 401
    assert lookups.count == LIMIT
    clock.now += 55  # the next minute: the address starts afresh
    assert client.get("/missions", headers=valid).status_code == 200
    assert client.get("/missions", headers=_bad()).status_code == 401


def test_malformed_and_remembered_refusals_count_too(client: TestClient, engine: Engine) -> None:
    create_key(engine, tenant="alpha", role="viewer")
    same = _bad()
    bad_headers = [{"Authorization": "Basic dXNlcjpwdw=="}, {"Authorization": "Bearer"}, same, same, same]
    for headers in bad_headers:
        assert client.get("/profiles", headers=headers).status_code == 401
    assert client.get("/profiles", headers=same).status_code == 429


def test_the_limit_counts_in_open_mode_too(client: TestClient) -> None:
    """A bad key is refused even while the service runs open (a client never silently acts as
    another tenant), and counted; requests without a key go on being served."""
    for _ in range(LIMIT):
        assert client.get("/missions", headers=_bad()).status_code == 401
    assert client.get("/missions", headers=_bad()).status_code == 429
    assert client.get("/missions").status_code == 200


def test_each_failure_is_logged_with_the_address_and_the_prefix_only(
    client: TestClient, engine: Engine, caplog: pytest.LogCaptureFixture
) -> None:
    create_key(engine, tenant="alpha", role="viewer")
    keys = [_bad()["Authorization"].removeprefix("Bearer ") for _ in range(LIMIT)]
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for key in keys:
            client.get("/missions", headers={"Authorization": f"Bearer {key}"})
        client.get("/missions", headers={"Authorization": "Basic dXNlcjpwdw=="})  # 429: not logged
    lines = [r for r in caplog.records if r.name == LOGGER]
    failures = [r.getMessage() for r in lines if r.getMessage().startswith("failed authentication")]
    assert len(failures) == LIMIT
    for key, line in zip(keys, failures, strict=True):
        assert line == f"failed authentication from testclient (key {key[:16]}...): the API key is not valid"
        assert key[16:] not in line
    assert all(r.levelno == logging.WARNING for r in lines)
    assert any("testclient reached 5 failed authentications" in r.getMessage() for r in lines)


def test_addresses_are_counted_apart() -> None:
    clock = Clock(60.0)
    failures = FailedAuthentications(RateLimiter(MemoryCounter(), 2, clock=clock), clock=clock)
    refusal = InvalidKeyError("the API key is not valid")
    for _ in range(2):
        failures.record("192.0.2.1", None, refusal)
    with pytest.raises(QuotaExceededError) as over:
        failures.check("192.0.2.1")
    assert over.value.retry_after_s == 60
    failures.check("192.0.2.2")  # another address: not refused


def test_a_spray_from_many_addresses_cannot_flood_the_log(caplog: pytest.LogCaptureFixture) -> None:
    clock = Clock(60.0)
    failures = FailedAuthentications(
        RateLimiter(MemoryCounter(), 30, clock=clock), log_lines_per_minute=3, clock=clock
    )
    refusal = InvalidKeyError("the API key is not valid")
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for n in range(50):
            failures.record(f"198.51.100.{n}", "Bearer sarplan_AAAAAAAAAAAAAAAAAAAAAAAA", refusal)
        clock.now += 60
        failures.record("203.0.113.1", None, refusal)
    messages = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert messages == [
        "failed authentication from 198.51.100.0 (key sarplan_AAAAAAAA...): the API key is not valid",
        "failed authentication from 198.51.100.1 (key sarplan_AAAAAAAA...): the API key is not valid",
        "failed authentication from 198.51.100.2 (key sarplan_AAAAAAAA...): the API key is not valid",
        "more than 3 failed authentications this minute: the rest are not logged",
        "47 failed authentications were not logged in the last minute",
        "failed authentication from 203.0.113.1 (key not a sarplan key): the API key is not valid",
    ]


def test_the_setting_sets_the_limit_and_a_broker_shares_the_counts(redis_url: str) -> None:
    settings = Settings(
        broker_url=redis_url, task_queue=f"auth-failures-{uuid.uuid4().hex}", auth_failures_per_minute=3
    )
    clock = Clock(120.0)
    # Two API processes of one service: each its own counter, the same Redis counts.
    first, second = (
        FailedAuthentications(
            RateLimiter(RedisCounter(redis_url, settings.task_queue), 3, clock=clock), clock=clock
        )
        for _ in range(2)
    )
    refusal = InvalidKeyError("the API key is not valid")
    first.record("192.0.2.9", None, refusal)
    second.record("192.0.2.9", None, refusal)
    first.check("192.0.2.9")
    second.record("192.0.2.9", None, refusal)
    with pytest.raises(QuotaExceededError):
        first.check("192.0.2.9")
    built = failed_authentications(settings)
    for _ in range(3):
        built.record("192.0.2.10", None, refusal)
    with pytest.raises(QuotaExceededError, match="3 failed authentications"):
        built.check("192.0.2.10")
