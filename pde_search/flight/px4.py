"""PX4 multicopter missions: where the vehicle is and where it faces. NOT VALIDATED.

No PX4 flight logs exist here; this model follows PX4's documented parameters and its
trajectory code (FlightTaskAuto, PositionSmoothing, TrajectoryConstraints, Navigator;
read, not copied) and has only been checked for internal consistency (tests). Use it for
what it says about durations and speed limits, not as a validated prediction.

Translation
    Leg speed = the mission speed (DO_CHANGE_SPEED, else MPC_XY_CRUISE) capped at
    MPC_XY_VEL_MAX. Each waypoint that the vehicle flies through is passed on a circular
    arc tangent to both legs, starting where the vehicle enters the acceptance radius
    (NAV_ACC_RAD, at most half of either leg), at the speed PX4 allows in a turn,
    ``sqrt(MPC_XY_TRAJ_P * MPC_ACC_HOR * r * tan(alpha / 2))`` (alpha: the angle between the
    legs, pi for a straight line), never faster than either leg's speed and than what the
    legs' lengths let the vehicle accelerate to or brake from (a backward and a forward
    pass, as computeXYSpeedFromWaypoints). Along the straights the speed changes with a
    jerk-limited profile (MPC_JERK_AUTO, MPC_ACC_HOR: constant-jerk ramps to a constant
    acceleration). The vehicle stops at the last waypoint, at a waypoint with a hold time,
    and before a zero-length leg; a waypoint counts as reached at the middle of its arc
    (a stop: on arrival), and is left after its hold.

Yaw
    PX4 points the vehicle at the current waypoint (MPC_YAW_MODE 0): the heading target is
    the leg's direction from the moment the leg becomes current. A leg with an absolute
    heading (the waypoint's yaw, NAV_WAYPOINT param4) turns to it instead; if the vehicle
    cannot turn there before it reaches the waypoint, it waits at the waypoint until the
    yaw error is below MIS_YAW_ERR. A relative sweep yaws through its angle while the leg
    holds. The heading follows its target with rate MPC_YAWRAUTO_MAX and acceleration
    MPC_YAWRAUTO_ACC (time-optimal), integrated with step ``yaw_step_s``.

:func:`fly` has exactly the signature and conventions of
:func:`pde_search.flight.arducopter.fly` (x east, y north, psi rad counter-clockwise from
east, t from the first waypoint becoming current), with :meth:`pde_search.flight.vehicle.PX4.to_array`
as ``params``. Yaw direction options of CONDITION_YAW (modes 3/4) are honoured for the
waypoint headings too.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..angles import wrap_pi

K_CRUISE = 0        # MPC_XY_CRUISE (m/s)
K_VEL_MAX = 1       # MPC_XY_VEL_MAX (m/s)
K_ACCEL = 2         # MPC_ACC_HOR (m/s^2)
K_JERK = 3          # MPC_JERK_AUTO (m/s^3)
K_TRAJ_P = 4        # MPC_XY_TRAJ_P
K_RADIUS = 5        # NAV_ACC_RAD (m)
K_YAW_RATE = 6      # MPC_YAWRAUTO_MAX (rad/s)
K_YAW_ACCEL = 7     # MPC_YAWRAUTO_ACC (rad/s^2)
K_YAW_ERR = 8       # MIS_YAW_ERR (rad)
K_START_LATENCY = 9
K_YAW_STEP = 10
N_PARAMS = 11

# per-leg plan columns (one row per leg)
C_T0 = 0        # start time of the straight
C_TS = 1        # duration of the straight
C_V0 = 2        # speed at its start
C_VP = 3        # peak speed
C_V1 = 4        # speed at its end
C_TUP = 5       # duration of the speed-up v0 -> vp
C_TDN = 6       # duration of the slow-down vp -> v1
C_LEN = 7       # length of the straight
C_AX = 8        # straight's start point
C_AY = 9
C_ARC = 10      # arc length at the end waypoint (0: no arc)
C_CX = 11       # arc centre
C_CY = 12
C_R = 13        # arc radius
C_PHI0 = 14     # arc start angle around the centre
C_DIR = 15      # +1 counter-clockwise turn, -1 clockwise
C_TARC = 16     # arc duration
C_WAIT = 17     # standing time at the end waypoint (hold / yaw wait)
N_COLS = 18


@njit(cache=True, inline='always')
def _change_time(dv, accel, jerk):
    """Duration of a jerk-limited speed change by dv >= 0 (constant-jerk ramps)."""
    if dv <= 0.0:
        return 0.0
    if dv >= accel * accel / jerk:
        return dv / accel + accel / jerk
    return 2.0 * math.sqrt(dv / jerk)


@njit(cache=True, inline='always')
def _change_dist(v_lo, v_hi, accel, jerk):
    """Distance covered changing speed between v_lo and v_hi (either way): the accel profile
    is symmetric in time, so it is the mean speed times the duration."""
    return 0.5 * (v_lo + v_hi) * _change_time(abs(v_hi - v_lo), accel, jerk)


@njit(cache=True)
def _reachable(v_from, length, vmax, accel, jerk):
    """Largest speed in [v_from, vmax] reachable from v_from (or brakable to v_from) within
    ``length`` metres."""
    if _change_dist(v_from, vmax, accel, jerk) <= length:
        return vmax
    lo = v_from
    hi = vmax
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _change_dist(v_from, mid, accel, jerk) <= length:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, inline='always')
def _change_state(x, v0, v1, accel, jerk):
    """(distance, speed) x seconds into a jerk-limited change from v0 to v1."""
    dv = abs(v1 - v0)
    sgn = 1.0 if v1 >= v0 else -1.0
    if dv <= 0.0:
        return v0 * x, v0
    if dv >= accel * accel / jerk:
        tj = accel / jerk
        tc = dv / accel - tj
        am = accel
    else:
        tj = math.sqrt(dv / jerk)
        tc = 0.0
        am = jerk * tj
    total = 2.0 * tj + tc
    x = min(max(x, 0.0), total)
    j = sgn * jerk
    if x <= tj:
        return v0 * x + j * x ** 3 / 6.0, v0 + 0.5 * j * x * x
    d1 = v0 * tj + j * tj ** 3 / 6.0
    va = v0 + 0.5 * j * tj * tj
    a = sgn * am
    if x <= tj + tc:
        y = x - tj
        return d1 + va * y + 0.5 * a * y * y, va + a * y
    d2 = d1 + va * tc + 0.5 * a * tc * tc
    vb = va + a * tc
    y = x - tj - tc
    return d2 + vb * y + 0.5 * a * y * y - j * y ** 3 / 6.0, vb + a * y - 0.5 * j * y * y


@njit(cache=True)
def _plan(wx, wy, speed, hold, stop_extra, params, plan, reached, complete):
    """Fill the per-leg plan; ``stop_extra[i] > 0`` forces a stop at waypoint i with that
    much waiting (yaw). Returns nothing; reached/complete filled (s)."""
    n = wx.shape[0] - 1
    accel = params[K_ACCEL]
    jerk = params[K_JERK]
    radius = params[K_RADIUS]
    lat = params[K_TRAJ_P] * accel
    vcap = params[K_VEL_MAX]
    cur = params[K_CRUISE]
    ux = np.empty(n)
    uy = np.empty(n)
    length = np.empty(n)
    vleg = np.empty(n)
    cut = np.zeros(n + 1)        # corner cut at waypoint i (index i+1 ends leg i)
    vturn = np.zeros(n + 1)      # speed through waypoint i+1 (index i+1); 0 = stop
    for i in range(n):
        dx = wx[i + 1] - wx[i]
        dy = wy[i + 1] - wy[i]
        length[i] = math.sqrt(dx * dx + dy * dy)
        if length[i] > 0.0:
            ux[i] = dx / length[i]
            uy[i] = dy / length[i]
        else:
            ux[i] = 0.0
            uy[i] = 0.0
        if speed[i] > 0.0:
            cur = speed[i]
        vleg[i] = min(cur, vcap)
    # corners: cut distance and turn speed
    for i in range(n - 1):
        if hold[i] > 0.0 or stop_extra[i] > 0.0 or length[i] <= 0.0 or length[i + 1] <= 0.0:
            continue
        cosang = ux[i] * ux[i + 1] + uy[i] * uy[i + 1]
        turn = math.acos(max(-1.0, min(1.0, cosang)))        # 0 straight, pi reversal
        alpha = math.pi - turn
        if alpha < 1e-3:
            continue                                           # reversal: stop
        c = min(radius, 0.5 * length[i], 0.5 * length[i + 1])
        if turn < 1e-6:
            v = min(vleg[i], vleg[i + 1])
            c = 0.0
        else:
            v = min(math.sqrt(lat * c * math.tan(0.5 * alpha)), vleg[i], vleg[i + 1])
        cut[i + 1] = c
        vturn[i + 1] = v
    # backward and forward passes: brakable and reachable within the straights
    for i in range(n - 1, 0, -1):
        straight = length[i] - cut[i] - cut[i + 1]
        vturn[i] = min(vturn[i], _reachable(vturn[i + 1], max(straight, 0.0), max(vturn[i], vturn[i + 1]), accel, jerk))
    for i in range(1, n):
        straight = length[i - 1] - cut[i - 1] - cut[i]
        vturn[i] = min(vturn[i], _reachable(vturn[i - 1], max(straight, 0.0), max(vturn[i], vturn[i - 1]), accel, jerk))
    t = params[K_START_LATENCY]
    for i in range(n):
        v0 = vturn[i]
        v1 = vturn[i + 1]
        straight = max(length[i] - cut[i] - cut[i + 1], 0.0)
        vp = max(v0, v1)
        if _change_dist(v0, vleg[i], accel, jerk) + _change_dist(v1, vleg[i], accel, jerk) <= straight:
            vp = max(vleg[i], vp)
        else:
            lo = vp
            hi = max(vleg[i], vp)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if _change_dist(v0, mid, accel, jerk) + _change_dist(v1, mid, accel, jerk) <= straight:
                    lo = mid
                else:
                    hi = mid
            vp = lo
        tup = _change_time(vp - v0, accel, jerk)
        tdn = _change_time(vp - v1, accel, jerk)
        rest = straight - _change_dist(v0, vp, accel, jerk) - _change_dist(v1, vp, accel, jerk)
        cruise = rest / vp if vp > 0.0 and rest > 0.0 else 0.0
        row = plan[i]
        row[C_T0] = t
        row[C_TS] = tup + cruise + tdn
        row[C_V0] = v0
        row[C_VP] = vp
        row[C_V1] = v1
        row[C_TUP] = tup
        row[C_TDN] = tdn
        row[C_LEN] = straight
        row[C_AX] = wx[i] + ux[i] * cut[i]
        row[C_AY] = wy[i] + uy[i] * cut[i]
        t += row[C_TS]
        row[C_ARC] = 0.0
        row[C_TARC] = 0.0
        c = cut[i + 1]
        if i < n - 1 and v1 > 0.0 and c > 0.0:
            cross = ux[i] * uy[i + 1] - uy[i] * ux[i + 1]
            d = 1.0 if cross > 0.0 else -1.0
            turn = math.acos(max(-1.0, min(1.0, ux[i] * ux[i + 1] + uy[i] * uy[i + 1])))
            r = c * math.tan(0.5 * (math.pi - turn))
            bx = wx[i + 1] - ux[i] * c
            by = wy[i + 1] - uy[i] * c
            # centre: to the left (ccw turn) or right of the incoming direction
            row[C_CX] = bx - d * uy[i] * r
            row[C_CY] = by + d * ux[i] * r
            row[C_R] = r
            row[C_PHI0] = math.atan2(by - row[C_CY], bx - row[C_CX])
            row[C_DIR] = d
            row[C_ARC] = r * turn
            row[C_TARC] = row[C_ARC] / v1
            reached[i] = t + 0.5 * row[C_TARC]
            complete[i] = reached[i]
            t += row[C_TARC]
            row[C_WAIT] = 0.0
        else:
            reached[i] = t
            wait = max(hold[i], stop_extra[i])
            row[C_WAIT] = wait
            complete[i] = t + wait
            t += wait


@njit(cache=True)
def _straight_state(plan, i, tau, accel, jerk):
    """(distance along the straight, speed) tau seconds into leg i's straight."""
    row = plan[i]
    tup = row[C_TUP]
    tdn = row[C_TDN]
    ts = row[C_TS]
    if tau <= tup:
        return _change_state(tau, row[C_V0], row[C_VP], accel, jerk)
    d_up = _change_dist(row[C_V0], row[C_VP], accel, jerk)
    cruise = ts - tup - tdn
    if tau <= tup + cruise:
        return d_up + row[C_VP] * (tau - tup), row[C_VP]
    s, v = _change_state(tau - tup - cruise, row[C_VP], row[C_V1], accel, jerk)
    return d_up + row[C_VP] * cruise + s, v


@njit(cache=True)
def _sample_positions(wx, wy, plan, params, t, out_x, out_y, out_speed):
    n = plan.shape[0]
    accel = params[K_ACCEL]
    jerk = params[K_JERK]
    i = 0
    prev = -np.inf
    for k in range(t.shape[0]):
        tt = t[k]
        if tt < prev:          # unsorted samples: restart the leg pointer
            i = 0
        prev = tt
        if tt <= plan[0, C_T0]:
            out_x[k] = wx[0]
            out_y[k] = wy[0]
            out_speed[k] = 0.0
            continue
        while i < n - 1 and tt >= plan[i + 1, C_T0]:
            i += 1
        row = plan[i]
        tau = tt - row[C_T0]
        ex = wx[i + 1] - wx[i]
        ey = wy[i + 1] - wy[i]
        el = math.sqrt(ex * ex + ey * ey)
        ux = ex / el if el > 0.0 else 0.0
        uy = ey / el if el > 0.0 else 0.0
        if tau <= row[C_TS]:
            s, v = _straight_state(plan, i, tau, accel, jerk)
            s = min(s, row[C_LEN])
            out_x[k] = row[C_AX] + ux * s
            out_y[k] = row[C_AY] + uy * s
            out_speed[k] = v
        elif row[C_ARC] > 0.0 and tau <= row[C_TS] + row[C_TARC]:
            ang = row[C_PHI0] + row[C_DIR] * (row[C_V1] * (tau - row[C_TS])) / row[C_R]
            out_x[k] = row[C_CX] + row[C_R] * math.cos(ang)
            out_y[k] = row[C_CY] + row[C_R] * math.sin(ang)
            out_speed[k] = row[C_V1]
        else:
            if row[C_ARC] > 0.0:
                ang = row[C_PHI0] + row[C_DIR] * row[C_ARC] / row[C_R]
                out_x[k] = row[C_CX] + row[C_R] * math.cos(ang)
                out_y[k] = row[C_CY] + row[C_R] * math.sin(ang)
                out_speed[k] = row[C_V1]
            else:
                out_x[k] = wx[i + 1]
                out_y[k] = wy[i + 1]
                out_speed[k] = 0.0


@njit(cache=True)
def _yaw_targets(wx, wy, yaw_mode, yaw_arg, yaw_rate, psi0, complete, params, tstart, base_out,
                 delta_out, rate_out):
    """Per leg: when its heading target starts (the previous waypoint completes), from which
    heading, by how much and how fast (a step when the rate is the limit)."""
    n = wx.shape[0] - 1
    rmax = params[K_YAW_RATE]
    target = psi0
    for i in range(n):
        tstart[i] = complete[i - 1] if i > 0 else 0.0
        dx = wx[i + 1] - wx[i]
        dy = wy[i + 1] - wy[i]
        if yaw_mode[i] == 0:
            goal = math.atan2(dy, dx) if dx * dx + dy * dy > 0.0 else target
            d = wrap_pi(goal - target)
        elif yaw_mode[i] == 2:
            d = yaw_arg[i]
        else:
            d = wrap_pi(yaw_arg[i] - target)
            if yaw_mode[i] == 3 and d < 0.0:
                d += 2.0 * math.pi
            elif yaw_mode[i] == 4 and d > 0.0:
                d -= 2.0 * math.pi
        r = yaw_rate[i] if (yaw_mode[i] != 0 and yaw_rate[i] > 0.0) else rmax
        base_out[i] = target
        delta_out[i] = d
        rate_out[i] = min(r, rmax)
        target = target + d


@njit(cache=True)
def _turn_time(delta, rate, rmax, amax):
    """Time-optimal time to turn by |delta| with the target slewing at ``rate``."""
    d = abs(delta)
    r = min(rate, rmax)
    if amax <= 0.0:
        return d / r
    if d <= r * r / amax:
        return 2.0 * math.sqrt(d / amax)
    return d / r + r / amax


@njit(cache=True)
def _sample_yaw(tstart, base, delta, rate, params, t, out_psi):
    """Heading follower: the target ramps from base by delta at ``rate`` from tstart; the
    heading follows with rate MPC_YAWRAUTO_MAX and acceleration MPC_YAWRAUTO_ACC."""
    n = tstart.shape[0]
    rmax = params[K_YAW_RATE]
    amax = params[K_YAW_ACCEL]
    h = params[K_YAW_STEP]
    m = t.shape[0]
    psi = base[0]
    omega = 0.0
    k = 0
    while k < m and t[k] < 0.0:
        out_psi[k] = wrap_pi(psi)
        k += 1
    tcur = 0.0
    cur = 0
    guard = 0.0
    for kk in range(m):
        guard = max(guard, t[kk])
    guard += 120.0
    while k < m:
        while cur < n - 1 and tcur >= tstart[cur + 1]:
            cur += 1
        prog = rate[cur] * (tcur - tstart[cur])
        ramping = prog < abs(delta[cur])
        target = base[cur] + (math.copysign(prog, delta[cur]) if ramping else delta[cur])
        err = target - psi
        if (not ramping and abs(err) < 1e-4 and abs(omega) < 1e-4) or tcur > guard:
            psi = target
            omega = 0.0
            t_next = tstart[cur + 1] if cur < n - 1 else np.inf
            while k < m and t[k] < t_next:
                out_psi[k] = wrap_pi(psi)
                k += 1
            tcur = t_next
            continue
        # time-optimal approach: the fastest rate from which the heading can still stop
        want = math.copysign(math.sqrt(2.0 * amax * abs(err)), err) if amax > 0.0 else err / h
        if abs(want) > abs(err) / h:
            want = err / h
        if ramping:
            want += math.copysign(rate[cur], delta[cur])
        want = max(-rmax, min(rmax, want))
        if amax > 0.0:
            dw = amax * h
            omega += max(-dw, min(dw, want - omega))
        else:
            omega = want
        psi_new = psi + omega * h
        while k < m and t[k] < tcur + h:
            out_psi[k] = wrap_pi(psi + (psi_new - psi) * (t[k] - tcur) / h)
            k += 1
        psi = psi_new
        tcur += h


@njit(cache=True)
def fly(wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, psi0, params, t,
        out_x, out_y, out_psi, out_speed, out_reached):
    """Predict a PX4 mission (see the module doc; same arguments as arducopter.fly)."""
    n = wx.shape[0] - 1
    m = t.shape[0]
    if n <= 0:
        for k in range(m):
            out_x[k] = wx[0]
            out_y[k] = wy[0]
            out_psi[k] = wrap_pi(psi0)
            out_speed[k] = 0.0
        return 0.0
    plan = np.zeros((n, N_COLS))
    complete = np.empty(n)
    extra = np.zeros(n)
    _plan(wx, wy, speed, hold, extra, params, plan, out_reached, complete)
    # waypoints with a heading: wait there if the turn is not done on arrival
    tstart = np.empty(n)
    base = np.empty(n)
    delta = np.empty(n)
    rate = np.empty(n)
    _yaw_targets(wx, wy, yaw_mode, yaw_arg, yaw_rate, psi0, complete, params, tstart, base, delta, rate)
    need = np.zeros(n)
    again = False
    for i in range(n):
        if yaw_mode[i] == 1 or yaw_mode[i] == 3 or yaw_mode[i] == 4:
            need[i] = _turn_time(max(abs(delta[i]) - params[K_YAW_ERR], 0.0), rate[i],
                                 params[K_YAW_RATE], params[K_YAW_ACCEL])
            if tstart[i] + need[i] > out_reached[i] + 1e-9:
                extra[i] = 1e-9            # it will have to stop there: re-plan with a stop
                again = True
    if again:
        _plan(wx, wy, speed, hold, extra, params, plan, out_reached, complete)
        _yaw_targets(wx, wy, yaw_mode, yaw_arg, yaw_rate, psi0, complete, params, tstart, base, delta, rate)
        for i in range(n):
            if extra[i] > 0.0:
                # wait on arrival until the turn is done (times relative to the leg's start)
                extra[i] = max(need[i] - (out_reached[i] - tstart[i]), 1e-9)
        _plan(wx, wy, speed, hold, extra, params, plan, out_reached, complete)
        _yaw_targets(wx, wy, yaw_mode, yaw_arg, yaw_rate, psi0, complete, params, tstart, base, delta, rate)
    for i in range(n):
        out_reached[i] = complete[i]
    _sample_positions(wx, wy, plan, params, t, out_x, out_y, out_speed)
    if m > 0:
        ordered = True
        for k in range(1, m):
            if t[k] < t[k - 1]:
                ordered = False
                break
        if ordered:
            _sample_yaw(tstart, base, delta, rate, params, t, out_psi)
        else:
            order = np.argsort(t)
            ps = np.empty(m)
            _sample_yaw(tstart, base, delta, rate, params, t[order], ps)
            for k in range(m):
                out_psi[order[k]] = ps[k]
    return complete[n - 1]
