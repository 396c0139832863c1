"""Slow and idle connections against a real ``sarplan serve`` (issue 19, "Slow headers are never
timed out"): a connection that never completes its request line and headers is closed after
SARPLAN_HEADER_TIMEOUT_S (408 when it had sent part of a request), an idle keep-alive one after
SARPLAN_KEEP_ALIVE_TIMEOUT_S, normal requests are served meanwhile, and connections beyond
SARPLAN_MAX_CONNECTIONS are answered 503 at once.

The timeouts are small (1 s) and each verdict is "closed within 30 s" against "still open after
30 s": the machine's speed cannot turn one into the other.
"""

from __future__ import annotations

import contextlib
import json
import resource
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.faults.procs import REPO, ApiServer, clean_env, wait_until

VERDICT_S = 30.0
HEAD = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"


def _serve(tmp_path: Path, name: str, **settings: str) -> Iterator[ApiServer]:
    env = clean_env(
        {
            "SARPLAN_DATABASE_URL": f"sqlite:///{tmp_path / name}.db",
            "SARPLAN_LOG_LEVEL": "INFO",
            # The raw requests here name the host without the port, which open mode's default
            # Host check refuses (421); the host list admits it on any port.
            "SARPLAN_ALLOWED_HOSTS": '["127.0.0.1"]',
            **{f"SARPLAN_{key}": value for key, value in settings.items()},
        }
    )
    server = ApiServer(name, env, tmp_path / f"{name}.log")
    server.start()
    try:
        yield server
    finally:
        server.stop(grace_s=5)


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ApiServer]:
    yield from _serve(tmp_path_factory.mktemp("api"), "api", HEADER_TIMEOUT_S="1", KEEP_ALIVE_TIMEOUT_S="1")


@pytest.fixture
def capped_api(tmp_path: Path) -> Iterator[ApiServer]:
    yield from _serve(tmp_path, "capped", HEADER_TIMEOUT_S="60", MAX_CONNECTIONS="5")


def _connect(server: ApiServer) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=VERDICT_S)
    sock.settimeout(VERDICT_S)
    return sock


def _read_until_closed(sock: socket.socket) -> bytes:
    """Everything the server sends until it closes the connection; AssertionError when it is
    still open after VERDICT_S."""
    received = b""
    deadline = time.monotonic() + VERDICT_S
    while True:
        sock.settimeout(max(0.1, deadline - time.monotonic()))
        try:
            chunk = sock.recv(65536)
        except TimeoutError:
            raise AssertionError(f"still open after {VERDICT_S:g} s; received {received!r}") from None
        except ConnectionResetError:
            return received
        if not chunk:
            return received
        received += chunk


def _status_and_body(answer: bytes) -> tuple[int, dict[str, str], bytes]:
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.split(": ", 1) for line in lines[1:])
    return int(lines[0].split()[1]), {k.lower(): v for k, v in headers.items()}, body


def _served(server: ApiServer) -> bool:
    return httpx.get(f"{server.base_url}/healthz", timeout=VERDICT_S).status_code == 200


@pytest.mark.parametrize(
    "sent",
    [b"GET /healthz HT", b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: abc"],
    ids=["half a request line", "half the headers"],
)
def test_a_half_sent_request_is_answered_408_and_closed(api: ApiServer, sent: bytes) -> None:
    with contextlib.closing(_connect(api)) as sock:
        sock.sendall(sent)
        assert _served(api), "a normal request is served meanwhile"
        status, headers, body = _status_and_body(_read_until_closed(sock))
    assert status == 408
    assert headers["content-type"] == "application/problem+json"
    assert headers["connection"] == "close"
    assert json.loads(body)["status"] == 408


def test_a_connection_that_sends_nothing_is_closed(api: ApiServer) -> None:
    with contextlib.closing(_connect(api)) as sock:
        assert _served(api)
        assert _read_until_closed(sock) == b""


def test_a_head_sent_a_byte_at_a_time_is_closed_all_the_same(api: ApiServer) -> None:
    """Every byte restarts no timer: the head has its timeout from its first byte."""
    with contextlib.closing(_connect(api)) as sock:
        deadline = time.monotonic() + VERDICT_S
        closed = False
        for byte in (b"GET /healthz HTTP/1.1\r\nX-Drip: " + b"a" * 10_000)[:-1]:
            try:
                sock.sendall(bytes([byte]))
            except (BrokenPipeError, ConnectionResetError):
                closed = True
                break
            if time.monotonic() > deadline:
                break
            time.sleep(0.2)
        if not closed:
            status, _, _ = _status_and_body(_read_until_closed(sock))
            assert status == 408


def test_an_idle_keep_alive_connection_and_a_half_sent_second_request_are_closed(api: ApiServer) -> None:
    with contextlib.closing(_connect(api)) as sock:
        sock.sendall(HEAD)
        answer = _read_first_answer(sock)
        assert answer.startswith(b"HTTP/1.1 200"), answer
        assert _read_until_closed(sock) == b"", "the idle connection is closed after its keep-alive"

    with contextlib.closing(_connect(api)) as sock:
        sock.sendall(HEAD)
        assert _read_first_answer(sock).startswith(b"HTTP/1.1 200")
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHo")  # the second request never completes
        status, _, _ = _status_and_body(_read_until_closed(sock))
    assert status == 408


def _read_first_answer(sock: socket.socket) -> bytes:
    """One complete answer to HEAD (its Content-Length read from the head)."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        assert chunk, f"closed before an answer: {data!r}"
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = next(
        int(line.split(b":", 1)[1])
        for line in head.split(b"\r\n")
        if line.lower().startswith(b"content-length")
    )
    while len(body) < length:
        chunk = sock.recv(65536)
        assert chunk
        body += chunk
    return head + b"\r\n\r\n" + body


def test_connections_beyond_the_cap_are_answered_503_at_once(capped_api: ApiServer) -> None:
    held = [_connect(capped_api) for _ in range(5)]
    try:
        with contextlib.closing(_connect(capped_api)) as extra:
            status, headers, body = _status_and_body(_read_until_closed(extra))
        assert status == 503
        assert headers["retry-after"] == "2"
        assert headers["content-type"] == "application/problem+json"
        assert "5 connections" in json.loads(body)["detail"]
    finally:
        for sock in held:
            sock.close()
    wait_until(
        lambda: _served(capped_api), timeout_s=VERDICT_S, message="a request once the held ones closed"
    )


@pytest.mark.parametrize(
    ("soft", "hard", "wanted", "fits", "soft_after"),
    [(1024, 20000, 1024, 1024, 2304), (1024, 1024, 1024, 384, 1024), (5000, 5000, 100, 100, 5000)],
)
def test_the_connection_cap_fits_the_open_file_limit(
    soft: int, hard: int, wanted: int, fits: int, soft_after: int
) -> None:
    """Run in a child: the open-file limit is raised (soft, up to hard) to hold the cap, a burst
    as large being refused and a reserve, or the cap is lowered to what fits."""
    code = (
        "import resource\n"
        "from app.api.connections import connection_budget\n"
        f"resource.setrlimit(resource.RLIMIT_NOFILE, ({soft}, {hard}))\n"
        f"print(connection_budget({wanted}), resource.getrlimit(resource.RLIMIT_NOFILE)[0])\n"
    )
    if resource.getrlimit(resource.RLIMIT_NOFILE)[1] < hard:
        pytest.skip(f"this machine's hard open-file limit is below {hard}")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.split() == [str(fits), str(soft_after)], out
