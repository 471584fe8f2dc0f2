"""A prior from the map: regions (polygons) with a probability of area, POA (docs/model.md section 11).

What CalTopo / SARTopo segments and a search manager's consensus give: "segment A 40 %, B 25 %,
C 15 %, the rest of the area 20 %". Each :class:`Region` is a polygon in the problem's local
metres with its POA; the belief is uniform within each polygon, and the mass outside every
polygon, ``1 - sum POA``, is uniform over the rest of the search area (0 when the POAs sum to 1).
The belief is a weighted sum of uniform components, each normalised over its polygon's part of
the area:

    b0 = sum_k POA_k U(P_k ∩ area) + (1 - sum_k POA_k) U(area minus the union of the P_k)

so overlapping polygons add their densities where they overlap, and ``J = sum_k POA_k J_k +
POA_out J_out`` over the same looks (what :func:`pde_search.model.posterior.region_report` tells the search manager).

- **Cell masses by area fraction**: a cell's mass is the exact integral of b0 over the cell (as
  for the Gaussian: SPEC section 4), ``POA_k area(cell ∩ P_k ∩ area) / area(P_k ∩ area)``
  summed over the components; the covering rule is the one every evaluator shares (a cell is
  seen when its centre, moved by the drift, lies in the footprint).
- **Not separable**: the evaluators take the (ny, nx) grid and its per-row prefix sums
  (:mod:`pde_search.model.masses`); memory 16 B per cell (1 km x 1 km at 1 m: 16 MB).
- **Drift**: the whole prior moves by the problem's ``target_velocity_xy_mps`` (0: stationary,
  what the service plans: a person in a segment is not walking a known course).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InvalidParameter
from .region import (  # noqa: F401  (re-exported: the prior's names in one place)
    MAX_GRID_CELLS,
    MAX_REGIONS,
    MAX_VERTICES,
    POA_SUM_TOLERANCE,
    Region,
    check_grid,
    check_regions,
    clipped_polygons,
    outside_poa,
)

if TYPE_CHECKING:
    from .problem import Problem

#: shapely boxes (cells) tested at a time when a polygon's cell areas are computed (memory ~ 200 B a box)
BOXES_PER_BLOCK = 65_536


def _edges(n: int, cell: float, extent: float) -> np.ndarray:
    return np.minimum(np.arange(n + 1, dtype=float) * cell, extent)


def cell_areas(poly, nx: int, ny: int, cell: float, width_m: float, height_m: float) -> np.ndarray:
    """(ny, nx) area (m^2) of each grid cell ∩ the search area ∩ ``poly`` (a shapely polygon inside the
    area): whole cells inside it by a prepared predicate, the cells its boundary crosses by exact
    intersection."""
    return edge_areas(poly, _edges(nx, cell, width_m), _edges(ny, cell, height_m))


def edge_areas(poly, ex: np.ndarray, ey: np.ndarray) -> np.ndarray:
    """(len(ey) - 1, len(ex) - 1) area (m^2) of each cell [ex[i], ex[i+1]] x [ey[j], ey[j+1]] ∩ ``poly``
    (increasing edges, e.g. the planning grid's or a coarse grid's)."""
    import shapely

    nx, ny = len(ex) - 1, len(ey) - 1
    out = np.zeros((ny, nx))
    if poly.is_empty:
        return out
    minx, miny, maxx, maxy = poly.bounds
    i0 = max(int(np.searchsorted(ex, minx, side="right")) - 2, 0)
    i1 = min(int(np.searchsorted(ex, maxx, side="left")) + 1, nx - 1)
    j0 = max(int(np.searchsorted(ey, miny, side="right")) - 2, 0)
    j1 = min(int(np.searchsorted(ey, maxy, side="left")) + 1, ny - 1)
    shapely.prepare(poly)
    rows = max(1, BOXES_PER_BLOCK // (i1 - i0 + 1))
    for b0 in range(j0, j1 + 1, rows):  # blocks of rows: at most BOXES_PER_BLOCK shapely boxes at a time
        gi, gj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(b0, min(b0 + rows, j1 + 1)))
        ii, jj = gi.ravel(), gj.ravel()
        boxes = shapely.box(ex[ii], ey[jj], ex[ii + 1], ey[jj + 1])
        full = shapely.contains(poly, boxes)
        touch = shapely.intersects(poly, boxes) & ~full
        out[jj[full], ii[full]] = (ex[ii[full] + 1] - ex[ii[full]]) * (ey[jj[full] + 1] - ey[jj[full]])
        if touch.any():
            out[jj[touch], ii[touch]] = shapely.area(shapely.intersection(boxes[touch], poly))
    return out


def _whole_cells(nx: int, ny: int, cell: float, width_m: float, height_m: float) -> np.ndarray:
    return np.outer(np.diff(_edges(ny, cell, height_m)), np.diff(_edges(nx, cell, width_m)))


def component_grids(problem: "Problem") -> list[tuple[float, np.ndarray | None]]:
    """(POA, the component's own belief: a (ny, nx) grid summing to 1) per region in the problem's order,
    then the outside (its POA, None when it holds no mass); every grid at once (tests, small grids: the
    planner takes them one at a time, :func:`iter_components`). Raises :class:`InvalidParameter`
    (``regions``) when mass must lie outside the regions but they cover the whole area."""
    return list(iter_components(problem))


def iter_components(problem: "Problem"):
    """:func:`component_grids` one grid at a time (memory: two (ny, nx) arrays besides the one yielded)."""
    return _components(problem.regions, float(problem.width_m), float(problem.height_m), float(problem.cell_m))


def _components(regions, w: float, h: float, c: float):
    nx, ny = math.ceil(w / c - 1e-9), math.ceil(h / c - 1e-9)  # Problem.grid_shape
    polys = clipped_polygons(w, h, regions)
    covered = np.zeros((ny, nx))
    for r, poly in zip(regions, polys):
        a = cell_areas(poly, nx, ny, c, w, h)
        covered += a
        a /= a.sum()
        yield float(r.poa), a
        del a
    rest = outside_poa(regions)
    if rest == 0.0:
        yield 0.0, None
        return
    from shapely import union_all

    union = union_all(polys)
    if abs(union.area - sum(p.area for p in polys)) > 1e-9 * max(union.area, 1.0):  # they overlap
        covered = cell_areas(union, nx, ny, c, w, h)
    left = np.maximum(_whole_cells(nx, ny, c, w, h) - covered, 0.0)
    del covered
    left[left < 1e-9 * c * c] = 0.0  # rounding of cells wholly inside the regions
    if not left.sum() > 1e-9 * w * h:
        raise InvalidParameter("regions", f"the regions cover the whole search area, so nothing can lie outside "
                                          f"them: their POAs must sum to 1 (they leave {rest:.6g} outside)")
    left /= left.sum()
    yield rest, left


@lru_cache(maxsize=4)
def _prior_grid(regions, w: float, h: float, c: float) -> np.ndarray:
    total = None
    for poa, g in _components(regions, w, h, c):
        if g is not None and poa > 0:
            if total is None:
                total = poa * g
            else:
                total += poa * g
    assert total is not None  # the POAs sum to more than 0 or the outside holds the rest
    total /= total.sum()  # POAs summing to 1 within the tolerance: exactly 1
    total.setflags(write=False)
    return total


def prior_grid(problem: "Problem") -> np.ndarray:
    """The (ny, nx) cell masses of the problem's prior of regions (summing to 1; read-only, cached)."""
    return _prior_grid(problem.regions, float(problem.width_m), float(problem.height_m), float(problem.cell_m))


class RegionBelief:
    """The belief of a prior of regions on the problem's grid, with the interface of
    :class:`pde_search.model.belief.Belief` that the reference oracle uses (``grid``, ``centres_x``,
    ``centres_y``, ``velocity_xy``, ``nx``, ``ny``, ``cell_m``); not separable (no mass_x, mass_y)."""

    def __init__(self, problem: "Problem"):
        if not problem.regions:
            raise ValueError("RegionBelief needs a problem with regions (Belief is a Gaussian's)")
        self.problem = problem
        self.nx, self.ny = problem.grid_shape
        self.cell_m = float(problem.cell_m)
        self.velocity_xy = (float(problem.target_velocity_xy_mps[0]), float(problem.target_velocity_xy_mps[1]))

    def centres_x(self) -> np.ndarray:
        return (np.arange(self.nx) + 0.5) * self.cell_m

    def centres_y(self) -> np.ndarray:
        return (np.arange(self.ny) + 0.5) * self.cell_m

    def grid(self) -> np.ndarray:
        """(ny, nx) cell masses summing to 1."""
        return prior_grid(self.problem)

    def components(self) -> list[tuple[float, np.ndarray | None]]:
        return component_grids(self.problem)


def belief_of(problem: "Problem"):
    """The problem's belief for the reference oracle: :class:`RegionBelief` for a prior of regions, else the
    Gaussian :class:`pde_search.model.belief.Belief`."""
    if problem.regions:
        return RegionBelief(problem)
    from .belief import Belief

    return Belief(problem)


def region_coarse_grid(problem: "Problem", max_cells: int = 64) -> dict:
    """The prior of regions on the coarse grid of :func:`pde_search.model.regions.coarse_grid` (nx x ny cells of
    W / nx x H / ny covering the area, at most ``max_cells`` a side, never finer than the planning grid): the
    exact mass of each cell, ``mass[j][i]`` (j north, i east), area fractions as on the planning grid. The prior
    as given (at last seen): ``t_since_last_seen_s`` is the mission start when it is stationary, else 0."""
    w, h, c = float(problem.width_m), float(problem.height_m), float(problem.cell_m)
    nx = max(1, min(max_cells, math.ceil(w / c - 1e-9)))
    ny = max(1, min(max_cells, math.ceil(h / c - 1e-9)))
    ex, ey = np.linspace(0.0, w, nx + 1), np.linspace(0.0, h, ny + 1)
    polys = clipped_polygons(w, h, problem.regions)
    mass = np.zeros((ny, nx))
    covered = np.zeros((ny, nx))
    for r, poly in zip(problem.regions, polys):
        a = edge_areas(poly, ex, ey)
        covered += a
        if r.poa > 0:
            mass += float(r.poa) * a / a.sum()
    rest = outside_poa(problem.regions)
    if rest > 0:
        from shapely import union_all

        union = union_all(polys)
        if abs(union.area - sum(p.area for p in polys)) > 1e-9 * max(union.area, 1.0):
            covered = edge_areas(union, ex, ey)
        left = np.maximum(np.outer(np.diff(ey), np.diff(ex)) - covered, 0.0)
        left[left < 1e-9 * (w / nx) * (h / ny)] = 0.0
        mass += rest * left / left.sum()
    stationary = not any(problem.target_velocity_xy_mps)
    return {"t_since_last_seen_s": float(problem.t_start_s) if stationary else 0.0, "nx": nx, "ny": ny,
            "cell_x_m": w / nx, "cell_y_m": h / ny, "mass": [[float(v) for v in row] for row in mass],
            "mass_in_area": float(mass.sum())}
