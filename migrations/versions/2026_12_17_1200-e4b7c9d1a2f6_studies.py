"""Studies: a base scenario planned at every point of a grid of values, each point a mission
(missions.study_id, study_index) that may also plan coverage curves (curve_fleet_sizes).

Revision ID: e4b7c9d1a2f6
Revises: c3e8f1a2b7d5
Create Date: 2026-12-17 12:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "e4b7c9d1a2f6"
down_revision: str | None = "c3e8f1a2b7d5"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

JSON_DOCUMENT = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    op.create_table(
        "studies",
        sa.Column("id", sa.String(length=36), nullable=False),
        sa.Column("tenant", sa.String(length=64), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("request", JSON_DOCUMENT, nullable=False),
        sa.Column("parameters", JSON_DOCUMENT, nullable=False),
        sa.Column("request_hash", sa.String(length=64), nullable=False),
        sa.Column("idempotency_key", sa.String(length=255), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("canceled_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(["tenant"], ["tenants.name"], name=op.f("fk_studies_tenant_tenants")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_studies")),
        sa.UniqueConstraint("tenant", "idempotency_key", name=op.f("uq_studies_tenant_idempotency_key")),
    )
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.create_index(
            "ix_studies_tenant_created_at_id", ["tenant", "created_at", "id"], unique=False
        )
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("study_id", sa.String(length=36), nullable=True))
        batch_op.add_column(sa.Column("study_index", sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column("curve_fleet_sizes", JSON_DOCUMENT, nullable=True))
        batch_op.create_foreign_key(
            batch_op.f("fk_missions_study_id_studies"), "studies", ["study_id"], ["id"]
        )
        batch_op.create_unique_constraint(
            batch_op.f("uq_missions_study_id_study_index"), ["study_id", "study_index"]
        )
        batch_op.create_check_constraint(
            batch_op.f("ck_missions_study_index"), "(study_id IS NULL) = (study_index IS NULL)"
        )


def downgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f("ck_missions_study_index"), type_="check")
        batch_op.drop_constraint(batch_op.f("uq_missions_study_id_study_index"), type_="unique")
        batch_op.drop_constraint(batch_op.f("fk_missions_study_id_studies"), type_="foreignkey")
        batch_op.drop_column("curve_fleet_sizes")
        batch_op.drop_column("study_index")
        batch_op.drop_column("study_id")
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_index("ix_studies_tenant_created_at_id")
    op.drop_table("studies")
