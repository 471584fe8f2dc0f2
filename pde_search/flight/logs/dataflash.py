"""ArduPilot DataFlash logs (``.bin``): what the autopilot wrote on board.

A DataFlash log is a sequence of records ``0xA3 0x95 <type> <body>``; FMT records
(type 128) define every other type's length, field formats and names. The records are
parsed by pymavlink's ``DFReader_binary`` (multipliers applied: degrees, metres,
degrees of yaw). Before that the framing is walked here once, because DFReader skips
damaged bytes and a cut last record silently: a record that does not start with the
header or has no FMT refuses the file ("corrupt"), a record that runs past the end
refuses it ("truncated"); erased-flash padding (all 0x00 or 0xFF) after the last record
is allowed.

Messages read (instance 0 where a message has instances):

- GPS: Status (>= 3: 3-D fix), GWk/GMS (GPS week, ms of week) against TimeUS (boot
  microseconds): UTC = GPS time - leap seconds (:func:`clock.gps_to_utc`); the boot
  clock's UTC offset is the median over the fixes; Lat/Lng when there is no POS;
- POS: Lat, Lng, RelHomeAlt (m above home) at TimeUS: the track;
- ATT: Yaw (degrees, 0-360) at TimeUS: the heading;
- camera events: CAM (a photo taken; Lat, Lng, RelAlt, Y or Yaw) or, when the log has no
  CAM, TRIG (a trigger sent): both at their TimeUS on the boot clock.
"""
from __future__ import annotations

import os
import tempfile
from collections import Counter

import numpy as np

from ...errors import InvalidParameter
from .clock import boot_offset, gps_to_utc
from .errors import TruncatedLog
from .track import CameraEvents, Track

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
FMT_LENGTH = 89  # 3 header + B type, B length, 4s name, 16s format, 64s columns


def looks_like_dataflash(data: bytes) -> bool:
    """Starts with an FMT record."""
    return len(data) >= 3 and data[:3] == HEAD + bytes([FMT_TYPE])


def walk(data: bytes) -> Counter:
    """Check the record framing; returns records per message name."""
    lengths = {FMT_TYPE: FMT_LENGTH}
    names = {FMT_TYPE: "FMT"}
    counts: Counter = Counter()
    n, o = len(data), 0
    while o < n:
        if data[o:o + 2] != HEAD:
            rest = data[o:]
            if rest.count(0xFF) == len(rest) or rest.count(0x00) == len(rest):
                break  # erased flash after the last record
            raise InvalidParameter("log", f"DataFlash log corrupt: no record header at byte {o} of {n}")
        if n - o < 3:
            raise TruncatedLog(f"DataFlash log truncated: a record header is cut at byte {o} of {n}", o)
        mtype = data[o + 2]
        size = lengths.get(mtype)
        if size is None:
            raise InvalidParameter("log", f"DataFlash log corrupt: record type {mtype} at byte {o} has no FMT")
        if o + size > n:
            raise TruncatedLog(f"DataFlash log truncated: the {names[mtype]} record at byte {o} needs "
                               f"{size} bytes, the file ends after {n - o}", o)
        if mtype == FMT_TYPE:
            ftype, flen = data[o + 3], data[o + 4]
            name = data[o + 5:o + 9].split(b"\0", 1)[0].decode("ascii", "replace")
            if flen < 3:
                raise InvalidParameter("log", f"DataFlash log corrupt: FMT at byte {o} gives {name!r} length {flen}")
            lengths[ftype], names[ftype] = flen, name
        counts[names[mtype]] += 1
        o += size
    return counts


def _dfreader(data: bytes):
    from pymavlink import DFReader

    fd, path = tempfile.mkstemp(suffix=".bin")  # DFReader maps a file
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            return DFReader.DFReader_binary(path, zero_time_base=True)
        except Exception as exc:  # DFReader raises plain Exceptions on bad formats
            raise InvalidParameter("log", f"DataFlash log corrupt: {exc}") from None
    finally:
        os.unlink(path)  # the reader keeps its map open


def _instance0(m) -> bool:
    i = getattr(m, "I", 0)
    return i in (0, None)


def _field(m, *names):
    for name in names:
        v = getattr(m, name, None)
        if v is not None:
            return float(v)
    return float("nan")


def read_dataflash(data: bytes, sha256: str) -> Track:
    counts = walk(data)
    if not counts or set(counts) == {"FMT"}:
        raise InvalidParameter("log", "DataFlash log has no records besides formats")
    reader = _dfreader(data)
    rows: dict[str, list] = {k: [] for k in ("GPS", "POS", "ATT", "CAM", "TRIG")}
    try:
        while True:
            m = reader.recv_match(type=list(rows))
            if m is None:
                break
            name = m.get_type()
            if name in rows and _instance0(m):
                rows[name].append(m)
    except Exception as exc:
        raise InvalidParameter("log", f"DataFlash log corrupt: {exc}") from None
    finally:
        try:
            reader.close()
        except Exception:  # pragma: no cover - closing a map that is already gone
            pass

    fixes = [m for m in rows["GPS"] if _field(m, "Status") >= 3 and _field(m, "GWk") > 0]
    if not fixes:
        raise InvalidParameter("log", "DataFlash log has no UTC time: no GPS record with a 3-D fix and a GPS week")
    boot = np.array([m.TimeUS * 1e-6 for m in fixes])
    utc = gps_to_utc([_field(m, "GWk") for m in fixes], [_field(m, "GMS") for m in fixes])
    offset = boot_offset(boot, utc, "GPS week/ms")

    notes = []
    if rows["POS"]:
        src = rows["POS"]
        alt = np.array([_field(m, "RelHomeAlt") for m in src])
        alt_source = "POS.RelHomeAlt" if np.any(np.isfinite(alt)) else ""
    else:
        src, alt, alt_source = fixes, None, ""
        notes.append("no POS records: positions from GPS, without an altitude above home")
    t = np.array([m.TimeUS * 1e-6 for m in src]) + offset
    lat = np.array([_field(m, "Lat") for m in src])
    lon = np.array([_field(m, "Lng") for m in src])

    att = rows["ATT"]
    yaw_t = np.array([m.TimeUS * 1e-6 for m in att]) + offset
    yaw = np.array([_field(m, "Yaw") for m in att])

    cams, cam_name = (rows["CAM"], "CAM") if rows["CAM"] else (rows["TRIG"], "TRIG")
    if cams:
        camera = CameraEvents(np.array([m.TimeUS * 1e-6 for m in cams]) + offset,
                              [_field(m, "Lat") for m in cams], [_field(m, "Lng") for m in cams],
                              [_field(m, "RelAlt") for m in cams], [_field(m, "Y", "Yaw") for m in cams], cam_name)
        no_fix = (camera.lat_deg == 0) & (camera.lon_deg == 0)
        camera.lat_deg[no_fix] = camera.lon_deg[no_fix] = camera.alt_m[no_fix] = np.nan
    else:
        camera = CameraEvents.none()
    return Track.build(t_utc=t, lat_deg=lat, lon_deg=lon, alt_m=alt, yaw_t_utc=yaw_t, yaw_deg=yaw, camera=camera,
                       format="dataflash", sha256=sha256, message_counts=dict(counts),
                       time_source="boot clock (TimeUS) + the GPS records' UTC offset (GPS week/ms - leap seconds)",
                       yaw_source="ATT.Yaw" if att else "", alt_source=alt_source,
                       notes=notes)

