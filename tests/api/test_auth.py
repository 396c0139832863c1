"""API keys, tenants, roles and quotas, through the real app (embedded mode, SQLite)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.db.engine import make_engine
from app.db.migrate import upgrade
from app.services.access import AccessMode, StartupRefused, check_startup
from app.services.keys import create_key, revoke_key
from app.services.ratelimit import MemoryCounter, RateLimiter
from tests.conftest import REPO, small_scenario, wait_for_status


@pytest.fixture
def engine(embedded_settings: Settings) -> Iterator[Engine]:
    engine = make_engine(embedded_settings.database_url)
    yield engine
    engine.dispose()


def _key(engine: Engine, tenant: str, role: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {create_key(engine, tenant=tenant, role=role).key}"}


def _profile(name: str, battery_j: float = 50_000.0) -> dict[str, Any]:
    return {
        "name": name,
        "rx_w": 4.0,
        "tx_w": 5.0,
        "sensing_w": 12.0,
        "idle_w": 0.3,
        "motion_w_at_mps": [[1.0, 7.4]],
        "battery_j": battery_j,
        "max_speed_mps": 2.0,
    }


def _assert_401(response: Any, *, invalid_token: bool) -> None:
    assert response.status_code == 401, response.text
    assert response.headers["content-type"] == "application/problem+json"
    challenge = response.headers["www-authenticate"]
    assert challenge.startswith("Bearer")
    assert ('error="invalid_token"' in challenge) is invalid_token


def test_keys_are_required_once_one_exists(embedded_client: TestClient, engine: Engine) -> None:
    assert embedded_client.get("/missions").status_code == 200  # open: no key yet
    assert embedded_client.get("/healthz").json()["access"] == "open-loopback"
    headers = _key(engine, "alpha", "viewer")
    assert embedded_client.get("/healthz").json()["access"] == "keys"
    _assert_401(embedded_client.get("/missions"), invalid_token=False)
    _assert_401(embedded_client.post("/missions", json=small_scenario()), invalid_token=False)
    _assert_401(embedded_client.get("/profiles"), invalid_token=False)
    assert embedded_client.get("/missions", headers=headers).status_code == 200
    for bad in ("Bearer sarplan_not-a-key", "Bearer", "Basic dXNlcjpwdw==", "Bearer a b"):
        _assert_401(embedded_client.get("/missions", headers={"Authorization": bad}), invalid_token=True)
    # Health and readiness stay reachable without a key (probes carry none).
    assert embedded_client.get("/healthz").status_code == 200
    assert embedded_client.get("/readyz").status_code == 200


def test_a_revoked_key_is_refused(embedded_client: TestClient, engine: Engine) -> None:
    created = create_key(engine, tenant="alpha", role="operator")
    _key(engine, "alpha", "viewer")  # another key stays active, so keys remain on
    headers = {"Authorization": f"Bearer {created.key}"}
    assert embedded_client.get("/missions", headers=headers).status_code == 200
    revoke_key(engine, created.info.id)
    response = embedded_client.get("/missions", headers=headers)
    _assert_401(response, invalid_token=True)
    assert "revoked" in response.json()["detail"]


def test_another_tenants_missions_and_profiles_are_404(embedded_client: TestClient, engine: Engine) -> None:
    alpha = _key(engine, "alpha", "operator")
    beta = _key(engine, "beta", "admin")
    created = embedded_client.post("/missions", json=small_scenario(), headers=alpha)
    assert created.status_code == 202, created.text
    mission_id = created.json()["id"]
    wait_for_status(_as(embedded_client, alpha), mission_id, {"succeeded"})
    for path in ("", "/plan", "/plan.geojson"):
        assert embedded_client.get(f"/missions/{mission_id}{path}", headers=alpha).status_code == 200
        assert embedded_client.get(f"/missions/{mission_id}{path}", headers=beta).status_code == 404
    assert embedded_client.post(f"/missions/{mission_id}/cancel", headers=beta).status_code == 404
    assert [m["id"] for m in embedded_client.get("/missions", headers=alpha).json()["items"]] == [mission_id]
    assert embedded_client.get("/missions", headers=beta).json()["items"] == []

    assert embedded_client.post("/profiles", json=_profile("scout"), headers=alpha).status_code == 201
    assert embedded_client.get("/profiles/scout", headers=beta).status_code == 404
    assert embedded_client.delete("/profiles/scout", headers=beta).status_code == 404
    # The name is free in beta's tenant: beta's own profile of that name, with other values.
    assert (
        embedded_client.put("/profiles/scout", json=_profile("scout", 9_000), headers=beta).status_code == 201
    )
    assert embedded_client.get("/profiles/scout", headers=alpha).json()["battery_j"] == 50_000
    assert embedded_client.get("/profiles/scout", headers=beta).json()["battery_j"] == 9_000
    # A mission naming a profile sees its own tenant's one.
    named = small_scenario(fleet={"profile": "scout", "available": 2})
    beta_mission = embedded_client.post("/missions", json=named, headers=beta).json()
    assert beta_mission["profile"] == "scout"
    gamma = _key(engine, "gamma", "operator")
    unknown = embedded_client.post("/missions", json=named, headers=gamma)
    assert unknown.status_code == 422
    assert unknown.json()["errors"][0]["pointer"] == "/fleet/profile"


def test_builtin_profiles_are_shared_and_read_only(embedded_client: TestClient, engine: Engine) -> None:
    for tenant in ("alpha", "beta"):
        headers = _key(engine, tenant, "admin")
        names = {p["name"] for p in embedded_client.get("/profiles", headers=headers).json()}
        assert {"wheeled", "quadruped"} <= names
        assert (
            embedded_client.put("/profiles/wheeled", json=_profile("wheeled"), headers=headers).status_code
            == 409
        )
        assert embedded_client.delete("/profiles/wheeled", headers=headers).status_code == 409
        assert embedded_client.post("/profiles", json=_profile("wheeled"), headers=headers).status_code == 409


def test_roles(embedded_client: TestClient, engine: Engine) -> None:
    viewer = _key(engine, "alpha", "viewer")
    operator = _key(engine, "alpha", "operator")
    admin = _key(engine, "alpha", "admin")
    mission_id = embedded_client.post("/missions", json=small_scenario(), headers=operator).json()["id"]
    assert embedded_client.post("/profiles", json=_profile("scout"), headers=admin).status_code == 201

    refused = [
        embedded_client.post("/missions", json=small_scenario(), headers=viewer),
        embedded_client.post(f"/missions/{mission_id}/cancel", headers=viewer),
        embedded_client.post("/profiles", json=_profile("other"), headers=viewer),
        embedded_client.put("/profiles/scout", json=_profile("scout"), headers=viewer),
        embedded_client.delete("/profiles/scout", headers=viewer),
    ]
    for response in refused:
        assert response.status_code == 403, response.text
        assert response.headers["content-type"] == "application/problem+json"
        assert "viewer" in response.json()["detail"]
    for path in ("/missions", f"/missions/{mission_id}", "/profiles", "/profiles/scout"):
        assert embedded_client.get(path, headers=viewer).status_code == 200, path
    assert (
        embedded_client.put("/profiles/scout", json=_profile("scout", 1e4), headers=operator).status_code
        == 200
    )
    assert embedded_client.post(f"/missions/{mission_id}/cancel", headers=admin).status_code in (202, 409)
    assert embedded_client.delete("/profiles/scout", headers=operator).status_code == 204


def test_idempotency_keys_are_per_tenant_and_reveal_nothing(
    embedded_client: TestClient, engine: Engine
) -> None:
    alpha = {**_key(engine, "alpha", "operator"), "Idempotency-Key": "shared-key"}
    beta = {**_key(engine, "beta", "operator"), "Idempotency-Key": "shared-key"}
    first = embedded_client.post("/missions", json=small_scenario(), headers=alpha)
    again = embedded_client.post("/missions", json=small_scenario(), headers=alpha)
    other_tenant = embedded_client.post("/missions", json=small_scenario(), headers=beta)
    assert first.status_code == again.status_code == other_tenant.status_code == 202
    assert again.json()["id"] == first.json()["id"]
    assert again.headers["idempotent-replayed"] == "true"
    assert other_tenant.json()["id"] != first.json()["id"]
    assert "idempotent-replayed" not in other_tenant.headers

    reused = embedded_client.post("/missions", json=small_scenario(name="another"), headers=beta)
    assert reused.status_code == 422
    assert first.json()["id"] not in reused.text
    assert other_tenant.json()["id"] not in reused.text

    for empty in ("", "   "):
        response = embedded_client.post(
            "/missions", json=small_scenario(), headers={**alpha, "Idempotency-Key": empty}
        )
        assert response.status_code == 422, (empty, response.text)
        assert response.json()["errors"][0]["parameter"] == "idempotency-key"


def test_a_public_address_with_no_key_is_closed(embedded_settings: Settings, engine: Engine) -> None:
    with pytest.raises(StartupRefused, match="SARPLAN_AUTH=off"):
        check_startup(engine, embedded_settings, "0.0.0.0")
    assert check_startup(engine, embedded_settings, "127.0.0.1") is AccessMode.open_loopback
    assert check_startup(engine, embedded_settings, "::1") is AccessMode.open_loopback
    off = embedded_settings.model_copy(update={"auth": "off"})
    assert check_startup(engine, off, "0.0.0.0") is AccessMode.open_auth_off

    # Started anyway (keys existed at start-up and were all revoked since): every call is refused.
    with TestClient(create_app(embedded_settings, bind_host="0.0.0.0")) as client:
        assert client.get("/healthz").json()["access"] == "closed"
        response = client.get("/missions")
        _assert_401(response, invalid_token=False)
        assert "sarplan keys create" in response.json()["detail"]
        headers = _key(engine, "alpha", "viewer")
        assert client.get("/missions", headers=headers).status_code == 200
        assert client.get("/healthz").json()["access"] == "keys"
    check_startup(engine, embedded_settings, "0.0.0.0")  # a key is active now


def test_serve_refuses_to_start_open_on_a_public_address(tmp_path: Path) -> None:
    env = {
        **os.environ,
        "SARPLAN_DATABASE_URL": f"sqlite:///{tmp_path / 'fresh.db'}",
        "SARPLAN_AUTH": "auto",
    }
    env.pop("SARPLAN_BROKER_URL", None)
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "serve", "--host", "0.0.0.0", "--port", "0"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert "no API key is active" in done.stderr


def test_keys_cli_on_a_fresh_database(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'fresh.db'}"
    env = {**os.environ, "SARPLAN_DATABASE_URL": url}

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "app.cli", "keys", *args],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )

    created = cli("create", "--tenant", "fire-brigade", "--role", "operator", "--label", "desk 1")
    assert created.returncode == 0, created.stderr
    key = created.stdout.strip()
    assert key.startswith("sarplan_") and len(key) > 40
    listed = cli("list")
    assert listed.returncode == 0
    assert key not in listed.stdout
    assert key[:16] in listed.stdout and "fire-brigade" in listed.stdout and "desk 1" in listed.stdout
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            stored = conn.execute(sa.text("SELECT key_hash, prefix FROM api_keys")).one()
        assert key not in stored.key_hash and stored.prefix == key[:16]
    finally:
        engine.dispose()
    assert cli("create", "--tenant", "Bad Name", "--role", "viewer").returncode == 2
    assert cli("revoke", "99").returncode == 2
    revoked = cli("revoke", "1")
    assert revoked.returncode == 0 and "revoked" in revoked.stdout
    assert "revoked" in cli("list").stdout


def test_request_rate_per_key(embedded_client: TestClient, engine: Engine) -> None:
    now = [120.0]
    embedded_client.app.state.rate_limiter = RateLimiter(MemoryCounter(), 3, clock=lambda: now[0])  # type: ignore[attr-defined]
    first, second = _key(engine, "alpha", "viewer"), _key(engine, "alpha", "viewer")
    for _ in range(3):
        assert embedded_client.get("/profiles", headers=first).status_code == 200
    over = embedded_client.get("/profiles", headers=first)
    assert over.status_code == 429
    assert over.headers["content-type"] == "application/problem+json"
    assert over.headers["retry-after"] == "60"
    assert embedded_client.get("/profiles", headers=second).status_code == 200  # its own count
    now[0] = 150.5
    assert embedded_client.get("/profiles", headers=first).headers["retry-after"] == "30"
    now[0] = 180.0  # the next minute
    assert embedded_client.get("/profiles", headers=first).status_code == 200


def test_active_missions_per_tenant(embedded_settings: Settings, engine: Engine) -> None:
    settings = embedded_settings.model_copy(update={"tenant_max_active_missions": 2})
    with TestClient(create_app(settings)) as client:
        alpha = _key(engine, "alpha", "operator")
        beta = _key(engine, "beta", "operator")
        # Stored but never sent (the app's dispatcher is replaced), so they stay queued.
        client.app.state.dispatcher = _Held()  # type: ignore[attr-defined]
        for _ in range(2):
            assert client.post("/missions", json=small_scenario(), headers=alpha).status_code == 202
        over = client.post("/missions", json=small_scenario(), headers=alpha)
        assert over.status_code == 429, over.text
        assert over.headers["retry-after"] == "30"
        assert "2 queued or running" in over.json()["detail"]
        assert len(client.get("/missions", headers=alpha).json()["items"]) == 2  # nothing stored
        assert client.post("/missions", json=small_scenario(), headers=beta).status_code == 202
        queued = client.get("/missions", headers=alpha).json()["items"][0]["id"]
        assert client.post(f"/missions/{queued}/cancel", headers=alpha).json()["status"] == "canceled"
        assert client.post("/missions", json=small_scenario(), headers=alpha).status_code == 202


class _Held:
    """A dispatcher whose messages never reach a worker: they all wait in its queue."""

    def __init__(self) -> None:
        self._sends = 0

    def send(self, mission_id: str) -> None:
        self._sends += 1

    def ping(self) -> None:
        pass

    def waiting(self) -> int | None:
        return self._sends


def _as(client: TestClient, headers: dict[str, str]) -> TestClient:
    client.headers.update(headers)
    return client


def test_missions_stored_before_tenants_belong_to_the_default_tenant(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'old.db'}"
    upgrade(url, revision="5b1e9c3a7d20")
    engine = make_engine(url)
    try:
        with engine.begin() as conn:
            conn.execute(
                sa.text(
                    "INSERT INTO missions (id, name, status, scenario, request_hash, idempotency_key, "
                    "profile, attempt, created_at, release_requested) VALUES ('m1', 'old', 'failed', "
                    "'{}', 'h', 'k1', '{\"name\": \"wheeled\"}', 0, '2026-12-01 00:00:00', 0)"
                )
            )
            conn.execute(
                sa.text(
                    "INSERT INTO profiles (name, builtin, document, created_at, updated_at) VALUES "
                    "('mine', 0, '{}', '2026-12-01 00:00:00', '2026-12-01 00:00:00')"
                )
            )
        upgrade(url)
        with engine.connect() as conn:
            assert conn.execute(sa.text("SELECT tenant FROM missions")).scalar_one() == "default"
            tenants = dict(conn.execute(sa.text("SELECT name, tenant FROM profiles")).all())
        assert tenants == {"mine": "default", "wheeled": "*", "quadruped": "*"}
    finally:
        engine.dispose()


def test_a_tenant_admin_manages_the_tenants_keys(embedded_client: TestClient, engine: Engine) -> None:
    admin = _key(engine, "alpha", "admin")
    operator = _key(engine, "alpha", "operator")
    beta_admin = _key(engine, "beta", "admin")
    listed = embedded_client.get("/keys", headers=admin).json()
    assert [(k["tenant"], k["role"]) for k in listed] == [("alpha", "admin"), ("alpha", "operator")]
    assert all("key" not in k and "key_hash" not in k for k in listed)
    assert embedded_client.get("/keys", headers=operator).status_code == 403
    assert embedded_client.post("/keys", json={"role": "viewer"}, headers=operator).status_code == 403

    created = embedded_client.post("/keys", json={"role": "viewer", "label": "wall"}, headers=admin)
    assert created.status_code == 201, created.text
    new = created.json()
    assert new["tenant"] == "alpha" and new["role"] == "viewer" and new["key"].startswith(new["prefix"])
    assert created.headers["location"] == f"/keys/{new['id']}"
    viewer = {"Authorization": f"Bearer {new['key']}"}
    assert embedded_client.get("/missions", headers=viewer).status_code == 200
    assert new["key"] not in embedded_client.get("/keys", headers=admin).text

    assert embedded_client.delete(f"/keys/{new['id']}", headers=beta_admin).status_code == 404
    revoked = embedded_client.delete(f"/keys/{new['id']}", headers=admin)
    assert revoked.status_code == 200 and revoked.json()["revoked_at"] is not None
    _assert_401(embedded_client.get("/missions", headers=viewer), invalid_token=True)

    bad = embedded_client.post("/keys", json={"role": "root"}, headers=admin)
    assert bad.status_code == 422
    assert bad.json()["errors"][0]["pointer"] == "/role"
    unknown = embedded_client.post("/keys", json={"role": "viewer", "tenant": "beta"}, headers=admin)
    assert unknown.status_code == 422  # a key is always of the admin's own tenant
