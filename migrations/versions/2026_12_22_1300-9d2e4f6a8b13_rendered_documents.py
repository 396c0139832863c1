"""Rendered documents: each document of a succeeded mission's plan as the API serves it, per
content coding (identity, gzip, br), with its strong ETag; rendered once, served as bytes.

Revision ID: 9d2e4f6a8b13
Revises: 9a3c5e7f1b24
Create Date: 2026-12-22 13:00:00+00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "9d2e4f6a8b13"
down_revision: str | None = "9a3c5e7f1b24"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "rendered_documents",
        sa.Column("mission_id", sa.String(length=36), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("coding", sa.String(length=16), nullable=False),
        sa.Column("media_type", sa.String(length=100), nullable=False),
        sa.Column("filename", sa.String(length=100), nullable=True),
        sa.Column("etag", sa.String(length=40), nullable=False),
        sa.Column("size_bytes", sa.Integer(), nullable=False),
        sa.Column("content", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint(
            "coding IN ('identity', 'gzip', 'br')", name=op.f("ck_rendered_documents_coding")
        ),
        sa.ForeignKeyConstraint(
            ["mission_id"],
            ["missions.id"],
            name=op.f("fk_rendered_documents_mission_id_missions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("mission_id", "name", "coding", name=op.f("pk_rendered_documents")),
    )
    if op.get_bind().dialect.name == "postgresql":
        # Stored out of line but not compressed again: most variants are gzip or brotli already,
        # and a read then costs no decompression.
        op.execute("ALTER TABLE rendered_documents ALTER COLUMN content SET STORAGE EXTERNAL")


def downgrade() -> None:
    op.drop_table("rendered_documents")
