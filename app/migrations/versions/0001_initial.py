"""Initial schema: plans (with queue state), plan_attempts, uploads, workers.

Revision ID: 0001_initial
Revises:
Create Date: 2024-12-14
"""
import sqlalchemy as sa
from alembic import op

revision = "0001_initial"
down_revision = None
branch_labels = None
depends_on = None

TS = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "plans",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("name", sa.String(200)),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("updated_at", TS, nullable=False),
        sa.Column("started_at", TS),
        sa.Column("finished_at", TS),
        sa.Column("request", sa.JSON, nullable=False),
        sa.Column("problem", sa.JSON, nullable=False),
        sa.Column("frame", sa.JSON, nullable=False),
        sa.Column("algorithm", sa.String(64), nullable=False),
        sa.Column("population", sa.Integer, nullable=False),
        sa.Column("iterations", sa.Integer, nullable=False),
        sa.Column("seed", sa.BigInteger, nullable=False),
        sa.Column("attempts", sa.Integer, nullable=False),
        sa.Column("failures", sa.Integer, nullable=False),
        sa.Column("max_attempts", sa.Integer, nullable=False),
        sa.Column("lease_owner", sa.String(128)),
        sa.Column("lease_expires_at", TS),
        sa.Column("cancel_requested", sa.Boolean, nullable=False),
        sa.Column("progress_iteration", sa.Integer),
        sa.Column("progress_best", sa.Float),
        sa.Column("progress_at", TS),
        sa.Column("result_geojson", sa.Text),
        sa.Column("result_summary", sa.JSON),
        sa.Column("error", sa.Text),
    )
    op.create_index("ix_plans_status_created", "plans", ["status", "created_at"])
    op.create_index("ix_plans_created", "plans", ["created_at"])

    op.create_table(
        "plan_attempts",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("plan_id", sa.String(32), sa.ForeignKey("plans.id", ondelete="CASCADE"), nullable=False),
        sa.Column("attempt", sa.Integer, nullable=False),
        sa.Column("worker", sa.String(128), nullable=False),
        sa.Column("started_at", TS, nullable=False),
        sa.Column("ended_at", TS),
        sa.Column("outcome", sa.String(16), nullable=False),
        sa.Column("error", sa.Text),
        sa.UniqueConstraint("plan_id", "attempt", name="uq_plan_attempts_plan_attempt"),
    )

    op.create_table(
        "uploads",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("plan_id", sa.String(32), sa.ForeignKey("plans.id", ondelete="CASCADE"), nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("vehicle", sa.String(100), nullable=False),
        sa.Column("autopilot", sa.String(32), nullable=False),
        sa.Column("items", sa.Integer, nullable=False),
        sa.Column("result", sa.String(32), nullable=False),
        sa.Column("detail", sa.Text),
    )
    op.create_index("ix_uploads_plan_id", "uploads", ["plan_id"])

    op.create_table(
        "workers",
        sa.Column("id", sa.String(128), primary_key=True),
        sa.Column("hostname", sa.String(255), nullable=False),
        sa.Column("pid", sa.Integer, nullable=False),
        sa.Column("threads", sa.Integer, nullable=False),
        sa.Column("started_at", TS, nullable=False),
        sa.Column("heartbeat_at", TS, nullable=False),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("plan_id", sa.String(32)),
    )


def downgrade() -> None:
    op.drop_table("workers")
    op.drop_index("ix_uploads_plan_id", table_name="uploads")
    op.drop_table("uploads")
    op.drop_table("plan_attempts")
    op.drop_index("ix_plans_created", table_name="plans")
    op.drop_index("ix_plans_status_created", table_name="plans")
    op.drop_table("plans")
