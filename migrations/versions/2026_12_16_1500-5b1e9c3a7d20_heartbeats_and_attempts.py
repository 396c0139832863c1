"""Heartbeat leases, the running process's identity, release on shutdown, and the attempts log.

Revision ID: 5b1e9c3a7d20
Revises: 7d41c2b9e0a3
Create Date: 2026-12-16 15:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "5b1e9c3a7d20"
down_revision: str | None = "7d41c2b9e0a3"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=True))
        batch_op.add_column(sa.Column("worker", sa.String(length=255), nullable=True))
        batch_op.add_column(
            sa.Column("release_requested", sa.Boolean(), nullable=False, server_default=sa.false())
        )
        batch_op.create_index(
            "ix_missions_status_lease_expires_at", ["status", "lease_expires_at"], unique=False
        )

    op.create_table(
        "mission_attempts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("mission_id", sa.String(length=36), nullable=False),
        sa.Column("attempt", sa.Integer(), nullable=False),
        sa.Column("worker", sa.String(length=255), nullable=False),
        sa.Column("claimed_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("heartbeat_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("outcome", sa.String(length=32), nullable=True),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["missions.id"],
            name=op.f("fk_mission_attempts_mission_id_missions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_attempts")),
    )
    with op.batch_alter_table("mission_attempts", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_mission_attempts_mission_id"), ["mission_id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("mission_attempts", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_attempts_mission_id"))
    op.drop_table("mission_attempts")
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_index("ix_missions_status_lease_expires_at")
        batch_op.drop_column("release_requested")
        batch_op.drop_column("worker")
        batch_op.drop_column("heartbeat_at")
