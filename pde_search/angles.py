"""Angle wrapping, one home for the kernels' two conventions (radians, numba-compiled, inlined).

- :func:`wrap_angle` into [-pi, pi): the paper's convention for heading changes between looks
  (the path decoder, :mod:`pde_search.model.path`) and for the route decoder's headings
  (:mod:`pde_search.optimizers.legs`); ``(a + pi) mod 2 pi - pi``.
- :func:`wrap_pi` into (-pi, pi]: the autopilots' own (ArduPilot's ``wrap_PI``, PX4's
  ``wrap_pi`` keep +pi and map -pi to +pi), for the yaw errors and headings of the flight models
  (:mod:`pde_search.flight.arducopter`, :mod:`pde_search.flight.px4`), so that a yaw turn of
  exactly half a circle goes the way the autopilot turns it.

They differ only at -pi / +pi. Both are ``inline='always'``: a call compiles into the kernel that
makes it, as the copies they replace did.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def wrap_angle(a):
    """``a`` (rad) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def wrap_pi(a):
    """``a`` (rad) wrapped into (-pi, pi], as the autopilots wrap a yaw error."""
    two_pi = 2.0 * math.pi
    a = (a + math.pi) - two_pi * math.floor((a + math.pi) / two_pi)  # in [0, 2 pi)
    if a <= 0.0:
        a += two_pi
    return a - math.pi
