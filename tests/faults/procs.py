"""Processes the fault tests own and may kill: a private Redis, a private PostgreSQL cluster,
Celery workers and API servers, each a subprocess of the test run.

Nothing here ever touches the machine's shared PostgreSQL (5432) or Redis (6379): every server
is started by this module on a port the OS hands out, and every signal goes to a pid this module
started (or a child of one). Every process is registered so that :func:`kill_everything` (at
fixture teardown and at interpreter exit) ends whatever a failing test left behind.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import pwd
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TypeVar

import httpx
import psutil
import redis
import sqlalchemy as sa

REPO = Path(__file__).resolve().parents[2]
PG_BIN_DIRS = (Path("/usr/lib/postgresql/15/bin"), Path("/usr/local/bin"))
HOST = socket.gethostname()

T = TypeVar("T")

# --- bookkeeping ------------------------------------------------------------------------------

_LIVE: dict[int, subprocess.Popen[bytes]] = {}
_CLUSTERS: list[PgCluster] = []


def _register(process: subprocess.Popen[bytes]) -> None:
    _LIVE[process.pid] = process


def kill_process_group(process: subprocess.Popen[bytes]) -> None:
    """SIGKILL ``process`` and everything in its process group (it was started in a session of
    its own, so the group is exactly it and its descendants that did not leave it)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signal.SIGKILL)
    with contextlib.suppress(ProcessLookupError):
        process.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        process.wait(timeout=10)
    _LIVE.pop(process.pid, None)


def kill_everything() -> None:
    """Last resort: every process and cluster this module started and that is still up."""
    for process in list(_LIVE.values()):
        kill_process_group(process)
    for cluster in list(_CLUSTERS):
        cluster.destroy()


atexit.register(kill_everything)


def free_port() -> int:
    """A TCP port that the OS says is free now (bind to port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class Fatal(AssertionError):
    """Raised by a :func:`wait_until` predicate to stop waiting at once (a process died)."""


def wait_until(
    predicate: Callable[[], T | None],
    *,
    timeout_s: float,
    interval_s: float = 0.2,
    message: str | Callable[[], str] = "condition",
) -> T:
    """Poll ``predicate`` until it returns something truthy (returned) or ``timeout_s`` passes
    (AssertionError naming ``message``). Exceptions of the predicate count as "not yet"."""
    deadline = time.monotonic() + timeout_s
    last_error: BaseException | None = None
    while True:
        try:
            value = predicate()
        except Fatal:
            raise
        except Exception as exc:
            value = None
            last_error = exc
        if value:
            return value
        if time.monotonic() >= deadline:
            text = message() if callable(message) else message
            suffix = f" (last error: {last_error!r})" if last_error is not None else ""
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {text}{suffix}")
        time.sleep(interval_s)


def tail(path: Path, lines: int = 60) -> str:
    try:
        text = path.read_text(errors="replace")
    except FileNotFoundError:
        return f"({path} does not exist)"
    return "\n".join(text.splitlines()[-lines:])


def clean_env(extra: dict[str, str]) -> dict[str, str]:
    """This process's environment without any SARPLAN_* variable, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SARPLAN_")}
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


# --- Redis --------------------------------------------------------------------------------------


class RedisServer:
    """``redis-server`` without persistence on a port of its own: start, kill -9, restart."""

    def __init__(self, workdir: Path) -> None:
        self.dir = workdir
        self.dir.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.log = self.dir / "redis.log"
        self.process: subprocess.Popen[bytes] | None = None

    def url(self, db: int = 0) -> str:
        return f"redis://127.0.0.1:{self.port}/{db}"

    def start(self) -> RedisServer:
        argv = [
            shutil.which("redis-server") or "redis-server",
            "--port", str(self.port),
            "--save", "",
            "--appendonly", "no",
            "--bind", "127.0.0.1",
            "--dir", str(self.dir),
            "--logfile", str(self.log),
        ]  # fmt: skip
        self.process = subprocess.Popen(
            argv, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True
        )
        _register(self.process)
        wait_until(self.ping, timeout_s=20, message=lambda: f"redis on {self.port}:\n{tail(self.log)}")
        return self

    def ping(self) -> bool:
        client = redis.Redis(host="127.0.0.1", port=self.port, socket_connect_timeout=1)
        try:
            return bool(client.ping())
        finally:
            client.close()

    def client(self, db: int = 0) -> redis.Redis:
        return redis.Redis(host="127.0.0.1", port=self.port, db=db, socket_connect_timeout=2)

    def kill(self) -> None:
        """kill -9: every queued message (no persistence) is gone."""
        assert self.process is not None
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=10)
        _LIVE.pop(self.process.pid, None)
        self.process = None

    def restart(self) -> None:
        """Start again on the same port, empty."""
        assert self.process is None
        self.start()

    def stop(self) -> None:
        if self.process is not None:
            kill_process_group(self.process)
            self.process = None


# --- PostgreSQL ---------------------------------------------------------------------------------


def _pg_tool(name: str) -> str:
    for folder in PG_BIN_DIRS:
        if (folder / name).is_file():
            return str(folder / name)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f"PostgreSQL tool {name} not found in {PG_BIN_DIRS} or PATH")
    return found


def _as_postgres(argv: list[str]) -> list[str]:
    """initdb and pg_ctl refuse to run as root: run them as the postgres OS user."""
    if os.geteuid() == 0:
        return ["runuser", "-u", "postgres", "--", *argv]
    return argv


class PgCluster:
    """A private PostgreSQL cluster (initdb + pg_ctl) on a free port, trust auth, fsync off.

    Its data, socket and log live in a temporary folder owned by the postgres user (the
    pytest tmp folders of root are not readable by it). ``stop()`` / ``start()`` keep the data
    and the port, so an outage test can stop it for a while and bring it back."""

    TEMPLATE = "sarplan_template"

    def __init__(self) -> None:
        self.base = Path(tempfile.mkdtemp(prefix="sarplan-faults-pg-"))
        if os.geteuid() == 0:
            pw = pwd.getpwnam("postgres")
            os.chown(self.base, pw.pw_uid, pw.pw_gid)
        self.data = self.base / "data"
        self.sockets = self.base / "sock"
        self.log = self.base / "postgres.log"
        self.port = free_port()
        self._initialised = False
        self._template_ready = False
        _CLUSTERS.append(self)

    def _run(self, argv: list[str], timeout_s: float = 120) -> None:
        result = subprocess.run(_as_postgres(argv), capture_output=True, text=True, timeout=timeout_s)
        if result.returncode != 0:
            raise RuntimeError(
                f"{' '.join(argv)} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}\n"
                f"{tail(self.log)}"
            )

    def url(self, database: str = "postgres") -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def start(self) -> PgCluster:
        if not self._initialised:
            self._run([_pg_tool("initdb"), "-D", str(self.data), "-U", "postgres", "-A", "trust",
                       "-E", "UTF8", "--no-sync", "--no-instructions"])  # fmt: skip
            self._run(["mkdir", "-p", str(self.sockets)])
            self._initialised = True
        options = (
            f"-p {self.port} -k {self.sockets} -c listen_addresses=127.0.0.1 -c fsync=off "
            "-c synchronous_commit=off -c full_page_writes=off -c max_connections=300"
        )
        self._run([_pg_tool("pg_ctl"), "-D", str(self.data), "-l", str(self.log), "-w", "-t", "60",
                   "-o", options, "start"])  # fmt: skip
        return self

    def stop(self, mode: str = "fast") -> None:
        """Stop the server (``fast``: disconnect every client; ``immediate``: like a crash)."""
        self._run([_pg_tool("pg_ctl"), "-D", str(self.data), "-m", mode, "-w", "-t", "60", "stop"])

    def running(self) -> bool:
        return self._postmaster_pid() is not None

    def _postmaster_pid(self) -> int | None:
        try:
            pid = int((self.data / "postmaster.pid").read_text().splitlines()[0])
        except (FileNotFoundError, IndexError, ValueError, PermissionError):
            return None
        return pid if psutil.pid_exists(pid) else None

    def execute(self, sql: str, database: str = "postgres") -> None:
        engine = sa.create_engine(self.url(database), isolation_level="AUTOCOMMIT")
        try:
            with engine.connect() as conn:
                conn.execute(sa.text(sql))
        finally:
            engine.dispose()

    def new_database(self, name: str | None = None) -> str:
        """A fresh database at the Alembic head (a copy of a template migrated once); its URL."""
        from app.db.migrate import upgrade

        if not self._template_ready:
            self.execute(f'CREATE DATABASE "{self.TEMPLATE}"')
            upgrade(self.url(self.TEMPLATE))
            self._template_ready = True
        name = name or f"faults_{uuid.uuid4().hex[:10]}"
        self.execute(f'CREATE DATABASE "{name}" TEMPLATE "{self.TEMPLATE}"')
        return self.url(name)

    def destroy(self) -> None:
        """Stop (immediately) and delete the cluster. Safe to call twice."""
        if self._initialised and self.running():
            try:
                self.stop("immediate")
            except Exception:
                pid = self._postmaster_pid()
                if pid is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)
        shutil.rmtree(self.base, ignore_errors=True)
        if self in _CLUSTERS:
            _CLUSTERS.remove(self)


# --- service processes ------------------------------------------------------------------------


class ServiceProcess:
    """A subprocess in its own session, with its output in a log file."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str], log: Path) -> None:
        self.name = name
        self.argv = argv
        self.env = env
        self.log = log
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        """Start and wait until it is ready."""
        self.launch()
        self.wait_ready()

    def wait_ready(self, timeout_s: float = 90) -> None:
        """Until the process can do its job (here: at once)."""

    def launch(self) -> None:
        """Start the process without waiting for it."""
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with self.log.open("ab") as out:
            self.process = subprocess.Popen(
                self.argv,
                cwd=REPO,
                env=self.env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        _register(self.process)

    @property
    def pid(self) -> int:
        assert self.process is not None, f"{self.name} was never started"
        return self.process.pid

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def descendants(self) -> list[psutil.Process]:
        try:
            return psutil.Process(self.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []

    def group_pids(self) -> list[int]:
        """Every live process in this process's group (it, its children, orphans left by it)."""
        out = []
        for proc in psutil.process_iter(["pid"]):
            with contextlib.suppress(psutil.Error, ProcessLookupError):
                if os.getpgid(proc.pid) == self.pid and proc.status() != psutil.STATUS_ZOMBIE:
                    out.append(proc.pid)
        return out

    def signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def wait_exit(self, timeout_s: float) -> int | None:
        """The exit code, or None if it is still running after ``timeout_s``."""
        assert self.process is not None
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, grace_s: float = 15) -> None:
        """SIGTERM (and SIGCONT, for a stopped member), then SIGKILL of the whole group."""
        if self.process is None:
            return
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.pid, signal.SIGCONT)
            with contextlib.suppress(ProcessLookupError):
                self.process.send_signal(signal.SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout=grace_s)
        kill_process_group(self.process)

    def kill(self) -> None:
        """kill -9 of the whole group at once (main process and children); returns once none of
        them is left (bounded)."""
        if self.process is not None:
            kill_process_group(self.process)
            deadline = time.monotonic() + 10
            while self.group_pids() and time.monotonic() < deadline:
                time.sleep(0.05)

    def log_tail(self, lines: int = 80) -> str:
        return f"--- {self.name} ({self.log}) ---\n{tail(self.log, lines)}"


class Worker(ServiceProcess):
    """``sarplan worker`` (the argv of ``worker_argv``) with a hostname of its own; with
    ``default_name``, the ``sarplan worker`` command itself, under the name it chooses (read from
    its log once it is ready)."""

    def __init__(
        self,
        name: str,
        env: dict[str, str],
        log: Path,
        *,
        concurrency: int | None,
        default_name: bool = False,
    ) -> None:
        from app.config import Settings
        from app.services.worker_cmd import worker_argv

        settings = Settings(
            database_url=env["SARPLAN_DATABASE_URL"],
            broker_url=env["SARPLAN_BROKER_URL"],
            task_queue=env["SARPLAN_TASK_QUEUE"],
        )
        self.default_name = default_name
        if default_name:
            self.nodename = ""
            argv = [sys.executable, "-m", "app.cli", "worker"]
            if concurrency is not None:
                argv += ["--concurrency", str(concurrency)]
        else:
            self.nodename = f"{name}@{HOST}"
            argv = [
                *worker_argv(settings, concurrency=concurrency, loglevel="INFO", nodename=f"{name}@%h"),
                "--without-gossip",
                "--without-mingle",
            ]
        super().__init__(name, argv, env, log)
        self.concurrency = concurrency or settings.worker_concurrency
        self._offset = 0

    def launch(self) -> None:
        self._offset = self.log.stat().st_size if self.log.exists() else 0
        super().launch()

    def wait_ready(self, timeout_s: float = 90) -> None:
        """Until Celery says "ready." and the pool has all its children."""

        def ready() -> bool:
            if not self.alive():
                raise Fatal(f"worker {self.name} exited:\n{self.log_tail()}")
            with self.log.open("rb") as f:
                f.seek(self._offset)
                found = re.search(rb"(\S+@\S+) ready\.", f.read())
            if found and self.default_name:
                self.nodename = found.group(1).decode()
            return found is not None

        wait_until(ready, timeout_s=timeout_s, message=lambda: f"worker {self.name} ready\n{self.log_tail()}")
        wait_until(
            lambda: len(self.pool_children()) >= self.concurrency,
            timeout_s=30,
            message=f"{self.concurrency} pool children of {self.name}",
        )

    def pool_children(self) -> list[int]:
        """Pids of the prefork pool's children (direct children of the main process)."""
        try:
            return [c.pid for c in psutil.Process(self.pid).children() if c.status() != psutil.STATUS_ZOMBIE]
        except psutil.NoSuchProcess:
            return []


class ApiServer(ServiceProcess):
    """``sarplan serve --host 127.0.0.1 --port <free>`` (migrates, then uvicorn)."""

    def __init__(self, name: str, env: dict[str, str], log: Path) -> None:
        self.port = free_port()
        argv = [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port)]
        super().__init__(name, argv, env, log)
        self.base_url = f"http://127.0.0.1:{self.port}"

    def wait_ready(self, timeout_s: float = 90) -> None:
        def up() -> bool:
            if not self.alive():
                raise Fatal(f"API {self.name} exited:\n{self.log_tail()}")
            return httpx.get(f"{self.base_url}/healthz", timeout=2).status_code == 200

        wait_until(up, timeout_s=timeout_s, message=lambda: f"API {self.name} up\n{self.log_tail()}")

    def client(self, timeout_s: float = 15) -> httpx.Client:
        return httpx.Client(base_url=self.base_url, timeout=timeout_s)


# --- the database as the tests read it --------------------------------------------------------


def as_utc(value: Any) -> datetime | None:
    """A timestamp column as an aware UTC datetime (SQLite gives strings or naive values)."""
    if value is None:
        return None
    if isinstance(value, str):
        value = datetime.fromisoformat(value)
    assert isinstance(value, datetime), value
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def worker_pid(worker: str | None) -> int | None:
    """The pid in a mission's ``worker`` column, "<nodename>:<pid>"."""
    if not worker or ":" not in worker:
        return None
    try:
        return int(worker.rsplit(":", 1)[1])
    except ValueError:
        return None


def worker_node(worker: str | None) -> str | None:
    if not worker or ":" not in worker:
        return None
    return worker.rsplit(":", 1)[0]


class Ledger:
    """Read-only views of the mission tables, straight from the database (not the API)."""

    def __init__(self, url: str) -> None:
        self.url = url
        if url.startswith("sqlite"):
            self.engine = sa.create_engine(url, connect_args={"timeout": 30})
        else:
            self.engine = sa.create_engine(
                url, pool_pre_ping=True, pool_size=2, connect_args={"connect_timeout": 3}
            )

    def close(self) -> None:
        self.engine.dispose()

    def _rows(self, sql: str, **params: Any) -> list[dict[str, Any]]:
        with self.engine.connect() as conn:
            return [dict(row._mapping) for row in conn.execute(sa.text(sql), params)]

    def mission(self, mission_id: str) -> dict[str, Any]:
        rows = self._rows("SELECT * FROM missions WHERE id = :id", id=mission_id)
        assert rows, f"mission {mission_id} is not in the database"
        return rows[0]

    def missions(self, ids: Iterable[str]) -> dict[str, dict[str, Any]]:
        return {mission_id: self.mission(mission_id) for mission_id in ids}

    def status(self, mission_id: str) -> str:
        return str(self.mission(mission_id)["status"])

    def attempts(self, mission_id: str) -> list[dict[str, Any]]:
        return self._rows(
            "SELECT * FROM mission_attempts WHERE mission_id = :id ORDER BY claimed_at, id",
            id=mission_id,
        )

    def plan_count(self, mission_id: str) -> int:
        return int(
            self._rows("SELECT count(*) AS n FROM plans WHERE mission_id = :id", id=mission_id)[0]["n"]
        )

    def plan_document(self, mission_id: str) -> dict[str, Any] | None:
        rows = self._rows("SELECT document FROM plans WHERE mission_id = :id", id=mission_id)
        if not rows:
            return None
        document = rows[0]["document"]
        return json.loads(document) if isinstance(document, str) else dict(document)

    def trial_count(self, mission_id: str) -> int:
        return int(
            self._rows("SELECT count(*) AS n FROM trials WHERE mission_id = :id", id=mission_id)[0]["n"]
        )
