"""Terrain from a DEM the team brings (issue 24): elevations (:mod:`.dem`) and the minimum clearance
(:mod:`.clearance`). rasterio is imported only when a DEM is read."""
from __future__ import annotations

from .clearance import DEFAULT_MIN_CLEARANCE_M, FLAT, check_clearance, terrain_report
from .dem import MAX_DEM_BYTES, Dem, DemPatch

__all__ = ["DEFAULT_MIN_CLEARANCE_M", "FLAT", "MAX_DEM_BYTES", "Dem", "DemPatch", "check_clearance", "terrain_report"]
