"""plans.kind: the job's kind ("plan" | "sortie" | "fleet", registered in pde_search.jobs), set
when a plan is created, so that the worker dispatches by a column instead of reading the kind out
of the spec. Existing rows are backfilled from their spec the way the worker told kinds apart until
now: a truthy ``spec.fleet`` is a fleet, else a truthy ``spec.search`` a sortie of a search, else a
plan (also a spec of None: plans created before migration 0002). On SQLite the column keeps the
default "plan" it was added with (dropping a default rebuilds the table); the service always sets it.

Revision ID: 0004_plan_kind
Revises: 0003_searches
Create Date: 2026-12-25
"""
import json

import sqlalchemy as sa
from alembic import op

revision = "0004_plan_kind"
down_revision = "0003_searches"
branch_labels = None
depends_on = None


def kind_of_spec(spec) -> str:
    """The kind of an existing row's ``spec`` (the JSON column, decoded; a string where a driver hands it
    back undecoded). Kept here, frozen with the migration: later code decides kinds where jobs are made."""
    if isinstance(spec, str):
        spec = json.loads(spec)
    spec = spec or {}
    if spec.get("fleet"):
        return "fleet"
    if spec.get("search"):
        return "sortie"
    return "plan"


def upgrade() -> None:
    # NOT NULL from the start, with "plan" as the default of the rows already there: SQLite can add such a
    # column in place, whereas making it NOT NULL afterwards rebuilds the table, and dropping the old table
    # with foreign keys on (app.db turns them on) would cascade-delete its attempts, uploads and sorties
    with op.batch_alter_table("plans") as batch:
        batch.add_column(sa.Column("kind", sa.String(16), nullable=False, server_default="plan"))
    plans = sa.table("plans", sa.column("id", sa.String(32)), sa.column("spec", sa.JSON),
                     sa.column("kind", sa.String(16)))
    conn = op.get_bind()
    by_kind: dict[str, list[str]] = {}
    for plan_id, spec in conn.execute(sa.select(plans.c.id, plans.c.spec)).all():
        by_kind.setdefault(kind_of_spec(spec), []).append(str(plan_id))
    for kind, ids in by_kind.items():
        if kind == "plan":
            continue  # the column's default
        for i in range(0, len(ids), 500):  # bounded IN lists
            conn.execute(sa.update(plans).where(plans.c.id.in_(ids[i:i + 500])).values(kind=kind))
    if conn.dialect.name != "sqlite":  # every new plan gets its kind from the service: no default after this
        op.alter_column("plans", "kind", server_default=None, existing_type=sa.String(16), existing_nullable=False)


def downgrade() -> None:
    with op.batch_alter_table("plans") as batch:
        batch.drop_column("kind")
