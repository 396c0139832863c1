"""Studies over HTTP on PostgreSQL + Redis + the real Celery worker: a study's points are
missions planned by the workers, its table fills in with the known fleet sizes, a cancel stops
the points not done, every 422 names its field, Idempotency-Key, tenants, figures, quotas, and
GET /missions keeping study points to ?study_id=."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from typing import Any

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.main import create_app
from app.config import Settings
from app.services.keys import create_key
from tests.conftest import FINISHED, slow_scenario, small_scenario, wait_for_status

UNKNOWN = "00000000-0000-4000-8000-000000000000"
PROBLEM = "application/problem+json"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def tiny_study(**changes: Any) -> dict[str, Any]:
    """3 x 3 cells, N = 4 instants (10 s epochs, TRT 40 s), 3 robots available. R robots explore
    at most 1 + 3R cells (the time bound) and every cell is within two moves of the corner: ERR
    0.5 (K = 5 of 9) takes 2 robots, completing at t_3 (20 s); ERR 0.9 (K = 9) takes 3, at t_4
    (30 s). One robot adds a cell per epoch, two add two (1, 3, 5, 7): the curves meet the bound.
    The profile changes nothing here (no battery binds on 3 epochs)."""
    study: dict[str, Any] = {
        "name": "tiny study",
        "scenario": small_scenario(
            fleet={"profile": "wheeled", "available": 3}, solver={"coverage_time_limit_s": 600}
        ),
        "vary": {"exploration_rate": [0.5, 0.9], "fleet.profile": ["wheeled", "quadruped"]},
        "curves": {"fleet_sizes": [1, 2]},
    }
    study.update(changes)
    return study


def slow_study(points: int = 3) -> dict[str, Any]:
    """Points that each search for seconds (the serpentine maze of ``slow_scenario``)."""
    return {
        "name": "slow study",
        "scenario": slow_scenario(),
        "vary": {"exploration_rate": [0.95, 0.96, 0.97, 0.98][:points]},
    }


def wait_for_study(
    client: TestClient, study_id: str, statuses: set[str], *, timeout_s: float = 180.0, **headers: str
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    body: dict[str, Any] = {}
    while time.monotonic() < deadline:
        response = client.get(f"/studies/{study_id}", headers=headers)
        assert response.status_code == 200, response.text
        body = response.json()
        if body["status"] in statuses:
            return body
        time.sleep(0.3)
    raise AssertionError(f"study {study_id} never reached {statuses}; last: {body}")


def test_a_study_is_planned_point_by_point_by_the_workers(broker_client: TestClient) -> None:
    created = broker_client.post("/studies", json=tiny_study())
    assert created.status_code == 202, created.text
    body = created.json()
    study_id = body["id"]
    assert created.headers["Location"] == f"/studies/{study_id}"
    assert created.headers["Retry-After"] == "2"
    assert body["status"] in ("queued", "running")
    assert body["progress"]["total"] == 4
    assert [row["index"] for row in body["table"]] == [0, 1, 2, 3]
    assert [row["parameters"] for row in body["table"]] == [
        {"exploration_rate": 0.5, "fleet.profile": "wheeled"},
        {"exploration_rate": 0.5, "fleet.profile": "quadruped"},
        {"exploration_rate": 0.9, "fleet.profile": "wheeled"},
        {"exploration_rate": 0.9, "fleet.profile": "quadruped"},
    ]

    done = wait_for_study(broker_client, study_id, {"succeeded"})
    table = done["table"]
    assert [row["status"] for row in table] == ["succeeded"] * 4
    assert [row["fleet_size"] for row in table] == [2, 2, 3, 3]
    assert [row["fleet_size_proven_minimal"] for row in table] == [True] * 4
    assert [row["completion_s"] for row in table] == [20, 20, 30, 30]
    assert done["progress"] == {
        "total": 4, "finished": 4, "succeeded": 4, "failed": 0, "canceled": 0, "running": 0, "queued": 0,
    }  # fmt: skip
    assert done["finished_at"] is not None
    for row in table:
        curves = {curve["fleet_size"]: curve for curve in row["curves"]}
        assert [v["explored_cells"] for v in curves[1]["values"]] == [1, 2, 3, 4]
        assert [v["explored_cells"] for v in curves[2]["values"]] == [1, 3, 5, 7]
        assert curves[2]["values"][-1]["explored_percent"] == round(700 / 9, 4)
        assert all(curve["proven"] for curve in curves.values())
        mission = broker_client.get(row["mission"]).json()
        assert (mission["study_id"], mission["study_index"]) == (study_id, row["index"])
        assert mission["links"]["study"] == f"/studies/{study_id}"
        assert mission["result"]["fleet_size"] == row["fleet_size"]
        plan = broker_client.get(f"{row['mission']}/plan").json()
        assert row["explored_percent"] == round(plan["explored_fraction"] * 100, 4)
        assert [c["fleet_size"] for c in plan["curves"]] == [1, 2]  # with the paths that achieve them
    assert "Retry-After" not in broker_client.get(f"/studies/{study_id}").headers

    # The points are missions, listed with ?study_id= only.
    assert broker_client.get("/missions").json()["items"] == []
    points = broker_client.get("/missions", params={"study_id": study_id}).json()["items"]
    assert sorted(m["study_index"] for m in points) == [0, 1, 2, 3]
    listed = broker_client.get("/studies").json()
    assert [(s["id"], s["status"], s["progress"]["succeeded"]) for s in listed["items"]] == [
        (study_id, "succeeded", 4)
    ]

    again = broker_client.post(f"/studies/{study_id}/cancel")
    assert again.status_code == 409
    assert again.json()["detail"] == f"study {study_id} has finished and cannot be canceled"


def test_the_figures_of_a_finished_study(broker_client: TestClient) -> None:
    study_id = broker_client.post("/studies", json=tiny_study()).json()["id"]
    done = wait_for_study(broker_client, study_id, {"succeeded"})
    assert done["figures"] == ["fleet_size-exploration_rate", "curves"]
    for name, links in done["links"]["figures"].items():
        for fmt, media_type in (("svg", "image/svg+xml"), ("png", "image/png")):
            path = links[fmt]
            assert path == f"/studies/{study_id}/figures/{name}.{fmt}"
            response = broker_client.get(path)
            assert response.status_code == 200, response.text
            assert response.headers["content-type"] == media_type
            if fmt == "svg":
                assert ET.fromstring(response.content).tag == "{http://www.w3.org/2000/svg}svg"
            else:
                assert response.content.startswith(PNG_SIGNATURE)
            etag = response.headers["etag"]
            cached = broker_client.get(path, headers={"If-None-Match": etag})
            assert (cached.status_code, cached.content) == (304, b"")
    svg = broker_client.get(f"/studies/{study_id}/figures/fleet_size-exploration_rate.svg").content
    assert b"tiny study: fleet size against exploration_rate" in svg
    missing = broker_client.get(f"/studies/{study_id}/figures/fleet_size-speed_mps.svg")
    assert missing.status_code == 404
    assert missing.json()["detail"] == (
        f"study {study_id} has no figure 'fleet_size-speed_mps'; its figures are "
        "fleet_size-exploration_rate, curves"
    )
    other = broker_client.get(f"/studies/{study_id}/figures/curves.gif")
    assert other.status_code == 404
    assert other.json()["detail"].startswith(f"study {study_id} has no figure 'curves.gif'; its figures are")
    assert broker_client.get(f"/studies/{UNKNOWN}/figures/curves.svg").status_code == 404


def test_cancel_stops_the_points_not_done(broker_client: TestClient) -> None:
    created = broker_client.post("/studies", json=slow_study(3))
    study_id = created.json()["id"]
    first = created.json()["table"][0]["mission_id"]
    wait_for_status(broker_client, first, {"running"}, timeout_s=60)
    figure = broker_client.get(f"/studies/{study_id}/figures/fleet_size-exploration_rate.png")
    assert figure.status_code == 409
    assert figure.headers["Retry-After"] == "2"
    assert "points unfinished" in figure.json()["detail"]

    canceled = broker_client.post(f"/studies/{study_id}/cancel")
    assert canceled.status_code == 202
    assert canceled.headers["Location"] == f"/studies/{study_id}"
    assert canceled.json()["status"] in ("canceling", "canceled")
    assert canceled.json()["canceled_at"] is not None
    done = wait_for_study(broker_client, study_id, {"canceled"}, timeout_s=60)
    assert [row["status"] for row in done["table"]] == ["canceled"] * 3
    assert [row["fleet_size"] for row in done["table"]] == [None] * 3
    assert done["progress"]["canceled"] == 3
    # A canceled study is answered as it is; its figures draw what was planned (nothing).
    assert broker_client.post(f"/studies/{study_id}/cancel").status_code == 202
    drawn = broker_client.get(f"/studies/{study_id}/figures/fleet_size-exploration_rate.svg")
    assert drawn.status_code == 200
    assert b"0 of 3 points planned" in drawn.content


def _errors(response: Any) -> list[tuple[str, str]]:
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == PROBLEM
    assert response.json()["type"] == "urn:sarplan:problem:invalid-study"
    return [(e["pointer"], e["detail"]) for e in response.json()["errors"]]


def test_every_422_names_its_field_and_stores_nothing(broker_client: TestClient) -> None:
    mixed = small_scenario(fleet={"mix": [{"profile": "wheeled", "available": 2}]})
    cases = [
        (
            tiny_study(vary={"exploration_rate": [0.5, 1.5]}),
            [("/vary/exploration_rate/1", "Input should be less than or equal to 1")],
        ),
        (
            tiny_study(vary={"fleet.profile": ["wheeled", "hovercraft"]}),
            [
                (
                    "/vary/fleet.profile/1",
                    "unknown energy profile 'hovercraft'; known profiles: quadruped, wheeled",
                )
            ],
        ),
        (
            tiny_study(vary={"speed_mps": [1, 3]}),
            [("/vary/speed_mps/1", "3 m/s is above the maximum speed of profile 'wheeled' (2 m/s)")],
        ),
        (
            tiny_study(vary={"solver.time_limit_s": [10, 500]}),
            [("/vary/solver.time_limit_s/1", "500 s per trial exceeds this service's limit of 120 s")],
        ),
        (
            tiny_study(
                scenario=small_scenario(start={"x_m": 500, "y_m": 5}), vary={"exploration_rate": [0.5, 0.7]}
            ),
            [("/scenario/start", "(500, 5) m is outside the area")],
        ),
        (
            tiny_study(scenario=mixed, vary={"exploration_rate": [0.5]}),
            [
                (
                    "/curves",
                    "the fleet of point(s) 0 is a mix: coverage curves are for a fleet of one profile "
                    "(vary fleet.profile instead)",
                )
            ],
        ),
        (
            tiny_study(vary={"fleet.available": list(range(1, 102))}),
            [("/vary", "101 points (101); this service's limit is 100 (max_study_points)")],
        ),
    ]
    for body, expected in cases:
        assert _errors(broker_client.post("/studies", json=body)) == expected
    assert broker_client.get("/studies").json()["items"] == []


def test_idempotency_key_replays_the_same_study(broker_client: TestClient) -> None:
    headers = {"Idempotency-Key": "study-1"}
    first = broker_client.post("/studies", json=tiny_study(), headers=headers)
    again = broker_client.post("/studies", json=tiny_study(), headers=headers)
    assert first.status_code == again.status_code == 202
    assert again.json()["id"] == first.json()["id"]
    assert again.headers["Idempotent-Replayed"] == "true"
    assert "Idempotent-Replayed" not in first.headers
    other = broker_client.post("/studies", json=tiny_study(name="another"), headers=headers)
    assert other.status_code == 422
    assert other.json()["type"] == "urn:sarplan:problem:idempotency-key-reused"
    assert first.json()["id"] not in other.text
    assert len(broker_client.get("/studies").json()["items"]) == 1
    assert len(broker_client.get("/missions", params={"study_id": first.json()["id"]}).json()["items"]) == 4
    wait_for_study(broker_client, first.json()["id"], {"succeeded"})


def test_tenants_never_see_each_others_studies(broker_client: TestClient, clean_pg: Engine) -> None:
    alpha = {"Authorization": f"Bearer {create_key(clean_pg, tenant='alpha', role='operator').key}"}
    alpha_viewer = {"Authorization": f"Bearer {create_key(clean_pg, tenant='alpha', role='viewer').key}"}
    beta = {"Authorization": f"Bearer {create_key(clean_pg, tenant='beta', role='admin').key}"}
    study_id = broker_client.post("/studies", json=tiny_study(), headers=alpha).json()["id"]
    wait_for_study(broker_client, study_id, {"succeeded"}, **alpha)
    assert broker_client.post("/studies", json=tiny_study(), headers=alpha_viewer).status_code == 403
    assert broker_client.get(f"/studies/{study_id}", headers=alpha_viewer).status_code == 200
    figure = f"/studies/{study_id}/figures/curves.svg"
    assert broker_client.get(figure, headers=alpha_viewer).status_code == 200
    for method, path in (
        ("GET", f"/studies/{study_id}"),
        ("POST", f"/studies/{study_id}/cancel"),
        ("GET", figure),
    ):
        response = broker_client.request(method, path, headers=beta)
        assert response.status_code == 404
        assert response.json()["detail"] == f"no study with id '{study_id}'"
    assert broker_client.get("/studies", headers=beta).json()["items"] == []
    assert broker_client.get("/missions", params={"study_id": study_id}, headers=beta).json()["items"] == []
    assert len(broker_client.get("/studies", headers=alpha).json()["items"]) == 1


@pytest.fixture
def quota_client(broker_settings: Settings, clean_pg: Engine, celery_worker: Any) -> Iterator[TestClient]:
    """The API with one active study and one active mission allowed per tenant."""
    settings = broker_settings.model_copy(
        update={"tenant_max_active_studies": 1, "tenant_max_active_missions": 1}
    )
    with TestClient(create_app(settings)) as client:
        yield client


def test_points_do_not_count_as_missions_and_studies_have_their_own_quota(quota_client: TestClient) -> None:
    study_id = quota_client.post("/studies", json=slow_study(2)).json()["id"]
    second = quota_client.post("/studies", json=tiny_study())
    assert second.status_code == 429
    assert second.headers["Retry-After"] == "30"
    assert second.json()["detail"] == (
        "tenant 'default' has 1 studies with unfinished points, this service's limit is 1; wait for "
        "one to finish or cancel one"
    )
    mission = quota_client.post("/missions", json=small_scenario())  # two active points, no mission
    assert mission.status_code == 202, mission.text
    quota_client.post(f"/studies/{study_id}/cancel")
    wait_for_study(quota_client, study_id, {"canceled"}, timeout_s=60)
    wait_for_status(quota_client, mission.json()["id"], FINISHED)
    assert quota_client.post("/studies", json=tiny_study()).status_code == 202


def test_studies_are_listed_newest_first_a_page_at_a_time(
    broker_client: TestClient, clean_pg: Engine
) -> None:
    ids = [broker_client.post("/studies", json=tiny_study(name=f"study {i}")).json()["id"] for i in range(3)]
    first = broker_client.get("/studies", params={"limit": 2}).json()
    assert [s["id"] for s in first["items"]] == ids[::-1][:2]
    rest = broker_client.get("/studies", params={"limit": 2, "cursor": first["next_cursor"]}).json()
    assert [s["id"] for s in rest["items"]] == [ids[0]]
    assert rest["next_cursor"] is None
    bad = broker_client.get("/studies", params={"cursor": "nonsense"})
    assert bad.status_code == 400
    for study_id in ids:
        wait_for_study(broker_client, study_id, {"succeeded"})
    with clean_pg.connect() as conn:
        points = conn.execute(
            sa.text("SELECT count(*) FROM missions WHERE study_id IS NOT NULL")
        ).scalar_one()
    assert points == 12


def test_points_may_name_the_tenants_profiles_and_keep_them_in_use(broker_client: TestClient) -> None:
    profile = {
        "name": "slow-wheels",
        "rx_w": 4.0,
        "tx_w": 5.0,
        "sensing_w": 12.0,
        "idle_w": 0.3,
        "motion_w_at_mps": [[1.0, 7.4]],
        "battery_j": 72_000.0,
        "max_speed_mps": 1.0,
    }
    assert broker_client.post("/profiles", json=profile).status_code == 201
    study = slow_study(1)
    study["vary"] = {"fleet.profile": ["quadruped", "slow-wheels"]}
    created = broker_client.post("/studies", json=study)
    assert created.status_code == 202, created.text
    rows = created.json()["table"]
    assert [row["profile"] for row in rows] == ["quadruped", "slow-wheels"]
    assert broker_client.get(rows[1]["mission"]).json()["profile"] == "slow-wheels"
    in_use = broker_client.delete("/profiles/slow-wheels")
    assert in_use.status_code == 409  # a queued or running point names it
    broker_client.post(f"/studies/{created.json()['id']}/cancel")
    wait_for_study(broker_client, created.json()["id"], {"canceled"}, timeout_s=60)
    assert broker_client.delete("/profiles/slow-wheels").status_code == 204
    unknown = broker_client.post("/studies", json=study)
    assert _errors(unknown) == [
        (
            "/vary/fleet.profile/1",
            "unknown energy profile 'slow-wheels'; known profiles: quadruped, wheeled",
        )
    ]
