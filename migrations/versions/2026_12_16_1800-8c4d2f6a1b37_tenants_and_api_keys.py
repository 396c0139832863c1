"""Tenants and API keys; missions and custom profiles belong to a tenant.

Rows stored before this migration go to the tenant ``default`` (the tenant of the open
service); the paper's profiles become the shared tenant ``*``. Idempotency keys become unique
per tenant.

Revision ID: 8c4d2f6a1b37
Revises: 5b1e9c3a7d20
Create Date: 2026-12-16 18:00:00+00:00
"""

from collections.abc import Sequence
from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

revision: str = "8c4d2f6a1b37"
down_revision: str | None = "5b1e9c3a7d20"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

DEFAULT_TENANT = "default"
SHARED_TENANT = "*"


def upgrade() -> None:
    tenants = op.create_table(
        "tenants",
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("name", name=op.f("pk_tenants")),
    )
    op.bulk_insert(tenants, [{"name": DEFAULT_TENANT, "created_at": datetime.now(UTC)}])

    op.create_table(
        "api_keys",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("tenant", sa.String(length=64), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("label", sa.String(length=200), nullable=True),
        sa.Column("prefix", sa.String(length=16), nullable=False),
        sa.Column("key_hash", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint("role IN ('viewer', 'operator', 'admin')", name=op.f("ck_api_keys_role")),
        sa.ForeignKeyConstraint(
            ["tenant"], ["tenants.name"], name=op.f("fk_api_keys_tenant_tenants")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_api_keys")),
        sa.UniqueConstraint("prefix", name=op.f("uq_api_keys_prefix")),
    )
    with op.batch_alter_table("api_keys", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_api_keys_tenant"), ["tenant"], unique=False)

    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("tenant", sa.String(length=64), nullable=False, server_default=DEFAULT_TENANT)
        )
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.alter_column("tenant", server_default=None)
        batch_op.drop_constraint("uq_missions_idempotency_key", type_="unique")
        batch_op.create_unique_constraint(
            "uq_missions_tenant_idempotency_key", ["tenant", "idempotency_key"]
        )
        batch_op.create_foreign_key(
            "fk_missions_tenant_tenants", "tenants", ["tenant"], ["name"]
        )
        batch_op.drop_index("ix_missions_created_at_id")
        batch_op.create_index(
            "ix_missions_tenant_created_at_id", ["tenant", "created_at", "id"], unique=False
        )
        batch_op.create_index(
            "ix_missions_tenant_status_created_at", ["tenant", "status", "created_at"], unique=False
        )

    with op.batch_alter_table("profiles", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("tenant", sa.String(length=64), nullable=False, server_default=DEFAULT_TENANT)
        )
    op.execute(
        sa.text("UPDATE profiles SET tenant = :shared WHERE builtin").bindparams(shared=SHARED_TENANT)
    )
    with op.batch_alter_table("profiles", schema=None) as batch_op:
        batch_op.alter_column("tenant", server_default=None)
        batch_op.drop_constraint("pk_profiles", type_="primary")
        batch_op.create_primary_key("pk_profiles", ["tenant", "name"])


def downgrade() -> None:
    # Custom profiles of several tenants may share a name: keep the oldest of each name.
    op.execute(
        sa.text(
            "DELETE FROM profiles WHERE EXISTS (SELECT 1 FROM profiles AS older "
            "WHERE older.name = profiles.name AND (older.created_at < profiles.created_at "
            "OR (older.created_at = profiles.created_at AND older.tenant < profiles.tenant)))"
        )
    )
    with op.batch_alter_table("profiles", schema=None) as batch_op:
        batch_op.drop_constraint("pk_profiles", type_="primary")
        batch_op.create_primary_key("pk_profiles", ["name"])
        batch_op.drop_column("tenant")

    # Idempotency keys were unique across the service: keep the key on the oldest mission.
    op.execute(
        sa.text(
            "UPDATE missions SET idempotency_key = NULL WHERE idempotency_key IS NOT NULL AND EXISTS "
            "(SELECT 1 FROM missions AS older WHERE older.idempotency_key = missions.idempotency_key "
            "AND (older.created_at < missions.created_at "
            "OR (older.created_at = missions.created_at AND older.id < missions.id)))"
        )
    )
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_index("ix_missions_tenant_status_created_at")
        batch_op.drop_index("ix_missions_tenant_created_at_id")
        batch_op.create_index("ix_missions_created_at_id", ["created_at", "id"], unique=False)
        batch_op.drop_constraint("fk_missions_tenant_tenants", type_="foreignkey")
        batch_op.drop_constraint("uq_missions_tenant_idempotency_key", type_="unique")
        batch_op.create_unique_constraint("uq_missions_idempotency_key", ["idempotency_key"])
        batch_op.drop_column("tenant")

    with op.batch_alter_table("api_keys", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_api_keys_tenant"))
    op.drop_table("api_keys")
    op.drop_table("tenants")
