"""Where the person probably is at mission start: highest-density regions and a coarse mass grid.

The initial belief b0 is an isotropic Gaussian N(mu0, sigma^2 I) truncated to the search
area [0, W] x [0, H] (:mod:`pde_search.model.belief`); at time t (seconds after the person
was last seen) it is b0 moved by the drift v t. Inside the area the density of b0 falls
with the distance from mu0, so its highest-density region of probability p is the disc
of some radius r_p around mu0 clipped to the area, moved by v t. For an untruncated
Gaussian r_p = sigma sqrt(-2 ln(1 - p)); the truncation puts more mass near mu0, so r_p is
smaller. It is found here from the exact mass of disc ∩ area:

    M(r) = (1 / (2 pi Z)) ∫ (1 - exp(-min(r, d(theta))^2 / (2 sigma^2))) dtheta

where d(theta) is the distance from mu0 to the area's edge along direction theta (the
area is convex, so every ray leaves it once) and Z the mass of the untruncated Gaussian
inside the area.
"""
from __future__ import annotations

import math

import numpy as np

from .problem import Problem

#: angular samples of the mass integral (midpoint rule; the error is below 1e-7)
_ANGLES = 8192
#: vertices of the full circle before clipping
_CIRCLE_VERTICES = 180
#: most coarse cells along each side of the area (the heat map grid)
MAX_GRID_CELLS = 64


def _phi(z: float) -> float:
    """Standard normal CDF."""
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def _axis_mass(lo: float, hi: float, mu: float, sigma: float) -> float:
    """Mass of N(mu, sigma^2) in [lo, hi] (0 if empty)."""
    if hi <= lo:
        return 0.0
    # subtract the tails on the far side of the mean: no difference of two numbers near 1
    if lo >= mu:
        return _phi((mu - lo) / sigma) - _phi((mu - hi) / sigma)
    return _phi((hi - mu) / sigma) - _phi((lo - mu) / sigma)


def _edge_distances(problem: Problem, theta: np.ndarray) -> np.ndarray:
    """d(theta): distance (m) from mu0 to the edge of the area along each direction."""
    mx, my = problem.mu0_xy
    c, s = np.cos(theta), np.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(c > 0, (problem.width_m - mx) / c, np.where(c < 0, -mx / c, np.inf))
        dy = np.where(s > 0, (problem.height_m - my) / s, np.where(s < 0, -my / s, np.inf))
    return np.maximum(np.minimum(dx, dy), 0.0)


def _mass_within_of(problem: Problem):
    """``mass_within(problem, .)`` as a function of the radius alone: the edge distances, sigma and Z,
    which do not depend on the radius, computed once (a bisection asks for 60 radii)."""
    theta = (np.arange(_ANGLES) + 0.5) * (2.0 * math.pi / _ANGLES)
    d = _edge_distances(problem, theta)
    s2 = 2.0 * problem.sigma_m**2
    z = area_mass(problem)

    def mass(radius_m: float) -> float:
        with np.errstate(divide="ignore"):  # sigma so small that s2 underflows to 0: the disc holds everything
            inside = np.mean(-np.expm1(-np.minimum(radius_m, d) ** 2 / s2))
        return float(inside / z)

    return mass


def mass_within(problem: Problem, radius_m: float) -> float:
    """Probability that the person is within ``radius_m`` of mu0 at t = 0 (b0, truncated to the area)."""
    return _mass_within_of(problem)(radius_m)


def area_mass(problem: Problem) -> float:
    """Z: mass of the untruncated Gaussian N(mu0, sigma^2 I) inside the area."""
    mx, my = problem.mu0_xy
    s = problem.sigma_m
    return _axis_mass(0.0, problem.width_m, mx, s) * _axis_mass(0.0, problem.height_m, my, s)


def region_radius(problem: Problem, probability: float) -> float:
    """r_p (m): the disc of this radius around mu0, clipped to the area, holds ``probability`` of b0."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability}")
    mx, my = problem.mu0_xy
    hi = max(math.hypot(x - mx, y - my) for x in (0.0, problem.width_m) for y in (0.0, problem.height_m))
    lo = 0.0
    mass_within_radius = _mass_within_of(problem)
    for _ in range(60):  # bisection to ~1e-18 of the diagonal
        mid = 0.5 * (lo + hi)
        if mass_within_radius(mid) < probability:
            lo = mid
        else:
            hi = mid
    return hi


def _clip_to_rectangle(points: list[tuple[float, float]], w: float, h: float) -> list[tuple[float, float]]:
    """Sutherland-Hodgman clipping of a polygon to [0, w] x [0, h] (orientation kept)."""
    def clip(pts, inside, cross):
        out = []
        for i, cur in enumerate(pts):
            prev = pts[i - 1]
            if inside(cur):
                if not inside(prev):
                    out.append(cross(prev, cur))
                out.append(cur)
            elif inside(prev):
                out.append(cross(prev, cur))
        return out

    def at_x(x0):
        return lambda a, b: (x0, a[1] + (b[1] - a[1]) * (x0 - a[0]) / (b[0] - a[0]))

    def at_y(y0):
        return lambda a, b: (a[0] + (b[0] - a[0]) * (y0 - a[1]) / (b[1] - a[1]), y0)

    pts = points
    for inside, cross in ((lambda p: p[0] >= 0.0, at_x(0.0)), (lambda p: p[0] <= w, at_x(w)),
                          (lambda p: p[1] >= 0.0, at_y(0.0)), (lambda p: p[1] <= h, at_y(h))):
        pts = clip(pts, inside, cross)
        if not pts:
            break
    dedup = []
    for p in pts:
        if not dedup or math.hypot(p[0] - dedup[-1][0], p[1] - dedup[-1][1]) > 1e-9:
            dedup.append(p)
    while len(dedup) > 1 and math.hypot(dedup[0][0] - dedup[-1][0], dedup[0][1] - dedup[-1][1]) <= 1e-9:
        dedup.pop()
    return dedup


def region_polygon(problem: Problem, probability: float, t_s: float | None = None):
    """The highest-density region of ``probability`` at time ``t_s`` (default mission start).

    Returns (radius_m, ring): ring is a closed counter-clockwise list of (x, y) local
    metres, the disc of radius r_p around mu0 clipped to the area, moved by v t_s.
    """
    t = problem.t_start_s if t_s is None else t_s
    r = region_radius(problem, probability)
    mx, my = problem.mu0_xy
    a = np.arange(_CIRCLE_VERTICES) * (2.0 * math.pi / _CIRCLE_VERTICES)
    circle = [(mx + r * math.cos(v), my + r * math.sin(v)) for v in a]
    ring = _clip_to_rectangle(circle, problem.width_m, problem.height_m)
    vx, vy = problem.target_velocity_xy_mps
    ring = [(x + vx * t, y + vy * t) for x, y in ring]
    ring.append(ring[0])
    return r, ring


def coarse_grid(problem: Problem, t_s: float | None = None, max_cells: int = MAX_GRID_CELLS) -> dict:
    """Exact masses of the belief at time ``t_s`` (default mission start) on a coarse grid over the area.

    The grid has nx x ny cells of cell_x_m x cell_y_m covering [0, W] x [0, H] exactly
    (at most ``max_cells`` a side, never finer than the planning grid); cell (i, j)
    (i east, j north from the south-west corner) holds ``mass_x[i] * mass_y[j]``.
    ``mass_in_area`` is their sum: less than 1 once the person may have walked out.
    """
    t = problem.t_start_s if t_s is None else t_s
    w, h, s = problem.width_m, problem.height_m, problem.sigma_m
    mx, my = problem.mu0_xy
    vx, vy = problem.target_velocity_xy_mps
    nx = max(1, min(max_cells, math.ceil(w / problem.cell_m - 1e-9)))
    ny = max(1, min(max_cells, math.ceil(h / problem.cell_m - 1e-9)))
    cx, cy = w / nx, h / ny

    def masses(n, c, extent, mu, shift):
        z = _axis_mass(0.0, extent, mu, s)
        out = []
        for i in range(n):  # b0 mass of the cell moved back by the drift, within the area
            lo, hi = max(i * c - shift, 0.0), min((i + 1) * c - shift, extent)
            out.append(_axis_mass(lo, hi, mu, s) / z)
        return out

    mass_x = masses(nx, cx, w, mx, vx * t)
    mass_y = masses(ny, cy, h, my, vy * t)
    return {"t_since_last_seen_s": float(t), "nx": nx, "ny": ny, "cell_x_m": cx, "cell_y_m": cy,
            "mass_x": mass_x, "mass_y": mass_y, "mass_in_area": float(sum(mass_x) * sum(mass_y))}
