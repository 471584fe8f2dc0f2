"""Flight logs -> looks, on real files written here (tests/log_writers.py): a pymavlink tlog
(also one recorded by a pymavlink TCP connection), a DataFlash .bin read by pymavlink's
DFReader, a ULog read by pyulog, a GPX track written by gpxpy."""
import hashlib
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from pde_search.errors import InvalidParameter
from pde_search.flight.logs import flown_looks, read_log
from pde_search.flight.logs.clock import gps_to_utc, utc_seconds
from pde_search.model.camera import Camera, detection_probability
from pde_search.model.looks import Looks
from pde_search.model.problem import Problem

from log_writers import (
    CAMERA_YAW_OFFSET_DEG,
    FRAME,
    T0,
    Flight,
    alt_m,
    latlon,
    write_dataflash,
    write_gpx,
    write_tlog,
    write_ulog,
    x_m,
    y_m,
    yaw_deg,
)

LAST_SEEN = T0 - 600.0
CAMERA = Camera()
WRITERS = {"tlog": write_tlog, "bin": write_dataflash, "ulg": write_ulog}
PLANNED = T0 + 1.95 + np.arange(16.0)  # look times of the sortie: 1.95 .. 16.95 s after T0 (4.95: the yaw wraps)


def psi_of(compass_deg):
    a = np.radians(90.0 - np.asarray(compass_deg, float))
    return np.arctan2(np.sin(a), np.cos(a))


def angle_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def expected_xy(lat, lon):
    x, y = FRAME.to_xy(np.asarray(lon), np.asarray(lat))
    return np.asarray(x), np.asarray(y)


@pytest.fixture(scope="module")
def flight():
    return Flight.default()


def write(tmp_path, ext, flight, **kw):
    path = tmp_path / f"flight.{ext}"
    written = WRITERS[ext](path, flight, **kw)
    return path, written


# ------------------------------------------------------------------ camera events
@pytest.mark.parametrize("ext", list(WRITERS))
def test_looks_from_camera_events_are_what_was_written(ext, tmp_path, flight):
    path, w = write(tmp_path, ext, flight)
    track = read_log(path)
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=PLANNED)
    assert report.source.startswith("camera events") and len(looks) == len(flight.cam_t) == report.looks
    x, y = expected_xy(w["cam_lat"], w["cam_lon"])
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.y_m, y, atol=1e-6)
    np.testing.assert_allclose(looks.x_m, x_m(flight.cam_t), atol=0.02)  # degE7 is ~1 cm
    np.testing.assert_allclose(looks.t_s, w["cam_t_utc"] - LAST_SEEN, atol=1e-6)
    # the camera's own yaw (10 degrees right of the vehicle), not the vehicle's
    assert np.max(angle_diff(looks.psi_rad, psi_of(w["cam_yaw"]))) < 1e-6
    assert np.max(angle_diff(looks.psi_rad, psi_of(yaw_deg(flight.cam_t) + CAMERA_YAW_OFFSET_DEG))) < 2e-4
    np.testing.assert_allclose(looks.altitude_m, w["cam_alt"], atol=1e-6)
    for k in (0, len(looks) - 1):
        assert looks.p_d[k] == pytest.approx(detection_probability(CAMERA, looks.altitude_m[k]), abs=1e-12)
    assert np.all(looks.vehicle == 0)
    d = report.to_dict()
    assert d["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert d["samples"] == len(flight.pos_t) and d["gaps"] == []
    assert d["time_span_utc"] == ["2024-05-01T10:00:00Z", "2024-05-01T10:00:20Z"]
    assert d["samples_in_window"] == np.count_nonzero((flight.pos_t >= 1.95) & (flight.pos_t <= 16.95)) == 75
    json.dumps(d)


def test_tlog_camera_image_captured_carries_the_camera_attitude(tmp_path, flight):
    path, w = write(tmp_path, "tlog", flight, camera="captured")
    looks, report = flown_looks(read_log(path), frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN)
    assert report.source == "camera events (CAMERA_IMAGE_CAPTURED)" and len(looks) == len(flight.cam_t)
    x, y = expected_xy(w["cam_lat"], w["cam_lon"])
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.t_s, w["cam_t_utc"] - LAST_SEEN, atol=1e-6)
    np.testing.assert_allclose(looks.altitude_m, w["cam_alt"], atol=1e-9)
    # yaw out of the quaternion of a camera tilted 60 degrees down (float32: ~1e-5 degree)
    assert np.max(angle_diff(looks.psi_rad, psi_of(w["cam_yaw"]))) < 1e-5


@pytest.mark.parametrize("ext,camera,source", [("tlog", "trigger", "CAMERA_TRIGGER"),
                                               ("ulg", "camera_trigger", "camera_trigger"),
                                               ("bin", "TRIG", "TRIG")])
def test_trigger_events_take_position_and_heading_from_the_track(ext, camera, source, tmp_path, flight):
    path, w = write(tmp_path, ext, flight, camera=camera)
    track = read_log(path)
    assert track.camera.source == source
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN)
    assert len(looks) == len(flight.cam_t)
    te = w["cam_t_utc"]
    if ext == "bin":  # TRIG carries its own position and yaw, like CAM
        x, y = expected_xy(w["cam_lat"], w["cam_lon"])
        yaw = w["cam_yaw"]
    else:
        x, y = expected_xy(np.interp(te, w["pos_t_utc"], w["lat"]), np.interp(te, w["pos_t_utc"], w["lon"]))
        yaw = yaw_deg(te - T0)  # the vehicle's, interpolated on the circle
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.y_m, y, atol=1e-6)
    np.testing.assert_allclose(looks.t_s, te - LAST_SEEN, atol=1e-6)
    assert np.max(angle_diff(looks.psi_rad, psi_of(yaw))) < 1e-5


# ------------------------------------------------------------------ planned times
@pytest.mark.parametrize("ext", list(WRITERS))
def test_planned_times_when_the_log_has_no_camera_events(ext, tmp_path, flight):
    path, w = write(tmp_path, ext, flight, camera=None)
    track = read_log(path)
    assert len(track.camera) == 0
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=PLANNED)
    assert report.source == "planned look times" and len(looks) == len(PLANNED)
    x, y = expected_xy(np.interp(PLANNED, w["pos_t_utc"], w["lat"]), np.interp(PLANNED, w["pos_t_utc"], w["lon"]))
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.y_m, y, atol=1e-6)
    np.testing.assert_allclose(looks.t_s, PLANNED - LAST_SEEN, atol=1e-9)
    np.testing.assert_allclose(looks.altitude_m, np.interp(PLANNED, w["pos_t_utc"], w["alt"]), atol=1e-6)
    # the heading crosses north at 5 s: interpolated on the circle, never through south
    assert np.max(angle_diff(looks.psi_rad, psi_of(yaw_deg(PLANNED - T0)))) < 1e-5


def test_camera_events_are_preferred_to_planned_times(tmp_path, flight):
    path, _w = write(tmp_path, "tlog", flight)
    looks, report = flown_looks(read_log(path), frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=PLANNED)
    assert report.source == "camera events (CAMERA_FEEDBACK)"
    assert len(looks) == len(flight.cam_t) != len(PLANNED)
    np.testing.assert_allclose(looks.t_s, T0 + flight.cam_t - LAST_SEEN, atol=1e-6)


def test_planned_times_outside_the_log_or_in_a_gap_give_no_look(tmp_path):
    gappy = Flight.default()
    gappy.pos_t = gappy.pos_t[(gappy.pos_t < 8.0) | (gappy.pos_t > 14.0)]  # 6.4 s without a position
    path, _w = write(tmp_path, "tlog", gappy, camera=None)
    planned = T0 + np.array([-3.0, 2.5, 10.5, 15.5, 25.0])
    looks, report = flown_looks(read_log(path), frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=planned)
    np.testing.assert_allclose(looks.t_s, planned[[1, 3]] - LAST_SEEN)
    assert report.skipped == {"planned time outside the log": 2, "planned time in a gap of the track > 5 s": 1}
    gaps = report.to_dict()["gaps"]
    assert len(gaps) == 1 and gaps[0]["duration_s"] == pytest.approx(6.4)


def test_a_log_outside_the_sortie_window_is_refused(tmp_path, flight):
    path, _w = write(tmp_path, "bin", flight)
    track = read_log(path)
    with pytest.raises(InvalidParameter) as e:
        flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                    planned_look_times_utc=T0 + 3600 + np.arange(10.0))
    assert e.value.field == "log" and "does not overlap" in e.value.reason
    assert "2024-05-01T10:00:00Z" in e.value.reason and "2024-05-01T11:00:00Z" in e.value.reason


def test_looks_before_last_seen_and_on_the_ground_are_dropped(tmp_path, flight):
    path, _w = write(tmp_path, "ulg", flight)
    track = read_log(path)
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=T0 + 5.5)
    assert len(looks) == np.count_nonzero(flight.cam_t > 5.5)
    assert report.skipped == {"before the person was last seen": 5}
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN, min_altitude_m=11.0)
    assert np.all(looks.altitude_m >= 11.0) and len(looks) == 10
    assert report.skipped == {"below 11 m (on the ground)": 9}  # photos at 1.05 .. 9.05 s are below 11 m
    with pytest.raises(InvalidParameter) as e:
        flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=T0 + 3600)
    assert e.value.field == "log" and "no look" in e.value.reason


def test_without_camera_events_or_planned_times_there_is_nothing_to_place(tmp_path, flight):
    path, _w = write(tmp_path, "tlog", flight, camera=None)
    with pytest.raises(InvalidParameter) as e:
        flown_looks(read_log(path), frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN)
    assert e.value.field == "log" and "planned look times" in e.value.reason


# ---------------------------------------------------------------------- clocks
def test_tlog_without_system_time_uses_the_receive_times(tmp_path, flight):
    path, w = write(tmp_path, "tlog", flight, system_time=False, latency_s=0.25)
    track = read_log(path)
    assert "receive" in track.time_source
    np.testing.assert_allclose(track.t_utc, w["pos_t_utc"] + 0.25, atol=1e-6)
    np.testing.assert_allclose(track.camera.t_utc, w["cam_t_utc"] + 0.25, atol=1e-6)
    # with SYSTEM_TIME the vehicle's clock is used, whatever the link's latency
    path, w = write(tmp_path, "tlog", flight, latency_s=0.25)
    np.testing.assert_allclose(read_log(path).t_utc, w["pos_t_utc"], atol=1e-6)


def test_gps_week_and_ms_to_utc_removes_the_leap_seconds():
    # 2024-05-01T10:00:00Z is GPS week 2312, 295218 s into the week (18 leap seconds)
    assert gps_to_utc(2312, 295218000) == pytest.approx(T0, abs=1e-6)
    # 2016-12-31T23:59:59Z (17 leap seconds) and 2017-01-01T00:00:00Z (18)
    t_2017 = 1483228800.0
    assert gps_to_utc(1930, 18 * 1000 + 0) == pytest.approx(t_2017, abs=1e-6)
    assert gps_to_utc(1930, 16 * 1000) == pytest.approx(t_2017 - 1, abs=1e-6)
    assert gps_to_utc(1929, 604800000 - 42 * 1000) == pytest.approx(t_2017 - 59, abs=1e-6)  # GPS 23:59:18


def test_times_need_a_utc_offset():
    assert utc_seconds("2024-05-01T10:00:00Z", "t") == T0
    assert utc_seconds("2024-05-01T12:00:00+02:00", "t") == T0
    with pytest.raises(InvalidParameter) as e:
        utc_seconds("2024-05-01T10:00:00", "last_seen_utc")
    assert e.value.field == "last_seen_utc" and "offset" in e.value.reason


def test_a_tlog_recorded_by_a_pymavlink_connection(tmp_path):
    """A vehicle (a pymavlink TCP client) flies; a ground station (a pymavlink TCP server with
    setup_logfile) records the tlog with its own clock; the vehicle's SYSTEM_TIME places it."""
    from pymavlink import mavutil

    path = tmp_path / "gcs.tlog"
    before = mavutil.current_dialect  # other tests may have chosen "common", which has no CAMERA_FEEDBACK
    mavutil.set_dialect("ardupilotmega")
    gcs = mavutil.mavlink_connection("tcpin:127.0.0.1:0")
    port = gcs.listen.getsockname()[1]
    gcs.setup_logfile(str(path))
    vehicle = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=7, source_component=1)
    utc0 = time.time() - 3600.0  # the vehicle's UTC: an hour behind the ground station's clock
    sent = []
    try:
        for k in range(12):
            t = k * 0.5
            lat, lon = latlon(t)
            la, lo = int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))
            msgs = [vehicle.mav.system_time_encode(int((utc0 + t) * 1e6), int(1000 * (30 + t))),
                    vehicle.mav.global_position_int_encode(int(1000 * (30 + t)), la, lo, 20000, 10000, 0, 0, 0, 9000),
                    vehicle.mav.attitude_encode(int(1000 * (30 + t)), 0, 0, math.radians(90.0), 0, 0, 0)]
            if k % 3 == 1:
                msgs.append(vehicle.mav.camera_feedback_encode(int((utc0 + t) * 1e6), 0, 0, k, la, lo, 20.0, 10.0,
                                                               0, -60, 95.0, 4.5, 0))
            for m in msgs:
                vehicle.mav.send(m)
                got = gcs.recv_match(type=m.get_type(), blocking=True, timeout=5)
                assert got is not None, f"{m.get_type()} was not received"
            sent.append((t, la, lo, k % 3 == 1))
    finally:
        gcs.logfile.close()
        vehicle.close()
        gcs.close()
        mavutil.set_dialect(before)
    track = read_log(path)
    assert track.format == "tlog" and len(track) == 12 and len(track.camera) == 4
    assert track.message_counts["SYSTEM_TIME"] == 12
    np.testing.assert_allclose(track.t_utc, utc0 + np.array([s[0] for s in sent]), atol=2e-3)
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=utc0 - 100)
    cams = [s for s in sent if s[3]]
    x, y = expected_xy([s[1] * 1e-7 for s in cams], [s[2] * 1e-7 for s in cams])
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.t_s, 100 + np.array([s[0] for s in cams]), atol=2e-3)
    assert np.max(angle_diff(looks.psi_rad, psi_of(95.0))) < 1e-6
    np.testing.assert_allclose(looks.altitude_m, 10.0)


# --------------------------------------------------------------------------- GPX
def test_gpx_track_heading_is_the_direction_of_travel(tmp_path):
    path = tmp_path / "track.gpx"
    w = write_gpx(path, np.arange(0.0, 21.0), turn_at_s=10.0)  # east for 10 s, then north
    track = read_log(path)
    assert track.format == "gpx" and "course over ground" in track.yaw_source and len(track.camera) == 0
    planned = T0 + np.array([3.5, 6.5, 14.5, 17.5])
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=planned)
    x, y = expected_xy(np.interp(planned, w["pos_t_utc"], w["lat"]), np.interp(planned, w["pos_t_utc"], w["lon"]))
    np.testing.assert_allclose(looks.x_m, x, atol=1e-6)
    np.testing.assert_allclose(looks.y_m, y, atol=1e-6)
    np.testing.assert_allclose(looks.x_m, [27.5, 42.5, 60, 60], atol=1e-3)
    # east is psi 0, north psi pi/2 (the geodesic azimuth differs from grid north by < 0.01 degree here)
    assert np.max(angle_diff(looks.psi_rad, [0, 0, math.pi / 2, math.pi / 2])) < 2e-4
    np.testing.assert_allclose(looks.altitude_m, np.interp(planned, w["pos_t_utc"], w["alt"]), atol=1e-6)
    assert report.to_dict()["altitude_source"].startswith("GPX ele")


def test_gpx_without_ele_takes_the_given_altitude(tmp_path):
    path = tmp_path / "track.gpx"
    write_gpx(path, np.arange(0.0, 21.0), ele=False)
    track = read_log(path)
    with pytest.raises(InvalidParameter) as e:
        flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN, planned_look_times_utc=PLANNED)
    assert e.value.field == "log" and "altitude" in e.value.reason
    looks, report = flown_looks(track, frame=FRAME, camera=CAMERA, last_seen_utc=LAST_SEEN,
                                planned_look_times_utc=PLANNED, altitude_m=15.0, vehicle=2)
    np.testing.assert_allclose(looks.altitude_m, 15.0)
    assert np.all(looks.p_d == detection_probability(CAMERA, 15.0)) and np.all(looks.vehicle == 2)
    assert "given" in report.altitude
    assert np.max(angle_diff(looks.psi_rad, math.atan2(3, 4))) < 2e-4  # course of x = 4t, y = 3t


# ------------------------------------------------------------------ bad files
def _bad_cases(tmp_path, flight):
    cases = {}
    for ext in WRITERS:
        path, _w = write(tmp_path, ext, flight)
        data = path.read_bytes()
        cases[f"{ext}-truncated"] = (data[: int(len(data) * 0.6) + 1], ext)
        mid = len(data) // 2
        cases[f"{ext}-corrupt"] = (data[:mid] + b"\x55" * 200 + data[mid + 200:], ext)
        cases[f"{ext}-header-only"] = (data[:40], ext)
    gpx = tmp_path / "t.gpx"
    write_gpx(gpx, np.arange(0.0, 10.0))
    text = gpx.read_bytes()
    cases["gpx-truncated"] = (text[: len(text) // 2], "gpx")
    cases["gpx-corrupt"] = (text.replace(b"<trkseg>", b"<trkseg", 1), "gpx")
    cases["gpx-no-times"] = (b"".join(line for line in text.splitlines(True) if b"<time>" not in line), "gpx")
    cases["gpx-no-track"] = (b'<?xml version="1.0"?><gpx version="1.1" creator="x"><wpt lat="1" lon="2"/></gpx>', "gpx")
    cases["empty"] = (b"", "tlog")
    cases["random"] = (bytes(np.random.default_rng(3).integers(0, 256, 4000, dtype=np.uint8)), "bin")
    cases["text"] = (b"time,lat,lon\n1,2,3\n", "csv")
    return cases


BAD = ["tlog-truncated", "tlog-corrupt", "tlog-header-only", "bin-truncated", "bin-corrupt", "bin-header-only",
       "ulg-truncated", "ulg-corrupt", "ulg-header-only", "gpx-truncated", "gpx-corrupt", "gpx-no-times",
       "gpx-no-track", "empty", "random", "text"]


@pytest.fixture(scope="module")
def bad_cases(tmp_path_factory, flight):
    return _bad_cases(tmp_path_factory.mktemp("bad"), flight)


@pytest.mark.parametrize("case", BAD)
def test_bad_files_are_refused_cleanly(case, bad_cases, capfd):
    data, ext = bad_cases[case]
    with pytest.raises(InvalidParameter) as e:
        read_log(data, f"flight.{ext}")
    assert e.value.field == "log" and e.value.reason
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err


def test_bad_file_reasons_say_what_is_wrong(bad_cases):
    reasons = {}
    for case in ("tlog-truncated", "bin-truncated", "ulg-truncated", "empty", "gpx-no-times", "random"):
        data, ext = bad_cases[case]
        with pytest.raises(InvalidParameter) as e:
            read_log(data, f"flight.{ext}")
        reasons[case] = e.value.reason
    assert "truncated" in reasons["tlog-truncated"] and "truncated" in reasons["bin-truncated"]
    assert "truncated" in reasons["ulg-truncated"] and "empty" in reasons["empty"]
    assert "no times" in reasons["gpx-no-times"] and "named .bin" in reasons["random"]


@pytest.mark.parametrize("ext", list(WRITERS))
def test_allow_truncated_reads_the_whole_records_before_the_cut(ext, tmp_path, flight):
    path, w = write(tmp_path, ext, flight)
    data = path.read_bytes()
    cut = data[: int(len(data) * 0.6) + 1]
    with pytest.raises(InvalidParameter):
        read_log(cut, f"f.{ext}")
    track = read_log(cut, f"f.{ext}", allow_truncated=True)
    assert any(n.startswith("truncated: read the first") for n in track.notes)
    assert track.sha256 == hashlib.sha256(cut).hexdigest()
    # what was read is the flight's first ~60 %, sample for sample
    assert 0.4 * len(flight.pos_t) < len(track) < 0.8 * len(flight.pos_t)
    np.testing.assert_allclose(track.t_utc, w["pos_t_utc"][: len(track)], atol=1e-6)
    np.testing.assert_allclose(track.lat_deg, w["lat"][: len(track)], atol=1e-12)


def test_logs_without_position_or_time_are_refused(tmp_path, flight):
    cases = [(write_tlog, dict(position=False), "no position"), (write_dataflash, dict(gps_fix=False), "no UTC"),
             (write_ulog, dict(gps_time=False), "no UTC")]
    for writer, kw, words in cases:
        path = tmp_path / f"x.{writer.__name__}"
        writer(path, flight, **kw)
        with pytest.raises(InvalidParameter) as e:
            read_log(path)
        assert e.value.field == "log" and words in e.value.reason, e.value.reason


def test_content_decides_the_format_not_the_name(tmp_path, flight):
    path, w = write(tmp_path, "ulg", flight)
    track = read_log(path.read_bytes(), "upload.bin")
    assert track.format == "ulog" and len(track) == len(flight.pos_t)


# ------------------------------------------------------------------------- CLI
def test_cli_looks_writes_the_flown_looks(tmp_path, flight):
    problem = Problem(width_m=80, height_m=80, start_xy=(10, 10), mu0_xy=(50, 70), sigma_m=20,
                      target_velocity_xy_mps=(0, -1.5), looks=16, altitude_m=6.5, rho_max_m=5, t_start_s=602.5 - 1)
    plan = tmp_path / "plan.geojson"
    plan.write_text(json.dumps({"type": "FeatureCollection", "features": [],
                                "plan": {"frame": FRAME.to_dict(), "problem": problem.to_dict()}}))
    log, _w = write(tmp_path, "bin", flight, camera=None)
    out = tmp_path / "looks.json"
    cli = [sys.executable, "-m", "pde_search.cli", "looks", str(log), "--plan", str(plan),
           "--last-seen", "2024-05-01T09:50:00Z"]
    r = subprocess.run([*cli, "--out", str(out)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["source"] == "planned look times" and report["looks"] == 16 and report["format"] == "dataflash"
    assert report["planned_window_utc"] == ["2024-05-01T10:00:02.500000Z", "2024-05-01T10:00:17.500000Z"]
    looks = Looks.from_dict(json.loads(out.read_text()))
    np.testing.assert_allclose(looks.t_s, 602.5 + np.arange(16.0), atol=1e-9)
    np.testing.assert_allclose(looks.x_m, x_m(2.5 + np.arange(16.0)), atol=0.02)
    np.testing.assert_allclose(looks.y_m, y_m(2.5 + np.arange(16.0)), atol=0.02)
    np.testing.assert_allclose(looks.altitude_m, alt_m(2.5 + np.arange(16.0)), atol=1e-5)
    # a log of another hour, and a time without a zone, are clear errors
    r = subprocess.run([*cli[:-1], "2024-05-01T07:50:00Z"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "invalid log" in r.stderr and "overlap" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([*cli[:-1], "2024-05-01T09:50:00"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "invalid last_seen" in r.stderr
