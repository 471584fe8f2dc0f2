"""Request schema of a fleet (issue 12): the optional ``fleet`` member of POST /plans.

Strict like every request model (pde_search.requests.schemas): JSON types only, unknown fields rejected.
Each vehicle gives its own take-off point and, optionally, altitude, top speed, camera,
autopilot with parameters and take-off delay; what it leaves out is the request's
(``uav.*``, ``camera``, ``vehicle``; a preset's own values for a scenario request).
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from pde_search.fleet.spec import MAX_VEHICLES

from .schemas import CameraSpec, LatLon, RequestModel, VehicleSpec


class FleetVehicleSpec(RequestModel):
    name: str | None = Field(None, max_length=100, description="label in reports and file names")
    start: LatLon = Field(description="take-off point; must lie inside the search area")
    altitude_m: float | None = Field(None, ge=0.5, le=500, description="mission altitude (m above launch); "
                                     "default the request's")
    max_speed_mps: float | None = Field(None, gt=0, le=100, description="largest ground speed (m/s); default "
                                        "the request's")
    camera: CameraSpec | None = Field(None, description="default the request's camera")
    vehicle: VehicleSpec | None = Field(None, description="autopilot and parameters; default the request's")
    takeoff_delay_s: float = Field(0.0, ge=0, le=86_400, description="take-off this long after the fleet's (s)")


class DeconflictionSpec(RequestModel):
    mode: Literal["separation", "altitude"] = Field(
        "separation", description="separation: every pair keeps min_separation_m horizontally whenever both fly; "
                                  "altitude: distinct altitude bands vertical_separation_m apart (and "
                                  "min_separation_m while one climbs or descends through another's band)")
    min_separation_m: float = Field(20.0, ge=0, le=10_000, description="horizontal separation (m)")
    vertical_separation_m: float = Field(10.0, gt=0, le=1_000, description="altitude band separation (m)")
    stagger_s: float = Field(0.0, ge=0, le=3_600, description="vehicle i takes off i x stagger_s later (s)")
    sample_s: float = Field(0.1, ge=0.01, le=1.0, description="time step of the trajectory comparison (s)")


class FleetRequest(RequestModel):
    """Several drones in one search: one path and mission each, one J, no conflicts."""

    vehicles: list[FleetVehicleSpec] = Field(min_length=1, max_length=MAX_VEHICLES)
    deconfliction: DeconflictionSpec = Field(default_factory=DeconflictionSpec)
    rounds: int = Field(1, ge=0, le=3, description="coordinate-ascent rounds after the greedy pass")
    joint: bool = Field(False, description="then one DE over every vehicle's genes at once (the joint check), "
                                           "kept when it finds a better fleet")
