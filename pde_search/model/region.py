"""The regions of a prior from the map, without numpy (``Problem`` checks them; the masses are
:mod:`pde_search.model.prior`'s): :class:`Region`, the POA rules (:func:`check_regions`) and the grid's
size rule (:func:`check_grid`). docs/model.md section 11."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InvalidParameter

#: most regions of a prior
MAX_REGIONS = 64
#: most vertices of one region's ring
MAX_VERTICES = 10_000
#: slack of the POA sum above 1 (rounding of percentages)
POA_SUM_TOLERANCE = 1e-9
#: most cells of a grid with a prior of regions: its mass grid and per-row prefix sums take 16 B per cell
#: (4 M cells: 64 MB; 1 km x 1 km at 1 m is 1 M cells)
MAX_GRID_CELLS = 4_000_000


@dataclass(frozen=True)
class Region:
    """One polygon of a prior: its exterior ring ``vertices`` ((x, y) m in the local frame, not closed),
    its probability of area ``poa`` in [0, 1] and an optional ``name`` (a segment's label)."""

    vertices: tuple[tuple[float, float], ...]
    poa: float
    name: str | None = None

    def to_dict(self) -> dict:
        d: dict = {"vertices": [[float(x), float(y)] for x, y in self.vertices], "poa": float(self.poa)}
        if self.name is not None:
            d["name"] = self.name
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Region":
        return cls(tuple((float(x), float(y)) for x, y in d["vertices"]), float(d["poa"]), d.get("name"))


def _area_box(problem_or_w, h=None):
    from shapely.geometry import box

    return box(0.0, 0.0, problem_or_w, h)


def clipped_polygons(width_m: float, height_m: float, regions) -> list:
    """Each region's shapely polygon clipped to the search area [0, W] x [0, H] (unchecked)."""
    from shapely.geometry import Polygon

    area = _area_box(width_m, height_m)
    return [Polygon(r.vertices).intersection(area) for r in regions]


def check_grid(nx: int, ny: int, cell_m: float) -> None:
    """Raise :class:`InvalidParameter` (``cell_m``) when a prior of regions' grid would pass MAX_GRID_CELLS."""
    if nx * ny > MAX_GRID_CELLS:
        raise InvalidParameter("cell_m", f"a prior of regions holds a mass for every cell: {nx} x {ny} = "
                                         f"{nx * ny:.3g} cells of {cell_m:g} m; at most {MAX_GRID_CELLS:.3g}: use a "
                                         "larger cell_m")


def check_regions(width_m: float, height_m: float, regions) -> None:
    """Raise :class:`InvalidParameter` naming ``regions[k]`` (its ``poa`` or its geometry) or ``regions``
    (the POA sum) for a prior that is not one: a POA outside [0, 1], POAs summing above 1, a ring of
    fewer than 3 vertices or not finite, a polygon that is not valid (self-intersecting: shapely's
    ``is_valid``), a region without area inside the search area."""
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    if len(regions) > MAX_REGIONS:
        raise InvalidParameter("regions", f"at most {MAX_REGIONS} regions, got {len(regions)}")
    area = _area_box(width_m, height_m)
    total = 0.0
    for k, r in enumerate(regions):
        name = f"regions[{k}]"
        if not isinstance(r, Region):
            raise InvalidParameter(name, f"must be a Region, got {type(r).__name__}")
        try:
            poa = float(r.poa)
        except (TypeError, ValueError):
            raise InvalidParameter(f"{name}.poa", f"must be a number, got {r.poa!r}") from None
        if not (math.isfinite(poa) and 0.0 <= poa <= 1.0):
            raise InvalidParameter(f"{name}.poa", f"must be a probability in [0, 1], got {r.poa!r}")
        total += poa
        if not 3 <= len(r.vertices) <= MAX_VERTICES:
            raise InvalidParameter(f"{name}.vertices", f"a polygon needs 3 to {MAX_VERTICES} vertices, got "
                                                       f"{len(r.vertices)}")
        for x, y in r.vertices:
            if not (math.isfinite(x) and math.isfinite(y)):
                raise InvalidParameter(f"{name}.vertices", f"must be finite coordinates, got ({x}, {y})")
        poly = Polygon(r.vertices)
        if not poly.is_valid:
            raise InvalidParameter(f"{name}.vertices", f"is not a valid polygon ({explain_validity(poly)}): "
                                                       "self-intersecting or degenerate")
        if not poly.area > 0:
            raise InvalidParameter(f"{name}.vertices", "has no area")
        inside = poly.intersection(area).area
        if not inside > 1e-9 * poly.area:
            raise InvalidParameter(name, f"lies wholly outside the search area [0, {width_m:g}] x [0, {height_m:g}] m")
    if total > 1.0 + POA_SUM_TOLERANCE:
        raise InvalidParameter("regions", f"the POAs sum to {total:.12g}; at most 1 (the rest of the area holds "
                                          "1 - their sum)")
    rest = outside_poa(regions)
    if rest > 0:
        from shapely import union_all

        covered = union_all(clipped_polygons(width_m, height_m, regions)).area
        if covered >= width_m * height_m * (1.0 - 1e-9):
            raise InvalidParameter("regions", f"the regions cover the whole search area, so nothing can lie outside "
                                              f"them: their POAs must sum to 1 (they leave {rest:.6g} outside)")


def outside_poa(regions) -> float:
    """The mass outside every region: 1 - sum POA, 0 when the POAs sum to 1 within POA_SUM_TOLERANCE."""
    rest = 1.0 - math.fsum(float(r.poa) for r in regions)
    return rest if rest > POA_SUM_TOLERANCE else 0.0
