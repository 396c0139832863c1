"""Missions show the search's best plan so far while an attempt runs.

Revision ID: 3f7a9d2c4e18
Revises: 8c4d2f6a1b37
Create Date: 2026-12-16 21:30:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "3f7a9d2c4e18"
down_revision: str | None = "8c4d2f6a1b37"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

JSON_DOCUMENT = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("best_so_far", JSON_DOCUMENT, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_column("best_so_far")
