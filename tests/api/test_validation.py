"""Bad mission bodies: one test per validation rule family. Each answer is a 422 problem
document naming every bad field by JSON pointer, and nothing is stored or queued."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.config import Settings
from tests.conftest import TEST_HOSTS, small_scenario

INVALID = "urn:sarplan:problem:invalid-scenario"
LIMIT = "urn:sarplan:problem:limit-exceeded"


@pytest.fixture
def client(sqlite_url: str) -> Iterator[TestClient]:
    settings = Settings(
        database_url=sqlite_url, max_cells=30, solver_time_limit_s=60, allowed_hosts=TEST_HOSTS
    )
    with TestClient(create_app(settings)) as client:
        yield client


def rejected(client: TestClient, body: Any, type_: str = INVALID) -> list[dict[str, str]]:
    response = client.post("/missions", json=body)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["type"] == type_
    assert problem["status"] == 422
    assert set(problem) == {"type", "title", "status", "detail", "instance", "errors"}
    assert client.get("/missions").json()["items"] == [], "an invalid mission was stored"
    errors: list[dict[str, str]] = problem["errors"]
    return errors


def test_unknown_and_missing_fields(client: TestClient) -> None:
    body = small_scenario(colour="red", cell_size_m=None)
    assert rejected(client, body) == [
        {"pointer": "/cell_size_m", "detail": "field required"},
        {"pointer": "/colour", "detail": "unknown field"},
    ]


def test_rates_outside_zero_one(client: TestClient) -> None:
    assert rejected(client, small_scenario(exploration_rate=1.5)) == [
        {"pointer": "/exploration_rate", "detail": "Input should be less than or equal to 1"}
    ]


def test_non_positive_sizes_and_times(client: TestClient) -> None:
    body = small_scenario(cell_size_m=0, speed_mps=-1)
    assert rejected(client, body) == [
        {"pointer": "/cell_size_m", "detail": "Input should be greater than 0"},
        {"pointer": "/speed_mps", "detail": "Input should be greater than 0"},
    ]


def test_response_time_shorter_than_an_epoch(client: TestClient) -> None:
    assert rejected(client, small_scenario(target_response_time_s=5)) == [
        {"pointer": "/target_response_time_s", "detail": "5 s is shorter than one epoch (10 s)"}
    ]


def test_start_outside_the_area_or_in_an_obstacle(client: TestClient) -> None:
    assert rejected(client, small_scenario(start={"x_m": 35, "y_m": 5})) == [
        {"pointer": "/start", "detail": "(35, 5) m is outside the area"}
    ]
    walled = small_scenario(obstacles=[{"x_m": 0, "y_m": 0, "width_m": 10, "height_m": 10}])
    assert rejected(client, walled) == [
        {
            "pointer": "/start",
            "detail": "(5, 5) m lies in cell [0, 0], which is in an obstacle or outside the area",
        }
    ]


def test_a_start_time_without_a_utc_offset(client: TestClient) -> None:
    assert rejected(client, small_scenario(start_time="2026-05-01T08:00:00")) == [
        {
            "pointer": "/start_time",
            "detail": "a time without a UTC offset names no instant: end it with Z or +hh:mm, "
            "e.g. 2026-05-01T08:00:00Z",
        }
    ]


def test_unknown_profile(client: TestClient) -> None:
    body = small_scenario(fleet={"profile": "hovercraft", "available": 2})
    assert rejected(client, body) == [
        {
            "pointer": "/fleet/profile",
            "detail": "unknown energy profile 'hovercraft'; known profiles: quadruped, wheeled",
        }
    ]


def test_speed_above_the_profiles_maximum(client: TestClient) -> None:
    assert rejected(client, small_scenario(speed_mps=3.0)) == [
        {"pointer": "/speed_mps", "detail": "3 m/s is above the maximum speed of profile 'wheeled' (2 m/s)"}
    ]


def test_area_without_a_free_cell(client: TestClient) -> None:
    body = small_scenario(obstacles=[{"x_m": 0, "y_m": 0, "width_m": 30, "height_m": 30}], start=None)
    assert rejected(client, body) == [
        {
            "pointer": "/area",
            "detail": "the area has no free cell (every cell centre is outside it or blocked)",
        }
    ]


def test_configured_limits_are_named_with_their_numbers(client: TestClient) -> None:
    big = small_scenario(area={"width_m": 100, "height_m": 100})
    assert rejected(client, big, LIMIT) == [
        {
            "pointer": "/cell_size_m",
            "detail": "100 free cells exceed the configured limit of 30; use larger cells",
        }
    ]
    slow = small_scenario(solver={"time_limit_s": 500})
    assert rejected(client, slow, LIMIT) == [
        {
            "pointer": "/solver/time_limit_s",
            "detail": "500 s per trial exceeds this service's limit of 60 s",
        }
    ]


def test_body_that_is_not_json_or_not_an_object(client: TestClient) -> None:
    response = client.post("/missions", content=b"{bad", headers={"content-type": "application/json"})
    # Not JSON at all is a malformed request (400); JSON that is not a scenario is a 422.
    assert response.status_code == 400
    assert response.json() == {
        "type": "urn:sarplan:problem:malformed-request",
        "title": "Malformed request",
        "status": 400,
        "detail": "the body is not valid JSON: Expecting property name enclosed in double quotes: "
        "line 1 column 2 (char 1)",
        "instance": "/missions",
    }
    assert rejected(client, [1, 2]) == [
        {"pointer": "", "detail": "Input should be a valid dictionary or instance of Scenario"}
    ]
