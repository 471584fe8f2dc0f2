"""plans.spec: what a plan is planned for besides its problem (the vehicle and its flight
model's parameters; later sorties' fixed looks and fleets add to it).

Revision ID: 0002_plan_spec
Revises: 0001_initial
Create Date: 2026-12-15
"""
import sqlalchemy as sa
from alembic import op

revision = "0002_plan_spec"
down_revision = "0001_initial"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("plans") as batch:
        batch.add_column(sa.Column("spec", sa.JSON, nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("plans") as batch:
        batch.drop_column("spec")
