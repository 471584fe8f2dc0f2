"""PX4 ULog files (``.ulg``): what PX4's logger wrote on board, read by pyulog.

ULog (PX4 "ULog File Format"): a 16-byte header (``ULog`` 0x01 0x12 0x35, version,
start timestamp), then messages ``uint16 size, uint8 type, payload``: formats (F),
info (I/M), parameters (P/Q), subscriptions (A), data (D), logged strings (L/C), sync
(S), dropouts (O). The framing is walked here once so that a cut or damaged file is
refused (pyulog stops at a cut message silently and flags damage in
``file_corruption``, which refuses the file too). Dropouts (the logger's own
"data lost" markers) are normal and only reported as gaps.

Topics read (multi-instance 0), timestamps in microseconds since boot:

- vehicle_global_position: lat, lon (deg), alt (m AMSL): the track;
- altitude above home: alt - home_position.alt (the home in effect at each sample), or,
  without home_position, -vehicle_local_position.z (above the EKF origin, noted);
- vehicle_attitude: q (w, x, y, z, body -> NED) -> yaw: the heading;
- vehicle_gps_position (or sensor_gps): time_utc_usec against timestamp gives the boot
  clock's UTC offset (the median);
- camera events: camera_capture (a photo: lat, lon, alt AMSL, q, result; failed captures,
  result 0, dropped) or, without any, camera_trigger (triggers: position and heading
  from the track), at their boot timestamp.
"""
from __future__ import annotations

import io
import struct

import numpy as np

from ...errors import InvalidParameter
from .clock import boot_offset
from .errors import TruncatedLog
from .track import CameraEvents, Track, quaternion_yaw_deg

MAGIC = b"ULog\x01\x12\x35"
HEADER_BYTES = 16
#: message types of the ULog format
KNOWN_TYPES = frozenset(b"FDIMPQARSOLCB")
TOPICS = ("vehicle_global_position", "vehicle_attitude", "vehicle_gps_position", "sensor_gps", "home_position",
          "vehicle_local_position", "camera_capture", "camera_trigger")
NADIR_PITCH_DEG = 85.0


def looks_like_ulog(data: bytes) -> bool:
    return data[:7] == MAGIC


def walk(data: bytes) -> None:
    """Check the message framing after the header."""
    n = len(data)
    if n < HEADER_BYTES:
        raise InvalidParameter("log", f"ULog truncated: {n} bytes, shorter than the 16-byte header")
    o = HEADER_BYTES
    while o < n:
        if n - o < 3:
            raise TruncatedLog(f"ULog truncated: a message header is cut at byte {o} of {n}", o)
        size, mtype = struct.unpack_from("<HB", data, o)
        if mtype not in KNOWN_TYPES:
            raise InvalidParameter("log", f"ULog corrupt: unknown message type 0x{mtype:02x} at byte {o} of {n}")
        if o + 3 + size > n:
            raise TruncatedLog(f"ULog truncated: the {chr(mtype)!r} message at byte {o} needs {3 + size} "
                               f"bytes, the file ends after {n - o}", o)
        o += 3 + size


def _topic(ulog, name):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return d.data
    return None


def _q_yaw(d):
    yaw, pitch = quaternion_yaw_deg(d["q[0]"], d["q[1]"], d["q[2]"], d["q[3]"])
    return yaw, pitch


def read_ulog(data: bytes, sha256: str) -> Track:
    from pyulog import ULog

    walk(data)
    try:
        ulog = ULog(io.BytesIO(data), message_name_filter_list=list(TOPICS))
    except Exception as exc:  # pyulog raises ULogException, struct.error, ...
        raise InvalidParameter("log", f"ULog corrupt: {exc}") from None
    if ulog.file_corruption:
        raise InvalidParameter("log", "ULog corrupt: pyulog found damaged messages")
    counts = {f"{d.name}" + (f"[{d.multi_id}]" if d.multi_id else ""): int(len(d.data["timestamp"]))
              for d in ulog.data_list}
    if ulog.dropouts:
        counts["dropouts"] = len(ulog.dropouts)

    gpos = _topic(ulog, "vehicle_global_position")
    if gpos is None or not len(gpos["timestamp"]):
        raise InvalidParameter("log", "ULog has no position: no vehicle_global_position samples")
    gps = _topic(ulog, "vehicle_gps_position")
    if gps is None or "time_utc_usec" not in gps:
        gps = _topic(ulog, "sensor_gps")
    if gps is None or "time_utc_usec" not in gps:
        raise InvalidParameter("log", "ULog has no UTC time: no vehicle_gps_position / sensor_gps time_utc_usec")
    offset = boot_offset(gps["timestamp"] * 1e-6, gps["time_utc_usec"].astype(np.float64) * 1e-6,
                         "vehicle_gps_position.time_utc_usec")

    boot = gpos["timestamp"] * 1e-6
    notes = []
    home = _topic(ulog, "home_position")
    local = _topic(ulog, "vehicle_local_position")
    alt = None
    alt_source = ""
    if home is not None and len(home["timestamp"]):
        i = np.clip(np.searchsorted(home["timestamp"], gpos["timestamp"], side="right") - 1, 0, None)
        alt = gpos["alt"].astype(np.float64) - home["alt"].astype(np.float64)[i]
        alt_source = "vehicle_global_position.alt - home_position.alt"
    elif local is not None and len(local["timestamp"]):
        alt = np.interp(boot, local["timestamp"] * 1e-6, -local["z"].astype(np.float64))
        alt_source = "-vehicle_local_position.z (above the EKF origin)"
        notes.append("no home_position: altitude above the EKF origin (where the estimator started)")

    att = _topic(ulog, "vehicle_attitude")
    if att is not None and len(att["timestamp"]):
        yaw_t = att["timestamp"] * 1e-6 + offset
        yaw, _pitch = _q_yaw(att)
    else:
        yaw_t, yaw = np.zeros(0), np.zeros(0)

    camera = CameraEvents.none()
    cap = _topic(ulog, "camera_capture")
    if cap is not None and len(cap["timestamp"]):
        keep = cap["result"] != 0 if "result" in cap else np.ones(len(cap["timestamp"]), bool)
        cyaw, cpitch = _q_yaw(cap) if "q[0]" in cap else (np.full(keep.shape, np.nan),) * 2
        cyaw = np.where(np.abs(cpitch) > NADIR_PITCH_DEG, np.nan, cyaw)
        calt = np.full(keep.shape, np.nan)
        if home is not None and len(home["timestamp"]):
            i = np.clip(np.searchsorted(home["timestamp"], cap["timestamp"], side="right") - 1, 0, None)
            calt = cap["alt"].astype(np.float64) - home["alt"].astype(np.float64)[i]
        lat, lon = cap["lat"].astype(np.float64), cap["lon"].astype(np.float64)
        nofix = (lat == 0) & (lon == 0)
        lat[nofix] = lon[nofix] = calt[nofix] = np.nan
        camera = CameraEvents(cap["timestamp"][keep] * 1e-6 + offset, lat[keep], lon[keep], calt[keep], cyaw[keep],
                              "camera_capture")
    else:
        trig = _topic(ulog, "camera_trigger")
        if trig is not None and len(trig["timestamp"]):
            camera = CameraEvents.at_times(trig["timestamp"] * 1e-6 + offset, "camera_trigger")

    return Track.build(t_utc=boot + offset, lat_deg=gpos["lat"], lon_deg=gpos["lon"], alt_m=alt, yaw_t_utc=yaw_t,
                       yaw_deg=yaw, camera=camera, format="ulog", sha256=sha256, message_counts=counts,
                       time_source="boot clock (timestamp) + the GPS's UTC offset (time_utc_usec)",
                       yaw_source="vehicle_attitude.q" if len(yaw_t) else "", alt_source=alt_source, notes=notes)
