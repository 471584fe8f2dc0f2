"""What a flight log says was flown: a :class:`Track` of timed positions and headings, and
the :class:`CameraEvents` (photos) it recorded, plus what the reader saw.

Conventions (every reader returns these):

- time: UTC as float seconds since the Unix epoch (float64, ``t_utc``), on the
  autopilot's clock mapped to UTC (see each reader for how);
- lat/lon: WGS84 degrees;
- altitude: metres above the launch (home) point, ``None``/NaN when the log has none;
- yaw: compass degrees in [0, 360), clockwise from north, of the vehicle (the camera's
  heading: the gimbal's yaw follows the vehicle in the missions this project builds).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import Geod

from ...errors import InvalidParameter
from .clock import iso_utc

#: a gap is a stretch longer than this (s) without a position sample
GAP_S = 1.0
#: a step shorter than this (m) gives no course over ground (GPS jitter while hovering)
COURSE_MIN_STEP_M = 0.5

_GEOD = Geod(ellps="WGS84")


def _f64(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).reshape(-1)


@dataclass(frozen=True, eq=False)
class CameraEvents:
    """n photos. t_utc: when (Unix s, UTC). lat_deg/lon_deg, alt_m (above launch), yaw_deg
    (compass): what the event itself carries, NaN where it carries nothing (the track
    fills it in). source: the message they come from (e.g. ``CAMERA_FEEDBACK``), '' if none."""

    t_utc: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    yaw_deg: np.ndarray
    source: str = ""

    def __post_init__(self):
        n = _f64(self.t_utc).shape[0]
        for name in ("t_utc", "lat_deg", "lon_deg", "alt_m", "yaw_deg"):
            a = _f64(getattr(self, name))
            if a.shape[0] != n:
                raise ValueError(f"camera events: {name} has {a.shape[0]} values, expected {n}")
            object.__setattr__(self, name, a)
        order = np.argsort(self.t_utc, kind="stable")
        for name in ("t_utc", "lat_deg", "lon_deg", "alt_m", "yaw_deg"):
            object.__setattr__(self, name, getattr(self, name)[order])

    @classmethod
    def none(cls) -> "CameraEvents":
        z = np.zeros(0)
        return cls(z, z, z, z, z, "")

    @classmethod
    def at_times(cls, t_utc, source: str, *, lat_deg=None, lon_deg=None, alt_m=None, yaw_deg=None):
        """Events at t_utc; the fields not given are NaN (taken from the track)."""
        t = _f64(t_utc)
        nan = np.full(t.shape[0], np.nan)
        pick = lambda v: nan if v is None else _f64(v)  # noqa: E731
        return cls(t, pick(lat_deg), pick(lon_deg), pick(alt_m), pick(yaw_deg), source)

    def __len__(self) -> int:
        return int(self.t_utc.shape[0])


@dataclass(frozen=True, eq=False)
class Track:
    """A flown track. Position samples ``t_utc``/``lat_deg``/``lon_deg``/``alt_m`` (strictly
    increasing times; alt_m None when the log has no altitude above launch); heading
    samples ``yaw_t_utc``/``yaw_deg`` (compass degrees, their own times, possibly from
    another message); ``camera`` the photos. What the reader saw: ``format`` (tlog,
    dataflash, ulog, gpx), ``sha256`` of the file's bytes, ``message_counts`` (message or
    topic name -> records read), ``time_source``/``yaw_source``/``alt_source`` (how time,
    heading and altitude were obtained), ``notes`` (anything else worth telling)."""

    t_utc: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray | None
    yaw_t_utc: np.ndarray
    yaw_deg: np.ndarray
    camera: CameraEvents
    format: str
    sha256: str
    message_counts: dict = field(default_factory=dict)
    time_source: str = ""
    yaw_source: str = ""
    alt_source: str = ""
    notes: tuple = ()

    # ------------------------------------------------------------ building
    @classmethod
    def build(cls, *, t_utc, lat_deg, lon_deg, alt_m=None, yaw_t_utc=None, yaw_deg=None,
              camera: CameraEvents | None = None, format: str, sha256: str, message_counts=None,
              time_source: str, yaw_source: str = "", alt_source: str = "", notes=()) -> "Track":
        """A track from raw samples: drops samples without a valid fix (non-finite, lat/lon
        out of range, or exactly 0/0 as autopilots send before they have one), sorts by
        time, keeps the first of samples with the same time; without heading samples the
        heading is the course over ground. Raises InvalidParameter("log") when no position
        remains."""
        t, lat, lon = _f64(t_utc), _f64(lat_deg), _f64(lon_deg)
        alt = None if alt_m is None else _f64(alt_m)
        ok = (np.isfinite(t) & np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180)
              & ~((lat == 0) & (lon == 0)))
        if not np.any(ok):
            raise InvalidParameter("log", f"has no position: no {format} record carries a valid latitude/longitude "
                                          "fix")
        order = np.argsort(t[ok], kind="stable")
        t, lat, lon = t[ok][order], lat[ok][order], lon[ok][order]
        keep = np.concatenate(([True], np.diff(t) > 0))
        t, lat, lon = t[keep], lat[keep], lon[keep]
        if alt is not None:
            alt = alt[ok][order][keep]
            if not np.any(np.isfinite(alt)):
                alt, alt_source = None, ""
            elif not np.all(np.isfinite(alt)):  # fill holes from the neighbours
                good = np.isfinite(alt)
                alt = np.interp(t, t[good], alt[good])
        yt = _f64([] if yaw_t_utc is None else yaw_t_utc)
        yd = _f64([] if yaw_deg is None else yaw_deg)
        good = np.isfinite(yt) & np.isfinite(yd)
        yt, yd = yt[good], yd[good] % 360.0
        o = np.argsort(yt, kind="stable")
        yt, yd = yt[o], yd[o]
        k = np.concatenate(([True], np.diff(yt) > 0)) if yt.size else np.zeros(0, bool)
        yt, yd = yt[k], yd[k]
        if yt.size == 0:
            yt, yd = course_over_ground(t, lat, lon)
            yaw_source = "course over ground (derived from the track's direction of travel)" if yt.size else ""
        return cls(t, lat, lon, alt, yt, yd, camera if camera is not None else CameraEvents.none(), format,
                   sha256, dict(message_counts or {}), time_source, yaw_source, alt_source if alt is not None else "",
                   tuple(notes))

    # ------------------------------------------------------------ queries
    def __len__(self) -> int:
        return int(self.t_utc.shape[0])

    @property
    def span_utc(self) -> tuple[float, float]:
        """(first, last) position sample time (Unix s, UTC)."""
        return float(self.t_utc[0]), float(self.t_utc[-1])

    def gaps(self, min_gap_s: float = GAP_S) -> list[tuple[float, float]]:
        """(start, end) UTC of every stretch longer than min_gap_s (s) without a position."""
        d = np.diff(self.t_utc)
        i = np.nonzero(d > min_gap_s)[0]
        return [(float(self.t_utc[k]), float(self.t_utc[k + 1])) for k in i]

    def gap_around(self, t) -> np.ndarray:
        """Per time in t: the length (s) of the interval between the position samples that
        bracket it (0 on a sample; inf outside the track)."""
        t = _f64(t)
        n = len(self)
        lo = np.clip(np.searchsorted(self.t_utc, t, side="right") - 1, 0, n - 1)
        hi = np.minimum(lo + 1, n - 1)
        out = np.where(self.t_utc[lo] == t, 0.0, self.t_utc[hi] - self.t_utc[lo])
        out[(t < self.t_utc[0]) | (t > self.t_utc[-1])] = np.inf
        return out

    def position_at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(lat, lon, alt or None) linearly interpolated at times t (Unix s); NaN outside."""
        t = _f64(t)
        outside = (t < self.t_utc[0]) | (t > self.t_utc[-1])
        lat = np.interp(t, self.t_utc, self.lat_deg)
        lon = np.interp(t, self.t_utc, self.lon_deg)
        lat[outside] = lon[outside] = np.nan
        alt = None
        if self.alt_m is not None:
            alt = np.interp(t, self.t_utc, self.alt_m)
            alt[outside] = np.nan
        return lat, lon, alt

    def yaw_at(self, t) -> np.ndarray:
        """Compass heading (degrees) interpolated on the circle (the shorter way between
        two samples) at times t; held at the first/last sample outside their span; NaN when
        the track has no heading at all."""
        t = _f64(t)
        if self.yaw_t_utc.size == 0:
            return np.full(t.shape, np.nan)
        unwrapped = np.unwrap(self.yaw_deg, period=360.0)
        return np.interp(t, self.yaw_t_utc, unwrapped) % 360.0

    def summary(self) -> dict:
        """What the reader saw, JSON-ready."""
        t0, t1 = self.span_utc
        gaps = self.gaps()
        return {
            "format": self.format,
            "sha256": self.sha256,
            "samples": len(self),
            "heading_samples": int(self.yaw_t_utc.size),
            "camera_events": len(self.camera),
            "camera_source": self.camera.source or None,
            "time_span_utc": [iso_utc(t0), iso_utc(t1)],
            "duration_s": t1 - t0,
            "gaps": [{"start_utc": iso_utc(a), "end_utc": iso_utc(b), "duration_s": b - a} for a, b in gaps],
            "time_source": self.time_source,
            "yaw_source": self.yaw_source or None,
            "altitude_source": self.alt_source or None,
            "message_counts": dict(sorted(self.message_counts.items())),
            "notes": list(self.notes),
        }


def course_over_ground(t, lat, lon) -> tuple[np.ndarray, np.ndarray]:
    """Direction of travel: the geodesic forward azimuth (compass degrees, pyproj WGS84)
    of every step of at least COURSE_MIN_STEP_M, at the step's middle time; steps while
    hovering give none, so the heading holds from the last move."""
    if len(t) < 2:
        return np.zeros(0), np.zeros(0)
    az, _back, dist = _GEOD.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])
    moved = np.asarray(dist) >= COURSE_MIN_STEP_M
    mid = 0.5 * (t[:-1] + t[1:])
    return mid[moved], np.asarray(az)[moved] % 360.0


def quaternion_yaw_deg(w, x, y, z) -> tuple[np.ndarray, np.ndarray]:
    """(compass yaw, pitch) in degrees of rotations body -> NED given as quaternions (w, x,
    y, z; Hamilton, as PX4 and MAVLink send them), by the z-y-x (yaw, pitch, roll) Euler
    decomposition. Yaw is ill-defined when |pitch| is near 90 degrees (a camera at nadir):
    callers check the pitch."""
    w, x, y, z = (_f64(v) for v in (w, x, y, z))
    yaw = np.degrees(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))) % 360.0
    pitch = np.degrees(np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)))
    return yaw, pitch
