"""Several drones in one search: a fleet spec, its deconfliction, and the fleet planner.

- :mod:`.spec`: :class:`FleetVehicle`, :class:`Deconfliction`, :class:`FleetSpec`, each
  vehicle's one-vehicle problem;
- :mod:`.timeline`: every vehicle's airborne track (climb, mission, return, descent) and the
  pairwise separation check;
- :mod:`.encoding`: one vehicle's legs scored under the separation constraint;
- :mod:`.planner`: :func:`plan_fleet` (greedy, then coordinate ascent), :class:`FleetPlan`;
- :mod:`.sectors`: the field teams' baseline (the area split into K sectors, one pattern each).
"""
from .planner import FleetPlan, VehiclePlan, check_fleet, plan_fleet
from .spec import Deconfliction, FleetSpec, FleetVehicle, spec_from_dict, spec_to_dict, vehicle_problem

__all__ = ["Deconfliction", "FleetPlan", "FleetSpec", "FleetVehicle", "VehiclePlan", "check_fleet", "plan_fleet",
           "spec_from_dict", "spec_to_dict", "vehicle_problem"]
