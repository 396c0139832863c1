"""Text PostgreSQL cannot store (NUL, lone UTF-16 surrogates) is a 400 naming where it was, on
the real PostgreSQL, wherever a request can carry it: each field the abuse run found, every
path parameter of the document, the query, the headers. Each of these was a 500 before (the
query failed in psycopg or PostgreSQL, or the answer could not be encoded)."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from typing import Any

import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.body import check_storable, parse_json
from app.api.main import create_app
from app.config import Settings
from app.services.errors import UnstorableTextError
from app.services.keys import create_key
from tests.conftest import small_scenario

PROBLEM = "urn:sarplan:problem:unstorable-text"
NUL = "U+0000 (NUL) at character 1 cannot be stored"
SURROGATE = "U+D800 (a lone UTF-16 surrogate, not a character) at character 1 cannot be stored"


@pytest.fixture
def client(broker_settings: Settings, clean_pg: Engine) -> Iterator[TestClient]:
    """The app on the run's PostgreSQL, with an admin key (no worker: nothing here is planned)."""
    with TestClient(create_app(broker_settings)) as client:
        key = create_key(clean_pg, tenant="default", role="admin").key
        client.headers["Authorization"] = f"Bearer {key}"
        yield client


def _refused(response: Any, **where: str) -> str:
    """Assert the 400 problem and that its one error names ``where`` (pointer or parameter);
    return that error's detail."""
    assert response.status_code == 400, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["type"] == PROBLEM
    [error] = problem["errors"]
    assert {k: v for k, v in error.items() if k != "detail"} == where, problem
    return str(error["detail"])


def _post_raw(client: TestClient, path: str, body: str, method: str = "POST", **headers: str) -> Any:
    """``body`` sent as written (json= would escape a lone surrogate's own way)."""
    return client.request(
        method, path, content=body.encode(), headers={"Content-Type": "application/json", **headers}
    )


def _nothing_stored(engine: Engine) -> None:
    with engine.connect() as conn:
        for table in ("missions", "studies"):
            assert conn.execute(sa.text(f"SELECT count(*) FROM {table}")).scalar_one() == 0
        assert conn.execute(sa.text("SELECT count(*) FROM profiles WHERE NOT builtin")).scalar_one() == 0


# --- the body -----------------------------------------------------------------------------------


def _profile(**changes: Any) -> dict[str, Any]:
    return {
        "name": "rover",
        "rx_w": 4.0,
        "tx_w": 5.0,
        "sensing_w": 12.0,
        "idle_w": 0.3,
        "motion_w_at_mps": [[1.0, 7.4]],
        "battery_j": 50_000.0,
        "max_speed_mps": 2.0,
        **changes,
    }


LAUNCH_POINTS = [{"x_m": 5, "y_m": 5}, {"name": "a\x00b", "x_m": 15, "y_m": 5}]
STUDY = {"name": "a\x00b", "scenario": small_scenario(), "vary": {"exploration_rate": [0.5]}}
BODIES: list[tuple[str, str, dict[str, Any], str]] = [
    ("POST", "/missions", small_scenario(name="a\x00b"), "/name"),
    ("POST", "/missions", small_scenario(description="a\x00b"), "/description"),
    ("POST", "/missions", small_scenario(start=None, launch_points=LAUNCH_POINTS), "/launch_points/1/name"),
    ("POST", "/profiles", _profile(description="a\x00b"), "/description"),
    ("PUT", "/profiles/rover", _profile(description="a\x00b"), "/description"),
    ("POST", "/keys", {"role": "viewer", "label": "a\x00b"}, "/label"),
    ("POST", "/studies", STUDY, "/name"),
]


@pytest.mark.parametrize(
    ("method", "path", "body", "pointer"), BODIES, ids=[f"{m} {p} {q}" for m, p, _, q in BODIES]
)
def test_a_nul_in_a_body_field_is_a_400_naming_the_field(
    client: TestClient, clean_pg: Engine, method: str, path: str, body: dict[str, Any], pointer: str
) -> None:
    assert _refused(client.request(method, path, json=body), pointer=pointer) == NUL
    _nothing_stored(clean_pg)
    with clean_pg.connect() as conn:
        assert conn.execute(sa.text("SELECT count(*) FROM api_keys")).scalar_one() == 1  # the test's


def test_a_lone_surrogate_in_a_body_is_a_400_naming_the_field(client: TestClient, clean_pg: Engine) -> None:
    """JSON's ``\\ud800`` decodes to a lone surrogate, which has no UTF-8 form. The planner's
    typed fields refused it already (a 422 "unable to parse raw data as a unicode string"); the
    body reader now refuses it in any string, as the 400 of a NUL."""
    body = json.dumps(small_scenario(name="NAME")).replace("NAME", "a\\ud800")
    assert _refused(_post_raw(client, "/missions", body), pointer="/name") == SURROGATE
    # In a member name, the pointer is the object's, and the detail quotes the name escaped.
    body = json.dumps(small_scenario(area={"width_m": 30, "height_m": 30, "NAME": 1})).replace(
        "NAME", "a\\ud800"
    )
    detail = _refused(_post_raw(client, "/missions", body), pointer="/area")
    assert detail == f"the member name 'a\\ud800': {SURROGATE}"
    # An escaped backslash before "u0000" is no NUL: the mission is accepted (and then queued).
    accepted = _post_raw(client, "/missions", json.dumps(small_scenario(name="a\\u0000b")))
    assert accepted.status_code == 202, accepted.text
    assert accepted.json()["name"] == "a\\u0000b"


def test_a_surrogate_in_a_replan_report_is_a_400(client: TestClient, clean_pg: Engine) -> None:
    """A member name (was a 422 at the whole body)."""
    mission = client.post("/missions", json=small_scenario())
    assert mission.status_code == 202, mission.text
    body = json.dumps({"elapsed_s": 0, "robots": [{"robot_id": 1, "status": "lost"}], "NAME": 1})
    response = _post_raw(
        client, f"/missions/{mission.json()['id']}/replans", body.replace("NAME", "a\\ud800")
    )
    assert _refused(response, pointer="") == f"the member name 'a\\ud800': {SURROGATE}"


def test_the_body_walk_names_the_first_bad_text_in_document_order() -> None:
    with pytest.raises(UnstorableTextError) as raised:
        check_storable({"a": ["ok", {"b": "x\x00"}], "c": "\x00"})
    assert raised.value.pointer == "/a/1/b"
    assert raised.value.reason == "U+0000 (NUL) at character 1 cannot be stored"
    # "~" and "/" in a member name are escaped in the pointer (RFC 6901).
    with pytest.raises(UnstorableTextError) as raised:
        parse_json(b'{"a/b~": "\\udfff"}', max_depth=8)
    assert raised.value.pointer == "/a~1b~0"
    check_storable({"fine": ["\u00e9", "\U0001f916", 1, None, True]})


# --- the path, the query, the headers -------------------------------------------------------


def _operations_with_path_parameters(client: TestClient) -> list[tuple[str, str, list[str]]]:
    document = client.get("/openapi.json").json()
    found = []
    for template, item in document["paths"].items():
        names = re.findall(r"\{([^}]+)\}", template)
        for method in item:
            if names and method in ("get", "post", "put", "delete"):
                found.append((method.upper(), template, names))
    return found


def test_a_nul_in_any_path_parameter_is_a_400_naming_it(client: TestClient, clean_pg: Engine) -> None:
    """Every operation of the document with a path parameter, each parameter in turn."""
    operations = _operations_with_path_parameters(client)
    assert len(operations) >= 20, operations
    for method, template, names in operations:
        for bad in names:
            path = template
            for name in names:
                path = path.replace(f"{{{name}}}", "a%00b" if name == bad else "1")
            response = client.request(method, path, json=_profile() if method == "PUT" else None)
            assert _refused(response, parameter=bad) == NUL, (method, path)
    _nothing_stored(clean_pg)


def test_a_nul_in_a_path_no_route_matches_is_a_400(client: TestClient) -> None:
    assert _refused(client.get("/nowhere%00")) == "U+0000 (NUL) at character 8 cannot be stored"
    # The dashboard's files (a route the document leaves out: "the path").
    assert _refused(client.get("/assets/a%00b.js")) == "U+0000 (NUL) at character 9 cannot be stored"


@pytest.mark.parametrize(
    "query",
    ["study_id=a%00b", "status=queued&study_id=%00", "cursor=a%00b", "limit=1%00"],
)
def test_a_nul_in_a_query_parameter_is_a_400_naming_it(client: TestClient, query: str) -> None:
    name = query.split("%00")[0].rsplit("&", 1)[-1].split("=")[0]
    detail = _refused(client.get(f"/missions?{query}"), parameter=name)
    assert detail.startswith("U+0000 (NUL)")


def test_a_nul_in_a_query_parameter_name_is_a_400(client: TestClient) -> None:
    assert _refused(client.get("/studies?a%00b=1")) == NUL


@pytest.mark.parametrize(
    ("header", "value"),
    [
        ("Idempotency-Key", "a\x00b"),
        ("Authorization", "Bearer sarplan_\x00"),
        ("If-None-Match", '"a\x00b"'),
    ],
)
def test_a_nul_in_a_header_is_a_400_naming_it(
    client: TestClient, clean_pg: Engine, header: str, value: str
) -> None:
    response = client.post("/missions", json=small_scenario(), headers={header: value})
    detail = _refused(response, parameter=header.lower())
    assert detail.startswith("U+0000 (NUL)")
    _nothing_stored(clean_pg)
