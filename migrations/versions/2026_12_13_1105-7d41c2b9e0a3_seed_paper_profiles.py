"""Seed the paper's two energy profiles (Tables I and II) as read-only rows.

Revision ID: 7d41c2b9e0a3
Revises: 2ca087fd5101
Create Date: 2026-12-13 11:05:00+00:00
"""

from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "7d41c2b9e0a3"
down_revision: str | None = "2ca087fd5101"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# The profiles as they were when this migration was written (app/planner/types/data/profiles.json);
# tests/db checks that the seeded rows still equal the planner's built-in profiles.
PAPER_PROFILES: list[dict[str, Any]] = [
    {
        "name": "wheeled",
        "description": "Clearpath Jackal wheeled robot (paper Table II, values from the OROS energy profiling).",
        "rx_w": 4.0,
        "tx_w": 4.95,
        "sensing_w": 12.0,
        "idle_w": 0.29,
        "motion_w_at_mps": [
            [
                1.0,
                7.4
            ]
        ],
        "battery_j": 72000.0,
        "max_speed_mps": 2.0
    },
    {
        "name": "quadruped",
        "description": "Unitree GO1 EDU quadruped robot (paper Tables I and II). Sensing = cameras and Nano processors 19.25 W + 3D LiDAR and SLAM 56.84 W; idle is standing (idle up).",
        "rx_w": 15.77,
        "tx_w": 16.72,
        "sensing_w": 76.09,
        "sensing_components_w": {
            "cameras_and_nano_processors": 19.25,
            "lidar_3d_and_slam": 56.84
        },
        "optional_components_w": {
            "human_recognition": 29.38
        },
        "idle_w": 80.33,
        "idle_lying_w": 21.62,
        "motion_w_at_mps": [
            [
                0.5,
                53.26
            ],
            [
                1.0,
                108.86
            ],
            [
                2.0,
                211.22
            ]
        ],
        "battery_j": 350000.0,
        "max_speed_mps": 3.5
    }
]

profiles = sa.table(
    "profiles",
    sa.column("name", sa.String()),
    sa.column("builtin", sa.Boolean()),
    sa.column("document", sa.JSON().with_variant(postgresql.JSONB(), "postgresql")),
    sa.column("created_at", sa.DateTime(timezone=True)),
    sa.column("updated_at", sa.DateTime(timezone=True)),
)


def upgrade() -> None:
    now = datetime.now(UTC)
    op.bulk_insert(
        profiles,
        [
            {
                "name": p["name"],
                "builtin": True,
                "document": p,
                "created_at": now,
                "updated_at": now,
            }
            for p in PAPER_PROFILES
        ],
    )


def downgrade() -> None:
    names = [p["name"] for p in PAPER_PROFILES]
    op.execute(profiles.delete().where(profiles.c.name.in_(names)))
