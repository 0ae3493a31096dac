"""Missions run by workers: lease, cancel flag, request hash of the idempotency key.

- `worker_id`, `lease_expires_at`: the worker that claimed a running mission and until when
  its claim holds (renewed by its heartbeat); an expired lease means the worker is gone.
- `cancel_requested`: set by the API, read by the worker between steps.
- `request_sha256`: hash of the whole normalised request an idempotency key was used for.
- index (status, created_at): the claim query takes the oldest queued mission.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("mission", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("request_sha256", sqlmodel.sql.sqltypes.AutoString(length=64), nullable=True)
        )
        batch_op.add_column(
            sa.Column("cancel_requested", sa.Boolean(), nullable=False, server_default=sa.false())
        )
        batch_op.add_column(
            sa.Column("worker_id", sqlmodel.sql.sqltypes.AutoString(length=64), nullable=True)
        )
        batch_op.add_column(
            sa.Column("lease_expires_at", sa.DateTime(timezone=True), nullable=True)
        )
        batch_op.create_index("ix_mission_status_created", ["status", "created_at"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("mission", schema=None) as batch_op:
        batch_op.drop_index("ix_mission_status_created")
        batch_op.drop_column("lease_expires_at")
        batch_op.drop_column("worker_id")
        batch_op.drop_column("cancel_requested")
        batch_op.drop_column("request_sha256")
