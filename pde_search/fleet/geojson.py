"""The fleet's plan GeoJSON: one document for the whole search, one per vehicle inside it.

:func:`fleet_geojson` writes a FeatureCollection (RFC 7946, format 2 features):

- the search's shared features once (``search_area``, ``last_known_position``,
  ``target_track``, ``belief_region``), those of the first vehicle's sortie;
- for every vehicle its own ``path``, ``waypoint``, ``flown_track``, ``look`` and
  ``footprint`` features exactly as :func:`pde_search.geojson.plan_geojson` writes them for
  a single plan, each with ``properties.vehicle`` = the vehicle's index (0..K-1);
- the foreign member ``plan``: the members a single plan's summary repeats
  (``detection_probability`` = the fleet's J in flight, over the union of every vehicle's
  looks; ``cumulative_detection`` over all looks in time order; ``mission``: the longest
  vehicle's duration, all looks and legs), ``fleet`` (:meth:`FleetPlan.summary`: shares,
  overlap, separation, history) and ``vehicles``: each vehicle's own ``plan`` member
  (its problem, vehicle parameters, mission, standalone J and curve).

:func:`vehicle_document` cuts one vehicle's single-plan document back out of a fleet
document: the shared features, its own features and its ``plan`` member, which the mission
builder and the file exports (:mod:`pde_search.flight.mission`, ``export``) take as they
take any plan. A fleet document itself is refused by them (it has K missions).
"""
from __future__ import annotations

import numpy as np

from ..errors import InvalidParameter
from ..geojson import FORMAT, plan_geojson
from ..model.fitness import FastEvaluator
from ..optimizers import OptimizeResult
from ..planner import Plan
from .planner import FleetPlan

SHARED_KINDS = ("search_area", "last_known_position", "target_track", "belief_region")
ALGORITHM = "fleet_flyable_pde"


def vehicle_plan(fleet: FleetPlan, i: int) -> Plan:
    """Vehicle i of ``fleet`` as a single :class:`pde_search.planner.Plan` (J and curve: its
    looks alone, its standalone share)."""
    v = fleet.vehicles[i]
    curve = FastEvaluator(v.problem).looks_curve(v.looks) if len(v.looks) else np.zeros(0)
    result = OptimizeResult(algorithm=ALGORITHM, seed=v.seed, genes=v.genes, path=None,
                            fitness=float(curve[-1]) if len(curve) else 0.0, curve=curve, evaluations=0,
                            iterations=0, elapsed_s=0.0, history=[], looks=v.looks, flight_plan=v.flight.plan)
    return Plan(v.problem, fleet.frame, result, v.vehicle, v.flight, curve)


def fleet_geojson(fleet: FleetPlan) -> dict:
    """The fleet as one GeoJSON FeatureCollection dictionary (module doc)."""
    if fleet.frame is None:
        raise InvalidParameter("frame", "a fleet document needs the frame that places the search on the Earth")
    docs = [plan_geojson(vehicle_plan(fleet, i)) for i in range(len(fleet.vehicles))]
    features = [f for f in docs[0]["features"] if f["properties"]["kind"] in SHARED_KINDS]
    for i, d in enumerate(docs):
        for f in d["features"]:
            if f["properties"]["kind"] not in SHARED_KINDS:
                f["properties"]["vehicle"] = i
                features.append(f)
    plans = [d["plan"] for d in docs]
    for p, v in zip(plans, fleet.vehicles):
        p["name"] = v.name
        p["index"] = v.index
    missions = [p["mission"] for p in plans]
    summary = fleet.summary()
    curve = [float(c) for c in fleet.curve]
    return {
        "type": "FeatureCollection",
        "plan": {
            "format": FORMAT,
            "detection_probability": fleet.detection_probability,
            "detection_probability_flown": fleet.detection_probability,
            "detection_probability_ideal": None,
            "cumulative_detection": curve,
            "mission": {
                "duration_s": max(m["duration_s"] for m in missions),
                "budget_s": max(m["budget_s"] for m in missions),
                "looks": sum(m["looks"] for m in missions),
                "legs": sum(m["legs"] for m in missions),
                "dt_s": missions[0]["dt_s"],
                "camera": missions[0]["camera"],
                "t0_after_last_seen_s": min(m["t0_after_last_seen_s"] for m in missions),
            },
            "algorithm": ALGORITHM,
            "seed": fleet.seed,
            "evaluations": int(fleet.evaluations),
            "elapsed_s": float(fleet.elapsed_s),
            "convergence": list(fleet.history),
            "frame": plans[0]["frame"],
            "problem": fleet.problem.to_dict(),
            "belief": plans[0]["belief"],
            "generator": plans[0]["generator"],
            "fleet": summary,
            "vehicles": plans,
        },
        "features": features,
    }


def is_fleet(doc: dict) -> bool:
    return isinstance(doc, dict) and isinstance(doc.get("plan"), dict) and "fleet" in doc["plan"]


def vehicle_document(doc: dict, index: int) -> dict:
    """Vehicle ``index``'s single-plan GeoJSON out of a fleet document (module doc)."""
    if not is_fleet(doc):
        raise InvalidParameter("plan", "is not a fleet plan")
    plans = doc["plan"]["vehicles"]
    if not 0 <= index < len(plans):
        raise InvalidParameter("vehicle", f"must be a vehicle index in [0, {len(plans) - 1}], got {index}")
    features = [f for f in doc["features"] if f["properties"]["kind"] in SHARED_KINDS
                or f["properties"].get("vehicle") == index]
    return {"type": "FeatureCollection", "plan": plans[index], "features": features}
