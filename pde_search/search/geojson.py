"""The search members of a sortie's plan GeoJSON: a plan made after earlier sorties found nothing.

:func:`add_search` adds to a document of :func:`pde_search.geojson.plan_geojson` whose plan was
made with the earlier sorties' flown looks as its fixed prefix (``plan.fixed``):

- ``plan.search``: ``sortie`` (its number in the search), ``conditional_detection_probability``
  (P(this sortie detects | the earlier ones did not), of the looks it is predicted to fly),
  ``cumulative_detection_probability`` (the search's P(success) after it, J(A + B)),
  ``detection_probability_before`` (J(A)), ``p_undetected`` (1 - J(A + B)),
  ``p_undetected_in_area`` (the part of it still inside the area at the sortie's last look,
  ``at_s`` seconds after last seen), ``cumulative_by_sortie`` (the search's P(success) after
  each sortie, this one last), ``flown_looks_before`` and ``posterior`` (the heat map at the
  sortie's start, :func:`pde_search.model.posterior.posterior_heat_map`: ``mass[j][i]``,
  ``cooled``, ``mass_in_area``, ...);
- features ``earlier_track`` (LineString: what an earlier sortie flew, property ``sortie`` and
  ``source``) and ``earlier_footprint`` (each earlier flown look's footprint, properties
  ``sortie``, ``t_s`` after last seen, ``p_d``).

The plan's own members keep their meaning: ``detection_probability`` and
``cumulative_detection`` count the fixed looks first (J(A + B)).
"""
from __future__ import annotations

import numpy as np

from ..model.fitness import FastEvaluator
from ..model.looks import Looks
from ..model.posterior import posterior_heat_map, sortie_outlook
from ..planner import Plan

SEARCH_FEATURE_KINDS = ("earlier_track", "earlier_footprint")
#: at most this many earlier footprints are written (the newest); the posterior counts every look
MAX_EARLIER_FOOTPRINTS = 3000


def _ring(frame, poly) -> list[list[float]]:
    xs = list(poly[:, 0]) + [poly[0, 0]]
    ys = list(poly[:, 1]) + [poly[0, 1]]
    lon, lat = frame.to_lonlat(np.asarray(xs), np.asarray(ys))
    return [[float(a), float(b)] for a, b in zip(lon, lat)]


def add_search(doc: dict, plan: Plan, *, sortie: int, earlier: list[dict]) -> dict:
    """Add the search members to ``doc`` (the plan's GeoJSON) in place and return it.

    earlier: one entry per earlier sortie, in order: ``{"sortie": n, "looks": k, "source": str,
    "track": [[lon, lat], ...]}``; their looks are ``plan.fixed`` in the same order
    (k looks each)."""
    problem, frame = plan.problem, plan.frame
    fixed = plan.fixed if plan.fixed is not None else Looks.empty()
    counts = [int(e["looks"]) for e in earlier]
    if sum(counts) != len(fixed):
        raise ValueError(f"earlier sorties list {sum(counts)} looks, the plan's fixed prefix has {len(fixed)}")
    outlook = sortie_outlook(problem, fixed, plan.flight.looks)
    ev = FastEvaluator(problem)
    by_sortie, end = [], 0
    for k in counts:
        end += k
        by_sortie.append(ev.looks_fitness(fixed.take(slice(0, end))) if end else 0.0)
    by_sortie.append(outlook.j_after)
    doc["plan"]["search"] = {
        "sortie": int(sortie),
        **outlook.to_dict(),
        "cumulative_by_sortie": [float(v) for v in by_sortie],
        "flown_looks_before": len(fixed),
        "posterior": posterior_heat_map(problem, fixed, problem.t_start_s),
    }
    features = doc["features"]
    for e in earlier:
        if len(e.get("track") or []) >= 2:
            features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": e["track"]},
                             "properties": {"kind": "earlier_track", "sortie": int(e["sortie"]),
                                            "source": e.get("source")}})
    sortie_of = np.repeat([int(e["sortie"]) for e in earlier], counts) if counts else np.zeros(0, int)
    for i in range(max(0, len(fixed) - MAX_EARLIER_FOOTPRINTS), len(fixed)):
        features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [_ring(frame,
                                                                                                  fixed.polygon(i))]},
                         "properties": {"kind": "earlier_footprint", "sortie": int(sortie_of[i]),
                                        "t_s": float(fixed.t_s[i]), "p_d": float(fixed.p_d[i])}})
    return doc


def predicted_looks(doc: dict) -> Looks:
    """The looks a plan GeoJSON says its sortie flies (its ``look`` features: pose, time after the first
    leg, altitude; footprint and P_D from ``plan.problem``'s camera): what "flown as planned" stores."""
    from ..geo import math_rad
    from ..model.problem import Problem

    problem = Problem.from_dict(doc["plan"]["problem"])
    feats = sorted((f["properties"] for f in doc["features"] if f["properties"].get("kind") == "look"),
                   key=lambda p: p["index"])
    return Looks.concat([Looks.from_poses([p["x_m"]], [p["y_m"]], [math_rad(p["heading_deg"])],
                                          [problem.t_start_s + p["t_s"]], camera=problem.camera,
                                          altitude_m=p["altitude_m"], vehicle=p.get("vehicle", 0)) for p in feats])


def predicted_track(doc: dict) -> list:
    """The plan's predicted track, ``[[lon, lat], ...]`` (its ``flown_track`` feature), [] without one."""
    return next((f["geometry"]["coordinates"] for f in doc["features"]
                 if f["properties"].get("kind") == "flown_track"), [])


def search_summary(doc: dict) -> dict | None:
    """``plan.search`` without the heat map (what the API's plan result repeats), None for a single-sortie plan."""
    search = doc["plan"].get("search")
    return None if search is None else {k: v for k, v in search.items() if k != "posterior"}
