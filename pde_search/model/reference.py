"""Reference evaluator: plain numpy over the whole grid, written to be obviously right.

It is the test oracle for every other evaluator (SPEC section 4). For each look i,
in time order, it moves every cell centre by the drift ``v t_i``, tests it against the
look's footprint F_i (closed convex polygon: all edge cross products >= 0), multiplies
the survival of each covered cell by ``1 - P_D,i``, and sums ``mass * (1 - survival)``.
Memory and time grow with the map area; use it for tests and benchmarks only. A belief is
:class:`pde_search.model.belief.Belief` (a Gaussian) or :class:`pde_search.model.prior.RegionBelief`
(a prior of regions): the oracle only needs its ``grid()``, cell centres and drift.
"""
from __future__ import annotations

import numpy as np

from .belief import Belief
from .looks import Looks, path_looks
from .prior import RegionBelief, belief_of


def covered_mask(polygon: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """True where the point (px, py) lies in the closed CCW convex polygon (4, 2)."""
    inside = np.ones(px.shape, dtype=bool)
    for e in range(4):
        ax, ay = polygon[e]
        bx, by = polygon[(e + 1) % 4]
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0.0
    return inside


def covered_by_looks(belief: Belief | RegionBelief, looks: Looks):
    """Yield (i, covered) for each look in time order: the (ny, nx) mask of cells whose centre,
    moved by v t_i, lies in the footprint F_i."""
    cx, cy = np.meshgrid(belief.centres_x(), belief.centres_y())
    vx, vy = belief.velocity_xy
    for i in np.argsort(looks.t_s, kind="stable"):
        t = looks.t_s[i]
        yield int(i), covered_mask(looks.polygon(i), cx + vx * t, cy + vy * t)


def looks_curve(belief: Belief | RegionBelief, looks: Looks) -> np.ndarray:
    """Cumulative detection probability after each look, looks ordered by time (stable)."""
    mass = belief.grid()
    survival = np.ones_like(mass)
    curve = []
    for i, covered in covered_by_looks(belief, looks):
        survival = np.where(covered, survival * (1.0 - looks.p_d[i]), survival)
        curve.append(float(np.sum(mass * (1.0 - survival))))
    return np.array(curve)


def looks_survival(belief: Belief | RegionBelief, looks: Looks) -> np.ndarray:
    """(ny, nx) probability that a target in each cell survived (was not detected by) every look."""
    survival = np.ones((belief.ny, belief.nx))
    for i, covered in covered_by_looks(belief, looks):
        survival = np.where(covered, survival * (1.0 - looks.p_d[i]), survival)
    return survival


def looks_first_detection(belief: Belief | RegionBelief, looks: Looks) -> np.ndarray:
    """First-detection probabilities, looks ordered by time, each computed on its own:
    sum over the cells of look i of mass * survival before i * P_D,i."""
    mass = belief.grid()
    survival = np.ones_like(mass)
    first = []
    for i, covered in covered_by_looks(belief, looks):
        first.append(float(np.sum(np.where(covered, mass * survival * looks.p_d[i], 0.0))))
        survival = np.where(covered, survival * (1.0 - looks.p_d[i]), survival)
    return np.array(first)


# ------------------------------------------------- the paper's path (waypoints 0..N)
def reference_curve(problem, xs, ys, psis) -> np.ndarray:
    """Cumulative detection probability P_1..P_N of the paper's path (waypoints 0..N)."""
    return looks_curve(belief_of(problem), path_looks(problem, xs, ys, psis))


def reference_first_detection(problem, xs, ys, psis) -> np.ndarray:
    """First-detection probabilities p_1..p_N of the paper's path, each computed on its own."""
    return looks_first_detection(belief_of(problem), path_looks(problem, xs, ys, psis))
