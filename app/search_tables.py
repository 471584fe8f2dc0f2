"""Tables of multi-sortie searches (migration 0003): the incident, its sorties, what each flew.

- ``searches``: the incident, created once (last known position, time last seen, drift, area,
  camera, grid), as its normalised request and the core problem and frame built from it;
- ``sorties``: sortie n of a search, planned as a plan of the queue (``plan_id``) with the flown
  looks of sorties 1..n-1 as its fixed prefix (``fixed_looks`` of them);
- ``flown_looks``: what a sortie flew, append-only (rows are inserted, never updated or
  deleted): its looks (every look's pose, time, altitude, footprint and P_D), where they came
  from (``as_planned``: the plan's predicted looks; or the flight log's format), the source
  file's SHA-256 and the ingestion report, and the search's standing after it.
"""
from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, Float, ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from .models import Base, UTCDateTime


class SearchRow(Base):
    __tablename__ = "searches"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    name: Mapped[str | None] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, nullable=False)
    #: the normalised incident request (POST /searches)
    request: Mapped[dict] = mapped_column(JSON, nullable=False)
    #: the incident's problem (a sortie's problem differs only in its UAV, looks and start time)
    problem: Mapped[dict] = mapped_column(JSON, nullable=False)
    frame: Mapped[dict] = mapped_column(JSON, nullable=False)
    #: when the person was last seen (Unix seconds, UTC): t_s = 0 of every look
    last_seen_utc: Mapped[float] = mapped_column(Float, nullable=False)


class SortieRow(Base):
    __tablename__ = "sorties"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    search_id: Mapped[str] = mapped_column(String(32), ForeignKey("searches.id", ondelete="CASCADE"), nullable=False,
                                           index=True)
    number: Mapped[int] = mapped_column(Integer, nullable=False)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, nullable=False)
    plan_id: Mapped[str] = mapped_column(String(32), ForeignKey("plans.id", ondelete="CASCADE"), nullable=False)
    request: Mapped[dict] = mapped_column(JSON, nullable=False)
    takeoff_utc: Mapped[float] = mapped_column(Float, nullable=False)
    fixed_looks: Mapped[int] = mapped_column(Integer, nullable=False)

    __table_args__ = (UniqueConstraint("search_id", "number", name="uq_sorties_search_number"),)


class FlownRow(Base):
    __tablename__ = "flown_looks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    search_id: Mapped[str] = mapped_column(String(32), ForeignKey("searches.id", ondelete="CASCADE"), nullable=False,
                                           index=True)
    sortie_id: Mapped[int] = mapped_column(Integer, ForeignKey("sorties.id", ondelete="CASCADE"), nullable=False)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, nullable=False)
    #: as_planned, or the log's format: tlog, dataflash, ulog, gpx
    source: Mapped[str] = mapped_column(String(32), nullable=False)
    filename: Mapped[str | None] = mapped_column(String(255))
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)
    n_looks: Mapped[int] = mapped_column(Integer, nullable=False)
    #: Looks.to_dict(): x_m, y_m, psi_rad, t_s, altitude_m, geom, p_d, vehicle
    looks: Mapped[dict] = mapped_column(JSON, nullable=False)
    #: the flown track, [[lon, lat], ...] (decimated to at most a few thousand vertices)
    track: Mapped[list] = mapped_column(JSON, nullable=False)
    report: Mapped[dict] = mapped_column(JSON, nullable=False)
    #: the search after this sortie: cumulative_detection_probability, p_undetected, p_undetected_in_area, at_s
    standing: Mapped[dict] = mapped_column(JSON, nullable=False)

    __table_args__ = (UniqueConstraint("sortie_id", name="uq_flown_looks_sortie"),)
