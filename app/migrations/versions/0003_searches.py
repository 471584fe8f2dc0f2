"""Searches of several sorties: searches, sorties (each a plan of the queue) and the looks each
sortie flew (append-only, with the source file's SHA-256).

Revision ID: 0003_searches
Revises: 0002_plan_spec
Create Date: 2026-12-15
"""
import sqlalchemy as sa
from alembic import op

revision = "0003_searches"
down_revision = "0002_plan_spec"
branch_labels = None
depends_on = None

TS = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "searches",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("name", sa.String(200)),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("request", sa.JSON, nullable=False),
        sa.Column("problem", sa.JSON, nullable=False),
        sa.Column("frame", sa.JSON, nullable=False),
        sa.Column("last_seen_utc", sa.Float, nullable=False),
    )
    op.create_table(
        "sorties",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("search_id", sa.String(32), sa.ForeignKey("searches.id", ondelete="CASCADE"), nullable=False),
        sa.Column("number", sa.Integer, nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("plan_id", sa.String(32), sa.ForeignKey("plans.id", ondelete="CASCADE"), nullable=False),
        sa.Column("request", sa.JSON, nullable=False),
        sa.Column("takeoff_utc", sa.Float, nullable=False),
        sa.Column("fixed_looks", sa.Integer, nullable=False),
        sa.UniqueConstraint("search_id", "number", name="uq_sorties_search_number"),
    )
    op.create_index("ix_sorties_search_id", "sorties", ["search_id"])
    op.create_table(
        "flown_looks",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("search_id", sa.String(32), sa.ForeignKey("searches.id", ondelete="CASCADE"), nullable=False),
        sa.Column("sortie_id", sa.Integer, sa.ForeignKey("sorties.id", ondelete="CASCADE"), nullable=False),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("source", sa.String(32), nullable=False),
        sa.Column("filename", sa.String(255)),
        sa.Column("sha256", sa.String(64), nullable=False),
        sa.Column("n_looks", sa.Integer, nullable=False),
        sa.Column("looks", sa.JSON, nullable=False),
        sa.Column("track", sa.JSON, nullable=False),
        sa.Column("report", sa.JSON, nullable=False),
        sa.Column("standing", sa.JSON, nullable=False),
        sa.UniqueConstraint("sortie_id", name="uq_flown_looks_sortie"),
    )
    op.create_index("ix_flown_looks_search_id", "flown_looks", ["search_id"])


def downgrade() -> None:
    op.drop_index("ix_flown_looks_search_id", "flown_looks")
    op.drop_table("flown_looks")
    op.drop_index("ix_sorties_search_id", "sorties")
    op.drop_table("sorties")
    op.drop_table("searches")
