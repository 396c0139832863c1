"""A succeeded mission's documents (the JSON plan, every export, every figure, the map) are
rendered once and served as stored bytes, on PostgreSQL + Redis + Celery: the stored bytes are
the planner's fresh render of the stored plan, in identity, gzip and brotli alike, with an ETag
per coding and 304s that read no bytes; one render for concurrent first requests; a client that
goes away stops its render; another tenant gets 404; a replan has its own bytes; a listing loads
no plan document, scenario or study request."""

from __future__ import annotations

import asyncio
import gzip
import json
import re
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import brotli
import pytest
import sqlalchemy as sa
from fastapi.testclient import TestClient
from sqlalchemy.engine import Engine

from app.api.cache import STATUS_CACHE_ENTRIES, FinishedDocuments
from app.api.documents import StoredDocuments, preferred_coding
from app.config import Settings
from app.db import repository as repo
from app.db.engine import read_scope
from app.planner import EXPORT_FORMATS, Plan, parse_scenario
from app.planner.output.figures import FIGURE_NAMES, render_figure
from app.planner.output.site_map import plan_map
from app.services.keys import create_key
from tests.conftest import FINISHED, small_scenario, wait_for_status

FIGURES = [f"{name}.{fmt}" for name in FIGURE_NAMES for fmt in ("svg", "png")]


def _documents(client: TestClient) -> StoredDocuments:
    documents: StoredDocuments = client.app.state.documents  # type: ignore[attr-defined]
    return documents


def _finished(client: TestClient, **changes: Any) -> str:
    mission_id: str = client.post("/missions", json=small_scenario(**changes)).json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    return mission_id


def _raw(client: TestClient, path: str, coding: str, **headers: str) -> tuple[int, dict[str, str], bytes]:
    """Status, headers and the bytes as sent (not decoded by the client)."""
    with client.stream("GET", path, headers={"Accept-Encoding": coding, **headers}) as response:
        return response.status_code, dict(response.headers), b"".join(response.iter_raw())


def _json(document: Any) -> bytes:
    return json.dumps(document, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()


def _fresh_renders(engine: Engine, settings: Settings, mission_id: str) -> dict[str, bytes]:
    """Every document of the mission, drawn now by the planner from the stored plan (URL path
    after /missions/{id}/ -> bytes), independently of the service's rendering code."""
    with read_scope(engine) as session:
        mission = repo.get_mission(session, mission_id)
        row = repo.get_plan(session, mission_id)
        assert mission is not None and row is not None
        scenario_doc, document = mission.scenario, row.document
    plan = Plan.model_validate(document)
    scenario = parse_scenario(scenario_doc)
    out = {"plan": _json(document)}
    out |= {f"plan.{name}": fmt.render(plan, scenario).encode() for name, fmt in EXPORT_FORMATS.items()}
    for filename in FIGURES:
        name, fmt = filename.split(".")
        out[f"figures/{filename}"] = render_figure(plan, name, fmt)
    assert plan.scenario is not None
    for frame in ("local", "lonlat"):
        laid_out = plan_map(plan, parse_scenario(plan.scenario), settings.planner_limits, frame)
        out[f"map?frame={frame}"] = _json(laid_out.model_dump(mode="json"))
    return out


def _stored_tags(engine: Engine, mission_id: str, doc: str) -> dict[str, str]:
    name = doc.replace("?frame=local", "").replace("?frame=", ".")
    with engine.connect() as conn:
        query = "SELECT coding, etag FROM rendered_documents WHERE mission_id = :m AND name = :n"
        return {row[0]: row[1] for row in conn.execute(sa.text(query), {"m": mission_id, "n": name})}


def test_every_document_is_the_fresh_render_in_every_coding(
    broker_client: TestClient, broker_settings: Settings, clean_pg: Engine
) -> None:
    mission_id = _finished(broker_client)
    fresh = _fresh_renders(clean_pg, broker_settings, mission_id)
    assert len(fresh) == 1 + len(EXPORT_FORMATS) + len(FIGURES) + 2
    for doc, expected in fresh.items():
        path = f"/missions/{mission_id}/{doc}"
        status, identity, body = _raw(broker_client, path, "identity")
        assert (status, body) == (200, expected), doc
        assert "content-encoding" not in identity and identity["content-length"] == str(len(expected))
        tags = {"identity": identity["etag"]}
        if doc.endswith(".png"):  # already compressed: stored and sent as it is
            status, sent, body = _raw(broker_client, path, "gzip, br")
            assert (status, body, sent["etag"]) == (200, expected, identity["etag"]), doc
            assert "content-encoding" not in sent
        else:
            for coding, decompress in (("gzip", gzip.decompress), ("br", brotli.decompress)):
                status, sent, body = _raw(broker_client, path, coding)
                assert status == 200 and sent["content-encoding"] == coding, doc
                assert decompress(body) == expected, (doc, coding)
                assert sent["content-length"] == str(len(body))
                assert "accept-encoding" in sent["vary"].lower()
                tags[coding] = sent["etag"]
            assert len(set(tags.values())) == 3, (doc, tags)  # a strong ETag per coding
        # Sent with the tags stored beside the bytes, not tags hashed again from the body.
        assert tags == _stored_tags(clean_pg, mission_id, doc), doc
        for coding, etag in tags.items():
            assert etag.startswith('"') and not etag.startswith("W/")
            status, not_modified, body = _raw(broker_client, path, coding, **{"If-None-Match": etag})
            assert (status, body, not_modified["etag"]) == (304, b"", etag), (doc, coding)
            head = broker_client.head(path, headers={"Accept-Encoding": coding})
            assert (head.status_code, head.content, head.headers["etag"]) == (200, b"", etag)
            if coding != "identity":
                # Another coding's tag does not validate this one.
                status, _, body = _raw(broker_client, path, coding, **{"If-None-Match": tags["identity"]})
                assert status == 200 and body, (doc, coding)


def test_accept_encoding_prefers_the_highest_q_then_brotli() -> None:
    offered = {"br", "gzip", "identity"}
    assert preferred_coding(None, offered) == "identity"
    assert preferred_coding("gzip, deflate", offered) == "gzip"
    assert preferred_coding("gzip, deflate, br", offered) == "br"
    assert preferred_coding("br;q=0.5, gzip", offered) == "gzip"
    assert preferred_coding("*", offered) == "br"
    assert preferred_coding("br;q=0, gzip;q=0", offered) == "identity"
    assert preferred_coding("gzip, br", {"identity"}) == "identity"


@contextmanager
def _inserts_held(engine: Engine) -> Iterator[None]:
    """Stored documents can be read but not written until the block ends (a render then waits
    at its insert, however fast the machine)."""
    with engine.connect() as conn:
        conn.execute(sa.text("LOCK TABLE rendered_documents IN EXCLUSIVE MODE"))
        yield
        conn.rollback()


def _wait(condition: Any, what: str, timeout_s: float = 120.0) -> None:
    done = threading.Event()
    for _ in range(int(timeout_s / 0.05)):
        if condition():
            return
        done.wait(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _stored_rows(engine: Engine, mission_id: str, name: str) -> int:
    with engine.connect() as conn:
        query = "SELECT count(*) FROM rendered_documents WHERE mission_id = :m AND name = :n"
        return int(conn.execute(sa.text(query), {"m": mission_id, "n": name}).scalar_one())


def test_concurrent_first_requests_share_one_render(broker_client: TestClient, clean_pg: Engine) -> None:
    mission_id = _finished(broker_client)
    documents = _documents(broker_client)
    path = f"/missions/{mission_id}/plan.geojson"
    answers: list[tuple[int, bytes]] = []

    def fetch() -> None:
        response = broker_client.get(path, headers={"Accept-Encoding": "identity"})
        answers.append((response.status_code, response.content))

    with _inserts_held(clean_pg):
        threads = [threading.Thread(target=fetch) for _ in range(6)]
        for thread in threads:
            thread.start()
        _wait(lambda: documents.waiting(mission_id, "plan.geojson") == 6, "six requests on one render")
        _wait(lambda: documents.renderer.renders == 1, "the render to start")
    for thread in threads:
        thread.join(timeout=120)
    assert len(answers) == 6 and {status for status, _ in answers} == {200}
    assert len({body for _, body in answers}) == 1
    assert broker_client.get(path).status_code == 200
    assert documents.renderer.renders == 1  # the later ones were served the stored bytes
    assert _stored_rows(clean_pg, mission_id, "plan.geojson") == 3


def test_a_client_that_goes_away_stops_the_render(broker_client: TestClient, clean_pg: Engine) -> None:
    mission_id = _finished(broker_client)
    documents = _documents(broker_client)
    app = broker_client.app
    sent: list[dict[str, Any]] = []

    async def request_and_leave() -> None:
        left = asyncio.Event()
        first = True

        async def receive() -> dict[str, Any]:
            nonlocal first
            if first:
                first = False
                return {"type": "http.request", "body": b"", "more_body": False}
            await left.wait()
            return {"type": "http.disconnect"}

        async def send(message: dict[str, Any]) -> None:
            sent.append(message)

        scope = {
            "type": "http",
            "asgi": {"version": "3.0"},
            "http_version": "1.1",
            "method": "GET",
            "scheme": "http",
            "path": f"/missions/{mission_id}/plan.kml",
            "raw_path": f"/missions/{mission_id}/plan.kml".encode(),
            "root_path": "",
            "query_string": b"",
            "headers": [(b"host", b"testserver")],
            "client": ("127.0.0.1", 50000),
            "server": ("testserver", 80),
        }
        answer = asyncio.ensure_future(app(scope, receive, send))  # type: ignore[arg-type]
        while documents.renderer.renders == 0 and not answer.done():
            await asyncio.sleep(0.05)
        left.set()
        await asyncio.wait_for(answer, timeout=120)

    with _inserts_held(clean_pg):
        asyncio.run(request_and_leave())
        _wait(lambda: documents.renderer.killed == 1, "the render to be stopped")
        assert documents.waiting(mission_id, "plan.kml") == 0
    assert _stored_rows(clean_pg, mission_id, "plan.kml") == 0  # the render was stopped, not finished
    assert not any(m.get("status") == 200 for m in sent)
    # The next request renders it again, in a new rendering process.
    response = broker_client.get(f"/missions/{mission_id}/plan.kml")
    assert response.status_code == 200 and response.content.startswith(b"<?xml")
    assert documents.renderer.renders == 2
    assert _stored_rows(clean_pg, mission_id, "plan.kml") == 3


@pytest.fixture
def statements(clean_pg: Engine) -> Iterator[list[str]]:
    """The SQL every engine of this process sends while the test runs."""
    seen: list[str] = []

    def capture(conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        seen.append(statement)

    sa.event.listen(sa.engine.Engine, "before_cursor_execute", capture)
    yield seen
    sa.event.remove(sa.engine.Engine, "before_cursor_execute", capture)


def _selects(statements: list[str], column: str) -> list[str]:
    """The statements that read the whole of ``table.column`` (SQLAlchemy qualifies every column
    it selects; ``column -> 'key'`` reads one field of a JSON document inside the database)."""
    whole = re.compile(re.escape(column) + r"(?!\w|\s*->)")
    return [
        s
        for s in statements
        if s.lstrip().upper().startswith("SELECT") and whole.search(s.split(" FROM ")[0])
    ]


def test_a_304_and_a_head_read_no_stored_bytes(
    broker_client: TestClient, clean_pg: Engine, broker_settings: Settings, statements: list[str]
) -> None:
    mission_id = _finished(broker_client)
    path = f"/missions/{mission_id}/plan"
    etag = broker_client.get(path, headers={"Accept-Encoding": "gzip"}).headers["etag"]
    assert _selects(statements, "rendered_documents.content") == []  # rendered now: bytes in hand
    from app.api.main import create_app

    with TestClient(create_app(broker_settings)) as fresh:  # another API process: nothing remembered
        statements.clear()
        response = fresh.get(path, headers={"Accept-Encoding": "gzip", "If-None-Match": etag})
        assert (response.status_code, response.headers["etag"]) == (304, etag)
        head = fresh.head(path, headers={"Accept-Encoding": "gzip"})
        assert (head.status_code, head.headers["etag"]) == (200, etag)
        assert _selects(statements, "rendered_documents.content") == []
        assert _selects(statements, "plans.document") == []
        assert fresh.get(path, headers={"Accept-Encoding": "gzip"}).status_code == 200
        assert len(_selects(statements, "rendered_documents.content")) == 1
        assert _documents(fresh).renderer.renders == 0  # stored by the other process: not drawn again


def test_another_tenants_stored_documents_are_404(broker_client: TestClient, clean_pg: Engine) -> None:
    alpha = {"Authorization": f"Bearer {create_key(clean_pg, tenant='alpha', role='operator').key}"}
    beta = {"Authorization": f"Bearer {create_key(clean_pg, tenant='beta', role='operator').key}"}
    broker_client.headers.update(alpha)
    mission_id = _finished(broker_client)
    docs = ["plan", "plan.geojson", "plan.csv", "figures/battery.png", "figures/explored.svg", "map"]
    for doc in docs:
        path = f"/missions/{mission_id}/{doc}"
        mine = broker_client.get(path, headers=alpha)
        assert mine.status_code == 200, doc
        for headers in (beta, {**beta, "If-None-Match": mine.headers["etag"]}):
            theirs = broker_client.get(path, headers=headers)
            assert theirs.status_code == 404, (doc, theirs.status_code)
            assert theirs.json()["detail"] == f"no mission with id {mission_id!r}"
        assert broker_client.head(path, headers=beta).status_code == 404


def test_a_replan_has_its_own_documents(
    broker_client: TestClient, clean_pg: Engine, broker_settings: Settings
) -> None:
    parent_id = _finished(broker_client)
    parent_plan = broker_client.get(f"/missions/{parent_id}/plan").json()
    parent_geojson = broker_client.get(f"/missions/{parent_id}/plan.geojson").content
    robot = parent_plan["robots"][0]
    at = robot["path"][1]
    report = {
        "elapsed_s": 10,
        "robots": [
            {
                "robot_id": robot["robot_id"],
                "status": "active",
                "x_m": at["x_m"],
                "y_m": at["y_m"],
                "battery_j": robot["battery_j"][1] / 2,
            },
            *({"robot_id": r["robot_id"], "status": "lost"} for r in parent_plan["robots"][1:]),
        ],
        "explored_cells": "as_planned",
    }
    created = broker_client.post(f"/missions/{parent_id}/replans", json=report)
    assert created.status_code == 202, created.text
    child_id = created.json()["id"]
    assert wait_for_status(broker_client, child_id, FINISHED)["status"] == "succeeded"
    fresh = _fresh_renders(clean_pg, broker_settings, child_id)
    for doc in ("plan", "plan.geojson"):
        response = broker_client.get(f"/missions/{child_id}/{doc}")
        assert response.content == fresh[doc], doc
    assert fresh["plan"] != _json(parent_plan) and fresh["plan.geojson"] != parent_geojson
    assert broker_client.get(f"/missions/{parent_id}/plan.geojson").content == parent_geojson


def test_listings_load_no_plan_scenario_or_study_request(
    broker_client: TestClient, statements: list[str]
) -> None:
    mission_id = _finished(broker_client)
    broker_client.post(
        "/studies",
        json={
            "name": "s",
            "scenario": small_scenario(),
            "vary": {"fleet.available": [1, 2]},
            "curves": {"fleet_sizes": [1]},
        },
    )
    statements.clear()
    missions = broker_client.get("/missions?limit=100")
    assert missions.status_code == 200 and [m["id"] for m in missions.json()["items"]] == [mission_id]
    replans = broker_client.get(f"/missions/{mission_id}/replans")
    assert replans.status_code == 200
    studies = broker_client.get("/studies?limit=100")
    assert studies.status_code == 200
    [study] = studies.json()["items"]
    assert set(study["links"]["figures"]) == {"fleet_size-fleet.available", "curves"}
    for column in ("plans.document", "missions.scenario", "missions.replan", "studies.request"):
        assert _selects(statements, column) == [], column
    assert _selects(statements, "missions.status")  # the listings did read missions


def test_a_page_of_finished_missions_is_their_status_documents_read_once(
    broker_client: TestClient, statements: list[str]
) -> None:
    """Each item of ``GET /missions`` is the mission's status document as ``GET /missions/{id}``
    sends it; once a finished mission's is rendered (by either), a page holding it reads neither
    its trials nor its plan summary again, only the page's rows."""
    first, second = _finished(broker_client), _finished(broker_client, name="second")
    # Their polls kept their documents; a fresh process's cache has none.
    broker_client.app.state.status_cache = FinishedDocuments(STATUS_CACHE_ENTRIES)  # type: ignore[attr-defined]
    statements.clear()
    page = broker_client.get("/missions?limit=100")
    assert page.status_code == 200
    assert _selects(statements, "trials.document")  # rendered now: the trials were read
    items = page.json()["items"]
    assert [item["id"] for item in items] == [second, first]
    for item in items:
        assert item == broker_client.get(f"/missions/{item['id']}").json()
    statements.clear()
    again = broker_client.get("/missions?limit=100")
    assert again.content == page.content
    assert _selects(statements, "trials.document") == []
    assert _selects(statements, "plans.fleet_size") == []
    assert _selects(statements, "missions.status")  # the page's rows were read
