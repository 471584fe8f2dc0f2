"""Plan GeoJSON (RFC 7946): the one writer the CLI and the service share.

A FeatureCollection with a top-level foreign member ``plan`` and features whose
``properties.kind`` is one of ``search_area``, ``last_known_position``,
``target_track``, ``path``, ``waypoint`` (index 0 = start, 1..N = looks),
``footprint`` (one per look) and ``belief_region`` (the 50 % and 90 % highest-density
regions of the belief at mission start, property ``probability``). ``plan.belief`` holds
the belief at mission start on a coarse grid over the search area (for heat maps, see
:func:`pde_search.model.regions.coarse_grid`). Coordinates are [lon, lat] in WGS84
degrees; polygon rings are closed with counter-clockwise exteriors. Headings are compass
degrees.
"""
from __future__ import annotations

import numpy as np

from . import __version__

from .model.camera import footprint_polygon
from .model.regions import coarse_grid, region_polygon
from .geo import compass_deg
from .planner import Plan

FEATURE_KINDS = ("search_area", "last_known_position", "target_track", "path", "waypoint", "footprint",
                 "belief_region")
#: probabilities of the belief regions written into every plan
REGION_PROBABILITIES = (0.5, 0.9)


def _lonlat(frame, xs, ys) -> list[list[float]]:
    lon, lat = frame.to_lonlat(np.asarray(xs, float), np.asarray(ys, float))
    return [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]


def _feature(geometry: dict, **properties) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def plan_geojson(plan: Plan) -> dict:
    """The plan as a GeoJSON FeatureCollection dictionary (JSON-serialisable)."""
    problem, frame, res = plan.problem, plan.frame, plan.result
    path = res.path
    n = problem.looks
    dt = problem.dt_s
    curve = [float(v) for v in res.curve]
    w, h = problem.width_m, problem.height_m
    vx, vy = problem.target_velocity_xy_mps

    features = [
        _feature(
            {"type": "Polygon", "coordinates": [_lonlat(frame, [0, w, w, 0, 0], [0, 0, h, h, 0])]},
            kind="search_area", width_m=w, height_m=h,
        ),
        _feature(
            {"type": "Point", "coordinates": _lonlat(frame, [problem.mu0_xy[0]], [problem.mu0_xy[1]])[0]},
            kind="last_known_position", x_m=float(problem.mu0_xy[0]), y_m=float(problem.mu0_xy[1]),
            sigma_m=problem.sigma_m,
        ),
    ]
    k = np.arange(n + 1)
    t_belief = problem.t_start_s + k * dt  # belief time: seconds since last seen
    features.append(
        _feature(
            {"type": "LineString",
             "coordinates": _lonlat(frame, problem.mu0_xy[0] + t_belief * vx, problem.mu0_xy[1] + t_belief * vy)},
            kind="target_track", speed_mps=float(np.hypot(vx, vy)),
            course_deg=compass_deg(float(np.arctan2(vy, vx))) if (vx or vy) else None,
            t_s=[float(t) for t in k * dt],
        )
    )
    wp = _lonlat(frame, path.xs, path.ys)
    features.append(_feature({"type": "LineString", "coordinates": wp}, kind="path", looks=n))
    for i in range(n + 1):
        features.append(
            _feature(
                {"type": "Point", "coordinates": wp[i]},
                kind="waypoint", index=i, t_s=float(i * dt), x_m=float(path.xs[i]), y_m=float(path.ys[i]),
                heading_deg=compass_deg(float(path.psis[i])), altitude_m=problem.altitude_m,
                cumulative_detection=0.0 if i == 0 else curve[i - 1],
            )
        )
    shape = problem.footprint
    for i in range(1, n + 1):
        poly = footprint_polygon(shape, path.xs[i], path.ys[i], path.psis[i])
        ring = _lonlat(frame, list(poly[:, 0]) + [poly[0, 0]], list(poly[:, 1]) + [poly[0, 1]])
        features.append(_feature({"type": "Polygon", "coordinates": [ring]}, kind="footprint", look=i,
                                 t_s=float(i * dt)))
    for p in REGION_PROBABILITIES:
        radius, ring = region_polygon(problem, p)
        xs, ys = zip(*ring)
        features.append(_feature({"type": "Polygon", "coordinates": [_lonlat(frame, xs, ys)]}, kind="belief_region",
                                 probability=p, radius_m=float(radius),
                                 t_since_last_seen_s=float(problem.t_start_s)))

    return {
        "type": "FeatureCollection",
        "plan": {
            "detection_probability": float(res.fitness),
            "cumulative_detection": curve,
            "algorithm": res.algorithm,
            "seed": res.seed,
            "evaluations": int(res.evaluations),
            "iterations": int(res.iterations),
            "elapsed_s": float(res.elapsed_s),
            "convergence": [float(v) for v in res.history],
            "frame": frame.to_dict(),
            "problem": problem.to_dict(),
            "belief": coarse_grid(problem),
            "generator": f"pde-search {__version__}",
        },
        "features": features,
    }
