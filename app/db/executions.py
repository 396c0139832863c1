"""The queries of executions (issue 21): executions, their reports, each robot's latest
report, the cells explored and the alerts. Functions take a Session and never commit (the
caller owns the transaction, as in :mod:`app.db.repository`)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from datetime import datetime
from functools import cache
from typing import Any

import sqlalchemy as sa
from sqlalchemy.dialects import postgresql, sqlite
from sqlmodel import Session, col, select

from app.db.models import (
    Execution,
    ExecutionAlert,
    ExecutionCell,
    ExecutionReport,
    ExecutionRobot,
    ExecutionStatus,
)


@cache
def _latest_upsert(dialect: str) -> Any:
    """Make a report its robot's latest where it is later than the one there (built once per
    dialect: building and compiling it for each batch cost a tenth of a report's CPU)."""
    table = ExecutionRobot.__table__  # type: ignore[attr-defined]
    insert = (postgresql.insert if dialect == "postgresql" else sqlite.insert)(table)
    excluded = insert.excluded
    later = sa.or_(
        excluded.t_s > table.c.t_s, sa.and_(excluded.t_s == table.c.t_s, excluded.seq > table.c.seq)
    )
    return insert.on_conflict_do_update(
        index_elements=["execution_id", "robot_id"],
        set_={"report_id": excluded.report_id, "t_s": excluded.t_s, "seq": excluded.seq},
        where=later,
    )


@cache
def _cell_upsert(dialect: str) -> Any:
    """Record a cell's first explored time, keeping the earliest (built once per dialect)."""
    table = ExecutionCell.__table__  # type: ignore[attr-defined]
    insert = (postgresql.insert if dialect == "postgresql" else sqlite.insert)(table)
    return insert.on_conflict_do_update(
        index_elements=["execution_id", "col", "row"],
        set_={"first_t_s": insert.excluded.first_t_s},
        where=insert.excluded.first_t_s < table.c.first_t_s,
    )


def _dialect(session: Session) -> str:
    return session.get_bind().dialect.name


def _insert(session: Session, table: Any) -> Any:
    """An INSERT with ON CONFLICT, in the session's dialect."""
    return (postgresql.insert if _dialect(session) == "postgresql" else sqlite.insert)(table)


# --- executions ------------------------------------------------------------------------------


def add_execution(session: Session, execution: Execution) -> None:
    session.add(execution)
    session.flush()


def get_execution(
    session: Session, tenant: str, execution_id: str, *, for_update: bool = False
) -> Execution | None:
    query = select(Execution).where(Execution.id == execution_id, Execution.tenant == tenant)
    if for_update:
        query = query.with_for_update()
    return session.exec(query).first()


def active_execution(session: Session, mission_id: str) -> Execution | None:
    return session.exec(
        select(Execution).where(
            Execution.mission_id == mission_id, Execution.status == ExecutionStatus.active.value
        )
    ).first()


def list_executions(session: Session, tenant: str, mission_id: str) -> Sequence[Execution]:
    return session.exec(
        select(Execution)
        .where(Execution.tenant == tenant, Execution.mission_id == mission_id)
        .order_by(col(Execution.created_at), col(Execution.id))
    ).all()


def executions_following(session: Session, plan_mission_id: str) -> Sequence[Execution]:
    return session.exec(select(Execution).where(Execution.plan_mission_id == plan_mission_id)).all()


# --- reports ---------------------------------------------------------------------------------


def stored_reports(
    session: Session, execution_id: str, keys: Iterable[tuple[int, int]]
) -> dict[tuple[int, int], ExecutionReport]:
    """The stored reports among (robot_id, seq) ``keys``."""
    wanted = sorted(set(keys))
    if not wanted:
        return {}
    rows = session.exec(
        select(ExecutionReport).where(
            ExecutionReport.execution_id == execution_id,
            sa.tuple_(col(ExecutionReport.robot_id), col(ExecutionReport.seq)).in_(wanted),
        )
    ).all()
    return {(r.robot_id, r.seq): r for r in rows}


def add_reports(session: Session, rows: Sequence[ExecutionReport]) -> None:
    """Insert ``rows`` (their ids set)."""
    session.add_all(rows)
    session.flush()


def latest_of(session: Session, execution_id: str) -> dict[int, ExecutionReport]:
    """Each robot's latest report (by time, then seq)."""
    rows = session.exec(
        select(ExecutionReport)
        .join(ExecutionRobot, col(ExecutionRobot.report_id) == col(ExecutionReport.id))
        .where(ExecutionRobot.execution_id == execution_id)
    ).all()
    return {r.robot_id: r for r in rows}


def advance_latest(session: Session, execution_id: str, reports: Sequence[ExecutionReport]) -> None:
    """Make each of ``reports`` (one per robot, stored) its robot's latest where it is later."""
    if not reports:
        return
    values = [
        {"execution_id": execution_id, "robot_id": r.robot_id, "report_id": r.id, "t_s": r.t_s, "seq": r.seq}
        for r in sorted(reports, key=lambda r: r.robot_id)
    ]
    session.execute(_latest_upsert(_dialect(session)), values)


def add_cells(session: Session, execution_id: str, first_t_s: dict[tuple[int, int], float]) -> None:
    """Record cells explored at the given times, keeping each cell's earliest."""
    if not first_t_s:
        return
    values = [
        {"execution_id": execution_id, "col": c, "row": r, "first_t_s": t}
        for (c, r), t in sorted(first_t_s.items())
    ]
    session.execute(_cell_upsert(_dialect(session)), values)


def first_explored_times(session: Session, execution_id: str) -> list[float]:
    """Each explored cell's earliest report time, ascending (the as-run explored curve)."""
    return list(
        session.exec(
            select(ExecutionCell.first_t_s)
            .where(ExecutionCell.execution_id == execution_id)
            .order_by(col(ExecutionCell.first_t_s))
        ).all()
    )


def explored_cells(session: Session, execution_id: str) -> list[tuple[int, int, float]]:
    rows = session.exec(
        select(ExecutionCell.col, ExecutionCell.row, ExecutionCell.first_t_s)
        .where(ExecutionCell.execution_id == execution_id)
        .order_by(col(ExecutionCell.first_t_s), col(ExecutionCell.row), col(ExecutionCell.col))
    ).all()
    return [(c, r, t) for c, r, t in rows]


def count_reports(session: Session, execution: Execution, added: int, *, now: datetime) -> None:
    execution.report_count += added
    execution.last_report_at = now
    session.add(execution)
    session.flush()


def list_reports(
    session: Session,
    execution_id: str,
    *,
    robot: int | None,
    since_s: float | None,
    after: tuple[float, int] | None,
    limit: int,
) -> list[ExecutionReport]:
    """Reports in time order (then id), from ``since_s`` on, after the page key ``after``."""
    query = select(ExecutionReport).where(ExecutionReport.execution_id == execution_id)
    if robot is not None:
        query = query.where(ExecutionReport.robot_id == robot)
    if since_s is not None:
        query = query.where(col(ExecutionReport.t_s) >= since_s)
    if after is not None:
        t_s, id_ = after
        query = query.where(
            sa.or_(
                col(ExecutionReport.t_s) > t_s,
                sa.and_(col(ExecutionReport.t_s) == t_s, col(ExecutionReport.id) > id_),
            )
        )
    query = query.order_by(col(ExecutionReport.t_s), col(ExecutionReport.id)).limit(limit)
    return list(session.exec(query).all())


def all_reports(session: Session, execution_id: str) -> list[ExecutionReport]:
    return list(
        session.exec(
            select(ExecutionReport)
            .where(ExecutionReport.execution_id == execution_id)
            .order_by(col(ExecutionReport.robot_id), col(ExecutionReport.t_s), col(ExecutionReport.seq))
        ).all()
    )


def reports_after(session: Session, execution_id: str, after_id: int, limit: int) -> list[ExecutionReport]:
    return list(
        session.exec(
            select(ExecutionReport)
            .where(ExecutionReport.execution_id == execution_id, col(ExecutionReport.id) > after_id)
            .order_by(col(ExecutionReport.id))
            .limit(limit)
        ).all()
    )


# --- alerts ----------------------------------------------------------------------------------


def raise_alerts(
    session: Session, execution_id: str, alerts: Sequence[dict[str, Any]], *, now: datetime
) -> None:
    """Insert the alerts not raised before (kind and subject: each is raised once)."""
    if not alerts:
        return
    table = ExecutionAlert.__table__  # type: ignore[attr-defined]
    statement = _insert(session, table).on_conflict_do_nothing(
        index_elements=["execution_id", "kind", "subject"]
    )
    session.execute(statement, [{"execution_id": execution_id, "raised_at": now, **a} for a in alerts])


def list_alerts(session: Session, execution_id: str) -> list[ExecutionAlert]:
    return list(
        session.exec(
            select(ExecutionAlert)
            .where(ExecutionAlert.execution_id == execution_id)
            .order_by(col(ExecutionAlert.t_s), col(ExecutionAlert.id))
        ).all()
    )


def get_alert(session: Session, execution_id: str, alert_id: int) -> ExecutionAlert | None:
    return session.exec(
        select(ExecutionAlert).where(
            ExecutionAlert.execution_id == execution_id, ExecutionAlert.id == alert_id
        )
    ).first()
