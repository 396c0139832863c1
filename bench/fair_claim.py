"""Cost of the fair share's claim with many queued missions (``python -m bench.fair_claim``).

    python -m bench.fair_claim [--queued 1000 10000] [--tenants 3 30] [--claims 200]
                               [--finished 20000]
                               [--pg postgresql+psycopg://postgres@127.0.0.1:5432/postgres]

For each database (a fresh SQLite file, and a fresh PostgreSQL database created on the server
of ``--pg`` and dropped at the end), each count of queued missions and each count of tenants:
migrates with Alembic, inserts ``--finished`` finished missions (the tenants' history), the
queued missions after them and one running mission per tenant (all spread evenly over the
tenants), then times ``--claims`` claims (the pick and the
compare-and-set, one transaction each, as a planner does; each claimed mission is ended at
once so the number queued stays about the same), and the pick alone (a read), after an
ANALYZE such as a live database has; prints the query plan of the pick. Writes
``bench/results/fair_claim.md`` and ``.json``. The figures are from this machine; no test
reads them.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
import uuid
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import sqlalchemy as sa

from app.db import fair_share
from app.db import repository as repo
from app.db.engine import make_engine, read_scope, session_scope
from app.db.migrate import upgrade
from app.db.models import Mission, MissionStatus

RESULTS = Path(__file__).resolve().parent / "results"
T0 = datetime(2026, 1, 1, tzinfo=UTC)


def _fill(url: str, queued: int, tenants: int, finished: int) -> None:
    engine = sa.create_engine(url)
    names = [f"tenant-{index:03d}" for index in range(tenants)]
    with engine.begin() as conn:
        conn.execute(sa.insert(sa.table("tenants", sa.column("name"), sa.column("created_at"))), [
            {"name": name, "created_at": T0} for name in names
        ])  # fmt: skip
        rows = []
        # The tenants' history first (older than every queued mission), then the queue, then one
        # running mission per tenant.
        kinds = [MissionStatus.succeeded] * finished + [MissionStatus.queued] * queued
        kinds += [MissionStatus.running] * tenants
        for index, status in enumerate(kinds):
            rows.append(
                {
                    "id": str(uuid.uuid4()),
                    "tenant": names[index % tenants],
                    "name": f"m{index}",
                    "status": status.value,
                    "scenario": "{}",
                    "request_hash": "0" * 64,
                    "profile": "{}",
                    "attempt": 0 if status is MissionStatus.queued else 1,
                    "created_at": T0 + timedelta(milliseconds=index),
                    "release_requested": False,
                }
            )
        table = Mission.__table__  # type: ignore[attr-defined]
        for start in range(0, len(rows), 2000):
            conn.execute(sa.insert(table), rows[start : start + 2000])
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        conn.exec_driver_sql("ANALYZE")  # what autovacuum (PostgreSQL) or a long-lived file has
    engine.dispose()


def _plan(url: str) -> str:
    engine = make_engine(url)
    with session_scope(engine) as session:
        query = fair_share.pick_query(max_attempts=3)
        compiled = query.compile(dialect=engine.dialect, compile_kwargs={"literal_binds": True})
        prefix = "EXPLAIN QUERY PLAN " if engine.dialect.name == "sqlite" else "EXPLAIN ANALYZE "
        rows = session.connection().exec_driver_sql(prefix + str(compiled)).all()
    engine.dispose()
    return "\n".join(" ".join(str(cell) for cell in row) for row in rows)


def _time_claims(url: str, claims: int) -> tuple[list[float], list[float]]:
    """Seconds of each claim (pick, compare-and-set and commit), and of the pick alone."""
    engine = make_engine(url)
    times, picks = [], []
    now = datetime.now(UTC)
    for index in range(claims):
        started = time.perf_counter()
        with read_scope(engine) as session:
            fair_share.next_mission(session, max_attempts=3)
        picks.append(time.perf_counter() - started)
        started = time.perf_counter()
        with session_scope(engine) as session:
            claimed = fair_share.claim_next(
                session,
                now=now,
                lease_until=now + timedelta(hours=1),
                max_attempts=3,
                worker=f"bench:{index}",
            )
        times.append(time.perf_counter() - started)
        assert claimed is not None
        with session_scope(engine) as session:
            repo.finish_unsuccessful(
                session, claimed[0], claimed[1], status=MissionStatus.canceled, trials=[], error=None, now=now
            )
    engine.dispose()
    return times, picks


def _case(url: str, database: str, queued: int, tenants: int, claims: int, finished: int) -> dict[str, Any]:
    upgrade(url)
    _fill(url, queued, tenants, finished)
    times, picks = _time_claims(url, claims)
    return {
        "pick_median_ms": statistics.median(picks) * 1000,
        "database": database,
        "queued": queued,
        "tenants": tenants,
        "finished": finished,
        "claims": claims,
        "median_ms": statistics.median(times) * 1000,
        "p95_ms": sorted(times)[int(0.95 * (len(times) - 1))] * 1000,
        "plan": _plan(url),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queued", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--tenants", type=int, nargs="+", default=[3, 30])
    parser.add_argument("--claims", type=int, default=200)
    parser.add_argument("--finished", type=int, default=20000, help="finished missions (history)")
    parser.add_argument("--pg", default="postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
    args = parser.parse_args()
    results = []
    admin = sa.create_engine(args.pg, isolation_level="AUTOCOMMIT")
    for queued in args.queued:
        for tenants in args.tenants:
            with tempfile.TemporaryDirectory() as folder:
                sqlite = f"sqlite:///{folder}/bench.db"
                results.append(_case(sqlite, "SQLite", queued, tenants, args.claims, args.finished))
            name = f"bench_fair_claim_{uuid.uuid4().hex[:8]}"
            with admin.connect() as conn:
                conn.execute(sa.text(f'CREATE DATABASE "{name}"'))
            try:
                url = sa.engine.make_url(args.pg).set(database=name).render_as_string(hide_password=False)
                results.append(_case(url, "PostgreSQL", queued, tenants, args.claims, args.finished))
            finally:
                with admin.connect() as conn:
                    conn.execute(sa.text(f'DROP DATABASE "{name}" WITH (FORCE)'))
            print(results[-2]["database"], results[-1]["database"], queued, tenants, "done", flush=True)
    admin.dispose()
    _write(results)


def _write(results: list[dict[str, Any]]) -> None:
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "fair_claim.json").write_text(json.dumps(results, indent=2) + "\n")
    lines = [
        "# Fair share: cost of one claim",
        "",
        f"`python -m bench.fair_claim` on {platform.node()} ({platform.processor() or platform.machine()}), "
        f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC. One claim = the pick and the compare-and-set in one "
        "transaction and its commit, as a planner makes it; each claimed mission is ended at once, "
        "so the queue keeps its size. One mission of each tenant is running; "
        f"{results[0]['finished']:,} finished missions, older than the queued ones, are the tenants' "
        "history. The machine is shared (2 cores, other work running): the figures show how the "
        "cost grows, not a best case.",
        "",
        "| database | queued missions | tenants | claims | pick alone, median (ms) | claim, median (ms) "
        "| claim, p95 (ms) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        lines.append(
            f"| {r['database']} | {r['queued']:,} | {r['tenants']} | {r['claims']} | "
            f"{r['pick_median_ms']:.2f} | {r['median_ms']:.2f} | {r['p95_ms']:.2f} |"
        )
    lines += ["", "## Query plans of the pick (largest queue)", ""]
    largest = max(r["queued"] for r in results)
    for r in results:
        if r["queued"] == largest:
            lines += [f"{r['database']}, {r['tenants']} tenants:", "", "```", r["plan"], "```", ""]
    (RESULTS / "fair_claim.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
