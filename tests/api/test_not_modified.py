"""Every 304 the OpenAPI document describes, against a real 304 of its route.

A 304 sends the header fields of RFC 9110 sec. 15.4.5 that its 200 would have sent (ETag,
Cache-Control, Vary, ...) and no representation metadata. The document once required the
exports' ``Content-Disposition`` on their 304s, which never carry it (a client validating
answers against the document failed on every revalidation of a download).
"""

from __future__ import annotations

import re
import time
from typing import Any

from fastapi.testclient import TestClient

from app.api.openapi import not_modified_headers
from tests.api.test_studies import tiny_study
from tests.conftest import FINISHED, small_scenario, wait_for_status


def _finished_study(client: TestClient) -> dict[str, Any]:
    created = client.post("/studies", json=tiny_study())
    assert created.status_code == 202, created.text
    study_id = created.json()["id"]
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        study: dict[str, Any] = client.get(f"/studies/{study_id}").json()
        if study["finished_at"] is not None:
            assert study["figures"], study
            return study
        time.sleep(0.2)
    raise AssertionError(f"study {study_id} never finished")


def _value(template: str, parameter: dict[str, Any], ids: dict[str, str]) -> str:
    name = parameter["name"]
    enum = parameter.get("schema", {}).get("enum")
    if enum:
        return str(enum[0])
    if template.startswith("/studies/") and name == "name":
        return ids["study_figure"]
    return ids[name]


def _matches(header: dict[str, Any], value: str) -> bool:
    schema = header.get("schema", {})
    if "enum" in schema and value not in schema["enum"]:
        return False
    return "pattern" not in schema or re.search(schema["pattern"], value) is not None


def test_every_documented_304_has_the_headers_of_a_real_one(embedded_client: TestClient) -> None:
    client = embedded_client
    mission = client.post("/missions", json=small_scenario())
    assert mission.status_code == 202, mission.text
    mission_id = mission.json()["id"]
    assert wait_for_status(client, mission_id, FINISHED)["status"] == "succeeded"
    study = _finished_study(client)
    execution = client.post(f"/missions/{mission_id}/executions", json={})
    assert execution.status_code == 201, execution.text
    ids = {
        "mission_id": mission_id,
        "execution_id": execution.json()["id"],
        "study_id": study["id"],
        "study_figure": study["figures"][0],
        "name": "wheeled",  # /profiles/{name}
    }
    document = client.get("/openapi.json").json()
    checked = []
    for template, item in document["paths"].items():
        operation = item.get("get")
        if operation is None or "304" not in operation["responses"]:
            continue
        path = template
        for parameter in operation.get("parameters", []):
            if parameter["in"] == "path":
                path = path.replace(f"{{{parameter['name']}}}", _value(template, parameter, ids))
            assert parameter["in"] != "query" or not parameter.get("required"), (template, parameter)
        ok = client.get(path)
        assert ok.status_code == 200, (path, ok.text)
        again = client.get(path, headers={"If-None-Match": ok.headers["etag"]})
        assert (again.status_code, again.content) == (304, b""), path
        documented = operation["responses"]["304"]["headers"]
        for name, header in documented.items():
            if header["required"]:
                assert name.lower() in again.headers, (path, name, dict(again.headers))
            if name.lower() in again.headers:
                assert _matches(header, again.headers[name]), (path, name, again.headers[name])
        # What a 304 must repeat of its 200 (RFC 9110 sec. 15.4.5) is documented, and equal.
        for name in ("ETag", "Cache-Control", "Vary"):
            if name.lower() in ok.headers:
                assert name in documented, (path, name)
                assert again.headers[name] == ok.headers[name], (path, name)
        assert "content-disposition" not in again.headers and "content-type" not in again.headers, path
        checked.append(template)
    # Every export (the six whose 304s broke the document) and every other kind of read.
    assert sum(".plan." in p or "/plan." in p for p in checked) == 6, checked
    assert len(checked) >= 20, checked


def test_the_304_of_a_download_documents_no_content_disposition() -> None:
    ok = {
        "content": {"application/json": {}, "application/geo+json": {}},
        "headers": {"Content-Disposition": {"required": True}, "Retry-After": {"required": False}},
    }
    headers = not_modified_headers(ok)
    assert set(headers) == {"ETag", "Cache-Control", "Vary", "Retry-After"}
    assert headers["Vary"]["required"] is True
    assert not_modified_headers({"content": {"text/csv": {}}})["Vary"]["required"] is False
