"""Executions (issue 21): a succeeded plan carried out in the field, its robots' reports, the
cells they explored and the alerts raised; and the ``robot`` role of API keys.

Revision ID: 4b8d1e6f2a90
Revises: 9d2e4f6a8b13
Create Date: 2026-12-25 09:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "4b8d1e6f2a90"
down_revision: str | None = "9d2e4f6a8b13"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

JSON_DOCUMENT = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
TIME = sa.DateTime(timezone=True)
ROLES_BEFORE = "role IN ('viewer', 'operator', 'admin')"
ROLES = "role IN ('viewer', 'operator', 'admin', 'robot')"


def _execution_fk(table: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint(
        ["execution_id"], ["executions.id"], name=f"fk_{table}_execution_id_executions", ondelete="CASCADE"
    )


def upgrade() -> None:
    with op.batch_alter_table("api_keys") as batch_op:
        batch_op.drop_constraint(op.f("ck_api_keys_role"), type_="check")
        batch_op.create_check_constraint("role", ROLES)
    op.create_table(
        "executions",
        sa.Column("id", sa.String(length=36), nullable=False),
        sa.Column("tenant", sa.String(length=64), nullable=False),
        sa.Column("mission_id", sa.String(length=36), nullable=False),
        sa.Column("plan_mission_id", sa.String(length=36), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("started_at", TIME, nullable=False),
        sa.Column("time_scale", sa.Float(), nullable=False),
        sa.Column("ended_at", TIME, nullable=True),
        sa.Column("created_at", TIME, nullable=False),
        sa.Column("report_count", sa.Integer(), nullable=False),
        sa.Column("last_report_at", TIME, nullable=True),
        sa.Column("adopted", JSON_DOCUMENT, nullable=False),
        sa.CheckConstraint("status IN ('active', 'ended')", name=op.f("ck_executions_status")),
        sa.ForeignKeyConstraint(["mission_id"], ["missions.id"], name=op.f("fk_executions_mission_id_missions")),
        sa.ForeignKeyConstraint(
            ["plan_mission_id"], ["missions.id"], name=op.f("fk_executions_plan_mission_id_missions")
        ),
        sa.ForeignKeyConstraint(["tenant"], ["tenants.name"], name=op.f("fk_executions_tenant_tenants")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_executions")),
    )
    op.create_index(
        "ix_executions_active_mission",
        "executions",
        ["mission_id"],
        unique=True,
        postgresql_where=sa.text("status = 'active'"),
        sqlite_where=sa.text("status = 'active'"),
    )
    op.create_index("ix_executions_tenant_created_at_id", "executions", ["tenant", "created_at", "id"])
    op.create_table(
        "execution_reports",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("execution_id", sa.String(length=36), nullable=False),
        sa.Column("robot_id", sa.Integer(), nullable=False),
        sa.Column("seq", sa.BigInteger(), nullable=False),
        sa.Column("t_s", sa.Float(), nullable=False),
        sa.Column("x_m", sa.Float(), nullable=False),
        sa.Column("y_m", sa.Float(), nullable=False),
        sa.Column("col", sa.Integer(), nullable=False),
        sa.Column("row", sa.Integer(), nullable=False),
        sa.Column("on_obstacle", sa.Boolean(), nullable=False),
        sa.Column("battery_j", sa.Float(), nullable=False),
        sa.Column("state", sa.String(length=16), nullable=False),
        sa.Column("explored_cells", JSON_DOCUMENT, nullable=True),
        sa.Column("errors", JSON_DOCUMENT, nullable=True),
        sa.Column("received_at", TIME, nullable=False),
        _execution_fk("execution_reports"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_execution_reports")),
        sa.UniqueConstraint(
            "execution_id", "robot_id", "seq", name=op.f("uq_execution_reports_execution_id_robot_id_seq")
        ),
    )
    op.create_index(
        "ix_execution_reports_execution_id_robot_id_t_s", "execution_reports", ["execution_id", "robot_id", "t_s"]
    )
    op.create_index("ix_execution_reports_execution_id_t_s", "execution_reports", ["execution_id", "t_s"])
    op.create_table(
        "execution_robots",
        sa.Column("execution_id", sa.String(length=36), nullable=False),
        sa.Column("robot_id", sa.Integer(), nullable=False),
        sa.Column("report_id", sa.Integer(), nullable=False),
        sa.Column("t_s", sa.Float(), nullable=False),
        sa.Column("seq", sa.BigInteger(), nullable=False),
        _execution_fk("execution_robots"),
        sa.ForeignKeyConstraint(
            ["report_id"],
            ["execution_reports.id"],
            name=op.f("fk_execution_robots_report_id_execution_reports"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("execution_id", "robot_id", name=op.f("pk_execution_robots")),
    )
    op.create_table(
        "execution_cells",
        sa.Column("execution_id", sa.String(length=36), nullable=False),
        sa.Column("col", sa.Integer(), nullable=False),
        sa.Column("row", sa.Integer(), nullable=False),
        sa.Column("first_t_s", sa.Float(), nullable=False),
        _execution_fk("execution_cells"),
        sa.PrimaryKeyConstraint("execution_id", "col", "row", name=op.f("pk_execution_cells")),
    )
    op.create_table(
        "execution_alerts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("execution_id", sa.String(length=36), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("subject", sa.String(length=32), nullable=False),
        sa.Column("robot_id", sa.Integer(), nullable=True),
        sa.Column("t_s", sa.Float(), nullable=False),
        sa.Column("raised_at", TIME, nullable=False),
        sa.Column("reason", sa.String(length=500), nullable=False),
        sa.Column("acknowledged_at", TIME, nullable=True),
        sa.Column("acknowledged_by", sa.String(length=64), nullable=True),
        _execution_fk("execution_alerts"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_execution_alerts")),
        sa.UniqueConstraint(
            "execution_id", "kind", "subject", name=op.f("uq_execution_alerts_execution_id_kind_subject")
        ),
    )
    op.create_index("ix_execution_alerts_execution_id", "execution_alerts", ["execution_id"])


def downgrade() -> None:
    op.drop_table("execution_alerts")
    op.drop_table("execution_cells")
    op.drop_table("execution_robots")
    op.drop_table("execution_reports")
    op.drop_table("executions")
    op.execute("DELETE FROM api_keys WHERE role = 'robot'")
    with op.batch_alter_table("api_keys") as batch_op:
        batch_op.drop_constraint(op.f("ck_api_keys_role"), type_="check")
        batch_op.create_check_constraint("role", ROLES_BEFORE)
