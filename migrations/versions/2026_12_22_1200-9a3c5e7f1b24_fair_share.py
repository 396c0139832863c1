"""Fair share of the planners between tenants: tenants.served_at, the time a planner last claimed
one of the tenant's missions (the round robin's tie-break, see app/db/fair_share.py), and a
partial index of the queued missions in claim order per tenant (one probe per tenant picks the
next mission, however long the queues and the tenants' history).

Revision ID: 9a3c5e7f1b24
Revises: e4b7c9d1a2f6
Create Date: 2026-12-22 12:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "9a3c5e7f1b24"
down_revision: str | None = "e4b7c9d1a2f6"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("tenants", schema=None) as batch_op:
        batch_op.add_column(sa.Column("served_at", sa.DateTime(timezone=True), nullable=True))
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.create_index(
            "ix_missions_queued_tenant_created_at_id",
            ["tenant", "created_at", "id"],
            unique=False,
            postgresql_where=sa.text("status = 'queued'"),
            sqlite_where=sa.text("status = 'queued'"),
        )


def downgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_index("ix_missions_queued_tenant_created_at_id")
    with op.batch_alter_table("tenants", schema=None) as batch_op:
        batch_op.drop_column("served_at")
