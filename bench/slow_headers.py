"""Half-sent requests against a real ``sarplan serve`` (issue 19, "Slow headers are never timed
out": 3,000 of them were held open).

    python -m bench.slow_headers [--connections 3000] [--header-timeout-s 10]

Starts ``sarplan serve`` (embedded, a SQLite file in a temporary folder) on a free port, opens
``--connections`` connections that each send half a request's headers and nothing more, and
measures, per connection, when the server answered it (408) and closed it, counted from its own
send. Meanwhile a normal client asks ``GET /healthz`` on a new connection every 50 ms; its
latency is compared with the same client before the flood. The server's open descriptors are
sampled from /proc. Two runs:

- ``room``: SARPLAN_MAX_CONNECTIONS above the flood, so that every half-sent connection is
  held until its header timeout;
- ``default cap``: SARPLAN_MAX_CONNECTIONS at its default (1024): the connections beyond it are
  answered 503 at once.

Writes bench/results/slow_headers.md and slow_headers.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import selectors
import socket
import statistics
import sys
import tempfile
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from app.config import Settings
from tests.faults.procs import ApiServer, clean_env, kill_everything

RESULTS = Path(__file__).resolve().parent / "results"
PARTIAL = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: "
NORMAL_EVERY_S = 0.05


def _log(message: str) -> None:
    print(f"[{datetime.now(UTC):%H:%M:%S}] {message}", file=sys.stderr, flush=True)


def _raise_fd_limit(needed: int) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < needed:
        target = needed if hard == resource.RLIM_INFINITY else min(needed, hard)
        resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
        if target < needed:
            raise SystemExit(f"the open-file limit ({hard}) is below the {needed} this run needs")


def _quantiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"n": 0, "min": None, "p50": None, "p99": None, "max": None}
    ordered = sorted(values)
    p99 = ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]
    return {
        "n": len(ordered),
        "min": ordered[0],
        "p50": statistics.median(ordered),
        "p99": p99,
        "max": ordered[-1],
    }


def _one_request(port: int) -> int | None:
    """``GET /healthz`` on a new connection (``Connection: close``); its status, None on failure."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            answer = b""
            while chunk := sock.recv(65536):
                answer += chunk
    except OSError:
        return None
    try:
        return int(answer.split(b" ", 2)[1])
    except (IndexError, ValueError):
        return None


class NormalClient:
    """``GET /healthz`` on a new connection every NORMAL_EVERY_S, in a thread (a raw socket, so
    that the figure is the server's and not an HTTP client's set-up)."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.samples: list[tuple[float, float | None, int | None]] = []  # (at, latency_s, status)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def start(self) -> NormalClient:
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.is_set():
            began = time.monotonic()
            status = _one_request(self.port)
            latency = time.monotonic() - began if status is not None else None
            self.samples.append((began, latency, status))
            self._stop.wait(max(0.0, NORMAL_EVERY_S - (time.monotonic() - began)))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=60)

    def summary(self, since: float, until: float) -> dict[str, Any]:
        window = [s for s in self.samples if since <= s[0] <= until]
        ok = [s[1] for s in window if s[2] == 200 and s[1] is not None]
        return {
            "requests": len(window),
            "ok": len(ok),
            "refused_503": sum(1 for s in window if s[2] == 503),
            "failed": sum(1 for s in window if s[2] is None),
            "latency_ms": {k: (v * 1000 if isinstance(v, float) else v) for k, v in _quantiles(ok).items()},
        }


def _fd_count(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return -1


def flood(server: ApiServer, connections: int, header_timeout_s: float) -> dict[str, Any]:
    """Open the half-sent connections, wait until the server closed every one (or gave up)."""
    normal = NormalClient(server.port).start()
    time.sleep(3.0)  # the baseline
    baseline_end = time.monotonic()

    selector = selectors.DefaultSelector()
    sent_at: dict[int, float] = {}
    answers: dict[int, bytes] = {}
    closed_at: dict[int, float] = {}
    connect_errors = 0
    socks: dict[int, socket.socket] = {}
    fd_samples: list[int] = []
    began = time.monotonic()
    for index in range(connections):
        try:
            sock = socket.create_connection(("127.0.0.1", server.port), timeout=10)
            sock.sendall(PARTIAL)
        except OSError:
            connect_errors += 1
            continue
        sent_at[index] = time.monotonic()
        sock.setblocking(False)
        socks[index] = sock
        answers[index] = b""
        selector.register(sock, selectors.EVENT_READ, index)
        if index % 200 == 0:
            fd_samples.append(_fd_count(server.pid))
    opened_s = time.monotonic() - began
    _log(f"{len(socks)} connections open in {opened_s:.1f} s ({connect_errors} could not connect)")

    give_up = time.monotonic() + header_timeout_s + 120
    last_fd_sample = 0.0
    while len(closed_at) < len(socks) and time.monotonic() < give_up:
        for key, _ in selector.select(timeout=0.2):
            index = key.data
            sock = socks[index]
            try:
                chunk = sock.recv(65536)
            except (ConnectionResetError, BlockingIOError):
                chunk = b""
            if chunk:
                answers[index] += chunk
                continue
            closed_at[index] = time.monotonic()
            selector.unregister(sock)
            sock.close()
        if time.monotonic() - last_fd_sample > 0.5:
            last_fd_sample = time.monotonic()
            fd_samples.append(_fd_count(server.pid))
    flood_end = time.monotonic()
    time.sleep(2.0)
    normal.stop()
    for index, sock in socks.items():
        if index not in closed_at:
            sock.close()

    def status_of(answer: bytes) -> str:
        if not answer:
            return "closed without an answer"
        return answer.split(b"\r\n", 1)[0].decode("latin-1", "replace")

    statuses: dict[str, int] = {}
    for index in closed_at:
        statuses[status_of(answers[index])] = statuses.get(status_of(answers[index]), 0) + 1
    timed_out = [closed_at[i] - sent_at[i] for i in closed_at if answers[i].startswith(b"HTTP/1.1 408")]
    refused = [closed_at[i] - sent_at[i] for i in closed_at if answers[i].startswith(b"HTTP/1.1 503")]
    return {
        "connections": connections,
        "opened": len(socks),
        "connect_errors": connect_errors,
        "open_all_s": opened_s,
        "closed": len(closed_at),
        "still_open_at_the_end": len(socks) - len(closed_at),
        "answers": statuses,
        "closed_after_408_s": _quantiles(timed_out),
        "closed_after_503_s": _quantiles(refused),
        "first_send_to_last_close_s": (max(closed_at.values()) - began) if closed_at else None,
        "server_fds_max": max(fd_samples) if fd_samples else None,
        "normal_before": normal.summary(began - 3.0, baseline_end),
        "normal_during": normal.summary(began, flood_end),
    }


def run(args: argparse.Namespace, label: str, max_connections: int, workdir: Path) -> dict[str, Any]:
    env = clean_env(
        {
            "SARPLAN_DATABASE_URL": f"sqlite:///{workdir / label.replace(' ', '-')}.db",
            "SARPLAN_LOG_LEVEL": "WARNING",
            # Its raw requests name the host without the port (the Host check's default wants it).
            "SARPLAN_ALLOWED_HOSTS": '["127.0.0.1"]',
            "SARPLAN_HEADER_TIMEOUT_S": f"{args.header_timeout_s:g}",
            "SARPLAN_MAX_CONNECTIONS": str(max_connections),
        }
    )
    server = ApiServer(label, env, workdir / f"{label.replace(' ', '-')}.log")
    server.start()
    try:
        _log(f"{label}: {args.connections} half-sent connections, max_connections {max_connections}")
        result = flood(server, args.connections, args.header_timeout_s)
    finally:
        server.stop(grace_s=10)
    result["max_connections"] = max_connections
    return {"label": label, **result}


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def _s(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def write(runs: list[dict[str, Any]], args: argparse.Namespace) -> None:
    RESULTS.mkdir(exist_ok=True)
    meta = {
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared with other work)",
        "python": platform.python_version(),
        "header_timeout_s": args.header_timeout_s,
        "connections": args.connections,
    }
    (RESULTS / "slow_headers.json").write_text(json.dumps({"meta": meta, "runs": runs}, indent=2) + "\n")
    lines = [
        "# Half-sent requests against `sarplan serve`",
        "",
        f"`python -m bench.slow_headers --connections {args.connections} --header-timeout-s "
        f"{args.header_timeout_s:g}`, {meta['date']}, {meta['machine']}, Python {meta['python']}.",
        "",
        f"Each of {args.connections} connections sends `GET /healthz HTTP/1.1`, a Host header and half",
        "of another header, then nothing. Times are from each connection's own send to the server's",
        "close. A normal client asks `GET /healthz` on a new connection every 50 ms, before (3 s)",
        "and during the flood.",
        "",
        "| run | max connections | opened | closed by the server | answers | closed after (408) min / p50 / p99 / max s | first send to last close s | server fds max |",  # noqa: E501
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in runs:
        q = r["closed_after_408_s"]
        answers = "; ".join(f"{k}: {v}" for k, v in sorted(r["answers"].items()))
        lines.append(
            f"| {r['label']} | {r['max_connections']} | {r['opened']} | {r['closed']} | {answers} | "
            f"{_s(q['min'])} / {_s(q['p50'])} / {_s(q['p99'])} / {_s(q['max'])} | "
            f"{_s(r['first_send_to_last_close_s'])} | {r['server_fds_max']} |"
        )
    lines += [
        "",
        "Normal client (`GET /healthz`, new connection each time):",
        "",
        "| run | when | requests | 200 | 503 | failed | latency p50 / p99 / max ms |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in runs:
        for when in ("before", "during"):
            n = r[f"normal_{when}"]
            q = n["latency_ms"]
            lines.append(
                f"| {r['label']} | {when} | {n['requests']} | {n['ok']} | {n['refused_503']} | "
                f"{n['failed']} | {_ms(q['p50'])} / {_ms(q['p99'])} / {_ms(q['max'])} |"
            )
    lines += [
        "",
        "`server fds max`: the most descriptors the server process held (sampled from /proc; its",
        "own files included). `failed`: no answer could be read (the connection was reset or",
        "closed first), as with a server at its cap that answers 503 and closes while the request",
        "is in flight. `closed_after_503_s` in the .json: how long the refused connections took.",
    ]
    (RESULTS / "slow_headers.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connections", type=int, default=3000)
    parser.add_argument("--header-timeout-s", type=float, default=Settings().header_timeout_s)
    args = parser.parse_args()
    _raise_fd_limit(args.connections + 512)
    default_cap = int(Settings.model_fields["max_connections"].default)
    try:
        with tempfile.TemporaryDirectory(prefix="sarplan-slow-headers-") as folder:
            workdir = Path(folder)
            runs = [
                run(args, "room", args.connections + 500, workdir),
                run(args, "default cap", default_cap, workdir),
            ]
    finally:
        kill_everything()
    write(runs, args)
    _log(f"wrote {RESULTS / 'slow_headers.md'}")


if __name__ == "__main__":
    main()
