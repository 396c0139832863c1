"""docker-compose.yml and the Dockerfile, checked against the settings (no Docker engine here)."""

from __future__ import annotations

import os
import shlex
from pathlib import Path
from typing import Any

import pytest
import yaml

from app.cli import main
from app.config import Settings, get_settings, setting_fields
from app.planner.types.limits import PlannerLimits
from app.services.worker_cmd import worker_argv
from tests.conftest import REPO

ENV_PREFIX = "SARPLAN_"


def _compose() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    return data


def _settings_from(env: dict[str, str]) -> Settings:
    fields = {}
    for key, value in env.items():
        assert key.startswith(ENV_PREFIX), key
        name = key.removeprefix(ENV_PREFIX).lower()
        assert name in setting_fields(), f"{key} is not a setting"
        fields[name] = value
    return Settings.model_validate(fields)


def test_compose_services_healthchecks_and_order() -> None:
    services = _compose()["services"]
    assert set(services) == {"postgres", "redis", "api", "worker"}
    for name, service in services.items():
        assert service["healthcheck"]["test"], name
    assert services["api"]["depends_on"] == {
        "postgres": {"condition": "service_healthy"},
        "redis": {"condition": "service_healthy"},
    }
    assert services["worker"]["depends_on"] == {
        "postgres": {"condition": "service_healthy"},
        "redis": {"condition": "service_healthy"},
        "api": {"condition": "service_healthy"},
    }
    assert "/readyz" in " ".join(services["api"]["healthcheck"]["test"])


def test_compose_commands_and_environment_match_the_settings() -> None:
    services = _compose()["services"]
    api, worker = services["api"], services["worker"]
    assert api["command"] == ["sarplan", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    assert api["ports"] == ["8000:8000"]
    assert worker["command"] == ["sarplan", "worker", "--name", "sarplan@%h"]
    assert "-d sarplan@$$HOSTNAME" in " ".join(worker["healthcheck"]["test"])
    assert api["environment"] == worker["environment"]

    settings = _settings_from(api["environment"])
    assert not settings.embedded  # so more than one API process may run
    db = settings.database_url
    pg = services["postgres"]["environment"]
    assert db == (
        f"postgresql+psycopg://{pg['POSTGRES_USER']}:{pg['POSTGRES_PASSWORD']}"
        f"@postgres:5432/{pg['POSTGRES_DB']}"
    )
    assert settings.broker_url == "redis://redis:6379/0"
    # The worker's command line, as `sarplan worker` builds it, listens on the task queue.
    argv = worker_argv(settings)
    assert argv[argv.index("--queues") + 1] == settings.task_queue


def test_dockerfile_is_slim_non_root_and_serves_after_migrating() -> None:
    lines = [ln.strip() for ln in (REPO / "Dockerfile").read_text().splitlines()]
    instructions = [ln for ln in lines if ln and not ln.startswith("#")]
    assert instructions[0] == "FROM python:3.11-slim"
    users = [ln.split()[1] for ln in instructions if ln.startswith("USER ")]
    assert users == ["sarplan"]
    cmd = instructions[-1]
    assert cmd == 'CMD ["sarplan", "serve", "--host", "0.0.0.0", "--port", "8000"]'
    env = " ".join(ln for ln in instructions if ln.startswith("ENV "))
    assert "SARPLAN_MIGRATIONS_DIR=/app/migrations" in shlex.split(env)
    for copied in ("app", "workers", "migrations", "alembic.ini", "pyproject.toml"):
        assert any(ln.startswith("COPY") and copied in ln.split() for ln in instructions), copied
    assert Path(REPO / "migrations" / "env.py").is_file()


def test_dockerfile_installs_the_runtime_lock_then_the_project_alone() -> None:
    """The image has the pinned versions serve.sh has, hash-checked; installing the project adds none."""
    text = (REPO / "Dockerfile").read_text().replace("\\\n", " ")
    runs = [shlex.split(ln.strip().removeprefix("RUN ")) for ln in text.splitlines() if ln.startswith("RUN ")]
    installs = [
        run[: run.index("&&")] if "&&" in run else run for run in runs if run[:2] == ["pip", "install"]
    ]
    assert installs == [
        ["pip", "install", "--require-hashes", "-r", "requirements/runtime.lock"],
        ["pip", "install", "--no-deps", "--no-build-isolation", "."],
    ]
    assert "COPY requirements/runtime.lock ./requirements/runtime.lock" in text.splitlines()
    assert (REPO / "requirements" / "runtime.lock").is_file()


def test_docs_list_every_setting_with_its_default() -> None:
    text = (REPO / "README.md").read_text()
    for name, field in setting_fields().items():
        value = field.get_default(call_default_factory=True)
        default = "(unset)" if value is None else f"`{value}`"
        assert f"| `SARPLAN_{name.upper()}` | {default} |" in text, name


def test_docs_describe_each_planner_limit_as_declared() -> None:
    """The planner limits' rows are PlannerLimits' fields, word for word (one declaration)."""
    text = (REPO / "README.md").read_text()
    for name, field in PlannerLimits.model_fields.items():
        row = f"| `SARPLAN_{name.upper()}` | `{field.get_default()}` | {field.description} |"
        assert row in text, row


def test_worker_concurrency_comes_from_the_settings_or_the_command_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    settings = Settings(broker_url="redis://127.0.0.1:6379/0", worker_concurrency=3)
    argv = worker_argv(settings)
    assert argv[argv.index("--concurrency") + 1] == "3"
    argv = worker_argv(settings, concurrency=5)
    assert argv[argv.index("--concurrency") + 1] == "5"

    execs: list[list[str]] = []
    monkeypatch.setattr(os, "execvp", lambda path, args: execs.append(list(args)))
    monkeypatch.setenv("SARPLAN_BROKER_URL", "redis://127.0.0.1:6379/0")
    get_settings.cache_clear()
    try:
        main(["worker", "--concurrency", "4"])
        assert execs[0][execs[0].index("--concurrency") + 1] == "4"
        with pytest.raises(SystemExit):
            main(["worker", "--concurrency", "0"])
    finally:
        get_settings.cache_clear()


def test_each_worker_has_a_name_of_its_own_unless_one_is_given(monkeypatch: pytest.MonkeyPatch) -> None:
    """Celery's default, celery@%h, is one name for every worker of a host (issue 19)."""
    settings = Settings(broker_url="redis://127.0.0.1:6379/0")

    def name(argv: list[str]) -> str:
        assert argv.count("--hostname") == 1, argv
        return argv[argv.index("--hostname") + 1]

    names = {name(worker_argv(settings)) for _ in range(20)}
    assert len(names) == 20, names
    assert all(n.startswith(f"sarplan-{os.getpid()}-") and n.endswith("@%h") for n in names), names
    assert name(worker_argv(settings, nodename="planner-a@%h")) == "planner-a@%h"

    execs: list[list[str]] = []
    monkeypatch.setattr(os, "execvp", lambda path, args: execs.append(list(args)))
    monkeypatch.setenv("SARPLAN_BROKER_URL", "redis://127.0.0.1:6379/0")
    get_settings.cache_clear()
    try:
        main(["worker", "--name", "planner-b@%h"])
        main(["worker"])
    finally:
        get_settings.cache_clear()
    assert name(execs[0]) == "planner-b@%h"
    assert name(execs[1]).startswith("sarplan-")
