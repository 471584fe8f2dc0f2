"""A flown track -> the :class:`~pde_search.model.looks.Looks` it took.

Where a look comes from:

- camera events, when the log has them (each photo is a look): at the event's time,
  its own position, altitude and yaw where the event carries them, else the track's,
  interpolated at the event's time (position linearly, yaw on the circle);
- otherwise the planned look times (the camera ran on its timer): the track
  interpolated at each planned time inside the log; a planned time in a gap of the
  track longer than ``max_gap_s`` gives no look (the vehicle's whereabouts are unknown).

Times: every UTC time is Unix seconds (float) or an aware datetime / ISO 8601 string
with an offset; a look's ``t_s`` is seconds after ``last_seen_utc`` (the belief's
reference time). Heading: the track's compass yaw -> psi, radians counter-clockwise from
east. Altitude: the log's altitude above launch, else ``altitude_m``; footprint and P_D
from ``camera`` at each look's altitude. Looks before the last-seen time or below
``min_altitude_m`` (on the ground) are dropped and counted in the report.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import InvalidParameter
from ...geo import LocalFrame
from ...model.camera import Camera
from ...model.looks import Looks
from .clock import iso_utc, utc_seconds
from .track import Track

#: a planned look in a longer stretch (s) without a position sample gives no look
MAX_GAP_S = 5.0
#: looks below this altitude above launch (m) are photos on the ground: dropped
MIN_ALTITUDE_M = 1.0
#: an altitude above (or below) launch beyond this (m) is not a flight's: the log is refused (the plan
#: request's own altitude limit)
MAX_ALTITUDE_M = 10_000.0


@dataclass(frozen=True)
class IngestionReport:
    """What :func:`flown_looks` used. source: ``camera events (NAME)`` or ``planned look
    times``; looks: looks made; skipped: reason -> count of events / planned times that
    gave no look; track: :meth:`Track.summary` (format, hash, samples, time span, gaps,
    message counts, ...); planned_window_utc: first and last planned look (ISO) or None;
    samples_in_window: position samples inside that window."""

    source: str
    looks: int
    skipped: dict
    track: dict
    planned_window_utc: list | None
    samples_in_window: int | None
    last_seen_utc: str
    altitude: str
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"source": self.source, "looks": self.looks, "skipped": dict(self.skipped),
                "planned_window_utc": self.planned_window_utc, "samples_in_window": self.samples_in_window,
                "last_seen_utc": self.last_seen_utc, "altitude": self.altitude, "notes": list(self.notes),
                **self.track}


def _times(values, field: str) -> np.ndarray:
    if isinstance(values, np.ndarray) and values.dtype.kind in "fi":
        out = values.astype(np.float64).reshape(-1)
        if out.size:
            if not np.all(np.isfinite(out)):
                raise InvalidParameter(field, "must be finite UTC times")
            utc_seconds(float(out.min()), field)
            utc_seconds(float(out.max()), field)
        return out
    return np.array([utc_seconds(v, field) for v in values], dtype=np.float64)


def flown_looks(track: Track, *, frame: LocalFrame, camera: Camera, last_seen_utc, planned_look_times_utc=None,
                altitude_m: float | None = None, vehicle: int = 0, max_gap_s: float = MAX_GAP_S,
                min_altitude_m: float = MIN_ALTITUDE_M) -> tuple[Looks, IngestionReport]:
    """The looks ``track`` took, and what was used to make them.

    frame: the plan's local frame (x east, y north, m). camera: the plan's camera.
    last_seen_utc: when the person was last seen (t_s = 0). planned_look_times_utc: the
    sortie's planned look times (UTC), used when the log has no camera events and to
    check that the log overlaps the sortie. altitude_m: the altitude (m) when the log has
    none (e.g. GPX without ele). vehicle: the looks' vehicle index.
    Raises InvalidParameter("log", ...) when the log has no position, does not overlap the
    planned window, or yields no look.
    """
    if len(track) == 0:
        raise InvalidParameter("log", "has no position")
    t_seen = utc_seconds(last_seen_utc, "last_seen_utc")
    planned = None if planned_look_times_utc is None else np.sort(_times(planned_look_times_utc,
                                                                           "planned_look_times_utc"))
    if planned is not None and planned.size == 0:
        planned = None
    if altitude_m is not None and not (np.isfinite(altitude_m) and altitude_m > 0):
        raise InvalidParameter("altitude_m", f"must be a positive number of metres, got {altitude_m}")
    t0, t1 = track.span_utc
    window, in_window = None, None
    if planned is not None:
        w0, w1 = float(planned[0]), float(planned[-1])
        window = [iso_utc(w0), iso_utc(w1)]
        if t1 < w0 or t0 > w1:
            raise InvalidParameter("log", f"does not overlap the planned sortie: the log spans {iso_utc(t0)} .. "
                                          f"{iso_utc(t1)} UTC, the planned looks {window[0]} .. {window[1]} UTC")
        in_window = int(np.count_nonzero((track.t_utc >= w0) & (track.t_utc <= w1)))

    skipped: dict[str, int] = {}
    notes: list[str] = []

    def drop(mask, reason):
        k = int(np.count_nonzero(mask))
        if k:
            skipped[reason] = skipped.get(reason, 0) + k

    cam = track.camera
    if len(cam):
        source = f"camera events ({cam.source})"
        t = cam.t_utc.copy()
        lat_t, lon_t, alt_t = track.position_at(t)
        need_track = ~(np.isfinite(cam.lat_deg) & np.isfinite(cam.lon_deg))
        lat = np.where(need_track, lat_t, cam.lat_deg)
        lon = np.where(need_track, lon_t, cam.lon_deg)
        lost = need_track & (track.gap_around(t) > max_gap_s)
        drop(lost, f"camera event without a position of its own, outside the track or in a gap > {max_gap_s:g} s")
        alt = cam.alt_m.copy()
        if alt_t is not None:
            alt = np.where(np.isfinite(alt), alt, alt_t)
        yaw = np.where(np.isfinite(cam.yaw_deg), cam.yaw_deg, track.yaw_at(t))
        if planned is not None:
            outside = int(np.count_nonzero((t < planned[0]) | (t > planned[-1])))
            if outside:
                notes.append(f"{outside} camera events lie outside the planned window (kept: they are real photos)")
    elif planned is not None:
        source = "planned look times"
        t = planned.copy()
        lat, lon, alt = track.position_at(t)
        alt = np.full(t.shape, np.nan) if alt is None else alt
        gap = track.gap_around(t)
        outside = ~np.isfinite(gap)
        lost = outside | (gap > max_gap_s)
        drop(outside, "planned time outside the log")
        drop(lost & ~outside, f"planned time in a gap of the track > {max_gap_s:g} s")
        yaw = track.yaw_at(t)
    else:
        raise InvalidParameter("log", "has no camera events, and no planned look times were given to place the looks")
    lat[lost] = np.nan
    ok = np.isfinite(lat) & np.isfinite(lon)

    if np.any(ok & ~np.isfinite(alt)):
        if altitude_m is None:
            raise InvalidParameter("log", "has no altitude above launch: give the flight altitude (altitude_m)")
        alt = np.where(np.isfinite(alt), alt, float(altitude_m))
        altitude = f"{altitude_m:g} m (given: the log has no altitude)"
    elif len(cam) and np.all(np.isfinite(cam.alt_m[ok])):
        altitude = f"from the log ({cam.source})"
    else:
        altitude = f"from the log ({track.alt_source})"
    if np.any(ok & ~np.isfinite(yaw)):
        raise InvalidParameter("log", "has no heading: no attitude and the track never moves")

    high = ok & np.isfinite(alt) & (np.abs(alt) > MAX_ALTITUDE_M)
    if np.any(high):
        i = int(np.flatnonzero(high)[0])
        raise InvalidParameter("log", f"has an altitude of {alt[i]:g} m above launch at {iso_utc(float(t[i]))} UTC "
                                      f"({int(np.count_nonzero(high))} such looks): no flight is more than "
                                      f"{MAX_ALTITUDE_M:g} m above or below its launch point; the log's altitudes "
                                      "are damaged")
    ts = t - t_seen
    before = ok & (ts < 0)
    drop(before, "before the person was last seen")
    low = ok & ~before & (alt < min_altitude_m)
    drop(low, f"below {min_altitude_m:g} m (on the ground)")
    ok &= ~before & ~low
    if not np.any(ok):
        raise InvalidParameter("log", f"gives no look ({source}): " + (", ".join(f"{v} {k}" for k, v in
                                                                                 skipped.items()) or "none usable"))
    x, y = frame.to_xy(lon[ok], lat[ok])
    psi = np.radians(90.0 - yaw[ok])
    psi = np.arctan2(np.sin(psi), np.cos(psi))
    looks = Looks.from_poses(np.atleast_1d(x), np.atleast_1d(y), psi, ts[ok], camera=camera, altitude_m=alt[ok],
                             vehicle=vehicle)
    report = IngestionReport(source=source, looks=len(looks), skipped=skipped, track=track.summary(),
                             planned_window_utc=window, samples_in_window=in_window, last_seen_utc=iso_utc(t_seen),
                             altitude=altitude, notes=notes)
    return looks, report
