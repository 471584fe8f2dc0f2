"""ArduCopter 4.x in AUTO: where the vehicle is and where it faces, at any time of a mission.

The compiled core :func:`fly` (``@njit``, plain arrays in and out, callable from other
numba code and from ``prange`` loops) models, from ArduPilot's source (AC_WPNav,
AP_Math/SCurve, ArduCopter mode_auto/autoyaw, AC_PosControl, AC_AttitudeControl; read,
not copied):

Translation
    Each leg (waypoint to waypoint) is a rest-to-rest jerk-limited S-curve
    (:mod:`pde_search.flight.scurve`) with the leg's speed (DO_CHANGE_SPEED, else
    WPNAV_SPEED), WPNAV_ACCEL and the jerk/snap AC_WPNav derives (WPNAV_JERK,
    ATC_INPUT_TC). The position target is the sum of every leg's displacement along its
    direction: at a "fast" waypoint (no hold, a next waypoint follows) the next leg's
    S-curve starts while this one brakes (SCurve::advance_target_along_track), at the
    earliest instant at which this leg is braking, the overlap is no longer than the next
    leg's acceleration, and the midpoint of the overlap lies within WPNAV_RADIUS of the
    waypoint, with speed below both legs' limits and acceleration below the corner limit
    (WPNAV_ACCEL_C, 0 = 2 x WPNAV_ACCEL). The waypoint counts as reached at the midpoint of
    the overlap. Since the next leg starts from rest and this one ends at rest, the vehicle
    slows at every waypoint, whatever the turn angle. A waypoint with a hold time (NAV_WAYPOINT
    param1) or followed by a zero-length leg is a stop: reached when this leg's S-curve ends,
    left after the hold. The vehicle follows the target ``tracking_lag_s`` later; the first
    leg starts ``start_latency_s`` after the mission's first waypoint becomes current;
    no leg is flown faster than ``max_ground_speed_mps``.

Wind
    With a wind (params K_WIND_X, K_WIND_Y: the air's velocity over the ground) each leg is
    planned at the ground speed the airframe holds along it (:func:`wind_ground_speed`: the
    drag of the air velocity = ground velocity - wind, per body axis with the nose on the
    track, against the lean limit that sets the calm top speed ``max_ground_speed_mps``),
    if that is below its commanded speed; a tail wind lets it fly its commanded speed above
    the calm top speed. Everything else as in calm air; calm air (0, 0) takes the calm path
    exactly. See :mod:`pde_search.flight.wind`.

Yaw
    The autopilot's yaw target (autoyaw): with WP_YAW_BEHAVIOR 1/2 the direction of the
    target velocity (AC_PosControl, updated while the target speed exceeds 5 % of the leg
    speed; held below) with its turn rate as feed-forward; 3 the direction of the vehicle's
    velocity above 1 m/s; 0 the heading held. A leg with a CONDITION_YAW slews the target from
    the moment the leg becomes current (the previous waypoint completed) to the commanded
    absolute heading (shortest way) or by a relative angle (a sweep), at the command's rate
    (0 = ATC_SLEW_YAW) capped by ATC_SLEW_YAW, and holds it until the next leg becomes
    current. The attitude controller's yaw shaping follows that target: rate =
    feed-forward + sqrt-controller(error; gain 1/ATC_INPUT_TC, ATC_ACCEL_Y_MAX) capped at
    ATC_SLEW_YAW, reached with acceleration ATC_ACCEL_Y_MAX. The follower is integrated with
    step ``yaw_step_s`` only while the target can change (corners, yaw commands, a start from
    rest, a mode change) or the follower has not settled; in between the heading is exact.
    A corner whose turn rate at its midpoint stays below ``yaw_track_fraction`` x
    ATC_SLEW_YAW (and its yaw acceleration well within ATC_ACCEL_Y_MAX), entered with the
    follower settled, is tracked exactly by the feed-forward control: the heading there is
    the target's, evaluated at the samples only. After a stop the yaw target is still the
    last direction of travel until the new leg's target speed passes 5 % of its speed
    (AC_PosControl keeps its yaw target below that speed; unvalidated: no log stops).

Cost: the planning is O(legs) (about 0.5 us per corner), the positions O(samples + legs),
the yaw O(samples) plus the integration steps of the corners that are not tracked exactly.
The core allocates its small work arrays per call and touches no global state, so it can
run in parallel (``prange``).

Conventions: x east, y north (m, local frame), heading ``psi`` in radians counter-clockwise
from east (as :class:`pde_search.model.looks.Looks`), times in seconds from t0 = the moment
the first waypoint of the mission becomes current.

Arguments of :func:`fly` (n legs, m samples):

``wx, wy`` (n+1): the start (index 0, where the vehicle hovers at rest) and the n waypoints.
``speed`` (n): ground speed of leg i (m/s; <= 0 keeps the previous leg's, the first leg
WPNAV_SPEED). ``hold`` (n): hold time at the end of leg i (s; ArduPilot keeps whole seconds).
``yaw_mode`` (n, int64): 0 the autopilot's WP_YAW_BEHAVIOR; CONDITION_YAW to the absolute
heading ``yaw_arg[i]`` (rad): 1 the short way, 3 counter-clockwise, 4 clockwise; 2
CONDITION_YAW by the relative angle ``yaw_arg[i]`` (rad, >0 counter-clockwise). ``yaw_rate`` (n): the command's
rate (rad/s, 0 = ATC_SLEW_YAW).
``psi0``: heading at t0 (rad). ``params``: :meth:`pde_search.flight.vehicle.ArduCopter.to_array`.
``t`` (m): sample times (s from t0, ascending is fastest; any order works).
Outputs (filled): ``out_x, out_y`` (m), ``out_psi`` (rad, wrapped to (-pi, pi]),
``out_speed`` (m/s), ``out_reached`` (n): the time waypoint i is reported reached
(MISSION_ITEM_REACHED: arrival + hold). Returns the mission duration = out_reached[n-1].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..angles import wrap_pi
from .scurve import LEG_SIZE, P_LENGTH, P_T, P_TA, P_VC, leg_profile, leg_state

# layout of the parameter vector (SI units), see vehicle.ArduCopter.to_array
K_SPEED = 0          # WPNAV_SPEED (m/s)
K_ACCEL = 1          # WPNAV_ACCEL (m/s^2)
K_ACCEL_C = 2        # corner acceleration (m/s^2)
K_JERK = 3           # S-curve jerk (m/s^3)
K_SNAP = 4           # S-curve snap (m/s^4)
K_RADIUS = 5         # WPNAV_RADIUS (m)
K_YAW_BEHAVIOR = 6   # WP_YAW_BEHAVIOR
K_YAW_RATE = 7       # ATC_SLEW_YAW (rad/s)
K_YAW_ACCEL = 8      # ATC_ACCEL_Y_MAX (rad/s^2, 0 = none)
K_YAW_TC = 9         # ATC_INPUT_TC (s)
K_START_LATENCY = 10
K_LAG = 11
K_VMAX = 12
K_YAW_STEP = 13
K_TRACK = 14         # corners with turn rate below this fraction of ATC_SLEW_YAW: exact
K_WIND_X = 15        # the air's velocity over the ground, east (m/s); 0 and 0: calm
K_WIND_Y = 16        # ... north (m/s)
K_DRAG_LIN = 17      # drag_linear_fraction (see wind_ground_speed)
N_PARAMS = 18

#: AC_PosControl updates its yaw target only above this fraction of the leg speed
YAW_SPEED_FRACTION = 0.05
#: ArduCopter YAW_LOOK_AHEAD_MIN_SPEED (m/s)
LOOK_AHEAD_MIN_SPEED = 1.0
#: overlap search: bisection steps (resolution ~ overlap / 2^10, a few ms; ArduPilot itself
#: decides on its 2.5 ms loop)
_BISECT = 10
_SETTLED = 1e-3      # rad and rad/s: the yaw follower counts as settled below this
#: a corner counts as trackable if its midpoint turn rate is within params[K_TRACK] of
#: ATC_SLEW_YAW and reaching it takes within this fraction of ATC_ACCEL_Y_MAX
_TRACK_ACCEL = 0.5
#: in wind, no leg is planned slower than this (m/s): a leg the vehicle cannot fly against
#: the wind crawls (the planner refuses such winds: pde_search.flight.wind.check_wind)
MIN_WIND_GROUND_SPEED = 0.05


@njit(cache=True, inline='always')
def yaw_delta(mode, arg, base):
    """Signed turn (rad, >0 counter-clockwise) of a CONDITION_YAW from heading ``base``.

    mode 1: to the absolute heading ``arg`` the short way; 3: counter-clockwise; 4:
    clockwise (CONDITION_YAW direction -1 / +1); 2: by the relative angle ``arg``.
    """
    if mode == 2:
        return arg
    d = wrap_pi(arg - base)
    if mode == 3 and d < 0.0:
        d += 2.0 * math.pi
    elif mode == 4 and d > 0.0:
        d -= 2.0 * math.pi
    return d


@njit(cache=True)
def _corner_ok(prof, oa, ua_x, ua_y, ob, ub_x, ub_y, overlap, speed_min, radius, accel_c):
    """ArduPilot's test for starting leg b ``overlap`` seconds before leg a ends: at the
    overlap's midpoint the target is within the radius of the waypoint, slower than both
    legs' limits and accelerating less than the corner limit."""
    s1, v1, a1 = leg_state(prof, oa, prof[oa + P_T] - 0.5 * overlap)
    s2, v2, a2 = leg_state(prof, ob, 0.5 * overlap)
    px = ua_x * (s1 - prof[oa + P_LENGTH]) + ub_x * s2
    py = ua_y * (s1 - prof[oa + P_LENGTH]) + ub_y * s2
    vx = ua_x * v1 + ub_x * v2
    vy = ua_y * v1 + ub_y * v2
    ax = ua_x * a1 + ub_x * a2
    ay = ua_y * a1 + ub_y * a2
    return (px * px + py * py < radius * radius and vx * vx + vy * vy < speed_min * speed_min
            and ax * ax + ay * ay < accel_c * accel_c)


@njit(cache=True)
def corner_overlap(prof, oa, ua_x, ua_y, va, ob, ub_x, ub_y, vb, radius, accel_c):
    """Seconds by which leg b's S-curve starts before leg a's ends (0: a stop).

    The largest overlap that is no longer than a's braking and b's acceleration and passes
    :func:`_corner_ok`, i.e. the first tick of ArduPilot's loop at which it would start b,
    found by bisection (the position and speed tests get easier as the overlap shrinks; the
    acceleration test can only fail for a near-reversal whose midpoint falls in both legs'
    constant-acceleration phases, and bisection then still ends on a passing overlap).
    """
    if prof[oa + P_LENGTH] <= 0.0 or prof[ob + P_LENGTH] <= 0.0:
        return 0.0
    vmin = min(va, vb)
    r = min(prof[oa + P_TA], prof[ob + P_TA])
    if _corner_ok(prof, oa, ua_x, ua_y, ob, ub_x, ub_y, r, vmin, radius, accel_c):
        return r
    lo = 0.0
    hi = r
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        if _corner_ok(prof, oa, ua_x, ua_y, ob, ub_x, ub_y, mid, vmin, radius, accel_c):
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _crossing_time(prof, o, speed):
    """Time after a rest start at which the leg's speed first exceeds ``speed`` (-1: never)."""
    if prof[o + P_VC] <= speed or prof[o + P_T] <= 0.0:
        return -1.0
    lo = 0.0
    hi = prof[o + P_TA]
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        _s, v, _a = leg_state(prof, o, mid)
        if v > speed:
            hi = mid
        else:
            lo = mid
    return hi


@njit(cache=True)
def _drag_inverse(r, lin):
    """x >= 0 with (1 - lin) x^2 + lin x = r (r >= 0): the air speed, in units of the top speed,
    whose drag takes the share r of the lean limit (stable form of the quadratic's root)."""
    return 2.0 * r / (lin + math.sqrt(lin * lin + 4.0 * (1.0 - lin) * r))


@njit(cache=True)
def wind_ground_speed(ux, uy, wind_x, wind_y, vair, lin):
    """The fastest ground speed (m/s) along the unit direction (ux, uy) in the wind (wind_x,
    wind_y) (the air's velocity over the ground, m/s), nose on the track: the drag of each body
    axis, as a share of what the lean limit balances, is (1 - lin) (a/vair)|a/vair| + lin a/vair
    for an air speed a along it (vair: the calm top speed, where the share is 1), and the two
    axes' shares may add up (as a vector) to 1. Returns <= 0 when the leg cannot be flown
    (a cross wind beyond the limit returns -1; a head wind beyond it its negative excess)."""
    along = ux * wind_x + uy * wind_y
    across = abs(ux * wind_y - uy * wind_x) / vair
    side = (1.0 - lin) * across * across + lin * across
    if side >= 1.0:
        return -1.0
    return along + vair * _drag_inverse(math.sqrt(1.0 - side * side), lin)


@njit(cache=True)
def schedule(wx, wy, speed, hold, params, prof, ux, uy, vlim, start, arrive, complete):
    """Plan the legs: fill the S-curve profiles ``prof`` (n * LEG_SIZE, flat), unit directions
    ``ux, uy``, speed limits ``vlim``, the S-curve start times ``start``, the arrival times
    ``arrive`` and the completion (reported reached) times ``complete``."""
    n = wx.shape[0] - 1
    cur = params[K_SPEED]
    vmax = params[K_VMAX]
    wind_x = params[K_WIND_X]
    wind_y = params[K_WIND_Y]
    windy = wind_x != 0.0 or wind_y != 0.0
    for i in range(n):
        dx = wx[i + 1] - wx[i]
        dy = wy[i + 1] - wy[i]
        length = math.sqrt(dx * dx + dy * dy)
        if length > 0.0:
            ux[i] = dx / length
            uy[i] = dy / length
        else:
            ux[i] = 0.0
            uy[i] = 0.0
        if speed[i] > 0.0:
            cur = speed[i]
        vlim[i] = min(cur, vmax)
        if windy and length > 0.0:  # the ground speed the airframe holds along this leg in the wind
            vg = wind_ground_speed(ux[i], uy[i], wind_x, wind_y, vmax, params[K_DRAG_LIN])
            vlim[i] = min(cur, max(vg, MIN_WIND_GROUND_SPEED))
        leg_profile(length, vlim[i], params[K_ACCEL], params[K_JERK], params[K_SNAP], prof, i * LEG_SIZE)
    if n == 0:
        return
    start[0] = params[K_START_LATENCY]
    for i in range(n):
        end = start[i] + prof[i * LEG_SIZE + P_T]
        if i < n - 1 and hold[i] <= 0.0:
            r = corner_overlap(prof, i * LEG_SIZE, ux[i], uy[i], vlim[i], (i + 1) * LEG_SIZE,
                               ux[i + 1], uy[i + 1], vlim[i + 1], params[K_RADIUS], params[K_ACCEL_C])
        else:
            r = 0.0
        if r > 0.0:
            arrive[i] = end - 0.5 * r
            complete[i] = arrive[i]
            start[i + 1] = end - r
        else:
            arrive[i] = end
            complete[i] = end + max(hold[i], 0.0)
            if i < n - 1:
                start[i + 1] = complete[i]


@njit(cache=True, inline='always')
def _target_velocity(prof, ux, uy, start, n, tt, j0):
    """(vx, vy, ax, ay) of the position target at time ``tt``; legs before ``j0`` are over."""
    vx = 0.0
    vy = 0.0
    ax = 0.0
    ay = 0.0
    j = j0
    while j < n and start[j] <= tt:
        if tt < start[j] + prof[j * LEG_SIZE + P_T]:
            _s, v, a = leg_state(prof, j * LEG_SIZE, tt - start[j])
            vx += ux[j] * v
            vy += uy[j] * v
            ax += ux[j] * a
            ay += uy[j] * a
        j += 1
    return vx, vy, ax, ay


@njit(cache=True, inline='always')
def _first_active(prof, start, n, tt, j0):
    """Advance ``j0`` past legs whose S-curve ended before ``tt``."""
    while j0 < n and start[j0] + prof[j0 * LEG_SIZE + P_T] <= tt:
        j0 += 1
    return j0


@njit(cache=True)
def sample_positions(wx, wy, prof, ux, uy, start, lag, t, out_x, out_y, out_speed):
    """Vehicle position and ground speed at the sample times (target ``lag`` s earlier)."""
    n = ux.shape[0]
    m = t.shape[0]
    first = 0
    bx = wx[0]
    by = wy[0]
    prev = -np.inf
    for k in range(m):
        tt = t[k] - lag
        if tt < prev:               # unsorted samples: restart the leg pointer
            first = 0
            bx = wx[0]
            by = wy[0]
        prev = tt
        while first < n and start[first] + prof[first * LEG_SIZE + P_T] <= tt:
            bx += ux[first] * prof[first * LEG_SIZE + P_LENGTH]
            by += uy[first] * prof[first * LEG_SIZE + P_LENGTH]
            first += 1
        px = bx
        py = by
        vx = 0.0
        vy = 0.0
        j = first
        while j < n and start[j] <= tt:
            s, v, _a = leg_state(prof, j * LEG_SIZE, tt - start[j])
            px += ux[j] * s
            py += uy[j] * s
            vx += ux[j] * v
            vy += uy[j] * v
            j += 1
        out_x[k] = px
        out_y[k] = py
        out_speed[k] = math.sqrt(vx * vx + vy * vy)


@njit(cache=True, inline='always')
def _sqrt_controller(error, p, accel, dt):
    """ArduPilot's sqrt controller: linear (gain p) near zero, constant deceleration
    ``accel`` further out, never stepping past zero within ``dt``."""
    if accel <= 0.0:
        out = p * error
    elif p <= 0.0:
        out = math.copysign(math.sqrt(2.0 * accel * abs(error)), error)
    else:
        linear = accel / (p * p)
        if abs(error) > linear:
            out = math.copysign(math.sqrt(2.0 * accel * (abs(error) - 0.5 * linear)), error)
        else:
            out = p * error
    if dt > 0.0 and abs(out) > abs(error) / dt:
        out = error / dt
    return out


@njit(cache=True)
def _merge_windows(wa, wb, wl, count):
    """Sort the intervals [wa, wb] by start and merge the overlapping ones in place; return
    how many disjoint intervals remain. Labels ``wl``: -2 an instant (a mode change, a rest
    start), -1 a corner the follower cannot track exactly, >= 0 the index of a corner it
    can. A merged interval keeps a corner's label only if that corner is all it contains
    besides instants; else it is -1 (integrate) or -2 (instants only)."""
    order = np.argsort(wa[:count])
    a2 = wa[:count][order].copy()
    b2 = wb[:count][order].copy()
    l2 = wl[:count][order].copy()
    k = 0
    for i in range(count):
        if k > 0 and a2[i] <= wb[k - 1]:
            if b2[i] > wb[k - 1]:
                wb[k - 1] = b2[i]
            if l2[i] != -2:
                wl[k - 1] = l2[i] if wl[k - 1] == -2 else -1
        else:
            wa[k] = a2[i]
            wb[k] = b2[i]
            wl[k] = l2[i]
            k += 1
    return k


@njit(cache=True)
def sample_yaw(prof, ux, uy, vlim, start, complete, yaw_mode, yaw_arg, yaw_rate, psi0,
               params, t, out_psi):
    """Integrate the yaw target and the attitude controller's yaw follower; fill out_psi.

    Returns the number of integration steps taken (a cost measure)."""
    n = ux.shape[0]
    m = t.shape[0]
    behavior = int(params[K_YAW_BEHAVIOR])
    rmax = params[K_YAW_RATE]
    amax = params[K_YAW_ACCEL]
    gain = 1.0 / max(params[K_YAW_TC], 0.01)
    h = params[K_YAW_STEP]
    lag = params[K_LAG]
    look_ahead = behavior == 3
    vel_shift = lag if look_ahead else 0.0

    # when the yaw target can change besides a commanded slew: corners, rest starts and
    # mode changes (a slew in progress keeps the integration going by itself)
    wa = np.empty(3 * n + 1)
    wb = np.empty(3 * n + 1)
    wl = np.empty(3 * n + 1, dtype=np.int64)
    nw = np.int64(0)  # not the literal 0: _merge_windows is compiled for int64 only, not for Literal[int](0) too
    for i in range(n):
        mode_start = complete[i - 1] if i > 0 else 0.0
        wa[nw] = mode_start
        wb[nw] = mode_start
        wl[nw] = -2
        nw += 1
        if i < n - 1 and start[i + 1] < start[i] + prof[i * LEG_SIZE + P_T]:
            wa[nw] = start[i + 1] + vel_shift
            wb[nw] = start[i] + prof[i * LEG_SIZE + P_T] + vel_shift
            wl[nw] = -1
            if (behavior == 1 or behavior == 2) and yaw_mode[i] == 0 and yaw_mode[i + 1] == 0:
                # the turn rate peaks at the corner's midpoint: if it stays well inside the
                # slew and acceleration limits there, the feed-forward follower tracks the
                # target exactly and the heading is the target's (no integration needed)
                tm = 0.5 * (wa[nw] + wb[nw])
                vx, vy, ax, ay = _target_velocity(prof, ux, uy, start, n, tm, 0)
                spd2 = vx * vx + vy * vy
                thr = YAW_SPEED_FRACTION * min(vlim[i], vlim[i + 1])
                if spd2 > 4.0 * thr * thr:
                    apex = abs(vx * ay - vy * ax) / spd2
                    half = 0.5 * (wb[nw] - wa[nw])
                    if apex <= params[K_TRACK] * rmax and (amax <= 0.0 or apex <= _TRACK_ACCEL * amax * half):
                        wl[nw] = i
            nw += 1
        rest_start = i == 0 or start[i] >= start[i - 1] + prof[(i - 1) * LEG_SIZE + P_T]
        if prof[i * LEG_SIZE + P_LENGTH] > 0.0 and rest_start:
            thr = LOOK_AHEAD_MIN_SPEED if look_ahead else YAW_SPEED_FRACTION * vlim[i]
            tx = _crossing_time(prof, i * LEG_SIZE, thr)
            if tx >= 0.0:
                wa[nw] = start[i] + tx + vel_shift
                wb[nw] = wa[nw]
                wl[nw] = -2
                nw += 1
    nw = _merge_windows(wa, wb, wl, nw)

    psi = psi0              # follower (attitude target), unwrapped
    omega = 0.0
    psi_pc = psi0           # AC_PosControl's yaw target (velocity direction)
    rate_pc = 0.0           # ... and its turn-rate feed-forward
    target = psi0           # autoyaw's yaw target
    cur = -1                # mission leg whose mode is active
    fix_start = 0.0
    fix_base = 0.0
    fix_delta = 0.0
    fix_rate = rmax
    j0 = 0
    wi = 0
    k = 0
    while k < m and t[k] < 0.0:
        out_psi[k] = wrap_pi(psi0)
        k += 1
    tcur = 0.0
    t_stop = t[m - 1] if m > 0 else 0.0
    for kk in range(m):
        t_stop = max(t_stop, t[kk])
    guard = t_stop + 120.0
    steps = 0
    while k < m:
        # mission leg (mode) at tcur
        while cur < n - 1 and (cur < 0 or tcur >= complete[cur]):
            cur += 1
            if yaw_mode[cur] != 0:
                fix_start = complete[cur - 1] if cur > 0 else 0.0
                fix_base = target
                r = yaw_rate[cur] if yaw_rate[cur] > 0.0 else rmax
                fix_rate = min(r, rmax)
                fix_delta = yaw_delta(yaw_mode[cur], yaw_arg[cur], fix_base)
        # velocity direction (position target, or the vehicle for look-ahead)
        tv = tcur - vel_shift
        j0 = _first_active(prof, start, n, tv, j0)
        vx, vy, ax, ay = _target_velocity(prof, ux, uy, start, n, tv, j0)
        spd2 = vx * vx + vy * vy
        thr = LOOK_AHEAD_MIN_SPEED if look_ahead else YAW_SPEED_FRACTION * vlim[cur]
        if spd2 > thr * thr:
            psi_pc = math.atan2(vy, vx)
            rate_pc = (vx * ay - vy * ax) / spd2
        ff = 0.0
        ramping = False
        if yaw_mode[cur] != 0:
            prog = fix_rate * (tcur - fix_start)
            if prog >= abs(fix_delta):
                target = fix_base + fix_delta
            else:
                target = fix_base + math.copysign(prog, fix_delta)
                ramping = True
        elif behavior == 1 or behavior == 2:
            target = psi_pc
            ff = max(-rmax, min(rmax, rate_pc))
        elif look_ahead:
            target = psi_pc
        # behavior 0: hold the current target
        err = wrap_pi(target - psi)
        while wi < nw and wb[wi] < tcur:
            wi += 1
        in_window = wi < nw and wa[wi] <= tcur
        if (not in_window and not ramping and abs(err) < _SETTLED and abs(omega) < _SETTLED
                and abs(ff) < _SETTLED) or tcur > guard:
            psi += err
            omega = 0.0
            t_next = wa[wi] if wi < nw else np.inf
            while k < m and t[k] < t_next:
                out_psi[k] = wrap_pi(psi)
                k += 1
            tcur = t_next
            continue
        if (in_window and wl[wi] >= 0 and abs(err) < _SETTLED and abs(omega) < _SETTLED
                and tcur <= wa[wi] + 1e-9):
            # a trackable corner entered settled: the heading is the target's throughout
            t_end = wb[wi]
            run = psi
            last = psi_pc
            jk = j0
            while k < m and t[k] <= t_end:
                jk = _first_active(prof, start, n, t[k], jk)
                vx, vy, ax, ay = _target_velocity(prof, ux, uy, start, n, t[k], jk)
                if vx * vx + vy * vy > thr * thr:
                    hd = math.atan2(vy, vx)
                    run += wrap_pi(hd - last)
                    last = hd
                out_psi[k] = wrap_pi(run)
                k += 1
            jk = _first_active(prof, start, n, t_end, jk)
            vx, vy, ax, ay = _target_velocity(prof, ux, uy, start, n, t_end, jk)
            if vx * vx + vy * vy > thr * thr:
                hd = math.atan2(vy, vx)
                run += wrap_pi(hd - last)
                last = hd
            psi = run
            psi_pc = last
            rate_pc = 0.0
            target = last
            omega = 0.0
            tcur = t_end
            wi += 1
            continue
        # one step of the attitude controller's yaw shaping
        want = ff + _sqrt_controller(err, gain, amax, h)
        want = max(-rmax, min(rmax, want))
        if amax > 0.0:
            dw = amax * h
            omega += max(-dw, min(dw, want - omega))
        else:
            omega = want
        psi_new = psi + omega * h
        t_new = tcur + h
        while k < m and t[k] < t_new:
            out_psi[k] = wrap_pi(psi + (psi_new - psi) * (t[k] - tcur) / h)
            k += 1
        psi = psi_new
        tcur = t_new
        steps += 1
    return steps


@njit(cache=True)
def fly(wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, psi0, params, t,
        out_x, out_y, out_psi, out_speed, out_reached):
    """Predict an ArduCopter AUTO mission at the sample times ``t`` (see the module doc).

    Fills out_x, out_y (m), out_psi (rad), out_speed (m/s) per sample and out_reached (s)
    per waypoint; returns the mission duration (s, t0 to the last waypoint reached).
    """
    n = wx.shape[0] - 1
    if n <= 0:
        for k in range(t.shape[0]):
            out_x[k] = wx[0]
            out_y[k] = wy[0]
            out_psi[k] = wrap_pi(psi0)
            out_speed[k] = 0.0
        return 0.0
    prof = np.empty(n * LEG_SIZE)
    ux = np.empty(n)
    uy = np.empty(n)
    vlim = np.empty(n)
    start = np.empty(n)
    arrive = np.empty(n)
    schedule(wx, wy, speed, hold, params, prof, ux, uy, vlim, start, arrive, out_reached)
    sample_positions(wx, wy, prof, ux, uy, start, params[K_LAG], t, out_x, out_y, out_speed)
    m = t.shape[0]
    ordered = True
    for k in range(1, m):
        if t[k] < t[k - 1]:
            ordered = False
            break
    if ordered:
        sample_yaw(prof, ux, uy, vlim, start, out_reached, yaw_mode, yaw_arg, yaw_rate, psi0,
                   params, t, out_psi)
    else:
        order = np.argsort(t)
        ts = t[order]
        ps = np.empty(m)
        sample_yaw(prof, ux, uy, vlim, start, out_reached, yaw_mode, yaw_arg, yaw_rate, psi0,
                   params, ts, ps)
        for k in range(m):
            out_psi[order[k]] = ps[k]
    return out_reached[n - 1]
