"""Crafted ``?cursor=`` values on every listing that pages, on the real PostgreSQL: a 400 naming
``cursor`` and saying why. A time whose UTC value is out of range was a 500 (OverflowError when
the time was bound to the query), and so was an id holding a NUL (PostgreSQL refuses it)."""

from __future__ import annotations

import base64
import json
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta, timezone

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.services.keys import create_key
from app.services.missions import decode_cursor, encode_cursor

LISTINGS = ("/missions", "/studies", "/missions?study_id=00000000-0000-4000-8000-000000000000")
NOT_ISSUED = "it is not the base64 JSON [time, id] of a listed row"


@pytest.fixture
def client(broker_settings: Settings, clean_pg: Engine) -> Iterator[TestClient]:
    """The app on the run's PostgreSQL, with a viewer key (no worker: nothing here is planned)."""
    with TestClient(create_app(broker_settings)) as client:
        key = create_key(clean_pg, tenant="default", role="viewer").key
        client.headers["Authorization"] = f"Bearer {key}"
        yield client


def _cursor(*members: object) -> str:
    """A cursor in this service's encoding (base64url of a JSON array, unpadded)."""
    return base64.urlsafe_b64encode(json.dumps(list(members)).encode()).decode().rstrip("=")


CRAFTED = [
    (_cursor("0001-01-01T00:00:00+14:00", "x"), "its time 0001-01-01T00:00:00+14:00 is out of range in UTC"),
    (_cursor("9999-12-31T23:59:59-14:00", "x"), "its time 9999-12-31T23:59:59-14:00 is out of range in UTC"),
    (_cursor("2026-01-01T00:00:00+00:00", "a\x00b"), "its id: U+0000 (NUL) at character 1 cannot be stored"),
    (_cursor("2026-01-01T00:00:00", "x"), "its time 2026-01-01T00:00:00 has no time zone"),
    (_cursor("2026-01-01T00:00:00+00:00", 7), NOT_ISSUED),
    (_cursor({"a": 1, "b": 2}), NOT_ISSUED),
    (_cursor("2026-01-01T00:00:00+00:00"), NOT_ISSUED),
    ("not-a-cursor", NOT_ISSUED),
]  # fmt: skip


@pytest.mark.parametrize("listing", LISTINGS)
@pytest.mark.parametrize(("cursor", "reason"), CRAFTED, ids=[r for _, r in CRAFTED])
def test_a_crafted_cursor_is_a_400_naming_cursor(
    client: TestClient, listing: str, cursor: str, reason: str
) -> None:
    response = client.get(listing, params={"cursor": cursor})
    assert response.status_code == 400, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["type"] == "urn:sarplan:problem:invalid-cursor"
    assert problem["detail"] == f"cursor {cursor!r} is not one this service issued: {reason}"
    assert problem["errors"] == [{"parameter": "cursor", "detail": reason}]


def test_a_cursor_this_service_issued_still_reads_back_in_utc() -> None:
    at = datetime(2026, 3, 1, 12, 30, 15, 123456, tzinfo=UTC)
    key = decode_cursor(encode_cursor(at, "0b7c6e4e-1c51-4a41-9c8f-0d3f1f0c2a10"))
    assert (key.created_at, key.id) == (at, "0b7c6e4e-1c51-4a41-9c8f-0d3f1f0c2a10")
    # A cursor written in another zone names the same instant (and is bound in UTC).
    east = decode_cursor(_cursor(at.astimezone(timezone(timedelta(hours=14))).isoformat(), "x"))
    assert east.created_at == at and east.created_at.tzinfo is UTC
