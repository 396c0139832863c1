"""HTTP as clients expect it (issue 8 items 3-5): request bodies, status codes, Allow, HEAD,
content negotiation, ETag, CORS, security headers, and an OpenAPI document that says so.

Embedded mode on a SQLite file of the test's own. Body reading is exercised through ``/echo``, a
route of the test app that calls :func:`app.api.body.read_json_body` like the real routes, and
directly with ASGI ``receive`` callables that count what was read.
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import json
import re
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi import Request
from fastapi.testclient import TestClient
from starlette.types import Message

from app.api.body import MAX_INTEGER_DIGITS, json_depth_exceeds, read_body, read_json_body
from app.api.errors import status_of, www_authenticate
from app.api.main import create_app
from app.config import Settings
from app.services.errors import (
    ForbiddenError,
    InvalidKeyError,
    MalformedRequestError,
    NotAcceptableError,
    PayloadTooLargeError,
    QuotaExceededError,
    UnauthorizedError,
    UnsupportedMediaTypeError,
)
from tests.conftest import FINISHED, TEST_HOSTS, TEST_RATE, small_scenario, wait_for_status

LIMIT = 64 * 1024
DEPTH = 8
DESK = "https://desk.example"
EVIL = "https://evil.example"
PROBLEM = "application/problem+json"


def _settings(sqlite_url: str, **changes: Any) -> Settings:
    return Settings(
        database_url=sqlite_url, rate_limit_per_minute=TEST_RATE, allowed_hosts=TEST_HOSTS, **changes
    )


def _with_echo(settings: Settings) -> Any:
    app = create_app(settings)

    @app.post("/echo")
    async def echo(request: Request) -> Any:
        return {"body": await read_json_body(request, settings)}

    return app


@pytest.fixture
def echo(sqlite_url: str) -> Iterator[TestClient]:
    settings = _settings(sqlite_url, max_body_bytes=LIMIT, max_json_depth=DEPTH)
    with TestClient(_with_echo(settings)) as client:
        yield client


@pytest.fixture
def cors(sqlite_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(_settings(sqlite_url, cors_origins=[DESK]))) as client:
        yield client


def _post(client: TestClient, body: bytes | str, content_type: str | None = "application/json") -> Any:
    headers = {"Content-Type": content_type} if content_type is not None else {}
    return client.post("/echo", content=body, headers=headers)


def _problem(response: Any, status: int, type_: str) -> dict[str, Any]:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == PROBLEM
    assert response.headers["cache-control"] == "no-store"
    doc: dict[str, Any] = response.json()
    assert doc["status"] == status
    assert doc["type"] == f"urn:sarplan:problem:{type_}"
    return doc


# --- status mapping -------------------------------------------------------------------------


def test_the_new_errors_map_to_their_statuses() -> None:
    assert [
        int(status_of(e("x")))
        for e in (
            MalformedRequestError,
            UnauthorizedError,
            InvalidKeyError,
            ForbiddenError,
            NotAcceptableError,
            PayloadTooLargeError,
            UnsupportedMediaTypeError,
        )
    ] == [400, 401, 401, 403, 406, 413, 415]
    assert status_of(QuotaExceededError("x", retry_after_s=7)) == 429
    assert www_authenticate(UnauthorizedError("x")) == 'Bearer realm="sarplan"'
    assert www_authenticate(InvalidKeyError("x")) == 'Bearer realm="sarplan", error="invalid_token"'


# --- 415 ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content_type",
    [
        None,
        "text/plain",
        "application/x-www-form-urlencoded",
        "multipart/form-data; boundary=x",
        "application/merge-patch+json",
        "application/json; charset=latin-1",
        "application/jsonx",
    ],
)
def test_a_body_that_is_not_json_is_415(echo: TestClient, content_type: str | None) -> None:
    response = _post(echo, b'{"a": 1}', content_type)
    _problem(response, 415, "unsupported-media-type")
    assert response.headers["accept"] == "application/json"


@pytest.mark.parametrize("content_type", ["application/json", "Application/JSON; charset=UTF-8"])
def test_json_with_or_without_a_utf8_charset_is_read(echo: TestClient, content_type: str) -> None:
    response = _post(echo, '{"name": "café"}'.encode(), content_type)
    assert response.status_code == 200, response.text
    assert response.json() == {"body": {"name": "café"}}


# --- 413 ----------------------------------------------------------------------------------------


def _request(headers: dict[str, str], chunks: Iterator[bytes], pulled: list[int]) -> Request:
    async def receive() -> Message:
        chunk = next(chunks, None)
        pulled.append(len(chunk or b""))
        return {"type": "http.request", "body": chunk or b"", "more_body": chunk is not None}

    scope = {
        "type": "http",
        "method": "POST",
        "path": "/echo",
        "headers": [(k.lower().encode(), v.encode()) for k, v in headers.items()],
    }
    return Request(scope, receive)


def _chunks(total: int, size: int = 1024) -> Iterator[bytes]:
    for _ in range(total // size):
        yield b" " * size


def test_a_declared_length_over_the_limit_is_refused_before_reading() -> None:
    pulled: list[int] = []
    request = _request({"content-length": str(26 * 2**20)}, _chunks(26 * 2**20), pulled)
    with pytest.raises(PayloadTooLargeError, match=f"limit of {LIMIT} bytes"):
        asyncio.run(read_body(request, LIMIT))
    assert pulled == []


@pytest.mark.parametrize("declared", [None, "10"])
def test_a_stream_over_the_limit_is_dropped_as_it_passes_it(declared: str | None) -> None:
    """No Content-Length (chunked) or one that lies: reading stops at the first chunk past the
    limit; the rest of the 26 MB is never pulled."""
    pulled: list[int] = []
    headers = {"content-length": declared} if declared else {}
    request = _request(headers, _chunks(26 * 2**20), pulled)
    with pytest.raises(PayloadTooLargeError):
        asyncio.run(read_body(request, LIMIT))
    assert sum(pulled) == LIMIT + 1024


def test_413_over_http_by_length_and_by_stream(echo: TestClient) -> None:
    _problem(_post(echo, b" " * (LIMIT + 1)), 413, "payload-too-large")
    streamed = echo.post("/echo", content=_chunks(LIMIT * 4), headers={"Content-Type": "application/json"})
    _problem(streamed, 413, "payload-too-large")
    padded = b"[1]" + b" " * (LIMIT - 3)
    assert _post(echo, padded).json() == {"body": [1]}  # exactly the limit is fine


# --- 400 ----------------------------------------------------------------------------------------


def test_deep_nesting_is_400_not_a_recursion_error(echo: TestClient) -> None:
    doc = _problem(_post(echo, "[" * 10_000 + "]" * 10_000), 400, "malformed-request")
    assert doc["detail"] == f"the body nests arrays and objects deeper than the {DEPTH} levels accepted"
    at_limit = "[" * DEPTH + "]" * DEPTH
    assert _post(echo, at_limit).status_code == 200
    _problem(_post(echo, '{"a":' * (DEPTH + 1) + "1" + "}" * (DEPTH + 1)), 400, "malformed-request")
    # Brackets inside strings are text, escaped quotes included.
    text = json.dumps({"s": '\\"[[[[[[[[[[[[{{{{{{{{{{'})
    assert _post(echo, text).json() == {"body": json.loads(text)}


def test_the_depth_scan_counts_only_structure() -> None:
    assert not json_depth_exceeds('["[[[[", "\\"[[[["]', 1)
    assert json_depth_exceeds('[["]"]]', 1)
    assert not json_depth_exceeds('[["]"]]', 2)


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ("1" * 5000, f"an integer of 5000 digits is longer than the {MAX_INTEGER_DIGITS} digits accepted"),
        ('{"a": -' + "9" * (MAX_INTEGER_DIGITS + 1) + "}", f"{MAX_INTEGER_DIGITS + 1} digits"),
        ('{"a": NaN}', "NaN is not a JSON number"),
        ("[Infinity]", "Infinity is not a JSON number"),
        ("[-Infinity]", "-Infinity is not a JSON number"),
        ('{"a": 1e999}', "the number 1e999 is out of range"),
        ("{bad", "Expecting property name enclosed in double quotes: line 1 column 2 (char 1)"),
        ("", "Expecting value: line 1 column 1 (char 0)"),
    ],
)
def test_malformed_json_is_400_naming_the_reason(echo: TestClient, body: str, reason: str) -> None:
    doc = _problem(_post(echo, body), 400, "malformed-request")
    assert reason in doc["detail"]


def test_invalid_utf8_is_400(echo: TestClient) -> None:
    doc = _problem(_post(echo, b'{"a": "\xff"}'), 400, "malformed-request")
    assert doc["detail"] == "the body is not UTF-8: invalid start byte at byte 7"
    assert _post(echo, '{"a": ' + "9" * MAX_INTEGER_DIGITS + "}").status_code == 200


@pytest.mark.parametrize(
    ("method", "path"), [("POST", "/missions"), ("POST", "/profiles"), ("PUT", "/profiles/tiny")]
)
def test_every_route_with_a_body_reads_it_so(embedded_client: TestClient, method: str, path: str) -> None:
    def send(body: bytes | str, content_type: str = "application/json") -> Any:
        return embedded_client.request(method, path, content=body, headers={"Content-Type": content_type})

    _problem(send('{"name": "tiny"}', "text/plain"), 415, "unsupported-media-type")
    _problem(send(b" " * (1_048_576 + 1)), 413, "payload-too-large")
    nested = _problem(send("[" * 10_000 + "]" * 10_000), 400, "malformed-request")
    assert nested["detail"] == "the body nests arrays and objects deeper than the 32 levels accepted"
    _problem(send('{"name": ' + "1" * 5000 + "}"), 400, "malformed-request")
    _problem(send('{"name": NaN}'), 400, "malformed-request")
    assert embedded_client.get("/missions").json()["items"] == []
    assert embedded_client.get("/profiles/tiny").status_code == 404


# --- 405, HEAD ----------------------------------------------------------------------------------


def test_allow_lists_every_method_of_the_path(embedded_client: TestClient) -> None:
    for method, path, allow in (
        ("DELETE", "/missions", "GET, HEAD, POST"),
        ("PATCH", "/missions/abc", "GET, HEAD"),
        ("GET", "/missions/abc/cancel", "POST"),
        ("PUT", "/profiles", "GET, HEAD, POST"),
        ("POST", "/profiles/tiny", "DELETE, GET, HEAD, PUT"),
    ):
        response = embedded_client.request(method, path)
        assert response.status_code == 405, (method, path)
        assert response.headers["allow"] == allow, (method, path)
        assert response.headers["content-type"] == PROBLEM
    head = embedded_client.head("/missions/abc/cancel")
    assert (head.status_code, head.headers["allow"], head.content) == (405, "POST", b"")


def test_head_is_get_without_the_body(embedded_client: TestClient) -> None:
    for path in ("/missions", "/profiles", "/profiles/wheeled", "/healthz", "/openapi.json"):
        get = embedded_client.get(path)
        head = embedded_client.head(path)
        assert head.status_code == get.status_code == 200, path
        assert head.content == b""
        for name in ("content-type", "content-length", "etag", "cache-control"):
            assert head.headers.get(name) == get.headers.get(name), (path, name)
    missing = embedded_client.head("/missions/nope")
    assert (missing.status_code, missing.content) == (404, b"")


# --- Accept -------------------------------------------------------------------------------------


def test_406_when_accept_admits_nothing_the_route_produces(embedded_client: TestClient) -> None:
    doc = _problem(embedded_client.get("/missions", headers={"Accept": "text/html"}), 406, "not-acceptable")
    assert doc["detail"] == "this resource is available as application/json; Accept admits none of them"
    refused = embedded_client.post(
        "/missions", json=small_scenario(), headers={"Accept": "application/json;q=0, text/csv"}
    )
    _problem(refused, 406, "not-acceptable")
    assert embedded_client.get("/missions").json()["items"] == []  # nothing was created
    for accept in ("application/json", "application/*", "*/*;q=0.1", "text/html, application/json;q=0.5"):
        response = embedded_client.get("/missions", headers={"Accept": accept})
        assert response.status_code == 200, accept
        assert response.headers["content-type"] == "application/json"
    # Errors are problem+json whatever Accept says.
    missing = embedded_client.get("/missions/nope", headers={"Accept": "application/json"})
    assert (missing.status_code, missing.headers["content-type"]) == (404, PROBLEM)


def test_the_plan_negotiates_geojson_and_revalidates_by_etag(embedded_client: TestClient) -> None:
    mission_id = embedded_client.post("/missions", json=small_scenario()).json()["id"]
    assert wait_for_status(embedded_client, mission_id, FINISHED)["status"] == "succeeded"
    path = f"/missions/{mission_id}/plan.geojson"
    by_type = {}
    for accept, served in (
        (None, "application/geo+json"),
        ("*/*", "application/geo+json"),
        ("application/geo+json", "application/geo+json"),
        ("application/json", "application/json"),
        ("application/json, application/geo+json;q=0.5", "application/json"),
    ):
        response = embedded_client.get(path, headers={"Accept": accept} if accept else {})
        assert response.status_code == 200, accept
        assert response.headers["content-type"] == served, accept
        # Accept-Encoding too: the stored document is also sent compressed.
        assert "Accept" in [v.strip() for v in response.headers["vary"].split(",")]
        assert response.json()["type"] == "FeatureCollection"
        by_type.setdefault(served, set()).add(response.headers["etag"])
    # One strong tag per representation: the same bytes as JSON and as GeoJSON differ.
    assert [len(tags) for tags in by_type.values()] == [1, 1]
    assert by_type["application/json"] != by_type["application/geo+json"]
    _problem(embedded_client.get(path, headers={"Accept": "text/csv"}), 406, "not-acceptable")

    plan = embedded_client.get(f"/missions/{mission_id}/plan")
    etag = plan.headers["etag"]
    assert re.fullmatch(r'"[0-9a-f]{32}"', etag)
    again = embedded_client.get(f"/missions/{mission_id}/plan", headers={"If-None-Match": etag})
    assert (again.status_code, again.content, again.headers["etag"]) == (304, b"", etag)
    status = embedded_client.get(f"/missions/{mission_id}")
    assert status.headers["etag"] != etag
    unchanged = embedded_client.get(
        f"/missions/{mission_id}", headers={"If-None-Match": status.headers["etag"]}
    )
    assert unchanged.status_code == 304


# --- ETag / 304 ---------------------------------------------------------------------------------


def test_etag_and_if_none_match(embedded_client: TestClient) -> None:
    first = embedded_client.get("/profiles")
    etag = first.headers["etag"]
    assert first.headers["cache-control"] == "no-cache"
    assert embedded_client.get("/profiles").headers["etag"] == etag  # same body, same tag
    for if_none_match in (etag, f"W/{etag}", f'"other", {etag}', "*"):
        response = embedded_client.get("/profiles", headers={"If-None-Match": if_none_match})
        assert response.status_code == 304, if_none_match
        assert response.content == b""
        assert response.headers["etag"] == etag
        assert "content-type" not in response.headers
    assert embedded_client.get("/profiles", headers={"If-None-Match": '"other"'}).status_code == 200
    created = embedded_client.put("/profiles/tiny", json=_profile("tiny"))
    assert created.status_code == 201, created.text
    changed = embedded_client.get("/profiles", headers={"If-None-Match": etag})
    assert changed.status_code == 200
    assert changed.headers["etag"] != etag
    # Errors and writes carry no validator.
    assert "etag" not in embedded_client.get("/profiles/nope").headers
    assert "etag" not in created.headers


def _profile(name: str) -> dict[str, Any]:
    return {
        "name": name,
        "rx_w": 1,
        "tx_w": 1,
        "sensing_w": 3,
        "idle_w": 1,
        "motion_w_at_mps": [[1, 2]],
        "battery_j": 4000,
        "max_speed_mps": 2,
    }


# --- CORS and foreign origins -------------------------------------------------------------------


def _preflight(client: TestClient, origin: str, method: str, headers: str = "") -> Any:
    request_headers = {"Origin": origin, "Access-Control-Request-Method": method}
    if headers:
        request_headers["Access-Control-Request-Headers"] = headers
    return client.options("/missions", headers=request_headers)


def test_preflight_from_a_listed_origin_is_allowed(cors: TestClient) -> None:
    response = _preflight(cors, DESK, "POST", "content-type, authorization, idempotency-key")
    assert response.status_code == 204, response.text
    assert response.headers["access-control-allow-origin"] == DESK
    assert response.headers["access-control-allow-methods"] == "GET, HEAD, POST"
    assert response.headers["access-control-allow-headers"] == (
        "Authorization, Content-Type, Idempotency-Key, If-None-Match"
    )
    assert response.headers["access-control-max-age"] == "600"
    assert "access-control-allow-credentials" not in response.headers

    answer = cors.post("/missions", json=small_scenario(), headers={"Origin": DESK})
    assert answer.status_code == 202, answer.text
    assert answer.headers["access-control-allow-origin"] == DESK
    assert (
        answer.headers["access-control-expose-headers"] == "Location, Retry-After, ETag, Idempotent-Replayed"
    )
    assert answer.headers["vary"] == "Origin"


@pytest.mark.parametrize(
    ("origin", "method", "headers", "reason"),
    [
        (EVIL, "POST", "content-type", "the web origin https://evil.example is not one this service allows"),
        (DESK, "DELETE", "", "DELETE is not served on /missions (allowed: GET, HEAD, POST)"),
        (DESK, "POST", "content-type, x-debug", "request headers x-debug are not allowed"),
    ],
)
def test_other_preflights_are_refused(
    cors: TestClient, origin: str, method: str, headers: str, reason: str
) -> None:
    response = _preflight(cors, origin, method, headers)
    doc = _problem(response, 403, "forbidden")
    assert doc["detail"].startswith(reason)
    assert "access-control-allow-origin" not in response.headers


def test_without_cors_origins_no_cors_headers_and_preflights_refused(embedded_client: TestClient) -> None:
    _problem(_preflight(embedded_client, DESK, "GET"), 403, "forbidden")
    response = embedded_client.get("/missions", headers={"Origin": DESK})
    assert response.status_code == 200
    assert "access-control-allow-origin" not in response.headers
    assert "vary" not in response.headers


@pytest.mark.parametrize(
    "content_type", ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=b"]
)
def test_a_foreign_page_can_neither_create_nor_cancel(cors: TestClient, content_type: str) -> None:
    """The requests a page on any site can send without a preflight."""
    mission_id = cors.post("/missions", json=small_scenario()).json()["id"]  # no Origin: curl
    foreign = {"Origin": EVIL, "Content-Type": content_type}
    body = json.dumps(small_scenario())
    doc = _problem(cors.post("/missions", content=body, headers=foreign), 403, "forbidden")
    assert doc["detail"].startswith("POST from the web origin https://evil.example is refused")
    _problem(cors.post(f"/missions/{mission_id}/cancel", headers=foreign), 403, "forbidden")
    _problem(cors.post(f"/missions/{mission_id}/cancel", headers={"Origin": "null"}), 403, "forbidden")
    assert [m["id"] for m in cors.get("/missions").json()["items"]] == [mission_id]
    assert cors.get(f"/missions/{mission_id}").json()["status"] != "canceled"
    # The same form from no origin at all (curl) is still not JSON: 415.
    no_origin = cors.post("/missions", content=body, headers={"Content-Type": content_type})
    _problem(no_origin, 415, "unsupported-media-type")


def test_same_origin_and_listed_origins_may_change_state(cors: TestClient) -> None:
    for origin in ("http://testserver", DESK):
        response = cors.post("/missions", json=small_scenario(), headers={"Origin": origin})
        assert response.status_code == 202, (origin, response.text)


# --- security headers and Cache-Control ---------------------------------------------------------


SECURITY = {
    "x-content-type-options": "nosniff",
    "referrer-policy": "no-referrer",
    "x-frame-options": "DENY",
}
API_CSP = "default-src 'none'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"


def test_security_headers_on_every_answer(embedded_settings: Settings) -> None:
    app = create_app(embedded_settings)

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("boom")

    with TestClient(app, raise_server_exceptions=False) as client:
        answers = {
            "200": client.get("/missions"),
            "202": client.post("/missions", json=small_scenario()),
            "404": client.get("/missions/nope"),
            "405": client.delete("/missions"),
            "406": client.get("/missions", headers={"Accept": "text/html"}),
            "415": client.post("/missions", content="x", headers={"Content-Type": "text/plain"}),
            "500": client.get("/boom"),
        }
        for status, response in answers.items():
            assert str(response.status_code) == status
            for name, value in SECURITY.items():
                assert response.headers[name] == value, (status, name)
            assert response.headers["content-security-policy"] == API_CSP, status
        assert answers["200"].headers["cache-control"] == "no-cache"
        for status in ("202", "404", "405", "406", "415", "500"):
            assert answers[status].headers["cache-control"] == "no-store", status

        docs = client.get("/docs")
    assert docs.status_code == 200
    policy = docs.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in policy
    assert "connect-src 'self'" in policy
    (script,) = re.findall(rb"<script>(.*?)</script>", docs.content, re.DOTALL)
    digest = base64.b64encode(hashlib.sha256(script).digest()).decode()
    assert f"script-src https://cdn.jsdelivr.net 'sha256-{digest}'" in policy
    assert docs.headers["x-frame-options"] == "DENY"


# --- OpenAPI ------------------------------------------------------------------------------------


def test_openapi_documents_what_is_sent(embedded_client: TestClient) -> None:
    schema = embedded_client.get("/openapi.json").json()
    paths = schema["paths"]
    put = paths["/profiles/{name}"]["put"]["responses"]
    assert put["201"]["headers"]["Location"]["required"] is True
    assert put["201"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/ProfilePublic"
    }
    assert "Location" not in put["200"].get("headers", {})

    create = paths["/missions"]["post"]["responses"]
    assert sorted(create) == [
        "202",
        "400",
        "401",
        "403",
        "406",
        "413",
        "415",
        "421",
        "422",
        "429",
        "500",
        "503",
    ]
    assert set(create["202"]["headers"]) == {"Location", "Retry-After", "Idempotent-Replayed"}
    links = create["202"]["links"]
    exports = {
        "GetPlanGeoJSON",
        "GetPlanMFJSON",
        "GetPlanKML",
        "GetPlanGPX",
        "GetPlanCSV",
        "GetPlanWaypoints",
    }
    assert set(links) == {
        "GetMission",
        "CancelMission",
        "GetPlan",
        "StartExecution",
        "ListExecutions",
        *exports,
    }
    assert all(link["parameters"] == {"mission_id": "$response.body#/id"} for link in links.values())
    operation_ids = {op["operationId"] for item in paths.values() for op in item.values()}
    assert {link["operationId"] for link in links.values()} <= operation_ids
    # A started execution links to its operations, but not to its event stream (it never ends).
    started = paths["/missions/{mission_id}/executions"]["post"]["responses"]["201"]["links"]
    assert all(link["parameters"] == {"execution_id": "$response.body#/id"} for link in started.values())
    assert {link["operationId"] for link in started.values()} <= operation_ids
    stream = paths["/executions/{execution_id}/events"]["get"]["operationId"]
    assert stream not in {link["operationId"] for link in started.values()}
    assert len(started) == 8

    for path, item in paths.items():
        for method, operation in item.items():
            where = f"{method.upper()} {path}"
            for status, response in operation["responses"].items():
                if int(status) >= 400:
                    assert response["content"] == {
                        PROBLEM: {"schema": {"$ref": "#/components/schemas/Problem"}}
                    }, where
                if int(status) in (429, 503):
                    assert response["headers"]["Retry-After"]["required"] is True, where
            if "401" in operation["responses"]:
                assert "WWW-Authenticate" in operation["responses"]["401"]["headers"], where
            streamed = "text/event-stream" in operation["responses"].get("200", {}).get("content", {})
            live = streamed or operation.get("x-sarplan-live", False)
            if method == "get" and not live:
                assert "ETag" in operation["responses"]["200"]["headers"], where
                assert "304" in operation["responses"], where
            elif live:  # an event stream never ends, a live document changes with the clock
                assert "304" not in operation["responses"], where
            public = path in ("/healthz", "/readyz")
            assert operation["security"] == ([] if public else [{"bearerAuth": []}]), where
    assert schema["components"]["securitySchemes"]["bearerAuth"] == {
        "type": "http",
        "scheme": "bearer",
        "description": schema["components"]["securitySchemes"]["bearerAuth"]["description"],
    }
    assert {"Problem", "InvalidParam", "Plan"} <= set(schema["components"]["schemas"])
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    geojson = paths["/missions/{mission_id}/plan.geojson"]["get"]["responses"]["200"]["content"]
    assert set(geojson) == {"application/json", "application/geo+json"}
