"""A request buys a bounded amount of validation (issue 19): a study's points are counted
together before any is rasterised, its points stop at the first failing ones, a mix's
compositions and a replan's parent plan are counted before the work, and validations take turns
for a slot without holding a thread. Every verdict is a count or an order, never a time."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from app.planner.compile import grid as grid_module
from app.services import missions as missions_service
from tests.conftest import FINISHED, TEST_HOSTS, TEST_ORIGIN, TEST_RATE, small_scenario, wait_for_status

# small_scenario: 3 x 3 cells, no obstacles, one profile: 9 point tests and 9 cells of 40 units.
POINT_WORK = 9 + 9 * 40


class Calls:
    def __init__(self, monkeypatch: pytest.MonkeyPatch, owner: object, name: str) -> None:
        self.count = 0
        wrapped = getattr(owner, name)

        def counting(*args: Any, **kwargs: Any) -> Any:
            self.count += 1
            return wrapped(*args, **kwargs)

        monkeypatch.setattr(owner, name, counting)


def _client(sqlite_url: str, **settings: Any) -> TestClient:
    return TestClient(
        create_app(
            Settings(
                database_url=sqlite_url,
                rate_limit_per_minute=TEST_RATE,
                auth_cache_s=0,
                allowed_hosts=TEST_HOSTS,
                **settings,
            )
        )
    )


@pytest.fixture
def client(sqlite_url: str) -> Iterator[TestClient]:
    with _client(sqlite_url, max_validation_work=20 * POINT_WORK) as client:
        yield client


def _study(points: int, **vary: list[Any]) -> dict[str, Any]:
    rates = [round(0.1 + 0.8 * i / points, 4) for i in range(points)]
    return {"name": "work", "scenario": small_scenario(), "vary": vary or {"exploration_rate": rates}}


def _errors(response: Any) -> list[tuple[str, str]]:
    assert response.status_code == 422, response.text
    return [(e["pointer"], e["detail"]) for e in response.json()["errors"]]


def test_a_study_over_the_budget_is_refused_before_any_point_is_rasterised(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    rectangle = Calls(monkeypatch, grid_module, "_rectangle_free")
    errors = _errors(client.post("/studies", json=_study(21)))
    assert rectangle.count == 0
    assert errors == [
        (
            "/vary",
            f"the first 21 of the study's 21 points take {21 * POINT_WORK} units of validation work "
            f"together (point 20 alone {POINT_WORK}: rasterising, free cells, positions, blocked cells "
            "and obstacles); use fewer points, larger cells or smaller areas; this service's limit is "
            f"{20 * POINT_WORK} (max_validation_work)",
        )
    ]
    assert client.get("/studies").json()["items"] == []
    accepted = client.post("/studies", json=_study(20))
    assert accepted.status_code == 202, accepted.text
    assert rectangle.count == 20


def test_a_studys_points_stop_at_the_first_five_failing(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every point's start is outside the area, found once its grid is built: five are built and
    reported, the other twelve never rasterised, and the answer says so."""
    rectangle = Calls(monkeypatch, grid_module, "_rectangle_free")
    errors = _errors(client.post("/studies", json=_study(17, **{"start.x_m": [100 + i for i in range(17)]})))
    assert rectangle.count == 5
    assert errors == [
        *[(f"/vary/start.x_m/{i}", f"start: ({100 + i}, 5) m is outside the area") for i in range(5)],
        ("/vary", "12 more point(s) were not checked: validation stops after the first 5 failing points"),
    ]


@pytest.fixture
def few_compositions(sqlite_url: str) -> Iterator[TestClient]:
    with _client(sqlite_url, max_compositions=2000) as client:
        yield client


def test_a_mix_with_too_many_compositions_is_a_422_at_once(few_compositions: TestClient) -> None:
    """Counted when the mission is accepted (before, it was accepted and failed in the worker)."""
    mix = [{"profile": "wheeled", "available": 70}, {"profile": "quadruped", "available": 29}]  # 71 x 30 - 1
    errors = _errors(few_compositions.post("/missions", json=small_scenario(fleet={"mix": mix})))
    assert errors == [
        (
            "/fleet/mix",
            "2129 compositions (the product of each entry's available + 1, less one); this service's "
            "limit is 2000 (max_compositions)",
        )
    ]


def corridor() -> dict[str, Any]:
    """6 x 1 cells, 6 instants, one robot explores it all: 6 + 6 x 40 = 246 units to validate."""
    return small_scenario(
        area={"width_m": 60, "height_m": 10, "origin": dict(TEST_ORIGIN)},
        exploration_rate=1.0,
        target_response_time_s=60,
        fleet={"profile": "wheeled", "available": 3},
    )


def _report(plan: dict[str, Any]) -> dict[str, Any]:
    robot = plan["robots"][0]
    at = robot["path"][2]
    return {
        "elapsed_s": 20,
        "robots": [
            {
                "robot_id": 1,
                "status": "active",
                "x_m": at["x_m"],
                "y_m": at["y_m"],
                "battery_j": robot["battery_j"][2],
            }
        ],
    }


@pytest.mark.parametrize(("limit", "accepted"), [(246 + 6 * 115, True), (246 + 6 * 115 - 1, False)])
def test_a_replan_counts_its_parent_plan_before_reading_it(
    sqlite_url: str, monkeypatch: pytest.MonkeyPatch, limit: int, accepted: bool
) -> None:
    """The parent plan's 6 path points cost 115 units each: at the limit the replan is accepted,
    one unit below it is refused naming /robots, and the plan is never validated."""
    with _client(sqlite_url, max_validation_work=limit) as client:
        mission_id = client.post("/missions", json=corridor()).json()["id"]
        assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
        plan = client.get(f"/missions/{mission_id}/plan").json()
        assert sum(len(r["path"]) for r in plan["robots"]) == 6
        read = Calls(monkeypatch, missions_service.Plan, "model_validate")
        response = client.post(f"/missions/{mission_id}/replans", json=_report(plan))
        if accepted:
            assert response.status_code == 202, response.text
            assert read.count == 1
            return
        assert read.count == 0
        assert _errors(response) == [
            (
                "/robots",
                "replanning takes 936 work units: the parent plan's 6 path points 690, its scenario "
                f"246, the explored cells reported 0; this service's limit is {limit} (max_validation_work)",
            )
        ]


def test_validations_take_turns_for_a_slot_and_a_waiting_one_is_refused_with_retry_after(
    sqlite_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One slot: while a validation holds it, a second POST waits and, past validation_wait_s, is a
    503 with Retry-After (nothing stored); reads are answered all the while (waiting holds no
    thread). Once the slot is free the same POST is accepted."""
    entered, release = threading.Event(), threading.Event()
    check = missions_service.check_service_limits

    def held(scenario: Any, settings: Settings) -> None:
        if scenario.name == "held":
            entered.set()
            assert release.wait(60), "the test never released the validation"
        check(scenario, settings)

    monkeypatch.setattr(missions_service, "check_service_limits", held)
    with _client(sqlite_url, validation_concurrency=1, validation_wait_s=0.5, retry_after_s=3) as client:
        first: dict[str, Any] = {}
        holder = threading.Thread(
            target=lambda: first.update(response=client.post("/missions", json=small_scenario(name="held")))
        )
        holder.start()
        try:
            assert entered.wait(60)
            busy = client.post("/missions", json=small_scenario(name="waits"))
            assert busy.status_code == 503, busy.text
            assert busy.headers["Retry-After"] == "3"
            assert busy.json()["type"] == "urn:sarplan:problem:validation-busy"
            for _ in range(3):
                assert client.get("/missions").status_code == 200
        finally:
            release.set()
            holder.join(60)
        assert first["response"].status_code == 202, first["response"].text
        assert [m["name"] for m in client.get("/missions").json()["items"]] == ["held"]
        assert client.post("/missions", json=small_scenario(name="waits")).status_code == 202


def test_a_mission_reads_only_the_stored_profiles_it_names(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A tenant's many stored profiles cost a request only the one it names (they were all
    parsed on every POST)."""
    base = client.get("/profiles/wheeled").json()
    for i in range(5):
        profile = {k: v for k, v in base.items() if k not in ("read_only", "links")} | {"name": f"mine-{i}"}
        assert client.put(f"/profiles/mine-{i}", json=profile).status_code == 201, profile
    parsed = Calls(monkeypatch, missions_service, "parse_profile")
    fleet = {"profile": "mine-3", "available": 2}
    assert client.post("/missions", json=small_scenario(fleet=fleet)).status_code == 202
    assert parsed.count == 1
