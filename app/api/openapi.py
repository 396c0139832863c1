"""The OpenAPI document, made to say what the service really sends.

FastAPI documents each route's declared success and a generic 422. This module adds, per
operation, every other answer the service gives, with its media type and headers:

- problems (``application/problem+json``, schema ``Problem``): 400 and 500 always (400: text
  the database cannot store, refused in any path, query or header by ``app.api.storable``, and
  a missing or malformed Host), 421 always (the Host check); 503 wherever the database is read;
  401/403/429 on every operation that needs a key; 404 where a path names a resource; 406 where
  there is content to negotiate; 413/415/422 where a JSON body is read (400 also for a body that
  is not well-formed); 422 where FastAPI validates a query or header parameter; and the domain's
  own (:data:`DOMAIN`);
- headers: ``ETag`` on every 200 GET, ``Location``,
  ``Retry-After``, ``Idempotent-Replayed`` and ``Content-Disposition`` where the routes send them
  (:data:`SUCCESS_HEADERS`), ``Retry-After`` on 409/429/503, ``WWW-Authenticate`` on 401,
  ``Accept`` on 415;
- the 304 of every GET that has content (with ``If-None-Match``), with the headers a 304 sends
  (:func:`not_modified_headers`), not the 200's body metadata;
- the 201 of a PUT that creates a profile; the ``Plan`` schema of the plan and the GeoJSON
  schema of its GeoJSON and MF-JSON exports;
- the ``bearerAuth`` scheme (API keys), required everywhere but :data:`PUBLIC_PATHS`;
- links from a created mission or profile to the operations on it (``$response.body#/id``), which
  clients and schemathesis' stateful phase follow.

``tests/api/test_schemathesis.py`` checks the result against the running service.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterable
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic.json_schema import models_json_schema

from app.api.errors import PROBLEM_JSON, Problem
from app.api.schemas import KeyRequest
from app.planner import EXPORT_FORMATS, EnergyProfile, Plan, ReplanRequest, Scenario, StudyRequest
from app.planner.types.execution import ReportBatch
from app.services.executions import AdoptRequest, ConnectionReport, FromExecution, StartRequest

REF = "#/components/schemas/{model}"
PUBLIC_PATHS = frozenset({"/healthz", "/readyz"})
"""Operations that need no key (probes)."""
NO_DATABASE_PATHS = frozenset({"/healthz"})
"""Operations that answer without the database (liveness)."""
UNSAFE = frozenset({"post", "put", "patch", "delete"})
HTTP_METHODS = ("get", "put", "post", "delete", "patch", "head", "options", "trace")

MISSION = "/missions/{mission_id}"
FIGURES = f"{MISSION}/figures/{{name}}"
EXPORTS = {f"{MISSION}/plan.{fmt.extension}": fmt for fmt in EXPORT_FORMATS.values()}
"""The plan's export routes and their formats."""
STUDY = "/studies/{study_id}"
EXECUTION = "/executions/{execution_id}"
STUDY_FIGURES = f"{STUDY}/figures/{{name}}"
DOMAIN: dict[tuple[str, str], tuple[int, ...]] = {
    ("get", "/missions"): (400,),  # a cursor this service did not issue
    ("post", "/missions"): (429,),  # the tenant's active missions (also the key's rate)
    ("post", f"{MISSION}/cancel"): (409,),  # already finished
    ("get", f"{MISSION}/plan"): (409,),  # not ready (Retry-After), or ended without a plan
    # As /plan, or (formats in lon/lat) a scenario without georeference.
    **{("get", path): (409,) for path in EXPORTS},
    ("get", f"{FIGURES}.svg"): (409,),  # as /plan
    ("get", f"{FIGURES}.png"): (409,),  # as /plan
    ("get", "/studies"): (400,),  # a cursor this service did not issue
    ("post", "/studies"): (429,),  # the tenant's active studies (also the key's rate)
    ("post", f"{STUDY}/cancel"): (409,),  # already finished
    ("get", f"{STUDY_FIGURES}.svg"): (409,),  # points unfinished (Retry-After)
    ("get", f"{STUDY_FIGURES}.png"): (409,),  # points unfinished (Retry-After)
    ("get", f"{MISSION}/map"): (409,),  # as /plan, or lon/lat without georeference
    ("post", "/profiles"): (409,),  # the name exists
    ("put", "/profiles/{name}"): (409,),  # one of the paper's (read-only) profiles
    ("delete", "/profiles/{name}"): (409,),  # read-only, or an active mission uses it
    ("post", f"{MISSION}/executions"): (409,),  # no plan to execute, or an active execution
    ("post", f"{EXECUTION}/reports"): (409,),  # ended, or full (SARPLAN_EXECUTION_MAX_REPORTS)
    ("get", f"{EXECUTION}/reports"): (400,),  # a cursor this service did not issue
    ("post", f"{EXECUTION}/connection"): (409,),  # ended
    ("post", f"{EXECUTION}/adopt"): (409,),  # ended
    ("get", f"{EXECUTION}/trails.geojson"): (409,),  # the area is not georeferenced
}
"""Problems that come from the domain, not from HTTP, per operation."""


def _header(description: str, *, required: bool = False, **schema: Any) -> dict[str, Any]:
    return {"description": description, "required": required, "schema": {"type": "string", **schema}}


LOCATION = _header("The URL of the resource (relative to the service).", required=True)
RETRY_AFTER_WHILE_RUNNING = _header(
    "Seconds until polling again is useful; sent while the mission is unfinished.", pattern=r"^\d+$"
)
RETRY_AFTER = _header("Seconds after which the request may succeed.", required=True, pattern=r"^\d+$")
ETAG = _header("Strong validator of this representation; send it as If-None-Match.", required=True)
REPLAYED = _header(
    "Sent when an earlier request with the same Idempotency-Key and body is answered again.",
    enum=["true"],
)
CONTENT_DISPOSITION = _header(
    'A download: `attachment; filename="<mission id>.<extension>"`.', required=True, pattern=r"^attachment; "
)

CACHE_CONTROL = _header(
    "As the 200's: `no-cache` (keep it, revalidate first), or a figure's `private, max-age=86400, "
    "immutable`.",
    required=True,
)
VARY_ACCEPT = _header(
    "`Accept` (the 200's media type depends on it), and `Origin` when CORS is on.", required=True
)
VARY_ORIGIN = _header("`Origin`, when CORS is on (SARPLAN_CORS_ORIGINS).")

SUCCESS_HEADERS: dict[tuple[str, str, str], dict[str, dict[str, Any]]] = {
    ("post", "/missions", "202"): {
        "Location": LOCATION,
        "Retry-After": RETRY_AFTER_WHILE_RUNNING,
        "Idempotent-Replayed": REPLAYED,
    },
    ("post", f"{MISSION}/cancel", "202"): {"Location": LOCATION, "Retry-After": RETRY_AFTER_WHILE_RUNNING},
    ("get", MISSION, "200"): {"Retry-After": RETRY_AFTER_WHILE_RUNNING},
    ("post", "/studies", "202"): {
        "Location": LOCATION,
        "Retry-After": RETRY_AFTER_WHILE_RUNNING,
        "Idempotent-Replayed": REPLAYED,
    },
    ("post", f"{STUDY}/cancel", "202"): {"Location": LOCATION, "Retry-After": RETRY_AFTER_WHILE_RUNNING},
    ("get", STUDY, "200"): {"Retry-After": RETRY_AFTER_WHILE_RUNNING},
    ("post", "/profiles", "201"): {"Location": LOCATION},
    ("put", "/profiles/{name}", "201"): {"Location": LOCATION},
    ("post", "/keys", "201"): {"Location": LOCATION},
    **{("get", path, "200"): {"Content-Disposition": CONTENT_DISPOSITION} for path in EXPORTS},
}
"""Headers the routes set on their successes."""

# (link name, target method, target path, parameter, runtime expression)
LINKS: dict[tuple[str, str, str], tuple[tuple[str, str, str, str, str], ...]] = {
    ("post", "/missions", "202"): (
        ("GetMission", "get", MISSION, "mission_id", "$response.body#/id"),
        ("CancelMission", "post", f"{MISSION}/cancel", "mission_id", "$response.body#/id"),
        ("GetPlan", "get", f"{MISSION}/plan", "mission_id", "$response.body#/id"),
        ("StartExecution", "post", f"{MISSION}/executions", "mission_id", "$response.body#/id"),
        ("ListExecutions", "get", f"{MISSION}/executions", "mission_id", "$response.body#/id"),
        *(
            (
                f"GetPlan{re.sub(r'[^A-Za-z0-9]', '', fmt.title)}",
                "get",
                path,
                "mission_id",
                "$response.body#/id",
            )
            for path, fmt in EXPORTS.items()
        ),
    ),
    ("post", f"{MISSION}/cancel", "202"): (
        ("GetMission", "get", MISSION, "mission_id", "$response.body#/id"),
    ),
    # An execution's operations, but not its event stream (an answer that never ends).
    ("post", f"{MISSION}/executions", "201"): tuple(
        (name, method, f"{EXECUTION}{tail}", "execution_id", "$response.body#/id")
        for name, method, tail in (
            ("GetExecution", "get", ""),
            ("PostReports", "post", "/reports"),
            ("ListReports", "get", "/reports"),
            ("PostConnection", "post", "/connection"),
            ("AdoptReplan", "post", "/adopt"),
            ("EndExecution", "post", "/end"),
            ("GetTrailsGeojson", "get", "/trails.geojson"),
            ("GetTrailsCsv", "get", "/trails.csv"),
        )
    ),
    ("post", "/studies", "202"): (
        ("GetStudy", "get", STUDY, "study_id", "$response.body#/id"),
        ("CancelStudy", "post", f"{STUDY}/cancel", "study_id", "$response.body#/id"),
    ),
    ("post", f"{STUDY}/cancel", "202"): (("GetStudy", "get", STUDY, "study_id", "$response.body#/id"),),
    ("post", "/profiles", "201"): (
        ("GetProfile", "get", "/profiles/{name}", "name", "$response.body#/name"),
        ("PutProfile", "put", "/profiles/{name}", "name", "$response.body#/name"),
        ("DeleteProfile", "delete", "/profiles/{name}", "name", "$response.body#/name"),
    ),
    ("put", "/profiles/{name}", "201"): (
        ("GetProfile", "get", "/profiles/{name}", "name", "$response.body#/name"),
        ("DeleteProfile", "delete", "/profiles/{name}", "name", "$response.body#/name"),
    ),
    ("put", "/profiles/{name}", "200"): (
        ("GetProfile", "get", "/profiles/{name}", "name", "$response.body#/name"),
        ("DeleteProfile", "delete", "/profiles/{name}", "name", "$response.body#/name"),
    ),
    ("post", "/keys", "201"): (("RevokeKey", "delete", "/keys/{key_id}", "key_id", "$response.body#/id"),),
}

CONTENT_SCHEMAS: dict[tuple[str, str, str], dict[str, Any]] = {
    ("get", f"{MISSION}/plan", "application/json"): {"$ref": REF.format(model="Plan")},
}
GEOJSON_FEATURE_COLLECTION: dict[str, Any] = {
    "type": "object",
    "description": "An RFC 7946 FeatureCollection (WGS84 lon/lat); MF-JSON's adds foreign members.",
    "required": ["type", "features"],
    "properties": {
        "type": {"const": "FeatureCollection"},
        "features": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["type", "geometry", "properties"],
                "properties": {"type": {"const": "Feature"}},
            },
        },
    },
}

BEARER_AUTH = {
    "type": "http",
    "scheme": "bearer",
    "description": (
        "An API key (`sarplan keys create --tenant T --role viewer|operator|admin`), sent as "
        "`Authorization: Bearer sarplan_...`. With no active key the service runs open on a "
        "loopback address (or with SARPLAN_AUTH=off) and needs none."
    ),
}

PROBLEM_DESCRIPTIONS: dict[int, str] = {
    400: (
        "The body is not well-formed JSON (syntax, UTF-8, nesting, number size), a cursor is bad, "
        "the Host header is missing or malformed, or the path, query, a header or the body holds "
        "text that cannot be stored (NUL, a lone surrogate); `errors` names where."
    ),
    401: "No API key, or one that is malformed, unknown or revoked.",
    403: "The key's role may not do this, or a browser on a web origin that is not allowed asked.",
    404: "No such resource (for this key's tenant).",
    406: "Accept admits none of the media types this operation produces.",
    409: "The resource's state does not allow this now.",
    413: "The body is larger than SARPLAN_MAX_BODY_BYTES.",
    415: "The body is not application/json.",
    421: "The Host header names a host this service does not answer to (SARPLAN_ALLOWED_HOSTS; "
    "while open, its loopback names).",
    422: "The request is well-formed but invalid; `errors` names each bad field.",
    429: "The key's request rate, the tenant's active missions (or studies) or the client address's "
    "failed authentications are over their limit.",
    500: "The server failed; the error is logged.",
    503: (
        "The database (or, for POST /missions and /studies, the broker) cannot be reached now, or "
        "(a mission, study or replan) every validation slot stayed taken for SARPLAN_VALIDATION_WAIT_S."
    ),
}


NOT_MODIFIED_KEEPS = frozenset({"Cache-Control", "Content-Location", "Date", "ETag", "Expires", "Vary"})
"""What a 304 sends of the 200 it stands for (RFC 9110 sec. 15.4.5): the fields that a 200
would have sent among these, and no representation metadata (``Content-Disposition``,
``Content-Type``), which "could mislead" a cache. ``Retry-After`` is kept too, so that a
poller still knows when to look again (``app.api.http.ConditionalGet``)."""


def not_modified_headers(ok: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The headers of the 304 that stands for the documented 200 ``ok``: its ETag and
    Cache-Control (sent on every answer), ``Vary: Accept`` where the 200 has more than one
    media type, and whichever other headers of the 200 RFC 9110 sec. 15.4.5 keeps."""
    headers: dict[str, dict[str, Any]] = {"ETag": ETAG, "Cache-Control": CACHE_CONTROL}
    headers["Vary"] = VARY_ACCEPT if len(ok.get("content", {})) > 1 else VARY_ORIGIN
    for name, header in ok.get("headers", {}).items():
        if name in NOT_MODIFIED_KEEPS | {"Retry-After"}:
            headers.setdefault(name, header)
    return headers


def _problem_headers(status: int, operation_key: tuple[str, str]) -> dict[str, dict[str, Any]]:
    if status in (429, 503):
        return {"Retry-After": RETRY_AFTER}
    path = operation_key[1]
    if status == 409 and (path.endswith(("/plan", ".svg", ".png", "/map")) or path in EXPORTS):
        return {"Retry-After": {**RETRY_AFTER, "required": False}}
    if status == 401:
        return {
            "WWW-Authenticate": _header(
                'RFC 6750: `Bearer realm="sarplan"`, with `error="invalid_token"` when a key was '
                "sent but is bad.",
                required=True,
            )
        }
    if status == 415:
        return {"Accept": _header("The media type request bodies may have.", required=True)}
    return {}


def problem_statuses(method: str, path: str, operation: dict[str, Any]) -> list[int]:
    """Every problem status the operation can answer (see the module docstring)."""
    parameters = operation.get("parameters", [])
    locations = {p.get("in") for p in parameters}
    # FastAPI validates query and header parameters, and path parameters that are not strings.
    validated = any(
        p.get("in") in ("query", "header") or p.get("schema", {}).get("type", "string") != "string"
        for p in parameters
    )
    has_body = "requestBody" in operation
    produces = any(
        r.get("content") for s, r in operation.get("responses", {}).items() if str(s).startswith("2")
    )
    statuses = {400, 421, 500, *DOMAIN.get((method, path), ())}  # 400: storable text, Host; 421: Host
    if path not in NO_DATABASE_PATHS:
        statuses.add(503)
    if path not in PUBLIC_PATHS:
        statuses |= {401, 403, 429}
    if "path" in locations and method != "put":  # PUT creates what is missing
        statuses.add(404)
    if produces:
        statuses.add(406)
    if has_body:
        statuses |= {413, 415, 422}
    if validated:
        statuses.add(422)
    return sorted(statuses)


def _problem_response(status: int, operation_key: tuple[str, str]) -> dict[str, Any]:
    response: dict[str, Any] = {
        "description": PROBLEM_DESCRIPTIONS.get(status, HTTPStatus(status).phrase),
        "content": {PROBLEM_JSON: {"schema": {"$ref": REF.format(model="Problem")}}},
    }
    headers = _problem_headers(status, operation_key)
    if headers:
        response["headers"] = headers
    return response


def _operation_ids(paths: dict[str, Any]) -> dict[tuple[str, str], str]:
    return {
        (method, path): operation["operationId"]
        for path, item in paths.items()
        for method, operation in item.items()
        if method in HTTP_METHODS and "operationId" in operation
    }


def _document_operation(method: str, path: str, operation: dict[str, Any], ids: dict[Any, str]) -> None:
    key = (method, path)
    responses: dict[str, Any] = operation["responses"]
    for status in [s for s in responses if not str(s).startswith(("2", "3"))]:
        del responses[status]  # FastAPI's application/json 422; replaced below
    problems = problem_statuses(method, path, operation)
    if method == "put" and path == "/profiles/{name}" and "201" not in responses:
        responses["201"] = {**copy.deepcopy(responses["200"]), "description": "Created"}
        responses["200"]["description"] = "Replaced"
    for status, response in responses.items():
        for media_type, content in response.get("content", {}).items():
            schema = CONTENT_SCHEMAS.get((method, path, media_type))
            if media_type == "application/geo+json" or (path in EXPORTS and EXPORTS[path].is_json):
                schema = GEOJSON_FEATURE_COLLECTION
            if schema is not None:
                content["schema"] = schema
        headers = dict(SUCCESS_HEADERS.get((method, path, status), {}))
        if method == "get" and status == "200" and response.get("content") and not _unvalidated(operation):
            headers["ETag"] = ETAG
        if headers:
            response["headers"] = {**response.get("headers", {}), **headers}
        links = {
            name: {"operationId": ids[(m, p)], "parameters": {param: expression}}
            for name, m, p, param, expression in LINKS.get((method, path, status), ())
            if (m, p) in ids  # a router left out of this app (tests build smaller apps)
        }
        if links:
            response["links"] = links
    if method == "get" and responses.get("200", {}).get("content") and not _unvalidated(operation):
        responses["304"] = {
            "description": "Not modified: If-None-Match names the current ETag (no body).",
            "headers": not_modified_headers(responses["200"]),
        }
        operation.setdefault("parameters", []).append(
            {
                "name": "If-None-Match",
                "in": "header",
                "required": False,
                "description": "An ETag from an earlier answer: 304 if the representation is unchanged.",
                "schema": {"type": "string"},
            }
        )
    for problem in problems:
        responses[str(problem)] = _problem_response(problem, key)
    operation["security"] = [] if path in PUBLIC_PATHS else [{"bearerAuth": []}]


LIVE = "x-sarplan-live"
"""An operation extension: its answer changes with the clock (an execution now), so it has no
ETag and no 304 (``Cache-Control: no-store``)."""


def _unvalidated(operation: dict[str, Any]) -> bool:
    """An event stream (it never ends) or a live document: no ETag and no 304."""
    streamed = "text/event-stream" in operation["responses"].get("200", {}).get("content", {})
    return streamed or bool(operation.get(LIVE))


def homogeneous_tuples_as_items(node: Any) -> None:
    """Rewrite, in place, every ``prefixItems`` tuple whose members validate alike (they differ
    in description at most) as ``items`` with ``minItems``/``maxItems``: the same values are
    valid, and schemathesis (4.32) turns ``prefixItems`` into a draft-4 list of ``items`` that its
    own response validator then rejects (schemathesis issues 3842 and 4099)."""
    if isinstance(node, list):
        for child in node:
            homogeneous_tuples_as_items(child)
        return
    if not isinstance(node, dict):
        return
    for child in node.values():
        homogeneous_tuples_as_items(child)
    members = node.get("prefixItems")
    if not isinstance(members, list) or not members or "items" in node:
        return
    bare = [{k: v for k, v in m.items() if k not in ("description", "title")} for m in members]
    if any(b != bare[0] for b in bare):
        return
    named = [m["description"] for m in members if "description" in m]
    del node["prefixItems"]
    node["items"] = bare[0]
    node["minItems"] = node["maxItems"] = len(members)
    if named and "description" not in node:
        node["description"] = " ".join(f"{i}: {d}" for i, d in enumerate(named, start=1))


def _add_component_schemas(components: dict[str, Any], definitions: Iterable[tuple[str, Any]]) -> None:
    for name, definition in definitions:
        components.setdefault(name, definition)


def build_openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's schema, completed as the module docstring says."""
    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    components = schema.setdefault("components", {})
    schemas = components.setdefault("schemas", {})
    # The request bodies the routes parse themselves (so that the planner, not FastAPI, reports
    # invalid fields), the plan document and the problem document.
    _, defs = models_json_schema(
        [
            (Scenario, "validation"),
            (EnergyProfile, "validation"),
            (KeyRequest, "validation"),
            (ReplanRequest, "validation"),
            (FromExecution, "validation"),
            (StartRequest, "validation"),
            (AdoptRequest, "validation"),
            (ReportBatch, "validation"),
            (ConnectionReport, "validation"),
            (StudyRequest, "validation"),
            (Plan, "serialization"),
            (Problem, "serialization"),
        ],
        ref_template=REF,
    )
    _add_component_schemas(schemas, defs.get("$defs", {}).items())
    for unused in ("HTTPValidationError", "ValidationError"):
        schemas.pop(unused, None)
    homogeneous_tuples_as_items(schemas)
    components["securitySchemes"] = {"bearerAuth": BEARER_AUTH}
    schema["security"] = [{"bearerAuth": []}]
    paths: dict[str, Any] = schema.get("paths", {})
    ids = _operation_ids(paths)
    for path, item in paths.items():
        for method, operation in item.items():
            if method in HTTP_METHODS:
                _document_operation(method, path, operation, ids)
    return schema
