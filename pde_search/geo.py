"""Local metric frame <-> WGS84 (SPEC section 1), through pyproj.

A :class:`LocalFrame` is an azimuthal equidistant projection centred on an anchor
point whose local coordinates are ``anchor_xy``: local (x, y) = projected (E, N) +
anchor_xy. x is east, y north, in metres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pyproj import CRS, Transformer

from .errors import InvalidParameter


def compass_deg(psi_rad: float) -> float:
    """Mathematical heading (rad, CCW from east) -> compass degrees clockwise from north."""
    return (90.0 - math.degrees(psi_rad)) % 360.0


def math_rad(compass: float) -> float:
    """Compass degrees (clockwise from north) -> mathematical heading in radians (-pi, pi]."""
    a = math.radians(90.0 - compass)
    return math.atan2(math.sin(a), math.cos(a))


def check_latlon(lat: float, lon: float, field: str = "") -> None:
    prefix = f"{field}." if field else ""
    if not (isinstance(lat, (int, float)) and math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise InvalidParameter(prefix + "lat", f"must be a latitude in [-90, 90] degrees, got {lat}")
    if not (isinstance(lon, (int, float)) and math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise InvalidParameter(prefix + "lon", f"must be a longitude in [-180, 180] degrees, got {lon}")


@dataclass(frozen=True)
class LocalFrame:
    """anchor_lat/lon (degrees WGS84) is the point with local coordinates anchor_xy (m)."""

    anchor_lat: float
    anchor_lon: float
    anchor_xy: tuple[float, float] = (0.0, 0.0)

    @property
    def projection(self) -> str:
        """PROJ string of the projection (azimuthal equidistant on the anchor)."""
        return (
            f"+proj=aeqd +lat_0={self.anchor_lat!r} +lon_0={self.anchor_lon!r} +x_0=0 +y_0=0 "
            "+datum=WGS84 +units=m +no_defs"
        )

    @cached_property
    def crs(self) -> CRS:
        return CRS.from_proj4(self.projection)

    @cached_property
    def _forward(self) -> Transformer:
        return Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)

    @cached_property
    def _inverse(self) -> Transformer:
        return Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)

    def to_lonlat(self, x, y):
        """Local metres -> (lon, lat) degrees; scalars or arrays."""
        return self._inverse.transform(np.asarray(x) - self.anchor_xy[0], np.asarray(y) - self.anchor_xy[1])

    def to_xy(self, lon, lat):
        """(lon, lat) degrees -> local metres."""
        e, n = self._forward.transform(lon, lat)
        return np.asarray(e) + self.anchor_xy[0], np.asarray(n) + self.anchor_xy[1]

    @property
    def origin_lonlat(self) -> tuple[float, float]:
        lon, lat = self.to_lonlat(0.0, 0.0)
        return float(lon), float(lat)

    def to_dict(self) -> dict:
        lon, lat = self.origin_lonlat
        return {
            "origin_lat": lat,
            "origin_lon": lon,
            "anchor_lat": self.anchor_lat,
            "anchor_lon": self.anchor_lon,
            "anchor_xy": [float(self.anchor_xy[0]), float(self.anchor_xy[1])],
            "projection": self.projection,
            "axes": "x east, y north, metres",
        }

    @classmethod
    def from_dict(cls, d: dict) -> "LocalFrame":
        return cls(d["anchor_lat"], d["anchor_lon"], tuple(d["anchor_xy"]))

    # ---------------------------------------------------------- constructors
    @classmethod
    def centred(cls, lat: float, lon: float, width_m: float, height_m: float) -> "LocalFrame":
        """Frame of a W x H area centred on (lat, lon)."""
        check_latlon(lat, lon, "center")
        return cls(float(lat), float(lon), (width_m / 2.0, height_m / 2.0))

    @classmethod
    def from_bbox(cls, min_lon: float, min_lat: float, max_lon: float, max_lat: float):
        """Frame and (width_m, height_m) of the rectangle that a lon/lat bbox spans.

        The area is centred on the bbox centre; its sides are the projected extents
        of the bbox edges' midpoints.
        """
        check_latlon(min_lat, min_lon, "bbox")
        check_latlon(max_lat, max_lon, "bbox")
        if not (min_lon < max_lon and min_lat < max_lat):
            raise InvalidParameter("bbox", "must be [min_lon, min_lat, max_lon, max_lat] with min < max")
        clat, clon = (min_lat + max_lat) / 2.0, (min_lon + max_lon) / 2.0
        probe = cls(clat, clon, (0.0, 0.0))
        xw, _ = probe.to_xy(min_lon, clat)
        xe, _ = probe.to_xy(max_lon, clat)
        _, ys = probe.to_xy(clon, min_lat)
        _, yn = probe.to_xy(clon, max_lat)
        width, height = float(xe - xw), float(yn - ys)
        return cls(clat, clon, (width / 2.0, height / 2.0)), width, height


def check_one_side_of_the_antimeridian(frame: LocalFrame, width_m: float, height_m: float, margin_m: float = 0.0,
                                       track_xy=None) -> None:
    """Refuse geometry that would cross longitude +-180 (or go round a pole): InvalidParameter ``area``.

    RFC 7946 section 3.1.9 asks for such geometry to be cut in two; this planner's files
    (GeoJSON, KML, GPX, missions) are written without cuts, so an area whose rectangle,
    grown by ``margin_m`` (how far a footprint reaches beyond its waypoint), or whose
    target track (``track_xy``: (xs, ys), local metres) crosses the antimeridian is not
    planned. Checked on the outline sampled every 1/64 of a side: a longitude jump of more
    than 180 degrees between neighbours is a crossing.
    """
    s = np.linspace(0.0, 1.0, 65)
    x0, y0, x1, y1 = -margin_m, -margin_m, width_m + margin_m, height_m + margin_m
    xs = np.concatenate([x0 + (x1 - x0) * s, np.full(65, x1), x1 - (x1 - x0) * s, np.full(65, x0)])
    ys = np.concatenate([np.full(65, y0), y0 + (y1 - y0) * s, np.full(65, y1), y1 - (y1 - y0) * s])
    lines = [frame.to_lonlat(xs, ys)[0]]
    if track_xy is not None:
        lines.append(frame.to_lonlat(np.asarray(track_xy[0], float), np.asarray(track_xy[1], float))[0])
    for lons in lines:
        lons = np.atleast_1d(np.asarray(lons, float))
        if lons.size > 1 and np.any(np.abs(np.diff(lons)) > 180.0):
            raise InvalidParameter(
                "area", "the search area (with the footprints' reach of "
                        f"{margin_m:.0f} m around it) or the target's track crosses the antimeridian (longitude "
                        "+-180) or goes round a pole; such geometry is not supported (RFC 7946 section 3.1.9 would "
                        "need every file cut in two): plan it as two areas, one on each side")
