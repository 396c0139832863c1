"""The live service against its own OpenAPI document, with schemathesis (its CLI, as a subprocess).

``sarplan serve`` runs embedded on a free port, once on a SQLite file of its own and once on a
PostgreSQL database of its own (created on the run's server and dropped at the end): text that
PostgreSQL cannot store (a NUL) failed only there. API keys are on: the run authenticates with
an operator key from ``sarplan keys create`` and every schemathesis check is on, the
authentication checks included (a request without the key must get 401). Every phase runs (the
OpenAPI examples, coverage, fuzzing, and the stateful phase, which follows the document's links
from a created mission or profile to the operations on it). The test fails on any 5xx and on any
answer whose status, headers, media type or body the document does not describe.

Generated strings may hold NUL (``allow-x00``, schemathesis' default, said explicitly), and the
hooks of :mod:`tests.api.schemathesis_hooks` put one into one in five generated path-parameter
sets, query strings and bodies: left to chance, a run never sent one where it mattered, and
missed the 500s that NUL gave on PostgreSQL.

Deterministic: ``--generation-deterministic`` (which also means no example database), no
schemathesis cache, one worker; the budget is a number of examples per operation, never a time.
The run must send at least :data:`MIN_REQUESTS` requests (counted in its NDJSON report), so that
a document that made schemathesis skip most operations could not pass.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import pytest
import sqlalchemy as sa

from tests.api.schemathesis_hooks import string_locations, with_nul
from tests.api.test_executions import _on_plan, block
from tests.conftest import FINISHED, PG_URL, drop_database, recreate_database
from tests.faults.procs import ApiServer, clean_env

MAX_EXAMPLES = 50
MIN_REQUESTS = 1000
MIN_EXECUTION_REQUESTS = 200
SCHEMATHESIS = str(Path(sys.executable).with_name("schemathesis"))
HOOKS = Path(__file__).with_name("schemathesis_hooks.py")

# Statuses a request valid by the document may still get (``positive_data_acceptance``): the
# schema cannot say everything the planner checks (a start inside the area, a profile's speeds
# within its maximum, a cursor this service issued), so 400 and 422 are answers to valid JSON too.
CONFIG = """
[cache]
enabled = false

[generation]
allow-x00 = true

[checks.positive_data_acceptance]
expected-statuses = ["2xx", "3xx", "400", "401", "403", "404", "409", "422", "429"]
"""

# Small planning limits keep the missions schemathesis creates cheap to plan; the rate limit is
# lifted (the run sends thousands of requests a minute), the active-mission and -study quotas too;
# a study has at most 4 points. The auth checks probe each operation with a made-up key, so the
# failed-authentication limit is lifted too: how many probes fall in one minute depends on the
# machine's speed, and past the limit the run's own key would get 429s.
SERVER_SETTINGS = {
    "SARPLAN_RATE_LIMIT_PER_MINUTE": "1000000",
    "SARPLAN_AUTH_FAILURES_PER_MINUTE": "1000000",
    "SARPLAN_TENANT_MAX_ACTIVE_MISSIONS": "100000",
    "SARPLAN_TENANT_MAX_ACTIVE_STUDIES": "100000",
    "SARPLAN_MAX_STUDY_POINTS": "4",
    "SARPLAN_MAX_CURVE_FLEET_SIZES": "2",
    "SARPLAN_MAX_CELLS": "100",
    "SARPLAN_MAX_INSTANTS": "50",
    "SARPLAN_MAX_FLEET_SIZE": "4",
    "SARPLAN_LOG_LEVEL": "WARNING",
}


def _requests_sent(ndjson: Path) -> int:
    sent = 0
    for line in ndjson.read_text().splitlines():
        event = json.loads(line)
        finished = event.get("ScenarioFinished")
        if finished is not None:
            sent += len(finished["recorder"].get("interactions", {}))
    return sent


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A database of the service's own: a SQLite file, or a PostgreSQL database beside the run's
    test database (dropped at the end)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'sarplan.db'}"
        return
    url = sa.engine.make_url(PG_URL)
    own = url.set(database=f"{url.database}_schemathesis").render_as_string(hide_password=False)
    recreate_database(own)
    try:
        yield own
    finally:
        drop_database(own)


def _operator_key(env: dict[str, str]) -> str:
    created = subprocess.run(
        [sys.executable, "-m", "app.cli", "keys", "create", "--tenant", "schemathesis", "--role", "operator"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return created.stdout.strip()


def _schemathesis(
    server: ApiServer, key: str, tmp_path: Path, *, extra_config: str = "", options: Sequence[str] = ()
) -> tuple[subprocess.CompletedProcess[str], int]:
    """One schemathesis run against ``server`` with every check on; its result and the number
    of requests it sent."""
    config = tmp_path / "schemathesis.toml"
    config.write_text(f"hooks = {json.dumps(str(HOOKS))}\n{extra_config}\n{CONFIG}")
    report = tmp_path / "schemathesis.ndjson"
    argv = [
        SCHEMATHESIS, "--config-file", str(config), "run", f"{server.base_url}/openapi.json",
        "--header", f"Authorization: Bearer {key}",
        "--checks", "all",
        "--max-examples", str(MAX_EXAMPLES),
        "--generation-deterministic",  # implies no example database
        "--workers", "1",
        "--request-timeout", "60",
        "--no-color",
        "--report", "ndjson", "--report-ndjson-path", str(report),
        *options,
    ]  # fmt: skip
    # The timeout only ends a hung run; the examples budget, not a clock, bounds a normal one.
    run = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=1800)
    return run, _requests_sent(report) if report.exists() else 0


def test_the_live_service_conforms_to_its_openapi_document(tmp_path: Path, database_url: str) -> None:
    env = clean_env({"SARPLAN_DATABASE_URL": database_url, **SERVER_SETTINGS})
    key = _operator_key(env)
    server = ApiServer("schemathesis-api", env, tmp_path / "serve.log")
    try:
        server.start()
        run, sent = _schemathesis(
            server, key, tmp_path, options=["--phases", "examples,coverage,fuzzing,stateful"]
        )
    finally:
        server.stop()
    assert run.returncode == 0, f"{run.stdout[-30000:]}\n{run.stderr[-5000:]}\n{server.log_tail()}"
    assert sent >= MIN_REQUESTS, f"schemathesis sent only {sent} requests:\n{run.stdout[-5000:]}"


def _executing(client: httpx.Client) -> tuple[str, str, int]:
    """A planned mission, its execution and a first report of each robot: (mission, execution,
    reports stored)."""
    mission_id = client.post("/missions", json=block()).json()["id"]
    deadline = 600
    while client.get(f"/missions/{mission_id}").json()["status"] not in FINISHED and deadline:
        time.sleep(0.2)
        deadline -= 1
    plan = client.get(f"/missions/{mission_id}/plan").json()
    # Deployed ten minutes ago, so that the document's example reports (at 0 and 20 s) are past.
    t0 = datetime.now(UTC) - timedelta(minutes=10)
    execution = client.post(f"/missions/{mission_id}/executions", json={"started_at": t0.isoformat()}).json()
    reports = [_on_plan(plan, robot, 0, 1000) for robot in plan["robots"]]  # a seq the examples do not use
    stored = client.post(f"/executions/{execution['id']}/reports", json={"reports": reports})
    assert stored.status_code == 200, stored.text
    return mission_id, execution["id"], len(reports)


def test_an_execution_conforms_to_the_document(tmp_path: Path, database_url: str) -> None:
    """The execution operations on a real execution: its id (and its mission's) fixed in every
    request, so that reports, connections, adoptions, reads and trails meet the stored
    execution, not a 404. Its event stream (an answer that never ends) and its end (after which
    every report is a 409) are left to the run above, which sends them unknown ids."""
    env = clean_env({"SARPLAN_DATABASE_URL": database_url, **SERVER_SETTINGS})
    key = _operator_key(env)
    server = ApiServer("schemathesis-execution", env, tmp_path / "serve.log")
    try:
        server.start()
        with httpx.Client(
            base_url=server.base_url, headers={"Authorization": f"Bearer {key}"}, timeout=60
        ) as c:
            mission_id, execution_id, first = _executing(c)
        run, sent = _schemathesis(
            server,
            key,
            tmp_path,
            extra_config=f'[parameters]\nexecution_id = "{execution_id}"\nmission_id = "{mission_id}"\n',
            options=[
                "--phases", "examples,coverage,fuzzing",
                "--include-path-regex", "^/executions/|/executions$",
                "--exclude-path-regex", "/(events|end)$",
            ],
        )  # fmt: skip
        with httpx.Client(
            base_url=server.base_url, headers={"Authorization": f"Bearer {key}"}, timeout=60
        ) as c:
            after = c.get(f"/executions/{execution_id}").json()
    finally:
        server.stop()
    assert run.returncode == 0, f"{run.stdout[-30000:]}\n{run.stderr[-5000:]}\n{server.log_tail()}"
    assert sent >= MIN_EXECUTION_REQUESTS, f"schemathesis sent only {sent} requests:\n{run.stdout[-5000:]}"
    # The run reached the execution: reports it generated were stored beside the first ones.
    assert after["report_count"] > first


def test_the_hooks_put_a_nul_into_one_string_of_a_copy() -> None:
    document = {"a": ["x", {"b": "yz"}], "n": 1}
    assert string_locations(document) == [("a", 0), ("a", 1, "b")]
    assert with_nul(document, ("a", 1, "b"), 1) == {"a": ["x", {"b": "y\x00z"}], "n": 1}
    assert with_nul(document, ("a", 0), 7) == {"a": ["x\x00", {"b": "yz"}], "n": 1}
    assert document == {"a": ["x", {"b": "yz"}], "n": 1}
    assert with_nul("id", (), 0) == "\x00id"
