"""Synthetic DEMs for the terrain tests (issue 24), written with rasterio: a V-shaped valley running north-south
through CENTER, its floor FLOOR_M m AMSL, its sides rising at SLOPE (30 %) east and west of the axis."""
from __future__ import annotations

import numpy as np
from pyproj import Transformer

from pde_search.geo import LocalFrame

CENTER = (46.5935, 7.9091)  # Lauterbrunnen (lat, lon)
FLOOR_M = 800.0
SLOPE = 0.30
_FRAME = LocalFrame(CENTER[0], CENTER[1])


def valley_m(lat, lon) -> np.ndarray:
    """The analytic valley: FLOOR_M + SLOPE |east of the axis| (m AMSL)."""
    x, _ = _FRAME.to_xy(np.asarray(lon, float), np.asarray(lat, float))
    return FLOOR_M + SLOPE * np.abs(np.asarray(x, float))


def write_geotiff(path, crs: str = "EPSG:4326", half_km: float = 2.0, pixel: float | None = None,
                  nodata_hole: tuple[float, float] | None = None, dtype: str = "float32") -> str:
    """The valley in ``crs`` (EPSG:4326: pixels of 0.0001 degree; a projected CRS: 10 m), +-half_km around CENTER.
    nodata_hole: a (lat, lon) whose pixel (and its neighbours) are nodata (-9999)."""
    import rasterio
    from rasterio.transform import from_origin

    to = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    back = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    cx, cy = to.transform(CENTER[1], CENTER[0])
    if crs == "EPSG:4326":
        px, py = (pixel or 1e-4), (pixel or 1e-4)
        hx, hy = half_km * 1000 / (111320 * np.cos(np.radians(CENTER[0]))), half_km * 1000 / 110540
    else:
        px = py = pixel or 10.0
        hx = hy = half_km * 1000
    ncols, nrows = int(2 * hx / px), int(2 * hy / py)
    left, top = cx - hx, cy + hy
    cols, rows = np.meshgrid(np.arange(ncols) + 0.5, np.arange(nrows) + 0.5)
    lon, lat = back.transform(left + cols * px, top - rows * py)
    z = valley_m(lat, lon).astype(dtype)
    if nodata_hole is not None:
        hx_, hy_ = to.transform(nodata_hole[1], nodata_hole[0])
        c, r = int((hx_ - left) / px), int((top - hy_) / py)
        z[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2] = -9999
    with rasterio.open(path, "w", driver="GTiff", width=ncols, height=nrows, count=1, dtype=dtype, crs=crs,
                       transform=from_origin(left, top, px, py), nodata=-9999) as ds:
        ds.write(z, 1)
    return str(path)


def write_hgt(folder, lat0: int = 46, lon0: int = 7, size: int = 1201) -> str:
    """An SRTM 3 arc-second tile N46E007.hgt (big-endian int16, rows north to south, edges shared with the
    neighbours) of the valley, rounded to whole metres like SRTM."""
    step = 1.0 / (size - 1)
    lat = lat0 + 1 - np.arange(size) * step
    lon = lon0 + np.arange(size) * step
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    z = np.round(valley_m(la, lo)).astype(">i2")
    path = f"{folder}/N{lat0:02d}E{lon0:03d}.hgt"
    z.tofile(path)
    return path
