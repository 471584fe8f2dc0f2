"""Ground elevation (metres above mean sea level) from a DEM the team brings (issue 24).

A DEM is a GeoTIFF (any CRS that pyproj can transform WGS84 into; elevations in metres, the
first band) or a folder of SRTM ``.hgt`` tiles (GDAL's SRTMHGT driver, WGS84). It is read
with rasterio, from local files only: URLs and GDAL's virtual file systems (``/vsicurl/`` and
the like) are refused, and only the GTiff and SRTMHGT drivers are tried, so nothing is ever
fetched from a network.

:class:`Dem` checks the source when it is opened (missing, not a raster, no usable CRS, a file
larger than :data:`MAX_DEM_BYTES`); :meth:`Dem.patch` reads the part of it under a lon/lat box
into memory (refusing a box the DEM does not cover, or nodata inside it), and
:class:`DemPatch` answers bilinear elevations at WGS84 points (numpy arrays) and the highest
ground of the patch. Every error is :class:`pde_search.errors.InvalidParameter` naming a field:
``dem_path`` for the source itself, the caller's field (``search_area`` by default) for
coverage and nodata.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidParameter

#: the largest DEM file read (bytes): a tile or a GeoTIFF larger than this is refused, say so
MAX_DEM_BYTES = 512 * 1024 * 1024
#: the largest patch read into memory (pixels, float64: 320 MB)
MAX_PATCH_PIXELS = 40_000_000
#: drivers tried: local GeoTIFFs and SRTM tiles, nothing that could reference a URL
GEOTIFF_DRIVERS = "GTiff"
HGT_DRIVERS = "SRTMHGT"


def _rasterio():
    try:
        import rasterio
    except ImportError as exc:  # pragma: no cover - rasterio is a runtime dependency
        raise InvalidParameter("dem_path", f"reading a DEM needs rasterio ({exc})") from None
    return rasterio


def _apply(t, c, r):
    """An affine transform of (c, r) (scalars or arrays), without affine's operators (which changed in 3.0)."""
    return t.a * c + t.b * r + t.c, t.d * c + t.e * r + t.f


def _mb(n: float) -> str:
    return f"{n / 1024 / 1024:.0f} MB"


def _check_local(path: str, fld: str) -> str:
    if not isinstance(path, str) or not path.strip():
        raise InvalidParameter(fld, "must be the path of a GeoTIFF or of a folder of SRTM .hgt tiles")
    low = path.strip().lower()
    if "://" in low or low.startswith("/vsi"):
        raise InvalidParameter(fld, f"{path!r} is not a local file: a DEM is read from local files only (no network)")
    return os.path.abspath(os.path.expanduser(path.strip()))


def _check_size(path: str, fld: str) -> int:
    size = os.path.getsize(path)
    if size > MAX_DEM_BYTES:
        raise InvalidParameter(fld, f"{path} is {_mb(size)}, larger than the {_mb(MAX_DEM_BYTES)} a DEM file may be: "
                                    "cut it to the region searched (e.g. gdal_translate -projwin) or use SRTM tiles")
    return size


@dataclass
class _Source:
    """One raster file: its path, bounds (in the DEM's CRS: left, bottom, right, top) and pixel size."""

    path: str
    bounds: tuple[float, float, float, float]
    res: tuple[float, float]
    nodata: float | None


@dataclass
class DemPatch:
    """Elevations of part of a DEM in memory: ``z[row, col]`` (m, NaN where the DEM has no data), the
    affine ``transform`` of its pixel corners, and the transformers between WGS84 and the DEM's CRS."""

    z: np.ndarray
    transform: Any  # affine.Affine
    to_dem: Any = field(repr=False)  # pyproj.Transformer
    to_wgs84: Any = field(repr=False)
    field: str = "search_area"

    def _fractional(self, lat, lon) -> tuple[np.ndarray, np.ndarray]:
        x, y = self.to_dem.transform(np.asarray(lon, float), np.asarray(lat, float))
        inv = ~self.transform
        col, row = _apply(inv, np.asarray(x, float), np.asarray(y, float))
        return np.asarray(col, float) - 0.5, np.asarray(row, float) - 0.5  # 0 = the first pixel's centre

    def elevation(self, lat, lon) -> np.ndarray:
        """Ground elevation (m AMSL) at WGS84 ``lat``/``lon`` (degrees, arrays of one shape): bilinear
        between the four pixel centres around each point (at the patch's outer half pixel, the edge
        pixels' values). Raises InvalidParameter (the patch's field) for a point off the patch or
        nodata among its neighbours."""
        lat_a, lon_a = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float))
        c, r = self._fractional(lat_a, lon_a)
        rows, cols = self.z.shape
        off = ~((c >= -0.5 - 1e-9) & (c <= cols - 0.5 + 1e-9) & (r >= -0.5 - 1e-9) & (r <= rows - 0.5 + 1e-9))
        if np.any(off):
            i = int(np.flatnonzero(off.ravel())[0])
            raise InvalidParameter(self.field, f"the DEM read does not cover ({lat_a.ravel()[i]:.6f}, "
                                               f"{lon_a.ravel()[i]:.6f})")
        c = np.clip(c, 0.0, cols - 1.0)
        r = np.clip(r, 0.0, rows - 1.0)
        c0 = np.minimum(np.floor(c).astype(np.intp), max(cols - 2, 0))
        r0 = np.minimum(np.floor(r).astype(np.intp), max(rows - 2, 0))
        c1, r1 = np.minimum(c0 + 1, cols - 1), np.minimum(r0 + 1, rows - 1)
        fc, fr = c - c0, r - r0
        z = self.z
        out = ((z[r0, c0] * (1 - fc) + z[r0, c1] * fc) * (1 - fr) + (z[r1, c0] * (1 - fc) + z[r1, c1] * fc) * fr)
        bad = ~np.isfinite(out)
        if np.any(bad):
            i = int(np.flatnonzero(bad.ravel())[0])
            raise InvalidParameter(self.field, f"the DEM has no data (a nodata hole) at ({lat_a.ravel()[i]:.6f}, "
                                               f"{lon_a.ravel()[i]:.6f})")
        return out

    def highest(self) -> tuple[float, float, float]:
        """(elevation m AMSL, lat, lon) of the highest pixel of the patch: no bilinear value inside the
        patch's pixel centres is higher."""
        k = int(np.nanargmax(self.z))
        r, c = divmod(k, self.z.shape[1])
        x, y = _apply(self.transform, c + 0.5, r + 0.5)
        lon, lat = self.to_wgs84.transform(x, y)
        return float(self.z[r, c]), float(lat), float(lon)


class Dem:
    """A DEM source, checked when opened: ``path`` a GeoTIFF file, an SRTM ``.hgt`` file, or a folder of
    ``.hgt`` tiles. ``field`` names the source in errors (``dem_path``; the CLI says ``--dem``)."""

    def __init__(self, path: str, field: str = "dem_path"):
        self.field = field
        self.path = _check_local(path, field)
        if not os.path.exists(self.path):
            raise InvalidParameter(field, f"{self.path} does not exist")
        if os.path.isdir(self.path):
            names = sorted(n for n in os.listdir(self.path) if n.lower().endswith(".hgt"))
            if not names:
                raise InvalidParameter(field, f"the folder {self.path} holds no SRTM .hgt tiles")
            self.kind = "hgt_folder"
            files = [os.path.join(self.path, n) for n in names]
        else:
            self.kind = "hgt" if self.path.lower().endswith(".hgt") else "geotiff"
            files = [self.path]
        self.drivers = HGT_DRIVERS if self.kind != "geotiff" else GEOTIFF_DRIVERS
        self.sources: list[_Source] = []
        crs_wkt: str | None = None
        for f in files:
            src = self._describe(f)
            wkt = src.pop("wkt")
            if crs_wkt is not None and wkt != crs_wkt:
                raise InvalidParameter(field, f"the tiles of {self.path} are not all in one CRS ({f})")
            crs_wkt = wkt
            self.sources.append(_Source(**src))
        from pyproj import CRS, Transformer

        self.crs = CRS.from_wkt(str(crs_wkt))
        try:
            self.to_dem = Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)
            self.to_wgs84 = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
            b = self.sources[0].bounds
            lon, lat = self.to_wgs84.transform((b[0] + b[2]) / 2, (b[1] + b[3]) / 2, errcheck=True)
            self.to_dem.transform(lon, lat, errcheck=True)
        except Exception as exc:  # pyproj's CRSError / ProjError: a CRS it cannot use
            raise InvalidParameter(field, f"cannot transform WGS84 into the DEM's CRS ({self.crs.name}): {exc}") \
                from None

    def _describe(self, path: str) -> dict:
        rasterio = _rasterio()
        _check_size(path, self.field)
        try:
            with rasterio.Env(GDAL_DISABLE_READDIR_ON_OPEN="EMPTY_DIR"), rasterio.open(path, driver=self.drivers) as ds:
                if ds.count < 1:
                    raise InvalidParameter(self.field, f"{path} has no raster band")
                if ds.crs is None:
                    raise InvalidParameter(self.field, f"{path} has no CRS (georeferencing): the DEM must say where "
                                                       "it is (e.g. EPSG:4326 or a UTM zone)")
                t = ds.transform
                if abs(t.b) > 0 or abs(t.d) > 0:
                    raise InvalidParameter(self.field, f"{path} is a rotated grid, which is not supported")
                bounds = tuple(float(v) for v in ds.bounds)
                return {"path": path, "bounds": bounds, "res": (float(abs(t.a)), float(abs(t.e))),
                        "nodata": None if ds.nodata is None else float(ds.nodata), "wkt": ds.crs.to_wkt()}
        except InvalidParameter:
            raise
        except Exception as exc:  # rasterio.errors.RasterioIOError and the like: not a raster it can read
            what = "an SRTM .hgt tile" if self.kind != "geotiff" else "a GeoTIFF"
            raise InvalidParameter(self.field, f"{path} is not {what} GDAL can read ({exc})") from None

    def describe(self) -> dict:
        """What the plan reports about the DEM (no server paths: the file or folder name)."""
        name = self.crs.to_epsg()
        return {"name": os.path.basename(self.path.rstrip(os.sep)), "kind": self.kind, "files": len(self.sources),
                "crs": f"EPSG:{name}" if name else self.crs.name,
                "resolution": [self.sources[0].res[0], self.sources[0].res[1]]}

    # ------------------------------------------------------------------ reading
    def _box(self, lon_min: float, lat_min: float, lon_max: float, lat_max: float):
        """The box's outline and interior, sampled 17 x 17, in the DEM's CRS."""
        s = np.linspace(0.0, 1.0, 17)
        lon, lat = np.meshgrid(lon_min + (lon_max - lon_min) * s, lat_min + (lat_max - lat_min) * s)
        x, y = self.to_dem.transform(lon.ravel(), lat.ravel())
        x, y = np.asarray(x, float), np.asarray(y, float)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InvalidParameter(self.field, "the area cannot be transformed into the DEM's CRS")
        return x, y

    def patch(self, lon_min: float, lat_min: float, lon_max: float, lat_max: float,
              field: str = "search_area") -> DemPatch:
        """The DEM under a lon/lat box (WGS84 degrees), with one pixel more on each side, in memory.
        Raises InvalidParameter(``field``) when the DEM does not cover the box or has nodata in it."""
        x, y = self._box(lon_min, lat_min, lon_max, lat_max)
        inside = np.zeros(x.shape, bool)
        for s in self.sources:
            inside |= (x >= s.bounds[0]) & (x <= s.bounds[2]) & (y >= s.bounds[1]) & (y <= s.bounds[3])
        if not np.all(inside):
            i = int(np.flatnonzero(~inside)[0])
            lon, lat = self.to_wgs84.transform(x[i], y[i])
            raise InvalidParameter(field, f"the DEM ({self.describe()['name']}) does not cover the area: "
                                          f"({lat:.6f}, {lon:.6f}) is outside it")
        rx, ry = self.sources[0].res
        left, right = float(x.min()) - 1.5 * rx, float(x.max()) + 1.5 * rx
        bottom, top = float(y.min()) - 1.5 * ry, float(y.max()) + 1.5 * ry
        if (right - left) / rx * (top - bottom) / ry > MAX_PATCH_PIXELS:
            raise InvalidParameter(field, f"the area spans more than {MAX_PATCH_PIXELS} pixels of the DEM: use a "
                                          "coarser DEM or a smaller area")
        z, transform = self._read(left, bottom, right, top)
        if z.size == 0:
            raise InvalidParameter(field, "the DEM does not cover the area")
        patch = DemPatch(z, transform, self.to_dem, self.to_wgs84, field)
        # nodata inside the box: the pixels whose centres lie within it (and one around)
        col, row = _apply(~transform, x, y)
        c, r = np.asarray(col, float) - 0.5, np.asarray(row, float) - 0.5
        c0, c1 = max(int(math.floor(c.min())), 0), min(int(math.ceil(c.max())) + 1, z.shape[1])
        r0, r1 = max(int(math.floor(r.min())), 0), min(int(math.ceil(r.max())) + 1, z.shape[0])
        core = z[r0:r1, c0:c1]
        if not np.all(np.isfinite(core)):
            rr, cc = np.argwhere(~np.isfinite(core))[0]
            xx, yy = _apply(transform, c0 + cc + 0.5, r0 + rr + 0.5)
            lon, lat = self.to_wgs84.transform(xx, yy)
            raise InvalidParameter(field, f"the DEM ({self.describe()['name']}) has no data (a nodata hole) under "
                                          f"the area, e.g. at ({lat:.6f}, {lon:.6f})")
        return patch

    def _read(self, left: float, bottom: float, right: float, top: float):
        rasterio = _rasterio()
        from rasterio.windows import from_bounds

        env = rasterio.Env(GDAL_DISABLE_READDIR_ON_OPEN="EMPTY_DIR")
        with env:
            if len(self.sources) == 1:
                with rasterio.open(self.sources[0].path, driver=self.drivers) as ds:
                    win = from_bounds(left, bottom, right, top, transform=ds.transform)
                    win = win.round_offsets(op="floor").round_lengths(op="ceil")
                    win = win.intersection(rasterio.windows.Window(0, 0, ds.width, ds.height))
                    band = ds.read(1, window=win, masked=True).astype(np.float64)
                    return np.ma.filled(band, np.nan), ds.window_transform(win)
            from rasterio.merge import merge

            # on the tiles' own pixel grid (merge aligns its output to the bounds given: a shifted grid would be
            # resampled, nearest neighbour, moving the ground by up to half a pixel)
            rx, ry = self.sources[0].res
            x0, y0 = self.sources[0].bounds[0], self.sources[0].bounds[3]
            left, right = x0 + math.floor((left - x0) / rx) * rx, x0 + math.ceil((right - x0) / rx) * rx
            bottom, top = y0 + math.floor((bottom - y0) / ry) * ry, y0 + math.ceil((top - y0) / ry) * ry

            wanted = [s.path for s in self.sources if s.bounds[0] < right and s.bounds[2] > left
                      and s.bounds[1] < top and s.bounds[3] > bottom]
            datasets = [rasterio.open(p, driver=self.drivers) for p in wanted]
            try:
                arr, transform = merge(datasets, bounds=(left, bottom, right, top), res=(rx, ry), dtype="float64",
                                         nodata=np.nan)
            finally:
                for ds in datasets:
                    ds.close()
            return arr[0], transform

    def elevation(self, lat, lon, field: str = "points") -> np.ndarray:
        """Ground elevation (m AMSL) at WGS84 points (arrays), bilinear; InvalidParameter(``field``) where the
        DEM does not cover them or has no data."""
        lat_a, lon_a = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float))
        if lat_a.size == 0:
            return np.zeros(lat_a.shape)
        patch = self.patch(float(lon_a.min()), float(lat_a.min()), float(lon_a.max()), float(lat_a.max()), field)
        return patch.elevation(lat_a, lon_a)
