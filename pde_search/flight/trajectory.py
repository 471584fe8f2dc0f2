"""What a mission flies: the flight model's Python API.

Build a :class:`FlightPlan` (local metres: where the vehicle hovers at rest, the altitude,
then the legs), call :func:`predict` with the vehicle's parameters
(:class:`pde_search.flight.vehicle.ArduCopter` or :class:`~pde_search.flight.vehicle.PX4`)
and get a :class:`Trajectory`: position, heading and ground speed at any time from t0 (the
first waypoint becomes current) to the last waypoint's reached time, the reached time of
every waypoint and the duration. ``Trajectory.sample(times)`` is vectorised; it runs the
same compiled core (:func:`pde_search.flight.arducopter.fly` / :func:`pde_search.flight.px4.fly`)
that fast code calls directly with :func:`core_inputs`' arrays.

A :class:`Leg` is what one navigation waypoint and the commands before it tell the
autopilot:

- ``x_m, y_m``: the waypoint (NAV_WAYPOINT), local metres (x east, y north);
- ``speed_mps``: a DO_CHANGE_SPEED (ground speed) for this leg; ``None`` keeps the previous
  leg's speed (the first leg: the autopilot's default, WPNAV_SPEED / MPC_XY_CRUISE);
- ``hold_s``: the hold time at the waypoint (NAV_WAYPOINT param1; ArduPilot keeps whole
  seconds); a hold makes the vehicle stop there;
- ``yaw``: a :class:`YawCommand` (CONDITION_YAW) executed when the leg becomes current, i.e.
  when the previous waypoint completes: to an absolute heading (optionally at a rate and in
  a given direction) or by a relative angle (a sweep).

:meth:`Leg.hover_sweep` is a leg that stays at the previous waypoint and yaws through an
angle at a rate while it holds (a zero-length waypoint with a hold and a relative
CONDITION_YAW); its hold defaults to the sweep's duration from the autopilot's yaw limits
(:func:`sweep_duration_s`), rounded up to whole seconds.

Headings in this API are compass degrees (clockwise from north, as in the mission items);
:class:`Poses` gives both compass degrees and ``psi_rad`` (counter-clockwise from east, the
convention of :class:`pde_search.model.looks.Looks`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter
from ..geo import compass_deg, math_rad
from . import arducopter as _ac
from . import px4 as _px4
from .vehicle import PX4, ArduCopter, Vehicle

#: CONDITION_YAW direction (param3): 0 shortest, 1 clockwise, -1 counter-clockwise
DIRECTIONS = (-1, 0, 1)


def _finite(value, field_name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidParameter(field_name, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InvalidParameter(field_name, f"must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class YawCommand:
    """A CONDITION_YAW: to ``heading_deg`` (compass, absolute) or by ``sweep_deg``
    (relative, positive clockwise as the autopilots count), at ``rate_dps`` (deg/s; 0 = the
    autopilot's default slew rate, which also caps it). ``direction`` (absolute only):
    0 the short way, 1 clockwise, -1 counter-clockwise. Exactly one of heading_deg and
    sweep_deg is set."""

    heading_deg: float | None = None
    sweep_deg: float | None = None
    rate_dps: float = 0.0
    direction: int = 0

    def validate(self, prefix: str) -> None:
        if (self.heading_deg is None) == (self.sweep_deg is None):
            raise InvalidParameter(prefix, "set exactly one of heading_deg and sweep_deg")
        if self.heading_deg is not None:
            _finite(self.heading_deg, f"{prefix}.heading_deg")
        if self.sweep_deg is not None:
            v = _finite(self.sweep_deg, f"{prefix}.sweep_deg")
            if abs(v) > 3600.0:
                raise InvalidParameter(f"{prefix}.sweep_deg", f"must be within +-3600 degrees, got {v}")
        r = _finite(self.rate_dps, f"{prefix}.rate_dps")
        if r < 0 or r > 3600.0:
            raise InvalidParameter(f"{prefix}.rate_dps", f"must be in [0, 3600] deg/s (0 = default), got {r}")
        if self.direction not in DIRECTIONS or isinstance(self.direction, bool):
            raise InvalidParameter(f"{prefix}.direction", f"must be -1, 0 or 1, got {self.direction!r}")

    def core(self) -> tuple[int, float, float]:
        """(yaw_mode, yaw_arg rad, yaw_rate rad/s) of the compiled cores."""
        rate = math.radians(self.rate_dps)
        if self.sweep_deg is not None:
            return 2, -math.radians(self.sweep_deg), rate      # clockwise = psi decreasing
        mode = {0: 1, -1: 3, 1: 4}[self.direction]
        return mode, math_rad(self.heading_deg), rate


@dataclass(frozen=True)
class Leg:
    """One navigation waypoint and the commands before it (see the module doc)."""

    x_m: float
    y_m: float
    speed_mps: float | None = None
    hold_s: float = 0.0
    yaw: YawCommand | None = None

    @classmethod
    def hover_sweep(cls, x_m: float, y_m: float, sweep_deg: float, rate_dps: float = 0.0,
                    hold_s: float | None = None, vehicle: Vehicle | None = None) -> "Leg":
        """Hold at (x_m, y_m) (the previous waypoint) while yawing by ``sweep_deg``
        (clockwise positive) at ``rate_dps``; the hold defaults to the sweep's duration
        for ``vehicle`` (default ArduCopter) rounded up to whole seconds."""
        if hold_s is None:
            hold_s = float(math.ceil(sweep_duration_s(sweep_deg, rate_dps, vehicle) - 1e-9))
        return cls(x_m, y_m, None, hold_s, YawCommand(sweep_deg=sweep_deg, rate_dps=rate_dps))

    def validate(self, prefix: str) -> None:
        _finite(self.x_m, f"{prefix}.x_m")
        _finite(self.y_m, f"{prefix}.y_m")
        if abs(self.x_m) > 1e6 or abs(self.y_m) > 1e6:
            raise InvalidParameter(f"{prefix}.x_m", "waypoints must lie within 1000 km of the origin")
        if self.speed_mps is not None:
            v = _finite(self.speed_mps, f"{prefix}.speed_mps")
            if v <= 0:
                raise InvalidParameter(f"{prefix}.speed_mps", f"must be positive, got {v}")
            if v > 100.0:
                raise InvalidParameter(f"{prefix}.speed_mps", f"must be at most 100 m/s, got {v}")
        h = _finite(self.hold_s, f"{prefix}.hold_s")
        if h < 0 or h > 86400.0:
            raise InvalidParameter(f"{prefix}.hold_s", f"must be in [0, 86400] s, got {h}")
        if self.yaw is not None:
            self.yaw.validate(f"{prefix}.yaw")


@dataclass(frozen=True)
class FlightPlan:
    """A mission in local metres: the vehicle hovers at rest at (start_x_m, start_y_m),
    ``altitude_m`` above launch, facing ``start_heading_deg`` (compass; None = the first
    leg's direction, as the mission builder's takeoff yaw), then flies ``legs``."""

    start_x_m: float
    start_y_m: float
    altitude_m: float
    legs: tuple[Leg, ...] = field(default_factory=tuple)
    start_heading_deg: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "legs", tuple(self.legs))
        _finite(self.start_x_m, "start.x_m")
        _finite(self.start_y_m, "start.y_m")
        alt = _finite(self.altitude_m, "altitude_m")
        if alt <= 0 or alt > 10000.0:
            raise InvalidParameter("altitude_m", f"must be in (0, 10000] m, got {alt}")
        if self.start_heading_deg is not None:
            _finite(self.start_heading_deg, "start_heading_deg")
        if not self.legs:
            raise InvalidParameter("legs", "a flight plan needs at least one leg")
        for i, leg in enumerate(self.legs):
            if not isinstance(leg, Leg):
                raise InvalidParameter(f"legs[{i}]", f"must be a Leg, got {type(leg).__name__}")
            leg.validate(f"legs[{i}]")

    @classmethod
    def through(cls, points, altitude_m: float, speed_mps: float | None = None,
                start_heading_deg: float | None = None) -> "FlightPlan":
        """Plan flying through ``points`` [(x, y), ...] (the first is the start) at one speed."""
        pts = [(float(x), float(y)) for x, y in points]
        if len(pts) < 2:
            raise InvalidParameter("points", "need a start and at least one waypoint")
        legs = [Leg(x, y, speed_mps if i == 0 else None) for i, (x, y) in enumerate(pts[1:])]
        return cls(pts[0][0], pts[0][1], altitude_m, tuple(legs), start_heading_deg)

    @property
    def waypoints_xy(self) -> np.ndarray:
        """(n+1, 2): the start and the n waypoints (m)."""
        return np.array([(self.start_x_m, self.start_y_m)] + [(leg.x_m, leg.y_m) for leg in self.legs])

    def start_psi(self) -> float:
        """Heading at t0 (rad, CCW from east)."""
        if self.start_heading_deg is not None:
            return math_rad(self.start_heading_deg)
        x, y = self.start_x_m, self.start_y_m
        for leg in self.legs:
            dx, dy = leg.x_m - x, leg.y_m - y
            if dx * dx + dy * dy > 1e-12:
                return math.atan2(dy, dx)
            x, y = leg.x_m, leg.y_m
        return 0.0

    def path_length_m(self) -> float:
        w = self.waypoints_xy
        return float(np.hypot(*np.diff(w, axis=0).T).sum())


@dataclass(frozen=True)
class CoreInputs:
    """The arrays the compiled cores take (see :func:`pde_search.flight.arducopter.fly`)."""

    wx: np.ndarray
    wy: np.ndarray
    speed: np.ndarray
    hold: np.ndarray
    yaw_mode: np.ndarray
    yaw_arg: np.ndarray
    yaw_rate: np.ndarray
    psi0: float
    params: np.ndarray


def core_inputs(plan: FlightPlan, vehicle: Vehicle) -> CoreInputs:
    """Plain arrays of ``plan`` for the compiled core of ``vehicle``'s autopilot."""
    n = len(plan.legs)
    w = plan.waypoints_xy
    speed = np.zeros(n)
    hold = np.zeros(n)
    mode = np.zeros(n, dtype=np.int64)
    arg = np.zeros(n)
    rate = np.zeros(n)
    for i, leg in enumerate(plan.legs):
        speed[i] = leg.speed_mps if leg.speed_mps is not None else 0.0
        hold[i] = leg.hold_s
        if leg.yaw is not None:
            mode[i], arg[i], rate[i] = leg.yaw.core()
    return CoreInputs(np.ascontiguousarray(w[:, 0]), np.ascontiguousarray(w[:, 1]), speed, hold,
                      mode, arg, rate, float(plan.start_psi()), vehicle.to_array())


def core_for(vehicle: Vehicle):
    """The compiled ``fly`` of the vehicle's autopilot."""
    if isinstance(vehicle, ArduCopter):
        return _ac.fly
    if isinstance(vehicle, PX4):
        return _px4.fly
    raise InvalidParameter("vehicle", f"must be ArduCopter or PX4 parameters, got {type(vehicle).__name__}")


@dataclass(frozen=True)
class Poses:
    """Samples of a trajectory: time (s from t0), position (m), heading and ground speed."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    speed_mps: np.ndarray

    @property
    def heading_deg(self) -> np.ndarray:
        """Compass degrees in [0, 360), clockwise from north."""
        return np.mod(90.0 - np.degrees(self.psi_rad), 360.0)


@dataclass(frozen=True)
class Trajectory:
    """The predicted flight of ``plan`` by ``vehicle`` (see :func:`predict`)."""

    plan: FlightPlan
    vehicle: Vehicle
    reached_s: np.ndarray      # per leg: when the autopilot reports its waypoint reached (s)
    duration_s: float          # t0 to the last waypoint reached (s)
    inputs: CoreInputs = field(repr=False, compare=False, default=None)   # the core's arrays

    def sample(self, times) -> Poses:
        """Poses at ``times`` (s from t0; any order, any shape flattened; before 0 the
        vehicle is at the start, after the duration at the last waypoint)."""
        t = np.ascontiguousarray(np.asarray(times, dtype=float).ravel())
        if not np.all(np.isfinite(t)):
            raise InvalidParameter("times", "must be finite")
        inp = self.inputs if self.inputs is not None else core_inputs(self.plan, self.vehicle)
        m = t.shape[0]
        x, y, psi, spd = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
        reached = np.empty(len(self.plan.legs))
        core_for(self.vehicle)(inp.wx, inp.wy, inp.speed, inp.hold, inp.yaw_mode, inp.yaw_arg,
                               inp.yaw_rate, inp.psi0, inp.params, t, x, y, psi, spd, reached)
        return Poses(t, x, y, psi, spd)

    def at(self, t_s: float) -> tuple[float, float, float]:
        """(x_m, y_m, heading_deg compass) at one time."""
        p = self.sample([t_s])
        return float(p.x_m[0]), float(p.y_m[0]), float(p.heading_deg[0])

    def track(self, rate_hz: float = 10.0) -> Poses:
        """Samples every 1/rate_hz s from t0 to the duration (both included)."""
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
            raise InvalidParameter("rate_hz", f"must be in (0, 1000], got {rate_hz!r}")
        n = int(math.floor(self.duration_s * rate_hz + 1e-9))
        t = np.arange(n + 1) / rate_hz
        if t[-1] < self.duration_s - 1e-9:
            t = np.append(t, self.duration_s)
        return self.sample(t)


def predict(plan: FlightPlan, vehicle: Vehicle | None = None) -> Trajectory:
    """Predict how ``vehicle`` (default: ArduCopter with the logs' parameters) flies ``plan``."""
    if vehicle is None:
        vehicle = ArduCopter()
    if not isinstance(plan, FlightPlan):
        raise InvalidParameter("plan", f"must be a FlightPlan, got {type(plan).__name__}")
    if getattr(vehicle, "wind_speed_mps", 0.0) > 0.0:
        _check_legs_in_wind(plan, vehicle)
    inp = core_inputs(plan, vehicle)
    reached = np.empty(len(plan.legs))
    e = np.empty(0)
    duration = core_for(vehicle)(inp.wx, inp.wy, inp.speed, inp.hold, inp.yaw_mode, inp.yaw_arg,
                                 inp.yaw_rate, inp.psi0, inp.params, e, e.copy(), e.copy(),
                                 e.copy(), e.copy(), reached)
    return Trajectory(plan, vehicle, reached, float(duration), inp)


def _check_legs_in_wind(plan: FlightPlan, vehicle: Vehicle) -> None:
    """InvalidParameter naming ``wind.speed_mps`` if a leg of ``plan`` cannot be flown against the
    vehicle's wind (its airframe makes no headway along it)."""
    from .wind import ground_speed_limit_mps

    x, y = plan.start_x_m, plan.start_y_m
    for i, leg in enumerate(plan.legs):
        dx, dy = leg.x_m - x, leg.y_m - y
        x, y = leg.x_m, leg.y_m
        if dx * dx + dy * dy <= 0.0:
            continue
        course = compass_deg(math.atan2(dy, dx))
        if ground_speed_limit_mps(vehicle, course) < _ac.MIN_WIND_GROUND_SPEED:
            raise InvalidParameter("wind.speed_mps", f"leg {i} (course {course:.0f} deg) cannot be flown against a "
                                   f"{vehicle.wind_speed_mps:g} m/s wind from {vehicle.wind_from_deg:g} deg: the "
                                   "airframe makes no headway along it")


def sweep_duration_s(sweep_deg: float, rate_dps: float = 0.0, vehicle: Vehicle | None = None) -> float:
    """Seconds a CONDITION_YAW sweep by ``sweep_deg`` at ``rate_dps`` takes (0 = the
    autopilot's default rate), from the autopilot's yaw rate and acceleration limits: the
    yaw target slews at the rate; the attitude controller follows it, reaching the rate with
    the yaw acceleration limit and settling on the end heading."""
    if vehicle is None:
        vehicle = ArduCopter()
    sweep = abs(_finite(sweep_deg, "sweep_deg"))
    rate = _finite(rate_dps, "rate_dps")
    if isinstance(vehicle, ArduCopter):
        rmax = vehicle.ATC_SLEW_YAW / 100.0
        amax = vehicle.ATC_ACCEL_Y_MAX / 100.0
    else:
        rmax = vehicle.MPC_YAWRAUTO_MAX
        amax = vehicle.MPC_YAWRAUTO_ACC
    r = min(rate, rmax) if rate > 0 else rmax
    ramp = r / amax if amax > 0 else 0.0
    return sweep / r + ramp
