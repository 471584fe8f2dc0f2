"""What a fleet sortie is: the vehicles (each with its own start, altitude, speed, camera and
autopilot) and the rules that keep them apart.

A :class:`FleetVehicle` is one drone. Its look footprint and P_D follow from its camera and
altitude (:mod:`pde_search.model.camera`), its flight from its autopilot parameters
(:mod:`pde_search.flight.vehicle`). :func:`vehicle_problem` gives the one-vehicle
:class:`~pde_search.model.problem.Problem` each is planned in: the fleet's search (area,
belief, target drift, N looks, dt, cells) with the vehicle's start, altitude, camera,
speed limit (rho_max = speed dt) and t0, the start of its first leg, in seconds after the
person was last seen:

    t0_i = takeoff_s + takeoff_delay_s_i + i stagger_s + climb_i

where ``takeoff_s`` is the fleet's take-off time after last seen and ``climb_i`` the climb
to the vehicle's altitude (:func:`pde_search.flight.flown.takeoff_to_first_leg_s`).

:class:`Deconfliction` holds the hard constraints (see :mod:`pde_search.fleet.timeline`):

- ``mode="separation"``: any two airborne vehicles stay at least ``min_separation_m``
  apart horizontally at every instant, whatever their altitudes;
- ``mode="altitude"``: every vehicle flies its own altitude band, at least
  ``vertical_separation_m`` from every other's; two vehicles closer than that vertically
  (while one climbs or descends) must still be ``min_separation_m`` apart horizontally.

Every check raises :class:`pde_search.errors.InvalidParameter` naming the field
(``fleet.vehicles[1].altitude_m``, ``fleet.deconfliction.min_separation_m``, ...).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InvalidParameter
from ..flight.flown import takeoff_to_first_leg_s
from ..flight.vehicle import ArduCopter, Vehicle
from ..model.camera import Camera
from ..model.problem import Problem, outside_by

#: most vehicles in one fleet
MAX_VEHICLES = 8
MODES = ("separation", "altitude")


def _number(field_name: str, value, low: float, high: float, *, low_ok: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameter(field_name, f"must be a finite number, got {value!r}")
    v = float(value)
    if v < low or (v == low and not low_ok) or v > high:
        lo = "[" if low_ok else "("
        raise InvalidParameter(field_name, f"must be in {lo}{low:g}, {high:g}], got {v:g}")
    return v


@dataclass(frozen=True)
class FleetVehicle:
    """One drone of a fleet.

    start_xy: take-off point (m, local frame); altitude_m: mission altitude (m above launch,
    None = the problem's); speed_mps: fastest ground speed the planner may ask for (m/s,
    None = the problem's rho_max / dt); camera: None = the problem's; vehicle: autopilot
    parameters of the flight model (ArduCopter or PX4); takeoff_delay_s: seconds after the
    fleet's take-off time this vehicle takes off (s); name: a label for reports and files.
    """

    start_xy: tuple[float, float]
    altitude_m: float | None = None
    speed_mps: float | None = None
    camera: Camera | None = None
    vehicle: Vehicle = field(default_factory=ArduCopter)
    takeoff_delay_s: float = 0.0
    name: str | None = None


@dataclass(frozen=True)
class Deconfliction:
    """Hard constraints between vehicles (module doc). sample_s: the time step (s) at which the
    predicted trajectories are compared; the enforced distance adds what two vehicles can close
    in half a step, so the separation holds at every instant, not only at the samples."""

    mode: str = "separation"
    min_separation_m: float = 20.0
    vertical_separation_m: float = 10.0
    stagger_s: float = 0.0
    sample_s: float = 0.1

    def validate(self) -> None:
        p = "fleet.deconfliction"
        if self.mode not in MODES:
            raise InvalidParameter(f"{p}.mode", f"must be one of {list(MODES)}, got {self.mode!r}")
        _number(f"{p}.min_separation_m", self.min_separation_m, 0.0, 10_000.0)
        _number(f"{p}.vertical_separation_m", self.vertical_separation_m, 0.0, 1_000.0, low_ok=False)
        _number(f"{p}.stagger_s", self.stagger_s, 0.0, 3_600.0)
        _number(f"{p}.sample_s", self.sample_s, 0.01, 1.0)

    @property
    def vertical_gap_m(self) -> float:
        """Vertical distance at or beyond which two vehicles need no horizontal separation (m):
        infinite in ``separation`` mode."""
        return math.inf if self.mode == "separation" else float(self.vertical_separation_m)


@dataclass(frozen=True)
class FleetSpec:
    """The vehicles and their constraints. takeoff_s: the fleet's take-off time after the
    person was last seen (s); None = the problem's ``t_start_s``."""

    vehicles: tuple[FleetVehicle, ...]
    deconfliction: Deconfliction = field(default_factory=Deconfliction)
    takeoff_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "vehicles", tuple(self.vehicles))

    def __len__(self) -> int:
        return len(self.vehicles)

    def validate(self, problem: Problem) -> None:
        """Raise InvalidParameter for the first invalid field (the problems of every vehicle
        included), and for altitude bands that are not distinct."""
        if not 1 <= len(self.vehicles) <= MAX_VEHICLES:
            raise InvalidParameter("fleet.vehicles",
                                   f"must list 1 to {MAX_VEHICLES} vehicles, got {len(self.vehicles)}")
        self.deconfliction.validate()
        if self.takeoff_s is not None:
            _number("fleet.takeoff_s", self.takeoff_s, 0.0, 7 * 24 * 3600.0)
        for i in range(len(self.vehicles)):
            vehicle_problem(problem, self, i)
        if self.deconfliction.mode == "altitude":
            gap = self.deconfliction.vertical_separation_m
            alts = [altitude(problem, v) for v in self.vehicles]
            for j in range(len(alts)):
                for i in range(j):
                    if abs(alts[i] - alts[j]) < gap - 1e-9:
                        raise InvalidParameter(
                            f"fleet.vehicles[{j}].altitude_m",
                            f"{alts[j]:g} m is {abs(alts[i] - alts[j]):g} m from vehicles[{i}]'s {alts[i]:g} m; "
                            f"altitude bands must be at least vertical_separation_m = {gap:g} m apart")


def altitude(problem: Problem, v: FleetVehicle) -> float:
    return float(problem.altitude_m if v.altitude_m is None else v.altitude_m)


def takeoff_time_s(problem: Problem, spec: FleetSpec, i: int) -> float:
    """When vehicle i takes off, in seconds after the person was last seen."""
    base = problem.t_start_s if spec.takeoff_s is None else spec.takeoff_s
    return float(base) + float(spec.vehicles[i].takeoff_delay_s) + i * float(spec.deconfliction.stagger_s)


def vehicle_problem(problem: Problem, spec: FleetSpec, i: int) -> Problem:
    """The one-vehicle problem of vehicle i (module doc); raises InvalidParameter naming
    ``fleet.vehicles[i].<field>``."""
    v = spec.vehicles[i]
    p = f"fleet.vehicles[{i}]"
    if len(v.start_xy) != 2:
        raise InvalidParameter(f"{p}.start_xy", "must be a pair (x, y)")
    x, y = (_number(f"{p}.start_xy", c, -1e7, 1e7) for c in v.start_xy)
    h = _number(f"{p}.altitude_m", altitude(problem, v), 0.0, 500.0, low_ok=False)
    speed = problem.rho_max_m / problem.dt_s if v.speed_mps is None else v.speed_mps
    speed = _number(f"{p}.speed_mps", speed, 0.0, 100.0, low_ok=False)
    _number(f"{p}.takeoff_delay_s", v.takeoff_delay_s, 0.0, 24 * 3600.0)
    if not hasattr(v.vehicle, "autopilot"):
        raise InvalidParameter(f"{p}.vehicle", f"must be ArduCopter or PX4 parameters, got {type(v.vehicle).__name__}")
    t0 = takeoff_time_s(problem, spec, i) + takeoff_to_first_leg_s(v.vehicle, h)
    where = outside_by(x, y, problem.width_m, problem.height_m)
    if where:  # a fleet's vehicles take off inside the area (for now; one vehicle's plan may fly a transit in)
        raise InvalidParameter(f"{p}.start_xy", f"({x:.2f}, {y:.2f}) m lies {where} of the search area "
                                                f"[0, {problem.width_m:g}] x [0, {problem.height_m:g}] m")
    try:
        return problem.with_(start_xy=(x, y), altitude_m=h, camera=v.camera or problem.camera,
                             rho_max_m=speed * problem.dt_s, rho_min_m=min(problem.rho_min_m, speed * problem.dt_s),
                             t_start_s=t0)
    except InvalidParameter as exc:
        name = {"start_xy": "start_xy", "altitude_m": "altitude_m", "rho_max_m": "speed_mps",
                "t_start_s": "takeoff_delay_s"}.get(exc.field, exc.field)
        raise InvalidParameter(f"{p}.{name}", exc.reason) from None


# ------------------------------------------------------------------ (de)serialise
def spec_to_dict(spec: FleetSpec) -> dict:
    """JSON-ready form of a fleet spec (what the service stores in plans.spec)."""
    from ..flight.vehicle import vehicle_to_spec

    return {
        "vehicles": [{"name": v.name, "start_xy": [float(c) for c in v.start_xy], "altitude_m": v.altitude_m,
                      "speed_mps": v.speed_mps, "camera": None if v.camera is None else v.camera.to_dict(),
                      "vehicle": vehicle_to_spec(v.vehicle), "takeoff_delay_s": float(v.takeoff_delay_s)}
                     for v in spec.vehicles],
        "deconfliction": {"mode": spec.deconfliction.mode, "min_separation_m": spec.deconfliction.min_separation_m,
                          "vertical_separation_m": spec.deconfliction.vertical_separation_m,
                          "stagger_s": spec.deconfliction.stagger_s, "sample_s": spec.deconfliction.sample_s},
        "takeoff_s": spec.takeoff_s,
    }


def spec_from_dict(d: dict) -> FleetSpec:
    """The inverse of :func:`spec_to_dict`."""
    from ..flight.vehicle import vehicle_from_spec

    vehicles = []
    for v in d["vehicles"]:
        cam = v.get("camera")
        if cam is not None:
            cam = {k: val for k, val in cam.items() if k in Camera.__dataclass_fields__}
        vehicles.append(FleetVehicle(tuple(v["start_xy"]), v.get("altitude_m"), v.get("speed_mps"),
                                     None if cam is None else Camera(**cam),
                                     vehicle_from_spec(**v.get("vehicle", {})), float(v.get("takeoff_delay_s", 0.0)),
                                     v.get("name")))
    return FleetSpec(tuple(vehicles), Deconfliction(**d.get("deconfliction", {})), d.get("takeoff_s"))
