"""The Host check against DNS rebinding, and no key minted over HTTP while the service runs open.

A page on evil.example that rebinds its name to 127.0.0.1 sends ``Host: evil.example:PORT`` and
``Origin: http://evil.example:PORT``: same-origin for the browser and for the Origin check of
app.api.cors. The apps here list no allowed hosts (unlike the other test apps), so they run on
the defaults, and their TestClient talks to them as ``127.0.0.1:PORT``.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine
from starlette.types import Message, Receive, Scope, Send

from app.api.hosts import HostCheck
from app.api.main import create_app
from app.config import Settings
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.keys import create_key, revoke_key
from tests.conftest import TEST_RATE, small_scenario
from tests.faults.procs import ApiServer, clean_env

PORT = 8123
EVIL = f"evil.example:{PORT}"
REBINDING = {"Host": EVIL, "Origin": f"http://{EVIL}"}


def _settings(sqlite_url: str, **changes: Any) -> Settings:
    return Settings(
        database_url=sqlite_url, broker_url=None, rate_limit_per_minute=TEST_RATE, auth_cache_s=0, **changes
    )


def _client(settings: Settings, *, bind_host: str = "127.0.0.1") -> TestClient:
    return TestClient(
        create_app(settings, bind_host=bind_host, port=PORT), base_url=f"http://127.0.0.1:{PORT}"
    )


@pytest.fixture
def engine(sqlite_url: str) -> Iterator[Engine]:
    engine = make_engine(sqlite_url)
    yield engine
    engine.dispose()


def _count(engine: Engine, table: str) -> int:
    with engine.connect() as conn:
        return int(conn.execute(sa.text(f"SELECT count(*) FROM {table}")).scalar_one())


def _assert_misdirected(response: httpx.Response, host: str) -> None:
    assert response.status_code == 421, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["type"] == "urn:sarplan:problem:misdirected-request"
    assert host in problem["detail"]
    # The refusal carries the security headers of every answer.
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["cache-control"] == "no-store"
    assert "access-control-allow-origin" not in response.headers


def test_a_rebinding_page_gets_nothing_from_an_open_service(sqlite_url: str, engine: Engine) -> None:
    with _client(_settings(sqlite_url)) as client:
        assert client.get("/healthz").json()["access"] == "open-loopback"
        for response in (
            client.get("/missions", headers=REBINDING),
            client.get("/healthz", headers=REBINDING),
            client.post("/keys", json={"role": "admin"}, headers=REBINDING),
            client.post("/missions", json=small_scenario(), headers=REBINDING),
            client.put("/profiles/mine", json={}, headers=REBINDING),
        ):
            _assert_misdirected(response, EVIL)
        assert "localhost:8123" in client.get("/missions", headers=REBINDING).json()["detail"]
    assert _count(engine, "api_keys") == 0
    assert _count(engine, "missions") == 0


def test_an_open_service_answers_its_loopback_names_with_its_port(sqlite_url: str) -> None:
    with _client(_settings(sqlite_url)) as client:
        for host in (f"127.0.0.1:{PORT}", f"localhost:{PORT}", f"[::1]:{PORT}", f"LOCALHOST.:{PORT}"):
            assert client.get("/missions", headers={"Host": host}).status_code == 200, host
        # Another port is another service; the bare names mean port 80.
        for host in ("localhost:9999", "127.0.0.1", "localhost", "127.0.0.2:8123", f"10.0.0.5:{PORT}"):
            _assert_misdirected(client.get("/missions", headers={"Host": host}), host)


def test_the_first_key_never_comes_over_http(sqlite_url: str, engine: Engine) -> None:
    with _client(_settings(sqlite_url)) as client:
        for body in ({"role": "admin"}, {"role": "viewer", "label": "x"}):
            refused = client.post("/keys", json=body)  # a proper loopback Host, no Origin
            assert refused.status_code == 403, refused.text
            assert "sarplan keys create" in refused.json()["detail"]
        assert _count(engine, "api_keys") == 0
        assert client.get("/healthz").json()["access"] == "open-loopback"  # still open
        assert client.get("/missions").status_code == 200
        # Once a key exists (from the CLI), its admins manage the tenant's keys over HTTP.
        admin = {"Authorization": f"Bearer {create_key(engine, tenant='default', role='admin').key}"}
        created = client.post("/keys", json={"role": "viewer"}, headers=admin)
        assert created.status_code == 201, created.text
    assert _count(engine, "api_keys") == 2


def test_the_check_follows_the_mode_of_each_request(sqlite_url: str, engine: Engine) -> None:
    """Unset list: with a key active any Host is answered (the key protects the service, and a
    proxy on this machine may forward its own name); the last key revoked, open again, checked."""
    with _client(_settings(sqlite_url)) as client:
        _assert_misdirected(client.get("/missions", headers=REBINDING), EVIL)
        created = create_key(engine, tenant="default", role="viewer")
        key = {"Authorization": f"Bearer {created.key}"}
        assert client.get("/missions", headers={**key, "Host": "sarplan.example"}).status_code == 200
        assert client.get("/missions", headers={"Host": "sarplan.example"}).status_code == 401
        revoke_key(engine, created.info.id)
        _assert_misdirected(client.get("/missions", headers={"Host": "sarplan.example"}), "sarplan.example")


def test_listed_hosts_are_checked_in_keys_mode_too(sqlite_url: str, engine: Engine) -> None:
    listed = ["desk.example", "*.ops.example", f"10.0.0.5:{PORT}"]
    key = {"Authorization": f"Bearer {create_key(engine, tenant='alpha', role='operator').key}"}
    with _client(_settings(sqlite_url, allowed_hosts=listed)) as client:
        for host in ("desk.example", "desk.example:9000", "a.ops.example", f"10.0.0.5:{PORT}"):
            assert client.get("/missions", headers={**key, "Host": host}).status_code == 200, host
        for host in ("ops.example", "10.0.0.5:9000", f"127.0.0.1:{PORT}", EVIL):
            refused = client.get("/missions", headers={**key, "Host": host})
            _assert_misdirected(refused, host)
            assert "SARPLAN_ALLOWED_HOSTS" in refused.json()["detail"]
        created = client.post("/missions", json=small_scenario(), headers={**key, **REBINDING})
        _assert_misdirected(created, EVIL)
    assert _count(engine, "missions") == 0


def test_an_auth_off_service_answers_its_loopback_names_and_its_bound_address(sqlite_url: str) -> None:
    settings = _settings(sqlite_url, auth="off")
    with _client(settings, bind_host="0.0.0.0") as client:
        assert client.get("/healthz").json()["access"] == "open-auth-off"
        assert client.get("/missions").status_code == 200
        _assert_misdirected(client.get("/missions", headers={"Host": f"192.168.1.5:{PORT}"}), "192.168.1.5")
        _assert_misdirected(client.get("/missions", headers=REBINDING), EVIL)
    with _client(settings, bind_host="192.168.1.5") as client:
        assert client.get("/missions", headers={"Host": f"192.168.1.5:{PORT}"}).status_code == 200
        _assert_misdirected(client.get("/missions", headers=REBINDING), EVIL)
    listed = _settings(sqlite_url, auth="off", allowed_hosts=["sarplan.lan"])
    with _client(listed, bind_host="0.0.0.0") as client:
        assert client.get("/missions", headers={"Host": "sarplan.lan:8000"}).status_code == 200
        _assert_misdirected(client.get("/missions"), f"127.0.0.1:{PORT}")


# --- malformed Host headers, at the middleware itself (an HTTP client always sends one) ------


async def _answered(app: HostCheck, headers: list[tuple[bytes, bytes]], http_version: str = "1.1") -> Message:
    scope: Scope = {
        "type": "http", "asgi": {"version": "3.0"}, "http_version": http_version, "method": "GET",
        "scheme": "http", "path": "/x", "raw_path": b"/x", "root_path": "", "query_string": b"",
        "headers": headers, "client": ("127.0.0.1", 50000), "server": ("127.0.0.1", PORT),
    }  # fmt: skip
    sent: list[Message] = []

    async def receive() -> Message:
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message: Message) -> None:
        sent.append(message)

    await app(scope, receive, send)
    return sent[0]


async def _reached(scope: Scope, receive: Receive, send: Send) -> None:
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"reached"})


def _status(headers: list[tuple[bytes, bytes]], http_version: str = "1.1") -> int:
    check = HostCheck(_reached, ["desk.example"], port=PORT, bind_host="127.0.0.1")
    return int(asyncio.run(_answered(check, headers, http_version))["status"])


def test_missing_repeated_and_malformed_hosts_are_400() -> None:
    assert _status([(b"host", b"desk.example")]) == 200
    assert _status([]) == 400  # HTTP/1.1 requires Host
    assert _status([(b"host", b"desk.example"), (b"host", b"desk.example")]) == 400
    for bad in (b"desk.example:http", b"", b"desk.example/x", b"[::1", b"a b", b"a" * 300):
        assert _status([(b"host", bad)]) == 400, bad
    assert _status([], http_version="1.0") == 200  # HTTP/1.0 had no Host (and no browser sends that)


# --- a real `sarplan serve` with raw Host headers --------------------------------------------


def _raw_request(port: int, request: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=30) as conn:
        conn.sendall(request)
        answer = b""
        while chunk := conn.recv(65536):
            answer += chunk
    return answer


def test_a_served_open_service_refuses_a_rebinding_page(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'served.db'}"
    upgrade(url)
    server = ApiServer("host-check-api", clean_env({"SARPLAN_DATABASE_URL": url}), tmp_path / "serve.log")
    engine = make_engine(url)
    try:
        server.start()
        evil = f"evil.example:{server.port}"
        rebinding = {"Host": evil, "Origin": f"http://{evil}"}
        with server.client() as client:
            assert client.get("/healthz").json()["access"] == "open-loopback"
            for response in (
                client.get("/missions", headers=rebinding),
                client.post("/keys", json={"role": "admin"}, headers=rebinding),
                client.post("/missions", json=small_scenario(), headers=rebinding),
            ):
                assert response.status_code == 421, response.text
                assert response.json()["type"] == "urn:sarplan:problem:misdirected-request"
            # The local user, as the browser and curl name the service.
            for host in (f"127.0.0.1:{server.port}", f"localhost:{server.port}"):
                assert client.get("/missions", headers={"Host": host}).status_code == 200
            assert client.post("/keys", json={"role": "admin"}).status_code == 403
        raw = _raw_request(
            server.port, f"GET /missions HTTP/1.1\r\nHost: {evil}\r\nConnection: close\r\n\r\n".encode()
        )
        assert raw.startswith(b"HTTP/1.1 421 "), raw[:200]
        assert b'"items"' not in raw
        no_host = _raw_request(server.port, b"GET /missions HTTP/1.1\r\nConnection: close\r\n\r\n")
        assert no_host.startswith(b"HTTP/1.1 400 "), no_host[:200]
        assert b'"items"' not in no_host
    finally:
        server.stop()
    assert _count(engine, "api_keys") == 0
    assert _count(engine, "missions") == 0
    engine.dispose()


def test_a_service_that_never_runs_open_answers_any_host_while_its_database_is_down() -> None:
    """Bound to a non-loopback address without SARPLAN_AUTH=off the service can never run open,
    so the Host check does not depend on the database: a proxy's name gets the outage's 503 (or
    /healthz's answer), never a 421 that blames the name."""
    down = "postgresql+psycopg://postgres@127.0.0.1:9/sarplan_nowhere?connect_timeout=2"
    settings = Settings(database_url=down, broker_url=None, rate_limit_per_minute=TEST_RATE, auth_cache_s=0)
    app = create_app(settings, bind_host="0.0.0.0", port=PORT)
    with TestClient(app, base_url="http://sarplan.example") as client:
        for path in ("/missions", "/healthz"):
            response = client.get(path, headers={"Host": "sarplan.example"})
            assert response.status_code != 421, response.text
        assert client.get("/missions").status_code == 503
