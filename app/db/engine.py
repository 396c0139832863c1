"""Engines and sessions. One engine per process: workers build theirs after the fork."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import sqlalchemy as sa
from sqlalchemy.engine import Engine
from sqlmodel import Session

_READ_ONLY = "sarplan_read_only"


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

        @sa.event.listens_for(engine, "begin")
        def _begin(connection: sa.Connection) -> None:
            # A deferred transaction that reads and then writes fails at once with "database is
            # locked" when another thread writes meanwhile; taking the write lock up front makes
            # concurrent writers wait for the busy timeout instead. Reads (read_scope) take no
            # lock at all: under WAL they see the last commit and never wait for a writer.
            if connection.get_execution_options().get(_READ_ONLY):
                connection.exec_driver_sql("BEGIN DEFERRED")
            else:
                connection.exec_driver_sql("BEGIN IMMEDIATE")

        return engine
    # A server that does not answer fails a connection attempt after 5 s instead of hanging.
    return sa.create_engine(url, pool_pre_ping=True, connect_args={"connect_timeout": 5})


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
