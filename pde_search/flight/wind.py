"""Flying in wind: the ground speed a multicopter makes good, and the wind a plan is made for.

Conventions (the request's ``wind``, the CLI's ``--wind-speed/--wind-from/--gust``, the vehicle's
``wind_speed_mps``, ``wind_from_deg``, ``gust_mps``): the wind's speed (m/s) at the flight altitude
and the compass direction it blows FROM (degrees clockwise from north, in [0, 360): 90 = a wind
from the east, blowing west), steady and the same at every height; calm (0 m/s) by default. A
gust (``gust_mps``, default 0) is a margin: it counts in the check that the vehicle can make
headway (:func:`check_wind`), not in the predicted path.

The model (ArduCopter, :func:`pde_search.flight.arducopter.wind_ground_speed`; parameters of
:class:`pde_search.flight.vehicle.ArduCopter`):

- ground velocity = air velocity + wind. AC_WPNav's speed (WPNAV_SPEED / DO_CHANGE_SPEED) is a
  ground speed, held while the airframe can hold it; the heading follows the ground track
  (WP_YAW_BEHAVIOR 2, and 1 and 3: the direction of the position target's, resp. the vehicle's,
  ground velocity), so the nose points along the leg and the vehicle crabs: its air velocity is
  ``crab`` degrees off its nose, and the camera still faces the track.
- the airframe's drag, per body axis (along the nose x, across it y), as a share of the largest
  horizontal force the lean-angle limit (ATC_ANGLE_MAX, 30 degrees by default) leaves against it:
  ``g(a) = (1 - f) (a / V)|a / V| + f (a / V)`` for an air speed ``a`` along that axis, with V =
  ``max_ground_speed_mps`` (the calm top speed the lean limit allows: 10 m/s for the SITL quad) and
  f = ``drag_linear_fraction`` (the share of that drag at V that grows linearly with air speed,
  rotor/momentum drag; the rest is quadratic, as ArduPilot's SITL multicopter model has both). The
  vehicle can hold a ground speed v along a leg while ``g(v - w_along)^2 + g(w_cross)^2 <= 1``
  (w_along: the wind's component along the leg, + behind; w_cross: across it), so the leg is
  flown at ``min(commanded, w_along + V g^-1(sqrt(1 - g(w_cross)^2)))``: ``V - w`` straight into a
  wind, the commanded speed with it (up to ``V + w``), in between across it. A wind across the leg
  with ``g(w_cross) >= 1``, or a head wind of at least V, cannot be flown against at all.
- every other rule is the calm model's (:mod:`pde_search.flight.arducopter`): each leg is
  ArduPilot's S-curve at that speed (WPNAV_ACCEL, WPNAV_JERK, the corner rules), the vehicle
  follows its target ``tracking_lag_s`` behind. AC_WPNav plans the S-curve at the commanded speed
  and, when the vehicle cannot keep up, slows the S-curve's time (the track time scaling) so that
  the target moves as fast as the vehicle does; an S-curve at the achievable speed is the same
  flight up to the shape of the speed changes (checked against the table below).
- calm air (wind 0) takes exactly the calm code path: the predictions are bit-for-bit those of the
  calm model (tests/flight/test_wind.py holds a snapshot).

Fitted: ``drag_linear_fraction`` = 0.6 to the 150 m leg flown across an 8 m/s wind (26.2 s flown;
f = 0 gives 23.9 s, f = 1 30.7 s); V stays the calm logs' 10 m/s, which the head-wind flights
confirm (into 4 and 8 m/s the SITL vehicle made good 6 and 2 m/s).
:data:`pde_search.flight.wind_flights.SITL_WIND_FLIGHTS` are the flights the model is checked
against (bench/flight_model.py, tests/flight/test_wind.py).

Not modelled: the position controller's transient errors in wind (a corner flown downwind
overshoots by the distance the vehicle needs to absorb the change of drag: no wind log here
measures it; the times above are within 10 % without it), acceleration limited by the lean
left after the drag (the flights with the wind behind take the calm time, so the S-curve's
WPNAV_ACCEL stands), wind changing with height or time, gusts in the path. PX4: no wind model
(the PX4 model itself is unvalidated); a PX4 plan in wind is refused (:func:`with_wind`).
"""
from __future__ import annotations

import math

from ..errors import InvalidParameter
from ..geo import compass_deg
from . import arducopter as _ac

#: into the wind (plus its gust) the vehicle must make good at least this ground speed (m/s), else
#: the wind is refused: its legs into the wind would crawl and it might not get back
MIN_HEADWAY_MPS = 1.0


def wind_vector(speed_mps: float, from_deg: float) -> tuple[float, float]:
    """(east, north) velocity of the air over the ground (m/s) of a wind of ``speed_mps`` blowing
    from the compass direction ``from_deg``."""
    a = math.radians(from_deg)
    return -speed_mps * math.sin(a), -speed_mps * math.cos(a)


def _vehicle_wind(vehicle, extra_mps: float = 0.0) -> tuple[float, float]:
    speed = float(getattr(vehicle, "wind_speed_mps", 0.0)) + extra_mps
    return wind_vector(speed, float(getattr(vehicle, "wind_from_deg", 0.0)))


def ground_speed_limit_mps(vehicle, track_deg: float, *, with_gust: bool = False) -> float:
    """The fastest ground speed (m/s) ``vehicle`` holds along the compass course ``track_deg`` in
    its wind (with its gust added to the wind when ``with_gust``); <= 0: it cannot fly that leg."""
    if getattr(vehicle, "autopilot", None) != "ardupilot":
        raise InvalidParameter("vehicle.autopilot", "the wind model is ArduCopter's")
    wx, wy = _vehicle_wind(vehicle, float(vehicle.gust_mps) if with_gust else 0.0)
    a = math.radians(90.0 - track_deg)
    return float(_ac.wind_ground_speed(math.cos(a), math.sin(a), wx, wy, float(vehicle.max_ground_speed_mps),
                                       float(vehicle.drag_linear_fraction)))


def crab_deg(vehicle, track_deg: float, ground_speed_mps: float) -> float:
    """Angle (degrees, + to the right of the nose) between the nose (on the ground track) and the
    air velocity when flying ``track_deg`` at ``ground_speed_mps`` in the vehicle's wind."""
    wx, wy = _vehicle_wind(vehicle)
    a = math.radians(90.0 - track_deg)
    ux, uy = math.cos(a), math.sin(a)
    along = ground_speed_mps - (ux * wx + uy * wy)
    across = -(ux * wy - uy * wx)  # air velocity to the left of the track is + in math terms
    if abs(along) < 1e-12 and abs(across) < 1e-12:
        return 0.0
    return -math.degrees(math.atan2(across, along))


def headway_mps(vehicle) -> float:
    """Ground speed (m/s) the vehicle makes good straight into its wind plus gust (the worst
    course: V - (wind + gust))."""
    if float(getattr(vehicle, "wind_speed_mps", 0.0)) + float(getattr(vehicle, "gust_mps", 0.0)) <= 0.0:
        return float(vehicle.max_ground_speed_mps) if hasattr(vehicle, "max_ground_speed_mps") else math.inf
    return ground_speed_limit_mps(vehicle, float(vehicle.wind_from_deg), with_gust=True)


def check_wind(vehicle, min_ground_speed_mps: float = MIN_HEADWAY_MPS) -> None:
    """Raise InvalidParameter naming ``wind.speed_mps`` (or ``wind.gust_mps``) when the vehicle
    cannot make ``min_ground_speed_mps`` good straight into its wind plus gust: some leg the plan
    needs (into the wind, the way back) would not be flown within the airframe's limits."""
    speed = float(getattr(vehicle, "wind_speed_mps", 0.0))
    gust = float(getattr(vehicle, "gust_mps", 0.0))
    if speed + gust <= 0.0:
        return
    if vehicle.autopilot != "ardupilot":
        raise InvalidParameter("wind", "the PX4 flight model is for calm air only (and unvalidated): plan a "
                                       "PX4 vehicle without wind, or use ardupilot")
    v = headway_mps(vehicle)
    need = max(float(min_ground_speed_mps), MIN_HEADWAY_MPS)
    if v < need:
        field = "wind.gust_mps" if gust > 0 and ground_speed_limit_mps(vehicle, vehicle.wind_from_deg) >= need \
            else "wind.speed_mps"
        raise InvalidParameter(field, f"a {speed:g} m/s wind (gusts +{gust:g} m/s) is more than the vehicle can fly "
                                      f"against: straight into it it makes good {max(v, 0.0):.2f} m/s, less than the "
                                      f"{need:g} m/s its legs need (its top air speed is "
                                      f"{float(vehicle.max_ground_speed_mps):g} m/s, max_ground_speed_mps)")


def with_wind(vehicle, speed_mps: float = 0.0, from_deg: float = 0.0, gust_mps: float = 0.0, *,
              min_ground_speed_mps: float = MIN_HEADWAY_MPS):
    """``vehicle`` flying in the wind (see the module doc for the conventions), checked: a bad value
    raises InvalidParameter naming ``wind.speed_mps`` / ``wind.from_deg`` / ``wind.gust_mps``, a wind
    the vehicle cannot make ``min_ground_speed_mps`` against names ``wind.speed_mps``; a PX4 vehicle
    in wind names ``wind`` (its model is calm-air only). Calm (0, 0) makes an ArduCopter calm."""
    for name, value in (("speed_mps", speed_mps), ("from_deg", from_deg), ("gust_mps", gust_mps)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InvalidParameter(f"wind.{name}", f"must be a finite number, got {value!r}")
    if speed_mps < 0:
        raise InvalidParameter("wind.speed_mps", f"must not be negative, got {speed_mps}")
    if gust_mps < 0:
        raise InvalidParameter("wind.gust_mps", f"must not be negative, got {gust_mps}")
    if not 0.0 <= from_deg < 360.0:
        raise InvalidParameter("wind.from_deg", f"must be in [0, 360) compass degrees (where the wind blows from), "
                                                f"got {from_deg}")
    if vehicle.autopilot != "ardupilot":
        if speed_mps == 0 and gust_mps == 0:
            return vehicle
        raise InvalidParameter("wind", "the PX4 flight model is for calm air only (and unvalidated): plan a "
                                       "PX4 vehicle without wind, or use ardupilot")
    try:
        out = vehicle.replace(wind_speed_mps=float(speed_mps), wind_from_deg=float(from_deg), gust_mps=float(gust_mps))
    except InvalidParameter as exc:  # the vehicle's own range check (e.g. above 50 m/s)
        raise InvalidParameter(exc.field.replace("vehicle.wind_", "wind.").replace("vehicle.", "wind."),
                               exc.reason) from None
    check_wind(out, min_ground_speed_mps)
    return out


def is_calm(vehicle) -> bool:
    return float(getattr(vehicle, "wind_speed_mps", 0.0)) == 0.0


def wind_report(vehicle, plan) -> dict:
    """What a plan reports about its wind: the wind it was made for (speed, from, gust, the
    conventions) and, per leg of ``plan`` (a FlightPlan), its course, commanded speed, the ground
    speed the model flies it at and the crab angle; ``None`` entries for hovers."""
    calm = is_calm(vehicle)
    doc = {
        "speed_mps": float(getattr(vehicle, "wind_speed_mps", 0.0)),
        "from_deg": float(getattr(vehicle, "wind_from_deg", 0.0)),
        "gust_mps": float(getattr(vehicle, "gust_mps", 0.0)),
        "convention": "steady wind at the flight altitude; from_deg: compass degrees it blows from",
        "modelled": vehicle.autopilot == "ardupilot",
    }
    legs = []
    x, y = plan.start_x_m, plan.start_y_m
    cur = vehicle.speed_mps
    for leg in plan.legs:
        if leg.speed_mps is not None:
            cur = float(leg.speed_mps)
        dx, dy = leg.x_m - x, leg.y_m - y
        x, y = leg.x_m, leg.y_m
        if math.hypot(dx, dy) <= 0.0:
            legs.append({"course_deg": None, "commanded_mps": cur, "ground_speed_mps": None, "crab_deg": None})
            continue
        course = compass_deg(math.atan2(dy, dx))
        if vehicle.autopilot != "ardupilot":
            legs.append({"course_deg": course, "commanded_mps": cur, "ground_speed_mps": min(cur, vehicle.speed_mps),
                         "crab_deg": 0.0})
            continue
        v = min(cur, float(vehicle.max_ground_speed_mps)) if calm else \
            min(cur, max(ground_speed_limit_mps(vehicle, course), _ac.MIN_WIND_GROUND_SPEED))
        legs.append({"course_deg": round(course, 6), "commanded_mps": cur, "ground_speed_mps": v,
                     "crab_deg": round(crab_deg(vehicle, course, v), 3)})
    doc["legs"] = legs
    return doc


def vehicle_report(vehicle) -> dict:
    """A plan's ``vehicle``: its autopilot and parameters, and whether that autopilot's flight model
    is checked against flights (``validated``; PX4's is not: modelled from its documentation only,
    so a PX4 plan's flown J is the model's, unchecked)."""
    validated = vehicle.autopilot == "ardupilot"
    return {"autopilot": vehicle.autopilot, "params": vehicle.to_dict(), "validated": validated,
            "validation": ("ArduCopter 4.7 SITL flights: 15 calm logs (bench/results/flight_model.md) and the wind "
                           "flights' times (pde_search.flight.wind_flights.SITL_WIND_FLIGHTS)") if validated else
                          ("not validated: no PX4 flight has been compared with the PX4 model; its flown J is a "
                           "prediction nobody has checked")}
