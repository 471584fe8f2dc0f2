"""The minimum clearance over a DEM's ground (issue 24, its first, safety slice).

The planner still flies at one altitude above the take-off point (docs/model.md section 1). With
a DEM, :func:`check_clearance` refuses, before any planning, a flight whose altitude does not
stay ``min_clearance_m`` above the highest ground under the search area grown by
:data:`REACH_M` (where the flown track can reach: the waypoints never leave the area, the flight
model's turns stay close to it) and the take-off point: conservative, the whole area, not just
the path that will be planned. After planning, :func:`terrain_report` measures the clearance
along the predicted flown track, sampled every :data:`TRACK_STEP_M`, and refuses (the same
error) a track that comes closer than ``min_clearance_m`` to the ground, so no plan that breaks
it is returned. Without a DEM the plan says :data:`FLAT`.
"""
from __future__ import annotations

import numpy as np

from ..errors import InvalidParameter
from ..geo import LocalFrame
from .dem import Dem

#: the default minimum clearance above the ground (m): uav.min_clearance_m
DEFAULT_MIN_CLEARANCE_M = 20.0
#: how far beyond the search area the checked ground reaches (m)
REACH_M = 15.0
#: the flown track's sampling step for the clearance it reports (m)
TRACK_STEP_M = 1.0
#: the terrain of a plan without a DEM
FLAT = {"model": "flat", "altitude_reference": "take-off point",
        "note": "no DEM: the ground is assumed flat at the take-off point's height"}


def _lonlat_box(frame: LocalFrame, x0: float, y0: float, x1: float, y1: float) -> tuple[float, float, float, float]:
    s = np.linspace(0.0, 1.0, 33)
    xs = np.concatenate([x0 + (x1 - x0) * s, np.full(33, x1), x1 - (x1 - x0) * s, np.full(33, x0)])
    ys = np.concatenate([np.full(33, y0), y0 + (y1 - y0) * s, np.full(33, y1), y1 - (y1 - y0) * s])
    lon, lat = frame.to_lonlat(xs, ys)
    return float(np.min(lon)), float(np.min(lat)), float(np.max(lon)), float(np.max(lat))


def check_clearance(dem: Dem, frame: LocalFrame, width_m: float, height_m: float, start_xy, altitude_m: float,
                    min_clearance_m: float = DEFAULT_MIN_CLEARANCE_M) -> dict:
    """Check the flight against the DEM before planning; the terrain section of the plan's spec.

    Raises InvalidParameter ``area`` (the DEM does not cover the area grown by REACH_M, or has nodata
    in it) or ``altitude_m`` (the highest ground there comes closer than ``min_clearance_m`` to the
    take-off ground + ``altitude_m``: where it is, its elevation and the altitude needed)."""
    box = _lonlat_box(frame, -REACH_M, -REACH_M, width_m + REACH_M, height_m + REACH_M)
    patch = dem.patch(*box, field="area")
    lon0, lat0 = frame.to_lonlat(float(start_xy[0]), float(start_xy[1]))
    ground0 = float(patch.elevation(np.array([float(lat0)]), np.array([float(lon0)]))[0])
    top, lat, lon = patch.highest()
    ceiling = ground0 + float(altitude_m)
    clearance = ceiling - top
    if clearance < min_clearance_m:
        need = top + min_clearance_m - ground0
        raise InvalidParameter(
            "altitude_m",
            f"{altitude_m:g} m above the take-off point (ground {ground0:.1f} m AMSL, so {ceiling:.1f} m AMSL) "
            f"clears the highest ground under the search area (and {REACH_M:g} m around it), {top:.1f} m AMSL at "
            f"({lat:.6f}, {lon:.6f}), by {clearance:.1f} m, less than uav.min_clearance_m = {min_clearance_m:g} m: "
            f"fly at altitude_m >= {need:.1f} m (the planner flies one altitude above take-off; terrain "
            "following is not done yet)")
    return {"model": "dem", "dem_path": dem.path, "dem": dem.describe(), "min_clearance_m": float(min_clearance_m),
            "takeoff_ground_m": ground0, "flight_amsl_m": ceiling,
            "highest_ground_m": top, "highest_ground_at": {"lat": lat, "lon": lon},
            "area_clearance_m": clearance, "reach_m": REACH_M}


def _dense_track(x: np.ndarray, y: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The polyline through (x, y) with extra points so that no two neighbours are more than ``step`` apart."""
    if len(x) < 2:
        return x, y
    seg = np.hypot(np.diff(x), np.diff(y))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    grid = np.union1d(s, np.arange(0.0, s[-1], step))
    return np.interp(grid, s, x), np.interp(grid, s, y)


def terrain_report(plan, spec: dict | None) -> dict:
    """``plan.terrain`` of a plan GeoJSON: :data:`FLAT` without a DEM; with one (``spec``, the
    terrain section :func:`check_clearance` returned), the DEM used, the take-off ground, and the
    smallest clearance along the predicted flown track (every TRACK_STEP_M). Raises InvalidParameter
    ``altitude_m`` when the track comes closer than min_clearance_m to the ground."""
    if not spec or spec.get("model") != "dem":
        return dict(FLAT)
    dem = Dem(spec["dem_path"])
    traj, frame = plan.flight.trajectory, plan.frame
    track = traj.track(10.0)
    x, y = _dense_track(np.asarray(track.x_m, float), np.asarray(track.y_m, float), TRACK_STEP_M)
    lon, lat = frame.to_lonlat(x, y)
    lon, lat = np.atleast_1d(np.asarray(lon, float)), np.atleast_1d(np.asarray(lat, float))
    ground = dem.elevation(lat, lon, field="area")
    ceiling = float(spec["takeoff_ground_m"]) + float(plan.flight.plan.altitude_m)
    clearance = ceiling - ground
    i = int(np.argmin(clearance))
    least = float(clearance[i])
    min_clearance = float(spec["min_clearance_m"])
    if least < min_clearance - 1e-9:
        raise InvalidParameter(
            "altitude_m", f"the predicted flown track passes {least:.1f} m above the ground at ({lat[i]:.6f}, "
                          f"{lon[i]:.6f}) (ground {ground[i]:.1f} m AMSL), less than uav.min_clearance_m = "
                          f"{min_clearance:g} m")
    return {"model": "dem", "dem": spec["dem"], "altitude_reference": "take-off point",
            "min_clearance_m": min_clearance, "takeoff_ground_m": float(spec["takeoff_ground_m"]),
            "flight_amsl_m": ceiling, "highest_ground_m": float(spec["highest_ground_m"]),
            "highest_ground_at": spec["highest_ground_at"],
            "track_clearance": {"min_m": least, "at": {"lat": float(lat[i]), "lon": float(lon[i])},
                                "ground_m": float(ground[i]), "max_ground_m": float(np.max(ground)),
                                "samples": int(len(x)), "step_m": TRACK_STEP_M},
            "not_yet": "footprints and P_D still assume flat ground at the take-off height; the mission flies one "
                       "altitude above take-off (no terrain following)"}
