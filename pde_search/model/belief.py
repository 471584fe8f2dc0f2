"""Initial belief: isotropic Gaussian truncated to the search area (SPEC section 4).

The truncated Gaussian is separable, so the exact mass of cell (i, j) is
``mass_x[i] * mass_y[j]``; only these two 1-D arrays are ever stored, so memory
grows with the side of the map, not with its area.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidParameter

if TYPE_CHECKING:  # (problem.py checks the belief: no import cycle at run time)
    from .problem import Problem

_SQRT2 = math.sqrt(2.0)
#: least probability mass of the untruncated Gaussian inside the area, per axis: below it the cell
#: masses, differences of CDF values, lose more than 1e-10 of their relative precision to rounding
MIN_AXIS_MASS = 1e-6


def axis_mass_inside(extent_m: float, mu: float, sigma: float) -> float:
    """P(0 <= X <= extent) for X ~ N(mu, sigma^2), computed as :func:`axis_masses` normalises."""
    z0, z1 = (0.0 - mu) / (sigma * _SQRT2), (extent_m - mu) / (sigma * _SQRT2)
    if extent_m <= mu:
        return 0.5 * math.erfc(-z1) - 0.5 * math.erfc(-z0)
    return 0.5 * math.erfc(z0) - 0.5 * math.erfc(z1)


def check_belief(width_m: float, height_m: float, mu0_xy, sigma_m: float) -> None:
    """Raise :class:`InvalidParameter` (``sigma_m``) when the truncated belief cannot be computed to precision."""
    for axis, extent, mu in (("x", width_m, mu0_xy[0]), ("y", height_m, mu0_xy[1])):
        mass = axis_mass_inside(extent, mu, sigma_m)
        if not mass >= MIN_AXIS_MASS:
            raise InvalidParameter(
                "sigma_m", f"{sigma_m:g} m is so wide for a {extent:g} m side that only {mass:.3g} of the belief's "
                           f"mass along {axis} lies inside the search area (at least {MIN_AXIS_MASS:g} is needed to "
                           "compute the cell masses to precision): the belief has no mass inside the search area")


def axis_masses(n_cells: int, cell_m: float, extent_m: float, mu: float, sigma: float) -> np.ndarray:
    """Exact probability mass of each of ``n_cells`` intervals [i c, (i+1) c] ∩ [0, extent].

    The 1-D Gaussian N(mu, sigma^2) is truncated to [0, extent] and normalised, so
    the result sums to 1 (up to rounding).
    """
    edges = np.minimum(np.arange(n_cells + 1, dtype=float) * cell_m, extent_m)
    # Differences of the CDF, taken on the side of the mean where they are not
    # a difference of two numbers close to 1.
    with np.errstate(over="ignore"):  # sigma tiny against a cell: z = +-inf, where erfc is exactly 0 or 2
        z = (edges - mu) / (sigma * _SQRT2)
    lower = np.array([0.5 * math.erfc(-v) for v in z])  # P(X < e), accurate for e < mu
    upper = np.array([0.5 * math.erfc(v) for v in z])  # P(X > e), accurate for e > mu
    masses = np.where(edges[1:] <= mu, lower[1:] - lower[:-1], upper[:-1] - upper[1:])
    total = lower[-1] - lower[0] if edges[-1] <= mu else (upper[0] - upper[-1])
    if not total > 0:
        raise InvalidParameter("sigma_m", "belief has no mass inside the search area")
    # cells straddling mu: exact either way; use 1 - both tails
    straddle = (edges[:-1] < mu) & (edges[1:] > mu)
    masses = np.where(straddle, 1.0 - lower[:-1] - upper[1:], masses)
    return masses / total


class Belief:
    """The initial belief b0 of a problem on its grid, and how it moves.

    mass_x (nx,), mass_y (ny,): 1-D cell masses; cell (i, j) has mass
    ``mass_x[i] * mass_y[j]``, centre ``((i + 0.5) c, (j + 0.5) c)``. b0 is the belief
    at the reference time t = 0 (the person last seen at mu0); at time t it is b0
    translated by ``velocity_xy * t`` (m/s, the target drift), untruncated.
    """

    def __init__(self, problem: Problem):
        if problem.scenarios:  # not one Gaussian: each scenario's belief is (Problem.scenario_problems)
            raise ValueError("a mixture target has one belief per scenario: use problem.scenario_problems() "
                             "(or pde_search.model.mixture.make_evaluator for J)")
        if problem.regions:  # not a Gaussian: pde_search.model.prior.RegionBelief (belief_of)
            raise ValueError("a prior of regions is not a Gaussian: use pde_search.model.prior.belief_of(problem)")
        self.problem = problem
        nx, ny = problem.grid_shape
        c = problem.cell_m
        self.nx, self.ny, self.cell_m = nx, ny, c
        self.mass_x = axis_masses(nx, c, problem.width_m, problem.mu0_xy[0], problem.sigma_m)
        self.mass_y = axis_masses(ny, c, problem.height_m, problem.mu0_xy[1], problem.sigma_m)
        self.velocity_xy = (float(problem.target_velocity_xy_mps[0]), float(problem.target_velocity_xy_mps[1]))

    def centres_x(self) -> np.ndarray:
        return (np.arange(self.nx) + 0.5) * self.cell_m

    def centres_y(self) -> np.ndarray:
        return (np.arange(self.ny) + 0.5) * self.cell_m

    def grid(self) -> np.ndarray:
        """Full (ny, nx) mass array — for plots and the reference evaluator only."""
        return np.outer(self.mass_y, self.mass_x)
