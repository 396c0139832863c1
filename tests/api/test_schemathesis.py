"""The live service against its own OpenAPI document, with schemathesis (its CLI, as a subprocess).

``sarplan serve`` runs embedded on a SQLite file of its own, on a free port, with API keys on: the
run authenticates with an operator key from ``sarplan keys create`` and every schemathesis check
is on, the authentication checks included (a request without the key must get 401). Every phase
runs (the OpenAPI examples, coverage, fuzzing, and the stateful phase, which follows the
document's links from a created mission or profile to the operations on it). The test fails on any
5xx and on any answer whose status, headers, media type or body the document does not describe.

Deterministic: ``--generation-deterministic`` (which also means no example database), no
schemathesis cache, one worker; the budget is a number of examples per operation, never a time.
The run must send at least :data:`MIN_REQUESTS` requests (counted in its NDJSON report), so that
a document that made schemathesis skip most operations could not pass.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.faults.procs import ApiServer, clean_env

MAX_EXAMPLES = 50
MIN_REQUESTS = 1000
SCHEMATHESIS = str(Path(sys.executable).with_name("schemathesis"))

# Statuses a request valid by the document may still get (``positive_data_acceptance``): the
# schema cannot say everything the planner checks (a start inside the area, a profile's speeds
# within its maximum, a cursor this service issued), so 400 and 422 are answers to valid JSON too.
CONFIG = """
[cache]
enabled = false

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


def test_the_live_service_conforms_to_its_openapi_document(tmp_path: Path) -> None:
    env = clean_env({"SARPLAN_DATABASE_URL": f"sqlite:///{tmp_path / 'sarplan.db'}", **SERVER_SETTINGS})
    created = subprocess.run(
        [sys.executable, "-m", "app.cli", "keys", "create", "--tenant", "schemathesis", "--role", "operator"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    key = created.stdout.strip()
    config = tmp_path / "schemathesis.toml"
    config.write_text(CONFIG)
    report = tmp_path / "schemathesis.ndjson"
    server = ApiServer("schemathesis-api", env, tmp_path / "serve.log")
    try:
        server.start()
        argv = [
            SCHEMATHESIS, "--config-file", str(config), "run", f"{server.base_url}/openapi.json",
            "--header", f"Authorization: Bearer {key}",
            "--checks", "all",
            "--phases", "examples,coverage,fuzzing,stateful",
            "--max-examples", str(MAX_EXAMPLES),
            "--generation-deterministic",  # implies no example database
            "--workers", "1",
            "--request-timeout", "60",
            "--no-color",
            "--report", "ndjson", "--report-ndjson-path", str(report),
        ]  # fmt: skip
        # The timeout only ends a hung run; the examples budget, not a clock, bounds a normal one.
        run = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=1800)
    finally:
        server.stop()
    assert run.returncode == 0, f"{run.stdout[-30000:]}\n{run.stderr[-5000:]}\n{server.log_tail()}"
    sent = _requests_sent(report)
    assert sent >= MIN_REQUESTS, f"schemathesis sent only {sent} requests:\n{run.stdout[-5000:]}"
