"""IAMSAR search patterns as baselines: parallel track (lawnmower) and expanding square.

These are the patterns a field team flies today (IAMSAR Manual, Vol. II, ch. 5). Each
is built within the same problem as every optimiser: it starts at the UAV start, flies
at the step limit rho_max per look for exactly N looks, and is encoded as polar genes,
so the shared decoder applies the same turn and area limits and the rest of the
system (worker, CLI, GeoJSON, export) needs no special case. Camera heading = direction
of travel (psi_k of each step).

How a pattern is built (all distances in metres, v the UAV speed rho_max / dt):

1. The datum is the last known position drifted by the (known) target velocity to the
   time the pattern is centred on: mu0 + v_target t (an IAMSAR datum with drift).
2. The UAV flies straight from its start to the commence search point (CSP), looking
   all the way; the pattern's looks start wherever the transit ends.
3. The polyline start -> CSP -> pattern legs is sampled at arc length k rho_max,
   k = 1..N: waypoint k is the point at that arc length (corners are cut by a chord,
   so no step is longer than rho_max).

- ``parallel_track``: legs of length L along heading theta, separated by track spacing
  S, alternately in both directions, stepping to one side (left or right of theta).
  The rectangle of n legs is centred on the datum at mid-pattern time; the CSP is its
  first corner. n, and hence L = (remaining path length - (n - 1) S) / n, is part of the
  grid search.
- ``expanding_square``: CSP at the datum where the UAV meets the drifting belief mean
  (or at the datum of mid-pattern time); legs S, S, 2S, 2S, 3S, ... with 90 degree turns
  all to the same side, first leg heading theta.

Best over orientation and spacing: a small grid (theta every 30 degrees, both turn
sides, S a few multiples of the footprint's mean width, plus the leg count / datum time
above) is scored by the same fitness through :meth:`Optimizer.evaluate` (one parallel
batch) and the best candidate is returned; ties go to the first in grid order.

The patterns are deterministic: ``iterative = False``; ``population`` and ``iterations``
are accepted (one interface) but ignored, the seed is recorded but unused. The progress
callback is called once, as iteration 0 of 0, after the grid has been scored, and the
cancel check is polled then. ``history`` has that one value; ``evaluations`` is the
grid size.

With the paper's budgets (30-200 looks at 15 m from a start hundreds of metres from the
datum) much of a pattern's length is the straight transit; the grid search also decides
how much of the remaining length goes into the pattern around the datum.
"""
from __future__ import annotations

import math

import numpy as np

from .base import Optimizer

ORIENTATIONS_DEG = tuple(range(0, 360, 30))
SIDES = (1, -1)  # +1: step/turn to the left (CCW) of the leg heading, -1: to the right


def polyline_genes(points: np.ndarray, step: float, looks: int) -> np.ndarray:
    """Polar genes of ``looks`` steps along a polyline, waypoint k at arc length k * step.

    points: (M, 2) vertices, points[0] = start. The polyline's last segment is extended
    as needed so the path is long enough. A zero-length step keeps the previous heading.
    """
    pts = np.asarray(points, dtype=float)
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    keep = lengths > 1e-12
    pts = np.vstack([pts[:1], pts[1:][keep]])
    seg, lengths = seg[keep], lengths[keep]
    if lengths.size == 0:
        raise ValueError("polyline has no length")
    need = looks * step - lengths.sum()
    if need > 0:  # extend the last segment
        pts[-1] = pts[-1] + seg[-1] / lengths[-1] * (need + step)
        seg = np.diff(pts, axis=0)
        lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.arange(1, looks + 1) * step
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, lengths.size - 1)
    t = (s - cum[i]) / lengths[i]
    wp = pts[i] + seg[i] * t[:, None]
    wp = np.vstack([pts[:1], wp])
    d = np.diff(wp, axis=0)
    rho = np.hypot(d[:, 0], d[:, 1])
    psi = np.arctan2(d[:, 1], d[:, 0])
    for k in range(looks):  # degenerate steps keep the heading of travel
        if rho[k] < 1e-12:
            psi[k] = psi[k - 1] if k else math.atan2(seg[0, 1], seg[0, 0])
    genes = np.empty(2 * looks)
    genes[0::2] = rho
    genes[1::2] = psi
    return genes


def parallel_track_polyline(csp, theta: float, side: int, spacing: float, leg: float, n_legs: int) -> np.ndarray:
    """Vertices of a parallel track starting at ``csp`` (without the start point)."""
    u = np.array([math.cos(theta), math.sin(theta)])
    w = side * np.array([-u[1], u[0]])
    p = np.asarray(csp, dtype=float)
    out = [p]
    direction = 1.0
    for k in range(n_legs):
        p = p + direction * leg * u
        out.append(p)
        if k < n_legs - 1:
            p = p + spacing * w
            out.append(p)
        direction = -direction
    return np.array(out)


def expanding_square_polyline(csp, theta: float, side: int, spacing: float, total_length: float) -> np.ndarray:
    """Vertices of an expanding square from ``csp``: legs S, S, 2S, 2S, ... turning 90 deg to ``side``."""
    p = np.asarray(csp, dtype=float)
    out = [p]
    length = 0.0
    k = 0
    while length < total_length:
        heading = theta + side * k * math.pi / 2
        leg = spacing * (k // 2 + 1)
        p = p + leg * np.array([math.cos(heading), math.sin(heading)])
        out.append(p)
        length += leg
        k += 1
    return np.array(out)


def _intercept_time(start, mu0, vel, speed) -> float:
    """Earliest t >= 0 with |mu0 + vel t - start| = speed t (inf when it cannot be reached)."""
    d = np.asarray(mu0, float) - np.asarray(start, float)
    v = np.asarray(vel, float)
    a = v @ v - speed**2
    b = 2 * d @ v
    c = d @ d
    if c == 0:
        return 0.0
    if abs(a) < 1e-12:
        return -c / b if b < 0 else math.inf
    disc = b * b - 4 * a * c
    if disc < 0:
        return math.inf
    roots = [(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]
    pos = [r for r in roots if r >= 0]
    return min(pos) if pos else math.inf


class _Pattern(Optimizer):
    """Shared machinery: build a grid of candidate paths, score them in one batch."""

    iterative = False

    def __init__(self, problem, *, seeds_only: bool = False, **kw):
        #: only candidate paths for another planner's seeds (flyable_pde): its take-off may lie outside the area
        self.seeds_only = bool(seeds_only)
        super().__init__(problem, **kw)
        self.iterations = 0  # deterministic: no iterations, population ignored
        p = problem
        self.step_m = float(p.rho_max_m)
        self.speed = self.step_m / float(p.dt_s)
        self.total_m = p.looks * self.step_m
        fp = p.footprint
        self.swath_m = 0.5 * (fp.w1 + fp.w2)
        self.start = np.asarray(p.start_xy, dtype=float)
        self.mu0 = np.asarray(p.mu0_xy, dtype=float)
        self.vel = np.asarray(p.target_velocity_xy_mps, dtype=float)
        self.candidates: list[dict] = []
        self.best_params: dict | None = None

    def datum(self, t_s: float) -> np.ndarray:
        return self.mu0 + self.vel * t_s

    def candidate_paths(self):
        """Yield (params, vertices) for every grid point; vertices start at the UAV start."""
        raise NotImplementedError

    def init_population(self) -> None:
        params, genes = [], []
        for prm, verts in self.candidate_paths():
            params.append(prm)
            genes.append(polyline_genes(verts, self.step_m, self.problem.looks))
        genes = np.array(genes)
        fit = self.evaluate(genes)
        self.candidates = params
        b = int(np.argmax(fit))
        self.best_params = dict(params[b], fitness=float(fit[b]))

    def step(self) -> None:  # never called: iterations == 0
        raise RuntimeError(f"{self.name} is not iterative")


class ParallelTrack(_Pattern):
    """IAMSAR parallel track search (PS), best over orientation, side, spacing and leg count."""

    name = "parallel_track"
    spacing_factors = (0.5, 0.75, 1.0, 1.5, 2.0)
    leg_counts = (1, 2, 3, 4, 6, 8, 12)

    def candidate_paths(self):
        for theta_deg in ORIENTATIONS_DEG:
            theta = math.radians(theta_deg)
            u = np.array([math.cos(theta), math.sin(theta)])
            for side in SIDES:
                w = side * np.array([-u[1], u[0]])
                for sf in self.spacing_factors:
                    s = sf * self.swath_m
                    for n in self.leg_counts:
                        csp = self.start.copy()
                        leg = 0.0
                        for _ in range(4):  # fixed point: the transit length sets the pattern size
                            transit = float(np.hypot(*(csp - self.start)))
                            remaining = self.total_m - transit
                            leg = max((remaining - (n - 1) * s) / n, self.step_m)
                            t_mid = (transit + 0.5 * max(remaining, 0.0)) / self.speed
                            centre = self.datum(t_mid)
                            csp = centre - 0.5 * leg * u - 0.5 * (n - 1) * s * w
                        verts = np.vstack([self.start, parallel_track_polyline(csp, theta, side, s, leg, n)])
                        yield ({"orientation_deg": theta_deg, "side": side, "spacing_m": s, "legs": n,
                                "leg_m": leg, "csp": csp.tolist()}, verts)


class ExpandingSquare(_Pattern):
    """IAMSAR expanding square search (SS), best over orientation, turn side, spacing and datum time."""

    name = "expanding_square"
    spacing_factors = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
    datum_leads = (0.0, 0.5)  # CSP at the intercept datum, or at the datum of mid-pattern time

    def candidate_paths(self):
        t_meet = _intercept_time(self.start, self.mu0, self.vel, self.speed)
        if not math.isfinite(t_meet):
            t_meet = 0.0
        for lead in self.datum_leads:
            csp = self.datum(t_meet)
            if lead:
                for _ in range(4):  # fixed point: CSP at the datum of the pattern's middle
                    transit = float(np.hypot(*(csp - self.start)))
                    remaining = max(self.total_m - transit, 0.0) / self.speed
                    csp = self.datum(transit / self.speed + lead * remaining)
            transit = float(np.hypot(*(csp - self.start)))
            remaining_m = max(self.total_m - transit, self.step_m)
            for theta_deg in ORIENTATIONS_DEG:
                theta = math.radians(theta_deg)
                for side in SIDES:
                    for sf in self.spacing_factors:
                        s = sf * self.swath_m
                        verts = np.vstack([self.start, expanding_square_polyline(csp, theta, side, s, remaining_m)])
                        yield ({"orientation_deg": theta_deg, "side": side, "spacing_m": s, "datum_lead": lead,
                                "csp": csp.tolist()}, verts)
