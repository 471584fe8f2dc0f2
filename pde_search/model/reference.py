"""Reference evaluator: plain numpy over the whole grid, written to be obviously right.

It is the test oracle for every other evaluator (SPEC section 4). For each look k it
moves every cell centre by k v dt, tests it against the footprint F_k (closed convex
polygon: all edge cross products >= 0), counts the looks n covering each cell, and
sums ``mass * (1 - (1 - P_D)**n)``. Memory and time grow with the map area; use it
for tests and benchmarks only.
"""
from __future__ import annotations

import numpy as np

from .belief import Belief
from .camera import footprint_polygon
from .problem import Problem


def covered_mask(polygon: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """True where the point (px, py) lies in the closed CCW convex polygon (4, 2)."""
    inside = np.ones(px.shape, dtype=bool)
    for e in range(4):
        ax, ay = polygon[e]
        bx, by = polygon[(e + 1) % 4]
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0.0
    return inside


def covered_cells(problem: Problem, xs, ys, psis):
    """Yield (mass, covered) for looks k = 1..N: the (ny, nx) cell masses and the mask of
    cells whose centre, moved by k v dt, lies in the footprint F_k."""
    belief = Belief(problem)
    mass = belief.grid()
    cx, cy = np.meshgrid(belief.centres_x(), belief.centres_y())
    shape = problem.footprint
    shift_x = problem.target_velocity_xy_mps[0] * problem.dt_s
    shift_y = problem.target_velocity_xy_mps[1] * problem.dt_s
    for k in range(1, len(xs)):
        polygon = footprint_polygon(shape, xs[k], ys[k], psis[k])
        yield mass, covered_mask(polygon, cx + k * shift_x, cy + k * shift_y)


def reference_curve(problem: Problem, xs, ys, psis) -> np.ndarray:
    """Cumulative detection probability P_1..P_N for waypoints 0..N."""
    q = 1.0 - problem.detection_probability
    looks_seen, curve = 0, []
    for mass, covered in covered_cells(problem, xs, ys, psis):
        looks_seen = looks_seen + covered
        curve.append(float(np.sum(mass * (1.0 - q**looks_seen))))
    return np.array(curve)


def reference_first_detection(problem: Problem, xs, ys, psis) -> np.ndarray:
    """First-detection probabilities p_1..p_N, each computed on its own.

    p_k = sum over cells of mass * (1 - P_D)**n_{k-1} * P_D * [cell covered at look k]:
    the target survived the k - 1 earlier looks and is seen at look k.
    """
    p_d = problem.detection_probability
    looks_seen, first = 0, []
    for mass, covered in covered_cells(problem, xs, ys, psis):
        survived = (1.0 - p_d) ** looks_seen
        first.append(float(np.sum(np.where(covered, mass * survived * p_d, 0.0))))
        looks_seen = looks_seen + covered
    return np.array(first)
