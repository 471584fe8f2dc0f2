"""Autopilot parameters that shape a flight, with the autopilots' own names and units.

:class:`ArduCopter` and :class:`PX4` are frozen dataclasses. Field names are the
autopilot parameter names (ArduPilot: ``WPNAV_SPEED`` in cm/s, ``WPNAV_ACCEL`` in cm/s^2,
``WPNAV_JERK`` in m/s^3, ``WPNAV_RADIUS`` in cm, ``ATC_SLEW_YAW`` in cdeg/s,
``ATC_ACCEL_Y_MAX`` in cdeg/s^2, ...; PX4: ``MPC_XY_CRUISE`` in m/s, ``NAV_ACC_RAD`` in m,
``MPC_YAWRAUTO_MAX`` in deg/s, ...), so values copied from a ground station or a parameter
file go in unchanged. Lower-case fields are the flight model's own constants (not autopilot
parameters), fitted to the ArduCopter 4.7 SITL logs; each says where its value comes from.

Every field is settable; construction validates all of them and raises
:class:`pde_search.errors.InvalidParameter` with the field named ``vehicle.<NAME>`` for a
zero, negative, non-finite or absurd value (the accepted range is in :data:`RANGES`).

``to_array()`` converts to the float64 vector (SI units: m, s, rad) that the compiled flight
model cores take (:mod:`pde_search.flight.arducopter`, :mod:`pde_search.flight.px4`).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from ..errors import InvalidParameter
from . import arducopter as _ac
from . import px4 as _px4

GRAVITY_MSS = 9.80665


def _check(obj, ranges: dict[str, tuple[float, float, bool]]) -> None:
    """Raise InvalidParameter for the first field outside its range.

    ``ranges[name] = (low, high, zero_ok)``: valid values are low < v <= high (low <= v
    when ``zero_ok`` and v == 0 is the documented "disabled" value).
    """
    for f in fields(obj):
        name = f.name
        if name not in ranges:
            continue
        value = getattr(obj, name)
        field = f"vehicle.{name}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameter(field, f"must be a number, got {value!r}")
        if not math.isfinite(value):
            raise InvalidParameter(field, f"must be a finite number, got {value!r}")
        low, high, zero_ok = ranges[name]
        if value == 0 and zero_ok:
            continue
        if value < 0:
            raise InvalidParameter(field, f"must not be negative, got {value}")
        if value == 0:
            raise InvalidParameter(field, "must be positive, got 0")
        if value <= low or value > high:
            raise InvalidParameter(field, f"must be in ({low}, {high}], got {value}")


#: ArduCopter ranges: (low, high, zero allowed as "disabled/default"). Wider than the
#: parameters' documented ranges (so every real configuration passes) but they reject
#: values no multicopter flies with (a 100 m/s waypoint speed, a 1 km waypoint radius).
ARDUCOPTER_RANGES: dict[str, tuple[float, float, bool]] = {
    "WPNAV_SPEED": (0.0, 5000.0, False),       # cm/s
    "WPNAV_ACCEL": (0.0, 2000.0, False),       # cm/s^2
    "WPNAV_ACCEL_C": (0.0, 4000.0, True),      # cm/s^2, 0 = 2 x WPNAV_ACCEL
    "WPNAV_JERK": (0.0, 50.0, False),          # m/s^3
    "WPNAV_RADIUS": (0.0, 10000.0, False),     # cm
    "ATC_SLEW_YAW": (0.0, 36000.0, False),     # cdeg/s
    "ATC_ACCEL_Y_MAX": (0.0, 180000.0, True),  # cdeg/s^2, 0 = no limit
    "ATC_INPUT_TC": (0.0, 2.0, False),         # s
    "ATC_ACCEL_R_MAX": (0.0, 360000.0, True),  # cdeg/s^2, 0 = no limit
    "ATC_ACCEL_P_MAX": (0.0, 360000.0, True),  # cdeg/s^2, 0 = no limit
    "ATC_RATE_R_MAX": (0.0, 1080.0, True),     # deg/s, 0 = no limit
    "ATC_RATE_P_MAX": (0.0, 1080.0, True),     # deg/s, 0 = no limit
    "PSC_JERK_XY": (0.0, 100.0, False),        # m/s^3
    "start_latency_s": (0.0, 10.0, True),
    "tracking_lag_s": (0.0, 5.0, True),
    "max_ground_speed_mps": (0.0, 100.0, False),
    "yaw_step_s": (0.0, 0.5, False),
    "yaw_track_fraction": (0.0, 1.0, True),
    "drag_linear_fraction": (0.0, 1.0, True),
    "wind_speed_mps": (0.0, 50.0, True),
    "wind_from_deg": (0.0, 360.0, True),   # [0, 360): 360 refused in __post_init__
    "gust_mps": (0.0, 50.0, True),
}


@dataclass(frozen=True)
class ArduCopter:
    """ArduCopter 4.x parameters of waypoint navigation and yaw (defaults: the values the
    ArduCopter 4.7 SITL logs in ``../shared/flight-logs`` report, which are the copter
    defaults; parameters the logs do not report take ArduCopter's documented default).
    """

    #: default horizontal speed (cm/s); a DO_CHANGE_SPEED overrides it per leg
    WPNAV_SPEED: float = 1000.0
    #: horizontal acceleration of the waypoint S-curves (cm/s^2)
    WPNAV_ACCEL: float = 250.0
    #: cornering acceleration limit (cm/s^2); 0 = 2 x WPNAV_ACCEL
    WPNAV_ACCEL_C: float = 0.0
    #: horizontal jerk of the waypoint S-curves (m/s^3)
    WPNAV_JERK: float = 1.0
    #: waypoint radius (cm): a corner's midpoint stays within it
    WPNAV_RADIUS: float = 200.0
    #: 0 hold heading, 1 face next waypoint, 2 same except RTL, 3 look ahead (velocity)
    WP_YAW_BEHAVIOR: int = 2
    #: yaw slew rate limit (cdeg/s)
    ATC_SLEW_YAW: float = 6000.0
    #: yaw acceleration limit (cdeg/s^2); 0 = no limit
    ATC_ACCEL_Y_MAX: float = 27000.0
    #: attitude input time constant (s); not in the logs, ArduCopter default 0.15. Sets the
    #: S-curve snap (jerk time = 2 ATC_INPUT_TC) and the yaw shaping gain 1/ATC_INPUT_TC.
    ATC_INPUT_TC: float = 0.15
    #: roll / pitch acceleration limits (cdeg/s^2), cap the S-curve snap; ArduCopter default
    ATC_ACCEL_R_MAX: float = 110000.0
    ATC_ACCEL_P_MAX: float = 110000.0
    #: roll / pitch rate limits (deg/s), cap the S-curve jerk; 0 = none (ArduCopter default)
    ATC_RATE_R_MAX: float = 0.0
    ATC_RATE_P_MAX: float = 0.0
    #: position controller jerk (m/s^3); read for completeness, it only shapes speed
    #: changes in the middle of a leg, which the model plans per leg (not used)
    PSC_JERK_XY: float = 5.0
    #: model constant: seconds from the first waypoint becoming current to the S-curve's
    #: effective start. Fitted on the 15 SITL logs (the mean offset of the autopilot's
    #: waypoint-reached events from the model's, 0.26-0.5 s; it grows with speed because the
    #: vehicle lags the target while it accelerates from rest and AC_WPNav then slows the
    #: target down; see bench/results/flight_model.md).
    start_latency_s: float = 0.45
    #: model constant: the vehicle's position is the target's ``tracking_lag_s`` earlier
    #: (AC_PosControl follows with feed-forward). Fitted: with start_latency_s fixed by the
    #: reached events, 0.1 s minimises the mean position RMS over the 15 logs.
    tracking_lag_s: float = 0.1
    #: model constant: the fastest the airframe flies through the air (m/s): where its drag
    #: takes all the lean the limit (ATC_ANGLE_MAX, 30 degrees by default) allows; in calm air
    #: its top ground speed. Fitted: asked for 15 m/s (straight_150m_15mps) the SITL quad never
    #: exceeded 10 m/s, and into a 4 / 8 m/s wind it made good 6 / 2 m/s (the issue's wind
    #: flights): a drag limit on the air speed, not WPNAV_SPEED acting as a cap.
    max_ground_speed_mps: float = 10.0
    #: model constant: integration step (s) of the yaw follower. 0.2 s keeps the headings
    #: within 5 degrees of a 400 Hz integration on all 15 logs (and the errors against the
    #: logs unchanged) at a quarter of the cost of 0.05 s; see bench/results/flight_model.md
    yaw_step_s: float = 0.2
    #: model constant: a corner whose turn rate at its midpoint stays below this fraction
    #: of ATC_SLEW_YAW (and whose yaw acceleration is well within ATC_ACCEL_Y_MAX) is
    #: tracked exactly by the feed-forward yaw control: the heading is the target's, with
    #: no integration (0 = always integrate). Matches a 400 Hz integration within 0.01 deg.
    yaw_track_fraction: float = 0.95
    #: model constant (wind): the share of the airframe's drag at its top air speed that grows
    #: linearly with the air speed (rotor and momentum drag); the rest grows with its square, per
    #: body axis (ArduPilot's SITL multicopter has both). It sets what the vehicle makes good
    #: across a wind (pde_search.flight.wind). Fitted: 0.6 flies the 150 m leg across an 8 m/s
    #: wind in the 26.2 s the SITL vehicle took (0 gives 23.9 s, 1 gives 30.7 s).
    drag_linear_fraction: float = 0.6
    #: flight condition, not a parameter: the steady wind at the flight altitude (m/s; 0 =
    #: calm), the compass direction it blows from (degrees in [0, 360), 90 = from the east) and a
    #: gust margin (m/s) that counts only in the check that the vehicle can make headway
    #: (pde_search.flight.wind.with_wind / check_wind), not in the predicted flight
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    gust_mps: float = 0.0

    def __post_init__(self):
        _check(self, ARDUCOPTER_RANGES)
        if self.wind_from_deg >= 360.0:
            raise InvalidParameter("vehicle.wind_from_deg",
                                   f"must be in [0, 360) compass degrees, got {self.wind_from_deg}")
        if self.WP_YAW_BEHAVIOR not in (0, 1, 2, 3) or isinstance(self.WP_YAW_BEHAVIOR, bool):
            raise InvalidParameter("vehicle.WP_YAW_BEHAVIOR",
                                   f"must be 0, 1, 2 or 3, got {self.WP_YAW_BEHAVIOR!r}")

    autopilot = "ardupilot"

    @classmethod
    def from_params(cls, params: dict | None, **overrides) -> "ArduCopter":
        """From a parameter dict (e.g. a log's ``autopilot_params``): known names are used,
        unknown names and ``None`` values ignored; ``overrides`` win."""
        known = {f.name for f in fields(cls)}
        kw = {}
        for name, value in (params or {}).items():
            if name in known and value is not None:
                kw[name] = int(value) if name == "WP_YAW_BEHAVIOR" and float(value).is_integer() else value
        kw.update(overrides)
        return cls(**kw)

    def replace(self, **changes) -> "ArduCopter":
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def speed_mps(self) -> float:
        return self.WPNAV_SPEED / 100.0

    @property
    def radius_m(self) -> float:
        return self.WPNAV_RADIUS / 100.0

    def scurve_jerk_snap(self) -> tuple[float, float]:
        """(jerk m/s^3, snap m/s^4) of the leg S-curves, as AC_WPNav derives them: the jerk
        is WPNAV_JERK capped by roll/pitch rate x g; the snap is jerk pi / (2 ATC_INPUT_TC)
        capped by roll/pitch acceleration x g, then halved."""
        jerk = float(self.WPNAV_JERK)
        rate_caps = [math.radians(r) * GRAVITY_MSS for r in (self.ATC_RATE_R_MAX, self.ATC_RATE_P_MAX) if r > 0]
        if rate_caps:
            jerk = min(jerk, *rate_caps)
        snap = jerk * math.pi / (2.0 * max(self.ATC_INPUT_TC, 0.1))
        accel_caps = [math.radians(a / 100.0) * GRAVITY_MSS
                      for a in (self.ATC_ACCEL_R_MAX, self.ATC_ACCEL_P_MAX) if a > 0]
        if accel_caps:
            snap = min(snap, *accel_caps)
        return jerk, 0.5 * snap

    def to_array(self) -> np.ndarray:
        """The float64 parameter vector of :func:`pde_search.flight.arducopter.fly` (SI)."""
        p = np.zeros(_ac.N_PARAMS)
        jerk, snap = self.scurve_jerk_snap()
        accel = self.WPNAV_ACCEL / 100.0
        p[_ac.K_SPEED] = self.WPNAV_SPEED / 100.0
        p[_ac.K_ACCEL] = accel
        p[_ac.K_ACCEL_C] = self.WPNAV_ACCEL_C / 100.0 if self.WPNAV_ACCEL_C > 0 else 2.0 * accel
        p[_ac.K_JERK] = jerk
        p[_ac.K_SNAP] = snap
        p[_ac.K_RADIUS] = self.WPNAV_RADIUS / 100.0
        p[_ac.K_YAW_BEHAVIOR] = float(self.WP_YAW_BEHAVIOR)
        p[_ac.K_YAW_RATE] = math.radians(self.ATC_SLEW_YAW / 100.0)
        p[_ac.K_YAW_ACCEL] = math.radians(self.ATC_ACCEL_Y_MAX / 100.0)
        p[_ac.K_YAW_TC] = self.ATC_INPUT_TC
        p[_ac.K_START_LATENCY] = self.start_latency_s
        p[_ac.K_LAG] = self.tracking_lag_s
        p[_ac.K_VMAX] = self.max_ground_speed_mps
        p[_ac.K_YAW_STEP] = self.yaw_step_s
        p[_ac.K_TRACK] = self.yaw_track_fraction
        if self.wind_speed_mps > 0.0:  # the air's velocity over the ground (east, north)
            a = math.radians(self.wind_from_deg)
            p[_ac.K_WIND_X] = -self.wind_speed_mps * math.sin(a)
            p[_ac.K_WIND_Y] = -self.wind_speed_mps * math.cos(a)
        p[_ac.K_DRAG_LIN] = self.drag_linear_fraction
        return p


PX4_RANGES: dict[str, tuple[float, float, bool]] = {
    "MPC_XY_CRUISE": (0.0, 50.0, False),       # m/s
    "MPC_XY_VEL_MAX": (0.0, 50.0, False),      # m/s
    "MPC_ACC_HOR": (0.0, 20.0, False),         # m/s^2
    "MPC_JERK_AUTO": (0.0, 100.0, False),      # m/s^3
    "MPC_XY_TRAJ_P": (0.0, 1.0, False),        # -
    "NAV_ACC_RAD": (0.0, 200.0, False),        # m
    "MPC_YAWRAUTO_MAX": (0.0, 360.0, False),   # deg/s
    "MPC_YAWRAUTO_ACC": (0.0, 1000.0, False),  # deg/s^2
    "MIS_YAW_ERR": (0.0, 90.0, False),         # deg
    "start_latency_s": (0.0, 10.0, True),
    "yaw_step_s": (0.0, 0.5, False),
}


@dataclass(frozen=True)
class PX4:
    """PX4 multicopter mission parameters (defaults: PX4's documented defaults,
    ``mc_pos_control`` / ``navigator`` parameter files). The PX4 model is NOT validated
    against flights: no PX4 logs exist here."""

    #: cruise speed in missions (m/s) unless a DO_CHANGE_SPEED sets one
    MPC_XY_CRUISE: float = 5.0
    #: hard cap on horizontal speed (m/s): a mission speed above it is flown at it
    MPC_XY_VEL_MAX: float = 12.0
    #: horizontal acceleration (m/s^2)
    MPC_ACC_HOR: float = 3.0
    #: jerk in autonomous modes (m/s^3)
    MPC_JERK_AUTO: float = 4.0
    #: gain on the cornering acceleration: turn speed sqrt(P a r tan(alpha/2))
    MPC_XY_TRAJ_P: float = 0.5
    #: waypoint acceptance radius (m): a waypoint is reached inside it
    NAV_ACC_RAD: float = 10.0
    #: yaw rate in autonomous modes (deg/s)
    MPC_YAWRAUTO_MAX: float = 60.0
    #: yaw acceleration in autonomous modes (deg/s^2)
    MPC_YAWRAUTO_ACC: float = 20.0
    #: a waypoint with a heading counts as reached only once the yaw error is below it (deg)
    MIS_YAW_ERR: float = 12.0
    #: model constant: seconds from mission start to the first leg's start (unknown: 0)
    start_latency_s: float = 0.0
    #: model constant: yaw follower integration step (s)
    yaw_step_s: float = 0.05

    autopilot = "px4"

    def __post_init__(self):
        _check(self, PX4_RANGES)

    @classmethod
    def from_params(cls, params: dict | None, **overrides) -> "PX4":
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in (params or {}).items() if k in known and v is not None}
        kw.update(overrides)
        return cls(**kw)

    def replace(self, **changes) -> "PX4":
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def speed_mps(self) -> float:
        return min(self.MPC_XY_CRUISE, self.MPC_XY_VEL_MAX)

    @property
    def radius_m(self) -> float:
        return self.NAV_ACC_RAD

    def to_array(self) -> np.ndarray:
        """The float64 parameter vector of :func:`pde_search.flight.px4.fly` (SI)."""
        p = np.zeros(_px4.N_PARAMS)
        p[_px4.K_CRUISE] = self.MPC_XY_CRUISE
        p[_px4.K_VEL_MAX] = self.MPC_XY_VEL_MAX
        p[_px4.K_ACCEL] = self.MPC_ACC_HOR
        p[_px4.K_JERK] = self.MPC_JERK_AUTO
        p[_px4.K_TRAJ_P] = self.MPC_XY_TRAJ_P
        p[_px4.K_RADIUS] = self.NAV_ACC_RAD
        p[_px4.K_YAW_RATE] = math.radians(self.MPC_YAWRAUTO_MAX)
        p[_px4.K_YAW_ACCEL] = math.radians(self.MPC_YAWRAUTO_ACC)
        p[_px4.K_YAW_ERR] = math.radians(self.MIS_YAW_ERR)
        p[_px4.K_START_LATENCY] = self.start_latency_s
        p[_px4.K_YAW_STEP] = self.yaw_step_s
        return p


Vehicle = ArduCopter | PX4


def default_vehicle(autopilot: str) -> Vehicle:
    """Default parameters of ``"ardupilot"`` (ArduCopter) or ``"px4"``."""
    if autopilot in ("ardupilot", "arducopter"):
        return ArduCopter()
    if autopilot == "px4":
        return PX4()
    raise InvalidParameter("vehicle.autopilot", f"must be 'ardupilot' or 'px4', got {autopilot!r}")


def vehicle_from_spec(autopilot: str = "ardupilot", params: dict | None = None, *, strict: bool = True) -> Vehicle:
    """The vehicle of a request: its autopilot (``ardupilot`` or ``px4``) with ``params``
    (parameter name -> value, in the autopilot's own units, e.g. ``{"WPNAV_SPEED": 800}``)
    over the defaults. strict: an unknown parameter name is an error (a misspelt name is
    never silently ignored). Raises InvalidParameter naming ``vehicle.autopilot`` or
    ``vehicle.params.<NAME>``."""
    base = default_vehicle(autopilot)
    cls = type(base)
    known = {f.name for f in fields(cls)}
    params = dict(params or {})
    for name, value in params.items():
        if name not in known:
            if strict:
                raise InvalidParameter(f"vehicle.params.{name}",
                                       f"unknown {autopilot} parameter; known: {', '.join(sorted(known))}")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameter(f"vehicle.params.{name}", f"must be a number, got {value!r}")
    try:
        return cls.from_params(params)
    except InvalidParameter as exc:  # vehicle.NAME -> vehicle.params.NAME
        name = exc.field.split(".", 1)[-1]
        raise InvalidParameter(f"vehicle.params.{name}", exc.reason) from None


def vehicle_to_spec(vehicle: Vehicle) -> dict:
    """``{"autopilot", "params"}``: what :func:`vehicle_from_spec` reads back."""
    return {"autopilot": vehicle.autopilot, "params": vehicle.to_dict()}
