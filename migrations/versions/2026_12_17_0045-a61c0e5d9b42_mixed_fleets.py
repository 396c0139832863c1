"""Mixed fleets: missions keep every entry's resolved profile and the stored profiles they name;
a search may try several compositions of one fleet size, so trials are unique by their place in
the search (``seq``), not by fleet size.

Revision ID: a61c0e5d9b42
Revises: 3f7a9d2c4e18
Create Date: 2026-12-17 00:45:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "a61c0e5d9b42"
down_revision: str | None = "3f7a9d2c4e18"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

JSON_DOCUMENT = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("profiles", JSON_DOCUMENT, nullable=True))
        batch_op.add_column(sa.Column("profile_names", JSON_DOCUMENT, nullable=True))
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.add_column(sa.Column("seq", sa.Integer(), nullable=True))
    # Trials stored before were one per fleet size, from 1 up: their place is their size - 1.
    op.execute("UPDATE trials SET seq = fleet_size - 1")
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.alter_column("seq", existing_type=sa.Integer(), nullable=False)
        batch_op.drop_constraint(op.f("uq_trials_mission_id_fleet_size"), type_="unique")
        batch_op.create_unique_constraint(op.f("uq_trials_mission_id_seq"), ["mission_id", "seq"])


def downgrade() -> None:
    with op.batch_alter_table("trials", schema=None) as batch_op:
        batch_op.drop_constraint(op.f("uq_trials_mission_id_seq"), type_="unique")
        batch_op.create_unique_constraint(op.f("uq_trials_mission_id_fleet_size"), ["mission_id", "fleet_size"])
        batch_op.drop_column("seq")
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_column("profile_names")
        batch_op.drop_column("profiles")
