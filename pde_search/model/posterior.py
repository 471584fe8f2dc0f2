"""A search of several sorties: what the looks already flown (and found nothing) say (SPEC section 4,
"Looks in general").

Let A be the looks already flown without a detection (each with its own pose, time and
P_D) and B a candidate next sortie; J is the exact detection probability on the prior.
Every look detects independently given the person's track, so

- P(the search has succeeded after B) = J(A + B)  (the *cumulative* probability of success);
- P(B detects | A did not) = [J(A + B) - J(A)] / (1 - J(A))  (the sortie's *conditional* J);
- P(still undetected after A + B) = 1 - J(A + B), of which the part still inside the search
  area at time t is the prior mass of the cells whose drifted centre lies in the area,
  times their survival;
- the posterior mass of a cell after A is ``mass * survival_A / (1 - J(A))`` with
  ``survival_A`` the product of (1 - P_D,i) over the looks of A covering the cell: it differs
  from the prior's (renormalised) only on the cells A covered.

So planning the next sortie is maximising J(A + B) with A a fixed prefix of looks
(:class:`pde_search.model.fitness.FastEvaluator` with ``fixed=A``), and nothing else changes.

The heat map (:func:`posterior_heat_map`) bins the posterior of the planning grid's cells,
each at its centre moved by the drift to the display time, into a coarse grid over the
area (as :func:`pde_search.model.regions.coarse_grid` does for the prior): work is
proportional to the covered cells plus rows x coarse columns, memory to the map side.
The test oracle is the reference's full-grid survival (:func:`pde_search.model.reference.looks_survival`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .belief import Belief
from .fitness import FastEvaluator
from .looks import Looks
from .problem import Problem
from .regions import MAX_GRID_CELLS
from .runs import look_runs


def conditional_detection(j_before: float, j_after: float) -> float:
    """P(the new looks detect | the earlier ones did not) = (J(A+B) - J(A)) / (1 - J(A)), in [0, 1].

    0 when nothing is left to find (J(A) = 1 to rounding)."""
    left = 1.0 - float(j_before)
    if left <= 1e-15:
        return 0.0
    return min(1.0, max(0.0, (float(j_after) - float(j_before)) / left))


@dataclass(frozen=True)
class SortieOutlook:
    """What a sortie B adds to a search whose earlier sorties flew the looks A.

    j_before: J(A), the search's probability of success before B; j_after: J(A + B), after it
    (the cumulative probability of success); conditional: P(B detects | A did not);
    p_undetected: 1 - J(A + B); p_undetected_in_area: the part of it that is still inside the
    search area at ``at_s`` (s after last seen; the end of B's looks by default).
    """

    j_before: float
    j_after: float
    conditional: float
    p_undetected: float
    p_undetected_in_area: float
    at_s: float

    def to_dict(self) -> dict:
        return {"detection_probability_before": self.j_before, "cumulative_detection_probability": self.j_after,
                "conditional_detection_probability": self.conditional, "p_undetected": self.p_undetected,
                "p_undetected_in_area": self.p_undetected_in_area, "at_s": self.at_s}


def sortie_outlook(problem: Problem, flown: Looks, sortie: Looks, *, at_s: float | None = None) -> SortieOutlook:
    """Conditional J of ``sortie`` after the looks ``flown`` (both on ``problem``'s prior and grid),
    the search's cumulative probability of success and the probability the person is still undetected."""
    ev = FastEvaluator(problem, fixed=flown if len(flown) else None)
    j_before = ev.fixed_fitness
    j_after = ev.looks_fitness(sortie) if len(sortie) else j_before
    everything = Looks.concat([flown, sortie])
    if at_s is None:
        at_s = float(np.max(everything.t_s)) if len(everything) else float(problem.t_start_s)
    in_area = undetected_in_area(problem, everything, at_s)
    return SortieOutlook(j_before, j_after, conditional_detection(j_before, j_after), 1.0 - j_after, in_area,
                         float(at_s))


# ------------------------------------------------------------------ the posterior on the grid
@nb.njit(cache=True)
def _binned_survival(x, y, psi, t, geom, p_d, mass_x, mass_y, cell, vx, vy, bin_x, bin_y, nbx, nby, out):
    """out[by, bx] += mass_x[i] mass_y[j] survival_ij over the cells (i, j) with bin_x[i] = bx and
    bin_y[j] = by (bin -1: outside, not binned). Returns the sum over every cell (binned or not),
    1 - J(looks). Uncovered rows add mass_y[j] times the column bins' prior sums."""
    nx = mass_x.shape[0]
    ny = mass_y.shape[0]
    col_bins = np.zeros(nbx)
    for i in range(nx):
        if bin_x[i] >= 0:
            col_bins[bin_x[i]] += mass_x[i]
    mass_x_total = 0.0
    for i in range(nx):
        mass_x_total += mass_x[i]
    row0, start, lo, hi, look = look_runs(x, y, psi, t, geom, cell, nx, ny, vx, vy)
    n_rows = start.shape[0] - 1
    surv = np.ones(nx)
    total = 0.0
    for j in range(ny):
        r = j - row0
        by = bin_y[j]
        if r < 0 or r >= n_rows or start[r] == start[r + 1]:  # no look covers the row
            total += mass_y[j] * mass_x_total
            if by >= 0:
                for b in range(nbx):
                    out[by, b] += mass_y[j] * col_bins[b]
            continue
        cmin = nx
        cmax = -1
        for k in range(start[r], start[r + 1]):
            q = 1.0 - p_d[look[k]]
            cmin = min(cmin, lo[k])
            cmax = max(cmax, hi[k])
            for c in range(lo[k], hi[k] + 1):
                surv[c] *= q
        # the row's sum: the prior minus what the covered span lost
        lost = 0.0
        for c in range(cmin, cmax + 1):
            lost += mass_x[c] * (1.0 - surv[c])
        total += mass_y[j] * (mass_x_total - lost)
        if by >= 0:
            for b in range(nbx):
                out[by, b] += mass_y[j] * col_bins[b]
            for c in range(cmin, cmax + 1):
                if bin_x[c] >= 0:
                    out[by, bin_x[c]] -= mass_y[j] * mass_x[c] * (1.0 - surv[c])
        for c in range(cmin, cmax + 1):
            surv[c] = 1.0
    return total


@nb.njit(cache=True)
def _survival_grid(x, y, psi, t, geom, p_d, cell, nx, ny, vx, vy, out):
    """out (ny, nx), ones on entry: the survival of every cell under the looks (the runs' rule)."""
    row0, start, lo, hi, look = look_runs(x, y, psi, t, geom, cell, nx, ny, vx, vy)
    for r in range(start.shape[0] - 1):
        for k in range(start[r], start[r + 1]):
            q = 1.0 - p_d[look[k]]
            for c in range(lo[k], hi[k] + 1):
                out[row0 + r, c] *= q
    return out


def survival_grid(problem: Problem, looks: Looks) -> np.ndarray:
    """(ny, nx) probability that a target starting in each cell was not detected by ``looks``
    (cells indexed by their position when the person was last seen). Memory ∝ the map's area:
    for tests and small maps; :func:`posterior_heat_map` never builds it."""
    belief = Belief(problem)
    out = np.ones((belief.ny, belief.nx))
    if len(looks):
        _survival_grid(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, looks.p_d, belief.cell_m,
                       belief.nx, belief.ny, *belief.velocity_xy, out)
    return out


def _bins(n_cells: int, cell: float, extent: float, shift: float, n_bins: int) -> np.ndarray:
    """Coarse bin of each planning cell's centre moved by ``shift`` (m); -1 outside [0, extent]."""
    centre = (np.arange(n_cells) + 0.5) * cell + shift
    b = np.floor(centre / (extent / n_bins)).astype(np.int64)
    b = np.where(centre == extent, n_bins - 1, b)
    return np.where((centre >= 0.0) & (centre <= extent), np.minimum(b, n_bins - 1), -1).astype(np.int64)


def _binned(problem: Problem, looks: Looks, t_s: float, nbx: int, nby: int) -> tuple[np.ndarray, float]:
    belief = Belief(problem)
    vx, vy = belief.velocity_xy
    bx = _bins(belief.nx, belief.cell_m, problem.width_m, vx * t_s, nbx)
    by = _bins(belief.ny, belief.cell_m, problem.height_m, vy * t_s, nby)
    out = np.zeros((nby, nbx))
    total = _binned_survival(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, looks.p_d,
                             belief.mass_x, belief.mass_y, belief.cell_m, vx, vy, bx, by, nbx, nby, out)
    return out, float(total)


def undetected_in_area(problem: Problem, looks: Looks, t_s: float) -> float:
    """P(the looks did not detect the person and the person is inside the search area at ``t_s``)
    (s after last seen): prior mass x survival over the cells whose centre, moved by v t_s, lies in the area."""
    out, _ = _binned(problem, looks, float(t_s), 1, 1)
    return float(out.sum())


def posterior_heat_map(problem: Problem, flown: Looks, t_s: float | None = None,
                       max_cells: int = MAX_GRID_CELLS) -> dict:
    """The posterior after the looks ``flown`` found nothing, at ``t_s`` (s after last seen; default the
    problem's mission start), on a coarse grid over the area.

    Cell (i, j) (i east, j north from the south-west corner, ``cell_x_m`` x ``cell_y_m``) holds
    the posterior mass of the planning cells whose centre, moved by the drift v t_s, lies in it:
    ``mass[j][i]`` = sum of prior mass x prod(1 - P_D) over the covering looks / (1 - J(flown)).
    ``mass_in_area`` is their sum (less than 1 once the person may have walked out);
    ``p_undetected`` = 1 - J(flown) and ``p_undetected_in_area`` its part inside the area;
    ``cooled`` is the prior's mass at the same time on the same grid, renormalised the same way,
    minus the posterior's: where the flown looks moved the probability from (negative: to).
    """
    t = float(problem.t_start_s if t_s is None else t_s)
    nbx = max(1, min(max_cells, math.ceil(problem.width_m / problem.cell_m - 1e-9)))
    nby = max(1, min(max_cells, math.ceil(problem.height_m / problem.cell_m - 1e-9)))
    post, left = _binned(problem, flown, t, nbx, nby)
    prior, _ = _binned(problem, Looks.empty(), t, nbx, nby)
    norm = left if left > 0 else float("nan")
    mass = post / norm if left > 0 else np.zeros_like(post)
    return {"t_since_last_seen_s": t, "nx": nbx, "ny": nby, "cell_x_m": problem.width_m / nbx,
            "cell_y_m": problem.height_m / nby, "looks": len(flown),
            "mass": [[float(v) for v in row] for row in mass],
            "cooled": [[float(v) for v in row] for row in (prior - mass)],
            "mass_in_area": float(mass.sum()), "p_undetected": left,
            "p_undetected_in_area": float(post.sum())}


# ------------------------------------------------------------------ what the search found out
def region_report(problem: Problem, looks, fixed=None) -> dict | None:
    """What ``looks`` (a sortie, after the fixed looks A if any) found out per region; None without regions.

    ``{"regions": [...], "outside": {...}}``: per region (problem order) ``index``, ``name``, ``poa``
    (before the sortie), ``area_m2`` (inside the search area), ``pod`` (the sortie's probability of
    detection if the person is in that region: J_k(B), or [J_k(A + B) - J_k(A)] / (1 - J_k(A)) after A)
    and ``posterior_poa`` (the probability the person is there after the sortie found nothing:
    POA_k (1 - J_k(A + B)) / (1 - J(A + B)); null if J = 1); ``outside`` the same for the rest of the
    area (pod null when it holds no mass). The posterior POAs and the outside's sum to 1."""
    if not problem.regions:
        return None
    from .prior import clipped_polygons, iter_components  # shapely: only for a prior of regions

    w, h = float(problem.width_m), float(problem.height_m)
    polys = clipped_polygons(w, h, problem.regions)
    parts: list[tuple[float, float | None, float | None]] = []
    for poa, g in iter_components(problem):  # one grid and one evaluator at a time
        if g is None:
            parts.append((poa, None, None))
            continue
        ev = FastEvaluator(problem, fixed=fixed if fixed is not None and len(fixed) else None, mass=g)
        j_a = ev.fixed_fitness
        j_ab = ev.looks_fitness(looks) if len(looks) else j_a
        parts.append((poa, j_a, j_ab))
        del ev, g  # before the next grid is built
    j = math.fsum(poa * jab for poa, _, jab in parts if jab is not None)  # = J of the prior
    left = 1.0 - j

    def row(poa: float, j_a: float | None, j_ab: float | None) -> dict:
        if j_a is None or j_ab is None:
            return {"poa": poa, "pod": None, "posterior_poa": 0.0 if left > 1e-15 else None}
        return {"poa": poa, "pod": conditional_detection(j_a, j_ab),
                "posterior_poa": float(poa * (1.0 - j_ab) / left) if left > 1e-15 else None}

    regions = [{"index": k, "name": r.name, "area_m2": float(p.area), **row(*parts[k])}
               for k, (r, p) in enumerate(zip(problem.regions, polys))]
    from shapely import union_all

    union = union_all(polys).area
    outside = {"area_m2": float(max(w * h - union, 0.0)), **row(*parts[-1])}
    return {"regions": regions, "outside": outside, "detection_probability": float(j)}
