"""Fixtures of the browser tests: ``sarplan serve`` on a SQLite file of its own (as the README's
first command runs it), Debian's Chromium driven headless by Playwright, and the folder the
screenshots go to.

Playwright's own browser download cannot be reached here, so the tests launch
``/usr/bin/chromium`` (``scripts/test.sh`` installs Debian's ``chromium`` where it is missing).
Without the background-networking flags Chromium keeps trying Google's hosts, which this
machine's closed network refuses. Every wait is generous (120 s): a busy 2-core CI machine may
be slow, never wrong.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect, sync_playwright

from tests.faults.procs import ApiServer, clean_env

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("SARPLAN_TEST_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WAIT_MS = 120_000
DESKTOP = {"width": 1280, "height": 800}
TABLET = {"width": 820, "height": 1180}
# Small planning limits and no rate limit: the tests' missions plan in milliseconds.
expect.set_options(timeout=WAIT_MS)
SERVER_SETTINGS = {"SARPLAN_RATE_LIMIT_PER_MINUTE": "1000000", "SARPLAN_LOG_LEVEL": "WARNING"}


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Screenshots of every step (``SARPLAN_DASHBOARD_ARTIFACTS``, default test-artifacts/dashboard)."""
    folder = Path(os.environ.get("SARPLAN_DASHBOARD_ARTIFACTS", REPO / "test-artifacts" / "dashboard"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"\ndashboard screenshots: {folder}")
    return folder


class Service:
    def __init__(self, tmp: Path, name: str, env: dict[str, str]) -> None:
        self.env = env
        self.server = ApiServer(name, env, tmp / f"{name}.log")

    @property
    def url(self) -> str:
        return self.server.base_url

    def create_key(self, tenant: str, role: str) -> str:
        """``sarplan keys create`` against this service's database."""
        created = subprocess.run(
            [sys.executable, "-m", "app.cli", "keys", "create", "--tenant", tenant, "--role", role],
            env=self.env,
            capture_output=True,
            text=True,
            check=True,
        )
        return created.stdout.strip()


def _service(tmp: Path, name: str) -> Service:
    env = clean_env({"SARPLAN_DATABASE_URL": f"sqlite:///{tmp / (name + '.db')}", **SERVER_SETTINGS})
    return Service(tmp, name, env)


@pytest.fixture(scope="module")
def open_service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """The service with no key: open on loopback, as ``sarplan serve`` starts on a fresh machine."""
    service = _service(tmp_path_factory.mktemp("dashboard-open"), "open")
    service.server.start()
    try:
        yield service
    finally:
        service.server.stop()


@pytest.fixture(scope="module")
def keyed_service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """The service with API keys on (an operator key made before it starts)."""
    service = _service(tmp_path_factory.mktemp("dashboard-keys"), "keys")
    service.operator_key = service.create_key("rescue", "operator")  # type: ignore[attr-defined]
    service.server.start()
    try:
        yield service
    finally:
        service.server.stop()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Browser]:
    with sync_playwright() as playwright:
        # launch() gives every run a fresh, empty profile of its own.
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield chromium
        finally:
            chromium.close()


class Console:
    """What the page said: Content-Security-Policy violations and uncaught errors fail a test."""

    def __init__(self, page: Page) -> None:
        self.messages: list[str] = []
        self.errors: list[str] = []
        page.on("console", lambda m: self.messages.append(f"{m.type}: {m.text}"))
        page.on("pageerror", lambda e: self.errors.append(str(e)))

    def violations(self) -> list[str]:
        return [m for m in self.messages if "Content Security Policy" in m or "Refused to" in m]


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport=DESKTOP, accept_downloads=True)
    context.set_default_timeout(WAIT_MS)
    page = context.new_page()
    page.console = Console(page)  # type: ignore[attr-defined]
    try:
        yield page
    finally:
        context.close()
