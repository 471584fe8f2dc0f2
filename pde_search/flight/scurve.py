"""Jerk-limited straight legs: ArduPilot's S-curve from rest to rest, in closed form.

ArduPilot's waypoint navigation (``AC_WPNav`` with ``AP_Math/SCurve``) moves the position
target along each straight leg on a speed profile built from *raised-cosine jerk pulses*:
the jerk rises from 0 to ``Jm`` as ``Jm/2 (1 - cos(pi x / tj))`` over the jerk time
``tj``, may stay at ``Jm`` for ``t2``, falls back to 0 over ``tj``; the acceleration it
builds may be held for ``t4``; a mirrored negative pulse brings the acceleration back to
0 at the cruise speed. A leg from rest to rest is that acceleration half, a cruise at
constant speed and the time-mirrored deceleration half. This module computes the segment
durations from the limits (speed, acceleration, jerk, snap, leg length) and evaluates
position, speed and acceleration along the leg at any time, in closed form (polynomials
and one sine/cosine), so that a trajectory is evaluated only at the instants asked for.

The segment durations solve the same kinematic constraints as ArduPilot's
``SCurve::calculate_path`` for a start from rest (derived here, not copied):

- jerk time ``tj = Jm pi / (2 Sm)`` (snap ``Sm``: the largest rate of change of jerk);
- a pulse pair of length ``Tp = tj + Am/Jm`` (``t2 = Am/Jm - tj`` at full jerk) reaches
  peak acceleration ``Am`` and gains ``Am Tp`` of speed; a hold ``t4`` at ``Am`` adds
  ``Am t4``: cruise speed ``Vc = Am (Tp + t4)``;
- the acceleration profile is symmetric in time, so the half covers ``Vc Ta / 2`` metres
  in ``Ta = 2 Tp + t4`` seconds, and it must fit into half the leg;
- if even the shortest pulse pair overshoots (peak acceleration below ``Jm tj``), the jerk
  time itself shrinks and ``Jm = 2 Sm tj / pi``;
- otherwise ``Am`` (no hold, when the speed or the half length is too small) or ``t4``
  (when ``Am`` = the acceleration limit) is the largest value meeting every limit.

Units: metres, seconds (m/s, m/s^2, m/s^3, m/s^4). Every function is ``@njit`` and takes
or fills plain float arrays, so the flight models call them from compiled code.

A leg profile is ``LEG_SIZE`` consecutive float64 entries (see the ``P_*`` indices):
length, cruise speed, total time, the acceleration half's duration and distance, the
jerk time and peak jerk, and the 8 boundary times of the 7 acceleration-half segments
with the acceleration, speed and distance at each boundary. The profiles of a mission's
legs sit in one flat buffer; every function takes the buffer and the profile's offset
(``leg * LEG_SIZE``), because slicing rows in compiled code costs more than the
evaluation itself.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# layout of one leg profile
P_LENGTH = 0      # leg length L (m)
P_VC = 1          # cruise speed reached (m/s)
P_T = 2           # total leg time, rest to rest (s)
P_TA = 3          # duration of the acceleration half (s)
P_PA = 4          # distance covered by the acceleration half (m)
P_TJ = 5          # jerk time tj (s)
P_JM = 6          # peak jerk Jm (m/s^3)
P_BT = 7          # 8 boundary times of the 7 acceleration segments
P_BA = 15         # acceleration at each boundary
P_BV = 23         # speed at each boundary
P_BP = 31         # distance at each boundary
LEG_SIZE = 39

# jerk shape of the 7 acceleration-half segments: +1 rising raised cosine, 0 constant,
# -1 falling raised cosine; and the sign of the jerk level in each
_SHAPE = (1, 0, -1, 0, 1, 0, -1)
_SIGN = (1.0, 1.0, 1.0, 0.0, -1.0, -1.0, -1.0)


@njit(cache=True)
def _cbrt(x):
    if x >= 0.0:
        return x ** (1.0 / 3.0)
    return -((-x) ** (1.0 / 3.0))


@njit(cache=True)
def _accel_for_half_length(jerk, tj, half_length):
    """Peak acceleration of a hold-free half (t4 = 0) that covers exactly ``half_length``.

    The half covers ``Am Tp^2`` with ``Tp = tj + Am/Jm``; with ``y = Tp`` this is the cubic
    ``y^3 - tj y^2 - half_length/Jm = 0``, which has one real root above ``tj`` (Cardano).
    """
    c = half_length / jerk
    p = -tj * tj / 3.0
    q = -2.0 * tj ** 3 / 27.0 - c
    disc = 0.25 * q * q + p ** 3 / 27.0
    sq = math.sqrt(max(disc, 0.0))
    y = _cbrt(-0.5 * q + sq) + _cbrt(-0.5 * q - sq) + tj / 3.0
    return jerk * (y - tj)


@njit(cache=True)
def _hold_for_half_length(pulse, accel, half_length):
    """Constant-acceleration hold t4 at which the half covers exactly ``half_length``.

    ``Am (Tp + t4)(2 Tp + t4) / 2 = half_length`` solved for t4 >= -Tp.
    """
    return 0.5 * (-3.0 * pulse + math.sqrt(pulse * pulse + 8.0 * half_length / accel))


@njit(cache=True)
def leg_profile(length, speed, accel, jerk, snap, out, o):
    """Fill ``out[o:o + LEG_SIZE]`` with the rest-to-rest S-curve of one straight leg.

    length: leg length (m, >= 0); speed: speed limit (m/s); accel: acceleration limit
    (m/s^2); jerk: jerk limit (m/s^3); snap: snap limit (m/s^4), all > 0.
    A zero-length leg gets a zero-duration profile.
    """
    for i in range(LEG_SIZE):
        out[o + i] = 0.0
    out[o + P_LENGTH] = length
    if length <= 0.0:
        return
    half = 0.5 * length
    tj = jerk * math.pi / (2.0 * snap)
    jm = jerk
    am = accel
    t2 = 0.0
    t4 = 0.0
    a_trial = min(accel, speed / (2.0 * tj), half / (4.0 * tj * tj))
    if a_trial < jerk * tj:
        # even one raised-cosine pulse pair at full jerk time overshoots: shorten tj,
        # keeping the snap (Jm = 2 Sm tj / pi) so the peak acceleration is Jm tj
        tj = min(tj, (half * math.pi / (8.0 * snap)) ** 0.25,
                 (speed * math.pi / (4.0 * snap)) ** (1.0 / 3.0),
                 math.sqrt(accel * math.pi / (2.0 * snap)))
        jm = 2.0 * snap * tj / math.pi
        am = jm * tj
        pulse = 2.0 * tj
        if speed > am * pulse and half > am * pulse * pulse:
            t4 = min(speed / am - pulse, _hold_for_half_length(pulse, am, half))
            t4 = max(t4, 0.0)
    else:
        pulse = tj + accel / jerk
        if speed < accel * pulse or half < accel * pulse * pulse:
            # no constant-acceleration hold: the largest peak acceleration that meets
            # the speed (Am (tj + Am/Jm) = V) and the half-length limits
            a_speed = 0.5 * jerk * (-tj + math.sqrt(tj * tj + 4.0 * speed / jerk))
            am = min(accel, a_speed, _accel_for_half_length(jerk, tj, half))
        else:
            t4 = min(speed / accel - pulse, _hold_for_half_length(pulse, accel, half))
            t4 = max(t4, 0.0)
        t2 = max(am / jerk - tj, 0.0)
    durations = (tj, t2, tj, t4, tj, t2, tj)
    out[o + P_TJ] = tj
    out[o + P_JM] = jm
    # integrate the 7 segments exactly to get the boundary states
    t = 0.0
    a = 0.0
    v = 0.0
    p = 0.0
    out[o + P_BT] = 0.0
    for k in range(7):
        d = durations[k]
        a, v, p = _advance(_SHAPE[k], _SIGN[k] * jm, tj, d, a, v, p)
        t += d
        out[o + P_BT + k + 1] = t
        out[o + P_BA + k + 1] = a
        out[o + P_BV + k + 1] = v
        out[o + P_BP + k + 1] = p
    out[o + P_BA + 7] = 0.0        # exact zero at the end of the half
    vc = out[o + P_BV + 7]
    pa = out[o + P_BP + 7]
    ta = t
    cruise = max(0.0, (length - 2.0 * pa) / vc) if vc > 0.0 else 0.0
    out[o + P_VC] = vc
    out[o + P_TA] = ta
    out[o + P_PA] = pa
    out[o + P_T] = 2.0 * ta + cruise


@njit(cache=True, inline='always')
def _advance(shape, j, tj, x, a0, v0, p0):
    """State (a, v, p) after x seconds of one segment from (a0, v0, p0).

    shape +1: jerk rises as j/2 (1 - cos(pi x/tj)); -1: falls as j/2 (1 + cos(pi x/tj));
    0: constant jerk j.
    """
    if shape == 0:
        return (a0 + j * x,
                v0 + a0 * x + 0.5 * j * x * x,
                p0 + v0 * x + 0.5 * a0 * x * x + j * x * x * x / 6.0)
    if x <= 0.0 or tj <= 0.0:
        return a0, v0, p0
    w = tj / math.pi
    s = math.sin(x / w)
    c = math.cos(x / w)
    h = 0.5 * j
    if shape > 0:
        return (a0 + h * (x - w * s),
                v0 + a0 * x + h * (0.5 * x * x - w * w * (1.0 - c)),
                p0 + v0 * x + 0.5 * a0 * x * x + h * (x * x * x / 6.0 - w * w * x + w * w * w * s))
    return (a0 + h * (x + w * s),
            v0 + a0 * x + h * (0.5 * x * x + w * w * (1.0 - c)),
            p0 + v0 * x + 0.5 * a0 * x * x + h * (x * x * x / 6.0 + w * w * x - w * w * w * s))


@njit(cache=True, inline='always')
def _half_state(prof, o, tau):
    """(a, v, p) of the acceleration half at time tau in [0, Ta]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= prof[o + P_TA]:
        return 0.0, prof[o + P_VC], prof[o + P_PA]
    k = 0
    while k < 6 and tau >= prof[o + P_BT + k + 1]:
        k += 1
    # segment k: jerk shape +1 (k = 0, 4), 0 (odd k), -1 (k = 2, 6); jerk sign + (k < 3),
    # 0 (k = 3), - (k > 3); arithmetic instead of tuple lookups (faster compiled)
    if k & 1:
        shape = 0
    elif k & 2:
        shape = -1
    else:
        shape = 1
    jm = prof[o + P_JM]
    j = jm if k < 3 else (0.0 if k == 3 else -jm)
    return _advance(shape, j, prof[o + P_TJ], tau - prof[o + P_BT + k],
                    prof[o + P_BA + k], prof[o + P_BV + k], prof[o + P_BP + k])


@njit(cache=True, inline='always')
def leg_state(prof, o, tau):
    """(distance along the leg, speed, acceleration) ``tau`` seconds after the leg's start,
    for the profile at offset ``o`` of ``prof``.

    Clamped: 0 before the start, the leg length after the end (at rest).
    """
    total = prof[o + P_T]
    length = prof[o + P_LENGTH]
    if tau <= 0.0 or total <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= total:
        return length, 0.0, 0.0
    ta = prof[o + P_TA]
    if tau <= ta:
        a, v, p = _half_state(prof, o, tau)
        return p, v, a
    if tau < total - ta:
        return prof[o + P_PA] + prof[o + P_VC] * (tau - ta), prof[o + P_VC], 0.0
    a, v, p = _half_state(prof, o, total - tau)
    return length - p, v, -a


def profile(length, speed, accel, jerk, snap):
    """Python convenience: the leg profile array of one leg (see :func:`leg_profile`)."""
    out = np.empty(LEG_SIZE)
    leg_profile(float(length), float(speed), float(accel), float(jerk), float(snap), out, 0)
    return out


def state(prof, tau):
    """Python convenience: (distance, speed, acceleration) of a :func:`profile` at ``tau``."""
    return leg_state(prof, 0, float(tau))
