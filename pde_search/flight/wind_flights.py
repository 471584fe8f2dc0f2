"""The flights the wind model is checked against (issue 'fly in the wind'): the measured times of
the ArduCopter 4.7 SITL flights in a steady wind (:data:`SITL_WIND_FLIGHTS`), the patterns they
flew, and the model's times for them (:func:`predicted_times`; bench/flight_model.py,
tests/flight/test_wind.py). Apart from :mod:`pde_search.flight.wind` so that the wind model itself does
not import the trajectory predictor that uses it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .trajectory import FlightPlan, predict
from .vehicle import ArduCopter


@dataclass(frozen=True)
class WindFlight:
    """A flight of the autopilot (ArduCopter 4.7 SITL, default copter parameters, a steady wind the
    same at every height; issue 'fly in the wind'): the pattern, commanded speed, wind, the
    directions the model is checked at (compass, the wind blows from) and the flown time, first to
    last waypoint (lo, hi: the range over the directions; hi = lo for one flight)."""

    name: str
    points: tuple
    speed_mps: float
    wind_mps: float
    from_deg: tuple
    flown_s: tuple
    note: str = ""


def straight(length: float = 150.0) -> tuple:
    """One leg east from rest."""
    return ((0.0, 0.0), (length, 0.0))


def lawnmower(sweep: float, spacing: float, sweeps: int = 4) -> tuple:
    """Sweeps east and west ``sweep`` m long, ``spacing`` m apart, stepping north (as the log
    lawnmower_60x10_5mps: 5 x 60 m, 10 m apart)."""
    pts = [(0.0, 0.0)]
    for k in range(sweeps):
        x = sweep if k % 2 == 0 else 0.0
        pts.append((x, spacing * k))
        if k < sweeps - 1:
            pts.append((x, spacing * (k + 1)))
    return tuple(pts)


def zigzag(leg: float, turn_deg: float, legs: int = 5) -> tuple:
    """Legs alternately east and ``turn_deg`` to the left of east (as the logs zigzag_40m_turn*)."""
    pts = [(0.0, 0.0)]
    x = y = 0.0
    for k in range(legs):
        a = 0.0 if k % 2 == 0 else math.radians(turn_deg)
        x, y = x + leg * math.cos(a), y + leg * math.sin(a)
        pts.append((x, y))
    return tuple(pts)


def square_spiral(step: float, legs: int = 8) -> tuple:
    """Legs step, step, 2 step, 2 step, ... turning left 90 degrees each time (east first)."""
    pts = [(0.0, 0.0)]
    x = y = 0.0
    dirs = ((1, 0), (0, 1), (-1, 0), (0, -1))
    for k in range(legs):
        d = step * (k // 2 + 1)
        x, y = x + d * dirs[k % 4][0], y + d * dirs[k % 4][1]
        pts.append((x, y))
    return tuple(pts)


EVERY_45 = tuple(float(d) for d in range(0, 360, 45))

#: The issue's wind (and fast calm) flights. The directions of the two "by direction" rows are not
#: given: the zigzag's and the spiral's flown times are consistent with any; the lawnmower's range
#: (126-133 s) is not with a wind along its sweeps (the upwind sweeps alone would take 2 x 60 s at
#: the 2 m/s the vehicle makes into 8 m/s, 150 s and more in all) nor with one from the south (its
#: cross legs downwind, its sweeps across the wind at 7.5 m/s: 92 s), so it is checked at the
#: other five directions.
SITL_WIND_FLIGHTS: tuple[WindFlight, ...] = (
    WindFlight("straight 150 m at 10 m/s, into 4 m/s", straight(), 10.0, 4.0, (90.0,), (31.4, 31.4)),
    WindFlight("straight 150 m at 10 m/s, into 8 m/s", straight(), 10.0, 8.0, (90.0,), (79.4, 79.4)),
    WindFlight("straight 150 m at 10 m/s, across 8 m/s", straight(), 10.0, 8.0, (0.0,), (26.2, 26.2),
               "fitted: drag_linear_fraction"),
    WindFlight("straight 150 m at 10 m/s, 8 m/s behind", straight(), 10.0, 8.0, (270.0,), (22.4, 22.4)),
    WindFlight("lawnmower 120 m x 30 m at 8 m/s, 8 m/s wind", lawnmower(120.0, 30.0), 8.0, 8.0,
               (0.0, 45.0, 135.0, 225.0, 315.0), (126.0, 133.0),
               "directions not given; along the sweeps (90, 270) or from the south (180) the model says 177 / 92 s"),
    WindFlight("zigzag 40 m legs, 90 degree turns, 12 m/s, 6 m/s wind", zigzag(40.0, 90.0), 12.0, 6.0, EVERY_45,
               (39.6, 47.3)),
    WindFlight("square spiral 20 m steps at 8 m/s, 5 m/s wind", square_spiral(20.0), 8.0, 5.0, EVERY_45,
               (76.7, 76.7), "direction not given: checked at every 45 degrees"),
    WindFlight("lawnmower 200 m x 40 m at 15 m/s, calm", lawnmower(200.0, 40.0), 15.0, 0.0, (0.0,), (118.7, 118.7)),
    WindFlight("zigzag 60 m legs, 120 degree turns, 15 m/s, calm", zigzag(60.0, 120.0), 15.0, 0.0, (0.0,),
               (50.6, 50.6)),
)


def flight_plan_of(points, speed_mps: float, altitude_m: float = 30.0):
    """The FlightPlan of flying ``points`` (the start first) at one commanded speed."""
    return FlightPlan.through(points, altitude_m, speed_mps)


def predicted_times(flight: WindFlight, vehicle=None) -> np.ndarray:
    """The model's time (s, first to last waypoint) of ``flight`` at each of its directions."""
    base = vehicle if vehicle is not None else ArduCopter()
    plan = flight_plan_of(flight.points, flight.speed_mps)
    out = []
    for d in flight.from_deg:
        v = base if flight.wind_mps == 0 else base.replace(wind_speed_mps=flight.wind_mps, wind_from_deg=d)
        out.append(predict(plan, v).duration_s)
    return np.array(out)
