"""Replans: a mission may continue another (its parent) from a field report.

Revision ID: c3e8f1a2b7d5
Revises: a61c0e5d9b42
Create Date: 2026-12-17 02:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "c3e8f1a2b7d5"
down_revision: str | None = "a61c0e5d9b42"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

JSON_DOCUMENT = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("parent_id", sa.String(length=36), nullable=True))
        batch_op.add_column(sa.Column("replan", JSON_DOCUMENT, nullable=True))
        batch_op.create_index(batch_op.f("ix_missions_parent_id"), ["parent_id"], unique=False)
        batch_op.create_foreign_key(
            batch_op.f("fk_missions_parent_id_missions"), "missions", ["parent_id"], ["id"]
        )


def downgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f("fk_missions_parent_id_missions"), type_="foreignkey")
        batch_op.drop_index(batch_op.f("ix_missions_parent_id"))
        batch_op.drop_column("replan")
        batch_op.drop_column("parent_id")
