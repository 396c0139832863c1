"""Engines and sessions. One engine per process: workers build theirs after the fork."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlmodel import Session

_READ_ONLY = "sarplan_read_only"
_HOLDS_WRITER = "sarplan_holds_writer"
POOL_SIZE = 20
"""PostgreSQL connections a process keeps open once it has used them."""
POOL_OVERFLOW = 20
"""PostgreSQL connections a process may open beyond POOL_SIZE at a peak (closed when given back)."""
WRITER_WAIT_S = 30.0
"""How long a SQLite write transaction waits for the process's writer turn before it falls back
to SQLite's own busy wait (the same 30 s as its busy timeout)."""


def is_sqlite(url: str) -> bool:
    return sa.engine.make_url(url).get_backend_name() == "sqlite"


def make_engine(url: str) -> Engine:
    """An engine for ``url``. SQLite gets WAL, foreign keys and a busy timeout so that the API
    thread and the embedded planning threads can share the file."""
    if is_sqlite(url):
        engine = sa.create_engine(
            url, connect_args={"check_same_thread": False, "timeout": 30}, pool_pre_ping=True
        )

        @sa.event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
            # Let SQLAlchemy, not pysqlite, open transactions (see the "begin" hook below).
            dbapi_connection.isolation_level = None
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA busy_timeout=30000")
            cursor.close()

        # The threads of this process take turns at writing on a lock of their own: SQLite's
        # busy handler sleeps 1, 2, 5, ... 100 ms between tries, so writers contending on the
        # file lock alone can leave it idle between transactions. (Measured alone, with 100
        # robots posting at 1 Hz, it changed little: 78 -> 80 reports/s; the upserts built once,
        # in app/db/executions.py, took it to 97/s.) Other processes (a CLI command) still meet
        # the file lock and its busy timeout.
        writer = threading.Lock()

        def _release(info: dict[str, Any]) -> None:
            if info.pop(_HOLDS_WRITER, False):
                writer.release()

        @sa.event.listens_for(engine, "begin")
        def _begin(connection: sa.Connection) -> None:
            # A deferred transaction that reads and then writes fails at once with "database is
            # locked" when another thread writes meanwhile; taking the write lock up front makes
            # concurrent writers wait their turn instead. Reads (read_scope) take no lock at
            # all: under WAL they see the last commit and never wait for a writer.
            if connection.get_execution_options().get(_READ_ONLY):
                connection.exec_driver_sql("BEGIN DEFERRED")
                return
            if not connection.info.get(_HOLDS_WRITER) and writer.acquire(timeout=WRITER_WAIT_S):
                connection.info[_HOLDS_WRITER] = True
            connection.exec_driver_sql("BEGIN IMMEDIATE")

        # The turn passes on when the connection goes back to the pool, after its COMMIT or
        # ROLLBACK has run (the "commit" event comes before it), or when it is dropped.
        @sa.event.listens_for(engine, "checkin")
        @sa.event.listens_for(engine, "invalidate")
        @sa.event.listens_for(engine, "close")
        def _returned(_dbapi_connection: Any, record: Any, *_args: Any) -> None:
            _release(record.info)

        return engine
    # A server that does not answer fails a connection attempt after 5 s instead of hanging.
    # Connections beyond the pool's size are closed when given back: with the default 5, the
    # API's 40 request threads under load kept opening and closing PostgreSQL connections (new
    # backend processes came and went in `top`). The pool grows only as far as a process uses it.
    return sa.create_engine(
        url,
        pool_pre_ping=True,
        pool_size=POOL_SIZE,
        max_overflow=POOL_OVERFLOW,
        connect_args={"connect_timeout": 5},
    )


def is_unavailable(exc: BaseException) -> bool:
    """Whether ``exc`` means "the database cannot be reached or is busy right now" (worth waiting
    out), as opposed to a bug or a constraint violation."""
    if isinstance(exc, sa.exc.DBAPIError) and exc.connection_invalidated:
        return True
    return isinstance(exc, sa.exc.OperationalError | sa.exc.InterfaceError | sa.exc.TimeoutError)


@contextmanager
def session_scope(engine: Engine) -> Iterator[Session]:
    """A session that commits on success and rolls back on error."""
    with Session(engine, expire_on_commit=False) as session:
        try:
            yield session
            session.commit()
        except BaseException:
            session.rollback()
            raise


@contextmanager
def read_scope(engine: Engine) -> Iterator[Session]:
    """A session for reads only: on SQLite it takes no write lock, so a read never waits for a
    writer and never makes one wait; on PostgreSQL it is a plain transaction. It is closed, not
    committed, at the end (its transaction rolls back, so a write through it has no effect), and
    the objects read keep their loaded values."""
    with Session(engine, expire_on_commit=False) as session:
        session.connection(execution_options={_READ_ONLY: True})
        yield session
