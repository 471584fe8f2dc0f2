"""MAVLink telemetry logs (``.tlog``): what a ground station received.

A tlog is a sequence of records: the ground station's receive time (8 bytes, big-endian
uint64, microseconds since the Unix epoch) followed by one MAVLink v1 (0xFE) or v2 (0xFD)
packet, as pymavlink's ``mavfile.setup_logfile``, MAVProxy, Mission Planner and
QGroundControl write them. Every record is framed and counted; the packets of the
messages read below are decoded and CRC-checked by pymavlink's ``ardupilotmega`` dialect
(common.xml plus ArduPilot's messages), the others are skipped undecoded (speed). The framing is read
here rather than through ``mavutil.mavlogfile`` because that reader switches pymavlink's
process-wide dialect and ``MAVLINK20`` environment variable on the first v2 packet, and
it skips damaged bytes silently; a record that does not decode refuses the file.

Messages read (from the vehicle that sent the most GLOBAL_POSITION_INT):

- GLOBAL_POSITION_INT: lat, lon (degE7), relative_alt (mm above home), hdg (cdeg,
  UINT16_MAX = unknown), time_boot_ms;
- ATTITUDE: yaw (rad, NED) at time_boot_ms: the heading, preferred to hdg;
- SYSTEM_TIME: time_unix_usec against time_boot_ms gives the vehicle's boot clock in UTC
  (the median offset). Without it (or when the boot clock restarts within the file) the
  ground station's receive times are used: they lag by the link's latency;
- camera events, the first kind present of: CAMERA_FEEDBACK (ArduPilot: time_usec UTC,
  lat/lng, alt_rel, yaw in degrees), CAMERA_IMAGE_CAPTURED (a MAVLink camera: time_utc or
  time_boot_ms, lat/lon, relative_alt, q the camera attitude), CAMERA_TRIGGER (time_usec,
  UTC or boot time; position and heading from the track).
"""
from __future__ import annotations

import struct
from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ...errors import InvalidParameter
from .clock import boot_offset, plausible_utc
from .errors import TruncatedLog
from .track import CameraEvents, Track, quaternion_yaw_deg

_TS = struct.Struct(">Q")
#: a camera quaternion with |pitch| above this (deg) points (nearly) straight down: its yaw
#: is ill-defined, so the vehicle's heading is used
NADIR_PITCH_DEG = 85.0
#: the boot clock restarted when time_boot_ms goes back by more than this (s)
REBOOT_BACKSTEP_S = 1.0


def looks_like_tlog(data: bytes) -> bool:
    """A plausible receive time followed by a MAVLink start byte."""
    if len(data) < 9 or data[8] not in (0xFE, 0xFD):
        return False
    return bool(plausible_utc(_TS.unpack_from(data, 0)[0] * 1e-6))


#: the messages read (decoded and CRC-checked); the others are only framed and counted
READ = ("GLOBAL_POSITION_INT", "ATTITUDE", "SYSTEM_TIME", "CAMERA_FEEDBACK", "CAMERA_IMAGE_CAPTURED", "CAMERA_TRIGGER")
_READ_IDS = frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in READ)


def _name(msgid: int) -> str:
    cls = mavlink.mavlink_map.get(msgid)
    return cls.msgname if cls is not None else f"UNKNOWN_{msgid}"


def _records(data: bytes):
    """(receive time s, message name, message or None) per record: the messages in READ
    decoded (CRC-checked), the others None; refuses damaged or cut records."""
    mav = mavlink.MAVLink(None)
    n, o = len(data), 0
    while o < n:
        if n - o < 10:
            raise TruncatedLog(f"tlog truncated: {n - o} stray bytes at the end (byte {o} of {n})", o)
        (usec,) = _TS.unpack_from(data, o)
        magic = data[o + 8]
        if magic == 0xFE:
            size = 6 + data[o + 9] + 2
            msgid = data[o + 13] if n - o >= 14 else -1
        elif magic == 0xFD:
            if n - o < 18:
                raise TruncatedLog(f"tlog truncated inside a packet header at byte {o} of {n}", o)
            size = 10 + data[o + 9] + 2 + (13 if data[o + 10] & 0x01 else 0)
            msgid = data[o + 15] | data[o + 16] << 8 | data[o + 17] << 16
        else:
            raise InvalidParameter("log", f"tlog corrupt: no MAVLink packet at byte {o + 8} of {n} "
                                          f"(start byte 0x{magic:02x})")
        if o + 8 + size > n:
            raise TruncatedLog(f"tlog truncated: the packet at byte {o + 8} needs {size} bytes, "
                               f"the file ends after {n - o - 8}", o)
        msg = None
        if msgid in _READ_IDS:
            try:
                msg = mav.decode(bytearray(data[o + 8:o + 8 + size]))
            except Exception as exc:  # pymavlink raises MAVError, struct.error, ...
                raise InvalidParameter("log", f"tlog corrupt: the packet at byte {o + 8} does not decode ({exc})") \
                    from None
        yield usec * 1e-6, _name(msgid), msg
        o += 8 + size


def read_tlog(data: bytes, sha256: str) -> Track:
    counts: Counter = Counter()
    rows: dict[str, list] = {k: [] for k in READ}
    for rx, name, msg in _records(data):
        counts[name] += 1
        if msg is not None:
            rows[name].append((msg.get_srcSystem(), rx, msg))
    if not counts:
        raise InvalidParameter("log", "tlog has no MAVLink packets")
    pos = rows["GLOBAL_POSITION_INT"]
    if not pos:
        raise InvalidParameter("log", "tlog has no position: no GLOBAL_POSITION_INT message "
                                      f"(messages seen: {', '.join(sorted(counts)[:12])})")
    systems = Counter(s for s, _rx, _m in pos)
    sysid = systems.most_common(1)[0][0]
    notes = []
    if len(systems) > 1:
        notes.append(f"positions from several vehicles (system ids {sorted(systems)}); read system {sysid}")
    mine = {k: [(rx, m) for s, rx, m in v if s == sysid] for k, v in rows.items()}
    pos = mine["GLOBAL_POSITION_INT"]

    boot = np.array([m.time_boot_ms * 1e-3 for _rx, m in pos])
    rx_pos = np.array([rx for rx, _m in pos])
    resets = np.nonzero(np.diff(boot) < -REBOOT_BACKSTEP_S)[0]
    sys_time = [(m.time_boot_ms * 1e-3, m.time_unix_usec * 1e-6) for _rx, m in mine["SYSTEM_TIME"]]
    use_boot = bool(sys_time) and not len(resets) and np.any(plausible_utc([u for _b, u in sys_time]))
    if use_boot:
        offset = boot_offset([b for b, _u in sys_time], [u for _b, u in sys_time], "SYSTEM_TIME")
        t_of = lambda rx, boot_s: boot_s + offset  # noqa: E731
        time_source = "vehicle boot clock (time_boot_ms) + SYSTEM_TIME's UTC offset"
    else:
        if not np.all(plausible_utc(rx_pos)):
            raise InvalidParameter("log", "tlog has no UTC time: no SYSTEM_TIME and the receive timestamps are not set")
        t_of = lambda rx, boot_s: rx  # noqa: E731
        time_source = "ground station receive timestamps (tlog records)"
        if len(resets):
            notes.append("the vehicle's boot clock restarted within the log: times are the ground station's")
        elif not sys_time:
            notes.append("no SYSTEM_TIME: times are the ground station's receive times (they lag by the link latency)")
    t = np.array([t_of(rx, b) for rx, b in zip(rx_pos, boot)])
    lat = np.array([m.lat * 1e-7 for _rx, m in pos])
    lon = np.array([m.lon * 1e-7 for _rx, m in pos])
    alt = np.array([m.relative_alt * 1e-3 for _rx, m in pos])

    att = mine["ATTITUDE"]
    if att:
        yaw_t = np.array([t_of(rx, m.time_boot_ms * 1e-3) for rx, m in att])
        yaw = np.degrees([m.yaw for _rx, m in att]) % 360.0
        yaw_source = "ATTITUDE.yaw"
    else:
        known = [(t_of(rx, m.time_boot_ms * 1e-3), m.hdg * 0.01) for rx, m in pos if m.hdg != 65535]
        yaw_t = np.array([a for a, _ in known])
        yaw = np.array([b for _, b in known])
        yaw_source = "GLOBAL_POSITION_INT.hdg" if known else ""

    camera = _camera_events(mine, t_of, use_boot)
    return Track.build(t_utc=t, lat_deg=lat, lon_deg=lon, alt_m=alt, yaw_t_utc=yaw_t, yaw_deg=yaw, camera=camera,
                       format="tlog", sha256=sha256, message_counts=dict(counts), time_source=time_source,
                       yaw_source=yaw_source, alt_source="GLOBAL_POSITION_INT.relative_alt", notes=notes)


def _camera_events(mine: dict, t_of, use_boot: bool) -> CameraEvents:
    fb = mine["CAMERA_FEEDBACK"]
    if fb:
        t = np.array([m.time_usec * 1e-6 if use_boot and plausible_utc(m.time_usec * 1e-6) else rx for rx, m in fb])
        return CameraEvents(t, [m.lat * 1e-7 for _rx, m in fb], [m.lng * 1e-7 for _rx, m in fb],
                            [m.alt_rel for _rx, m in fb], [m.yaw % 360.0 for _rx, m in fb], "CAMERA_FEEDBACK")
    cap = [(rx, m) for rx, m in mine["CAMERA_IMAGE_CAPTURED"] if m.capture_result != 0]  # 0: the capture failed
    if cap:
        t = np.array([t_of(rx, m.time_boot_ms * 1e-3) for rx, m in cap])
        q = np.array([list(m.q) for _rx, m in cap], dtype=np.float64)
        yaw, pitch = quaternion_yaw_deg(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
        bad = ~np.isfinite(q).all(axis=1) | (np.abs(q).sum(axis=1) == 0) | (np.abs(pitch) > NADIR_PITCH_DEG)
        yaw[bad] = np.nan
        lat = np.array([m.lat * 1e-7 for _rx, m in cap])
        lon = np.array([m.lon * 1e-7 for _rx, m in cap])
        nofix = (lat == 0) & (lon == 0)
        lat[nofix] = lon[nofix] = np.nan
        return CameraEvents(t, lat, lon, [m.relative_alt * 1e-3 if not nf else np.nan for (_rx, m), nf in
                                          zip(cap, nofix)], yaw, "CAMERA_IMAGE_CAPTURED")
    trig = mine["CAMERA_TRIGGER"]
    if trig:
        t = []
        for rx, m in trig:
            s = m.time_usec * 1e-6
            t.append(s if use_boot and plausible_utc(s) else (t_of(rx, s) if use_boot else rx))
        return CameraEvents.at_times(t, "CAMERA_TRIGGER")
    return CameraEvents.none()
