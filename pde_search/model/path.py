"""Polar path encoding (paper eqs. 21-27, SPEC section 5).

A path is a gene vector U = (rho_1, psi_1, ..., rho_N, psi_N): step lengths in metres
and headings in radians counter-clockwise from east. Decoding applies the rules every
optimiser shares:

- rho is clamped to [rho_min, rho_max], psi to [-pi, pi];
- with a turn limit, the heading change from the previous step is clamped to
  [-max_turn, max_turn] (psi_0 is the problem's start heading);
- each waypoint is clamped into the search area [0, W] x [0, H] (as the authors' code).

The camera at look k faces psi_k.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..angles import wrap_angle
from .problem import Problem

TWO_PI = 2.0 * math.pi


@nb.njit(cache=True, inline="always")
def decode_step(rho_gene, psi_gene, x, y, prev, width, height, rho_min, rho_max, max_turn):
    """One step of the decoding: (x, y, psi, cos psi, sin psi) of the next waypoint."""
    rho = min(max(rho_gene, rho_min), rho_max)
    psi = min(max(psi_gene, -math.pi), math.pi)
    if max_turn > 0.0:
        d = wrap_angle(psi - prev)
        d = min(max(d, -max_turn), max_turn)
        psi = prev + d
        if psi >= math.pi:
            psi -= 2.0 * math.pi
        elif psi < -math.pi:
            psi += 2.0 * math.pi
    c = math.cos(psi)
    s = math.sin(psi)
    x = min(max(x + rho * c, 0.0), width)
    y = min(max(y + rho * s, 0.0), height)
    return x, y, psi, c, s


@nb.njit(cache=True)
def decode_into(genes, x0, y0, psi0, width, height, rho_min, rho_max, max_turn, xs, ys, psis):
    """Decode one gene vector into waypoints 0..N (xs, ys, psis of length N+1).

    max_turn <= 0 means no turn limit.
    """
    n = genes.shape[0] // 2
    x = x0
    y = y0
    prev = psi0
    xs[0] = x0
    ys[0] = y0
    psis[0] = psi0
    for k in range(n):
        x, y, psi, c, s = decode_step(genes[2 * k], genes[2 * k + 1], x, y, prev, width, height, rho_min, rho_max,
                                      max_turn)
        xs[k + 1] = x
        ys[k + 1] = y
        psis[k + 1] = psi
        prev = psi
    return xs, ys, psis


@nb.njit(cache=True)
def decode_looks_into(genes, x0, y0, psi0, width, height, rho_min, rho_max, max_turn, x, y, psi, cos_psi, sin_psi):
    """:func:`decode_into` writing looks 1..n instead of waypoints 0..n: x, y, psi and the cosine
    and sine of psi (arrays of length n = genes.shape[0] // 2), for the fast evaluator."""
    n = genes.shape[0] // 2
    xk = x0
    yk = y0
    prev = psi0
    for k in range(n):
        xk, yk, p, c, s = decode_step(genes[2 * k], genes[2 * k + 1], xk, yk, prev, width, height, rho_min, rho_max,
                                      max_turn)
        x[k] = xk
        y[k] = yk
        psi[k] = p
        cos_psi[k] = c
        sin_psi[k] = s
        prev = p


def gene_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the 2N genes."""
    n = problem.looks
    lo = np.tile([problem.rho_min_m, -math.pi], n)
    hi = np.tile([problem.rho_max_m, math.pi], n)
    return lo, hi


def uniform_genes(problem: Problem, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Gene vectors drawn uniformly within the bounds: shape (2N,) or (n, 2N)."""
    lo, hi = gene_bounds(problem)
    return rng.uniform(lo, hi, size=None if n is None else (n, lo.size))


def decode_args(problem: Problem) -> tuple:
    """The scalar arguments of :func:`decode_into` for a problem."""
    max_turn = math.radians(problem.max_turn_deg) if problem.max_turn_deg is not None else -1.0
    return (
        float(problem.start_xy[0]),
        float(problem.start_xy[1]),
        float(problem.start_heading_rad),
        float(problem.width_m),
        float(problem.height_m),
        float(problem.rho_min_m),
        float(problem.rho_max_m),
        max_turn,
    )


class Path:
    """Decoded flight path: waypoints 0..N in metres and headings in radians."""

    def __init__(self, xs: np.ndarray, ys: np.ndarray, psis: np.ndarray):
        self.xs, self.ys, self.psis = xs, ys, psis

    @property
    def looks(self) -> int:
        return len(self.xs) - 1

    @classmethod
    def from_genes(cls, problem: Problem, genes: np.ndarray) -> "Path":
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        if genes.shape != (2 * problem.looks,):
            raise ValueError(f"expected {2 * problem.looks} genes, got shape {genes.shape}")
        n = problem.looks + 1
        xs, ys, psis = np.empty(n), np.empty(n), np.empty(n)
        decode_into(genes, *decode_args(problem), xs, ys, psis)
        return cls(xs, ys, psis)

    def to_genes(self) -> np.ndarray:
        """Genes that decode back to this path when it is feasible (inverse of decoding)."""
        dx = np.diff(self.xs)
        dy = np.diff(self.ys)
        g = np.empty(2 * self.looks)
        g[0::2] = np.hypot(dx, dy)
        g[1::2] = self.psis[1:]
        return g
