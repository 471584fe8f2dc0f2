"""Real flight log files of one short simulated flight, for the log readers' tests.

- ``.tlog``: MAVLink packets encoded by pymavlink (ardupilotmega dialect), each after its
  8-byte big-endian receive time in microseconds, written through pymavlink's
  ``mavlogfile`` (the framing ``mavfile.setup_logfile`` writes, with chosen times);
- ``.bin``: a small DataFlash writer (FMT records, then GPS/POS/ATT/CAM/TRIG records,
  formats as ArduPilot logs them: ``0xA3 0x95 type body``, little-endian, scaled ints);
- ``.ulg``: a small ULog writer (PX4's "ULog File Format": header, flag bits, formats,
  subscriptions, data);
- ``.gpx``: gpxpy's writer.

The flight: 20 s from T0 = 2024-05-01T10:00:00Z, x = 10 + 4 t, y = 10 + 3 t (m in FRAME),
10 + 0.1 t m above launch, yaw (350 + 2 t) mod 360 degrees (crosses north at t = 5 s);
positions at 5 Hz, attitude at 10 Hz, a photo every second at t = 1.05, 2.05, ... with
the camera's yaw 10 degrees right of the vehicle's.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

import numpy as np

from pde_search.geo import LocalFrame

T0 = datetime(2024, 5, 1, 10, 0, 0, tzinfo=timezone.utc).timestamp()
FRAME = LocalFrame(21.0528321, 105.7764591, (50.0, 70.0))
HOME_AMSL_M = 12.5
BOOT_AT_T0_S = 60.0
CAMERA_YAW_OFFSET_DEG = 10.0


def x_m(t):
    return 10.0 + 4.0 * np.asarray(t, float)


def y_m(t):
    return 10.0 + 3.0 * np.asarray(t, float)


def alt_m(t):
    return 10.0 + 0.1 * np.asarray(t, float)


def yaw_deg(t):
    return (350.0 + 2.0 * np.asarray(t, float)) % 360.0


def latlon(t):
    lon, lat = FRAME.to_lonlat(x_m(t), y_m(t))
    return np.asarray(lat), np.asarray(lon)


@dataclass
class Flight:
    pos_t: np.ndarray  # s after T0
    att_t: np.ndarray
    cam_t: np.ndarray

    @classmethod
    def default(cls, duration_s: float = 20.0) -> "Flight":
        return cls(np.round(np.arange(0, duration_s + 1e-9, 0.2), 6), np.round(np.arange(0, duration_s + 1e-9, 0.1), 6),
                   np.arange(1.05, duration_s, 1.0))


# ----------------------------------------------------------------------------- tlog
def write_tlog(path, flight: Flight, *, camera: str | None = "feedback", system_time: bool = True,
               latency_s: float = 0.2, position: bool = True) -> dict:
    """A tlog of the flight; returns what was written (UTC times, degE7 positions, ...)."""
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    cam_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=100)
    rec: list[tuple[float, object, object]] = []  # (s after T0 on the vehicle, message, encoder)
    boot_ms = lambda t: int(round((BOOT_AT_T0_S + t) * 1000))  # noqa: E731
    rec.append((0.0, mav.heartbeat_encode(2, 3, 0, 0, 4), mav))
    if system_time:
        for t in np.arange(0.0, flight.pos_t[-1] + 1e-9, 1.0):
            rec.append((t, mav.system_time_encode(int(round((T0 + t) * 1e6)), boot_ms(t)), mav))
    lat, lon = latlon(flight.pos_t)
    lat_e7, lon_e7 = np.round(lat * 1e7).astype(int), np.round(lon * 1e7).astype(int)
    rel_mm = np.round(alt_m(flight.pos_t) * 1000).astype(int)
    if position:
        for k, t in enumerate(flight.pos_t):
            rec.append((t, mav.global_position_int_encode(boot_ms(t), int(lat_e7[k]), int(lon_e7[k]),
                                                          int(rel_mm[k] + HOME_AMSL_M * 1000), int(rel_mm[k]),
                                                          300, 400, 0, int(round(yaw_deg(t) * 100)) % 36000), mav))
    for t in flight.att_t:
        yaw = math.radians(float(yaw_deg(t)))
        rec.append((t, mav.attitude_encode(boot_ms(t), 0.0, 0.0, math.atan2(math.sin(yaw), math.cos(yaw)), 0, 0, 0),
                    mav))
    clat, clon = latlon(flight.cam_t)
    clat_e7, clon_e7 = np.round(clat * 1e7).astype(int), np.round(clon * 1e7).astype(int)
    cyaw = (yaw_deg(flight.cam_t) + CAMERA_YAW_OFFSET_DEG) % 360.0
    for k, t in enumerate(flight.cam_t):
        if camera == "feedback":
            m = mav.camera_feedback_encode(int(round((T0 + t) * 1e6)), 0, 0, k + 1, int(clat_e7[k]), int(clon_e7[k]),
                                           float(alt_m(t) + HOME_AMSL_M), float(alt_m(t)), 0.0, -60.0, float(cyaw[k]),
                                           4.5, 0)
            rec.append((t, m, mav))
        elif camera == "trigger":
            rec.append((t, cam_mav.camera_trigger_encode(int(round((T0 + t) * 1e6)), k), cam_mav))
        elif camera == "captured":  # a MAVLink camera (component 100): attitude as a quaternion, tilted 60 deg down
            q = yaw_pitch_quaternion(float(cyaw[k]), -60.0)
            rec.append((t, cam_mav.camera_image_captured_encode(
                boot_ms(t), int(round((T0 + t) * 1e6)), 1, int(clat_e7[k]), int(clon_e7[k]),
                int(round((alt_m(t) + HOME_AMSL_M) * 1000)), int(round(alt_m(t) * 1000)), q, k, 1, b""), cam_mav))
    rec.sort(key=lambda r: r[0])
    out = mavutil.mavlogfile(str(path), write=True)
    for t, m, enc in rec:
        usec = int(round((T0 + t + latency_s) * 1e6))
        out.write(struct.pack(">Q", usec) + m.pack(enc))
    out.close()
    return {"pos_t_utc": T0 + flight.pos_t, "lat": lat_e7 * 1e-7, "lon": lon_e7 * 1e-7, "alt": rel_mm * 1e-3,
            "cam_t_utc": T0 + flight.cam_t, "cam_lat": clat_e7 * 1e-7, "cam_lon": clon_e7 * 1e-7,
            "cam_alt": (np.float32(alt_m(flight.cam_t)).astype(float) if camera == "feedback"
                        else np.round(alt_m(flight.cam_t) * 1000) / 1000),
            "cam_yaw": np.float32(cyaw).astype(float)}


# ------------------------------------------------------------------------ DataFlash
_DF_STRUCT = {"B": "B", "b": "b", "H": "H", "h": "h", "I": "I", "i": "i", "f": "f", "d": "d", "Q": "Q", "q": "q",
              "c": "h", "C": "H", "e": "i", "E": "I", "L": "i", "n": "4s", "N": "16s", "Z": "64s", "M": "B"}
_DF_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}


class DataFlashWriter:
    """ArduPilot DataFlash records: ``A3 95 <type> <little-endian body>``; FMT (type 128)
    defines each type: B type, B length, 4s name, 16s format, 64s columns."""

    def __init__(self):
        self.buf = bytearray()
        self.types: dict[str, tuple[int, str, list[str]]] = {}
        self._fmt(0x80, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")

    def _length(self, fmt: str) -> int:
        return 3 + struct.calcsize("<" + "".join(_DF_STRUCT[c] for c in fmt))

    def _fmt(self, type_id: int, name: str, fmt: str, columns: str):
        self.buf += b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, self._length(fmt), name.encode(),
                                                  fmt.encode(), columns.encode())
        self.types[name] = (type_id, fmt, columns.split(","))

    def define(self, type_id: int, name: str, fmt: str, columns: str):
        self._fmt(type_id, name, fmt, columns)

    def write(self, name: str, **values):
        type_id, fmt, cols = self.types[name]
        packed = []
        for c, col in zip(fmt, cols):
            v = values.get(col, 0)
            if c in _DF_SCALE:
                v = int(round(v * _DF_SCALE[c]))
            elif c in "nNZ":
                v = str(v).encode()
            packed.append(v)
        self.buf += b"\xa3\x95" + bytes([type_id]) + struct.pack("<" + "".join(_DF_STRUCT[c] for c in fmt), *packed)


def gps_week_ms(utc_s: float) -> tuple[int, int]:
    """UTC -> GPS week and ms of week (GPS = UTC + 18 s since 2017)."""
    gps = datetime.fromtimestamp(utc_s, tz=timezone.utc) + timedelta(seconds=18) - datetime(1980, 1, 6,
                                                                                          tzinfo=timezone.utc)
    total_ms = round(gps.total_seconds() * 1000)
    return total_ms // (604800 * 1000), total_ms % (604800 * 1000)


def write_dataflash(path, flight: Flight, *, camera: str | None = "CAM", gps_fix: bool = True) -> dict:
    w = DataFlashWriter()
    w.define(130, "GPS", "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U")
    w.define(131, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt")
    w.define(132, "ATT", "QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF")
    w.define(133, "CAM", "QBHIHLLeeeccC", "TimeUS,I,Img,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,R,P,Y")
    w.define(134, "TRIG", "QBHIHLLeeeccC", "TimeUS,I,Img,GPSTime,GPSWeek,Lat,Lng,Alt,RelAlt,GPSAlt,R,P,Y")
    us = lambda t: int(round((BOOT_AT_T0_S + t) * 1e6))  # noqa: E731
    rows = []
    lat, lon = latlon(flight.pos_t)
    for k, t in enumerate(flight.pos_t):
        wk, ms = gps_week_ms(T0 + t)  # GPS at 5 Hz, with the positions
        rows.append((t, "GPS", dict(TimeUS=us(t), I=0, Status=3 if gps_fix else 1, GMS=ms if gps_fix else 0,
                                    GWk=wk if gps_fix else 0, NSats=12, HDop=0.7, Lat=lat[k], Lng=lon[k],
                                    Alt=HOME_AMSL_M + alt_m(t))))
        rows.append((t, "POS", dict(TimeUS=us(t), Lat=lat[k], Lng=lon[k], Alt=HOME_AMSL_M + alt_m(t),
                                    RelHomeAlt=alt_m(t), RelOriginAlt=alt_m(t))))
    for t in flight.att_t:
        rows.append((t, "ATT", dict(TimeUS=us(t), Yaw=float(yaw_deg(t)))))
    clat, clon = latlon(flight.cam_t)
    cyaw = (yaw_deg(flight.cam_t) + CAMERA_YAW_OFFSET_DEG) % 360.0
    if camera:
        for k, t in enumerate(flight.cam_t):
            wk, ms = gps_week_ms(T0 + t)
            rows.append((t, camera, dict(TimeUS=us(t), I=0, Img=k + 1, GPSTime=ms, GPSWeek=wk, Lat=clat[k],
                                         Lng=clon[k], Alt=HOME_AMSL_M + alt_m(t), RelAlt=alt_m(t),
                                         GPSAlt=HOME_AMSL_M + alt_m(t), P=-60.0, Y=float(cyaw[k]))))
    rows.sort(key=lambda r: r[0])
    for _t, name, vals in rows:
        w.write(name, **vals)
    with open(path, "wb") as f:
        f.write(w.buf)
    q = lambda v: np.round(np.asarray(v) * 1e7) * 1e-7  # noqa: E731
    return {"pos_t_utc": T0 + flight.pos_t, "lat": q(lat), "lon": q(lon),
            "alt": np.float32(alt_m(flight.pos_t)).astype(float), "cam_t_utc": T0 + flight.cam_t,
            "cam_lat": q(clat), "cam_lon": q(clon), "cam_alt": np.round(alt_m(flight.cam_t) * 100) / 100,
            "cam_yaw": np.round(cyaw * 100) / 100}


# ----------------------------------------------------------------------------- ULog
_ULOG_TYPES = {"uint64_t": "Q", "int64_t": "q", "uint32_t": "I", "int32_t": "i", "uint16_t": "H", "int16_t": "h",
               "uint8_t": "B", "int8_t": "b", "float": "f", "double": "d", "bool": "?", "char": "c"}


class ULogWriter:
    """PX4 ULog: 16-byte header (``ULog`` 01 12 35, version 1, uint64 start time), then
    messages ``uint16 size, uint8 type, payload``: B flag bits, F formats, A subscriptions,
    D data (uint16 msg_id + the fields packed in format order)."""

    def __init__(self, start_us: int):
        self.buf = bytearray(b"ULog\x01\x12\x35" + b"\x01" + struct.pack("<Q", start_us))
        self._msg("B", bytes(8) + bytes(8) + struct.pack("<3Q", 0, 0, 0))
        self.formats: dict[str, str] = {}
        self.ids: dict[str, int] = {}

    def _msg(self, mtype: str, payload: bytes):
        self.buf += struct.pack("<HB", len(payload), ord(mtype)) + payload

    def format(self, name: str, fields: list[tuple[str, str]]):
        text = name + ":" + "".join(f"{t} {n};" for t, n in fields)
        self._msg("F", text.encode())
        codes = ""
        for t, _n in fields:
            base, _, count = t.partition("[")
            codes += (count.rstrip("]") if count else "") + _ULOG_TYPES[base]
        self.formats[name] = "<" + codes

    def subscribe(self, name: str, multi_id: int = 0) -> int:
        msg_id = len(self.ids)
        self.ids[name] = msg_id
        self._msg("A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        return msg_id

    def data(self, name: str, *values):
        flat = []
        for v in values:
            flat.extend(v if isinstance(v, (list, tuple)) else [v])
        self._msg("D", struct.pack("<H", self.ids[name]) + struct.pack(self.formats[name], *flat))


def yaw_pitch_quaternion(yaw_deg_: float, pitch_deg: float = 0.0) -> list[float]:
    """(w, x, y, z) of yaw then pitch (z-y-x Euler, body -> NED), roll 0."""
    cy, sy = math.cos(math.radians(yaw_deg_) / 2), math.sin(math.radians(yaw_deg_) / 2)
    cp, sp = math.cos(math.radians(pitch_deg) / 2), math.sin(math.radians(pitch_deg) / 2)
    return [cy * cp, -sy * sp, cy * sp, sy * cp]


def write_ulog(path, flight: Flight, *, camera: str | None = "camera_capture", gps_time: bool = True) -> dict:
    us = lambda t: int(round((BOOT_AT_T0_S + t) * 1e6))  # noqa: E731
    w = ULogWriter(us(0.0) - 5_000_000)
    w.format("vehicle_global_position", [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"),
                                         ("float", "alt")])
    w.format("vehicle_attitude", [("uint64_t", "timestamp"), ("float[4]", "q")])
    w.format("vehicle_gps_position", [("uint64_t", "timestamp"), ("uint64_t", "time_utc_usec"),
                                      ("uint8_t", "fix_type")])
    w.format("home_position", [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")])
    w.format("camera_capture", [("uint64_t", "timestamp"), ("uint64_t", "timestamp_utc"), ("uint32_t", "seq"),
                                ("double", "lat"), ("double", "lon"), ("float", "alt"), ("float[4]", "q"),
                                ("int8_t", "result")])
    w.format("camera_trigger", [("uint64_t", "timestamp"), ("uint64_t", "timestamp_utc"), ("uint32_t", "seq"),
                                ("bool", "feedback")])
    for name in ("vehicle_global_position", "vehicle_attitude", "vehicle_gps_position", "home_position",
                 "camera_capture", "camera_trigger"):
        w.subscribe(name)
    lat0, lon0 = latlon(0.0)
    rows = [(-1.0, "home_position", (us(-1.0), float(lat0), float(lon0), HOME_AMSL_M))]
    lat, lon = latlon(flight.pos_t)
    for k, t in enumerate(flight.pos_t):
        rows.append((t, "vehicle_global_position", (us(t), float(lat[k]), float(lon[k]),
                                                    float(HOME_AMSL_M + alt_m(t)))))
        if round(t * 10) % 5 == 0:
            rows.append((t, "vehicle_gps_position", (us(t), int(round((T0 + t) * 1e6)) if gps_time else 0, 3)))
    for t in flight.att_t:
        rows.append((t, "vehicle_attitude", (us(t), yaw_pitch_quaternion(float(yaw_deg(t))))))
    clat, clon = latlon(flight.cam_t)
    cyaw = (yaw_deg(flight.cam_t) + CAMERA_YAW_OFFSET_DEG) % 360.0
    for k, t in enumerate(flight.cam_t):
        if camera == "camera_capture":
            rows.append((t, camera, (us(t), int(round((T0 + t) * 1e6)), k, float(clat[k]), float(clon[k]),
                                     float(HOME_AMSL_M + alt_m(t)), yaw_pitch_quaternion(float(cyaw[k]), -60.0), 1)))
        elif camera == "camera_trigger":
            rows.append((t, camera, (us(t), int(round((T0 + t) * 1e6)), k, True)))
    rows.sort(key=lambda r: r[0])
    for _t, name, vals in rows:
        w.data(name, *vals)
    with open(path, "wb") as f:
        f.write(w.buf)
    f32 = lambda v: np.float32(v).astype(float)  # noqa: E731
    return {"pos_t_utc": T0 + flight.pos_t, "lat": lat, "lon": lon,
            "alt": f32(HOME_AMSL_M + alt_m(flight.pos_t)) - f32(HOME_AMSL_M), "cam_t_utc": T0 + flight.cam_t,
            "cam_lat": clat, "cam_lon": clon, "cam_alt": f32(HOME_AMSL_M + alt_m(flight.cam_t)) - f32(HOME_AMSL_M),
            "cam_yaw": cyaw}


# ------------------------------------------------------------------------------ GPX
def write_gpx(path, times_s, *, ele: bool = True, turn_at_s: float | None = None) -> dict:
    """A GPX track at the given times (s after T0): the flight's line, or, with turn_at_s,
    east at 5 m/s then north at 5 m/s from the turn on."""
    import gpxpy.gpx

    t = np.asarray(times_s, float)
    if turn_at_s is None:
        xs, ys = x_m(t), y_m(t)
    else:
        xs = 10.0 + 5.0 * np.minimum(t, turn_at_s)
        ys = 10.0 + 5.0 * np.maximum(t - turn_at_s, 0.0)
    lon, lat = FRAME.to_lonlat(xs, ys)
    doc = gpxpy.gpx.GPX()
    trk = gpxpy.gpx.GPXTrack()
    doc.tracks.append(trk)
    seg = gpxpy.gpx.GPXTrackSegment()
    trk.segments.append(seg)
    rel = np.where(np.arange(len(t)) == 0, 0.0, alt_m(t))  # the first point is the launch, on the ground
    for k, tk in enumerate(t):
        when = datetime.fromtimestamp(T0, tz=timezone.utc) + timedelta(seconds=float(tk))
        seg.points.append(gpxpy.gpx.GPXTrackPoint(float(lat[k]), float(lon[k]),
                                                  elevation=float(HOME_AMSL_M + rel[k]) if ele else None,
                                                  time=when))
    with open(path, "w") as f:
        f.write(doc.to_xml())
    return {"pos_t_utc": T0 + t, "lat": np.asarray(lat), "lon": np.asarray(lon), "alt": rel}
