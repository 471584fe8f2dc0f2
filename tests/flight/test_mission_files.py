"""Mission and mapping files, opened by real parsers: MAVSDK's MissionRaw importers,
pymavlink's MAVWPLoader, gpxpy and xml.etree."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import replace

import gpxpy
import pytest
from mavsdk import Autopilot
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mav

from pde_search import cli
from pde_search.errors import InvalidParameter
from pde_search.flight.export import FILE_FRAME, MEDIA_TYPES, render
from pde_search.flight.mission import MAV_FRAME_GLOBAL_INT, MissionItem, build_fence, build_mission, degE7, mission_spec
from pde_search.geojson import plan_geojson
from pde_search.planner import make_plan
from pde_search.presets import get_preset

from mavsdk_peer import (
    FakeHeartbeat,
    MavsdkAutopilot,
    assert_same_items,
    free_udp_port,
    mavsdk_ground_station,
    same_float,
)

KML = "{http://www.opengis.net/kml/2.2}"


@pytest.fixture(scope="module")
def doc() -> dict:
    p = get_preset("experiment")
    return plan_geojson(make_plan(p.problem(), p.frame, population=16, iterations=2, seed=9))


@pytest.fixture(scope="module")
def generic_importer():
    """MissionRaw of a ground station connected to the in-process MAVSDK autopilot."""
    with MavsdkAutopilot() as vehicle:
        with mavsdk_ground_station(f"udpout://127.0.0.1:{vehicle.port}") as (_gs, system, mission_raw):
            assert system.autopilot_type() == Autopilot.GENERIC
            yield mission_raw


@pytest.fixture(scope="module")
def ardupilot_importer():
    """MissionRaw of a ground station that sees an ArduPilot heartbeat (MAVSDK then adds home)."""
    port = free_udp_port()
    with FakeHeartbeat(f"udpout:127.0.0.1:{port}", autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA):
        with mavsdk_ground_station(f"udpin://127.0.0.1:{port}") as (_gs, system, mission_raw):
            assert system.autopilot_type() == Autopilot.ARDUPILOT
            yield mission_raw


def in_file_frames(items: list[MissionItem]) -> list[MissionItem]:
    return [replace(it, frame=FILE_FRAME.get(it.frame, it.frame)) for it in items]


def waypoint_features(doc):
    return sorted((f for f in doc["features"] if f["properties"]["kind"] == "waypoint"),
                  key=lambda f: f["properties"]["index"])


# ------------------------------------------------------------------- .plan
def test_qgc_plan_structure(doc):
    content, media = render(doc, "plan")
    assert media == "application/json"
    plan = json.loads(content)
    assert (plan["fileType"], plan["version"]) == ("Plan", 1) and plan["groundStation"]
    m = plan["mission"]
    assert m["version"] == 2 and m["firmwareType"] == mav.MAV_AUTOPILOT_PX4
    assert m["vehicleType"] == mav.MAV_TYPE_QUADROTOR
    assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
    lon0, lat0 = waypoint_features(doc)[0]["geometry"]["coordinates"]
    assert m["plannedHomePosition"][:2] == [degE7(lat0) / 1e7, degE7(lon0) / 1e7] and len(m["plannedHomePosition"]) == 3
    fence = build_fence(doc)
    assert plan["geoFence"] == {"version": 2, "circles": [], "polygons": [
        {"inclusion": True, "version": 1, "polygon": [[it.x / 1e7, it.y / 1e7] for it in fence]}]}
    assert plan["rallyPoints"] == {"version": 2, "points": []}
    items = build_mission(doc)
    assert len(m["items"]) == len(items)
    for n, (j, it) in enumerate(zip(m["items"], items), start=1):
        assert set(j) == {"autoContinue", "command", "doJumpId", "frame", "params", "type"}
        assert j["type"] == "SimpleItem" and j["doJumpId"] == n and j["command"] == it.command
        assert len(j["params"]) == 7 and j["autoContinue"] is True
    assert json.loads(render(doc, "plan", autopilot="ardupilot")[0])["mission"]["firmwareType"] == 3


def test_qgc_plan_through_mavsdk_importer(doc, generic_importer):
    items = build_mission(doc, rtl=False)
    imported = generic_importer.import_qgroundcontrol_mission_from_string(render(doc, "plan", rtl=False)[0])
    assert_same_items(imported.mission_items, in_file_frames(items))  # lat/lon back to the same degE7
    # the geofence: one inclusion polygon, its vertices back to the same degE7
    fence = build_fence(doc)
    assert [(g.command, g.param1, g.x, g.y) for g in imported.geofence_items] == [
        (mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0, it.x, it.y) for it in fence]
    assert imported.rally_items == []


def test_qgc_plan_ardupilot_through_mavsdk_importer(doc, ardupilot_importer):
    items = build_mission(doc, autopilot="ardupilot")
    imported = ardupilot_importer.import_qgroundcontrol_mission_from_string(
        render(doc, "plan", autopilot="ardupilot")[0]).mission_items
    # MAVSDK puts plannedHomePosition in front as item 0 for ArduPilot: our home item
    want = [items[0]] + in_file_frames(items[1:])
    assert_same_items(imported, want, ignore=("current",))
    assert [g.current for g in imported[:2]] == [0, 1]  # MAVSDK marks the first file item current


# --------------------------------------------------------------- .waypoints
def expected_waypoints_rows(doc, autopilot, **options) -> list[MissionItem]:
    items = build_mission(doc, autopilot=autopilot, **options)
    if autopilot == "px4":
        lon0, lat0 = waypoint_features(doc)[0]["geometry"]["coordinates"]
        home = MissionItem(0, MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, 1, 1, 0.0, 0.0, 0.0, 0.0,
                           degE7(lat0), degE7(lon0), 0.0)
        items = [home] + [replace(it, seq=it.seq + 1, current=0) for it in items]
    return in_file_frames(items)


def test_waypoints_text_layout(doc):
    content, media = render(doc, "waypoints")
    assert media.startswith("text/plain")
    lines = content.splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    lon0, lat0 = waypoint_features(doc)[0]["geometry"]["coordinates"]
    home = rows[0]
    assert home[:4] == ["0", "1", "0", str(mav.MAV_CMD_NAV_WAYPOINT)]
    assert round(float(home[8]) * 1e7) == degE7(lat0) and round(float(home[9]) * 1e7) == degE7(lon0)
    assert [int(r[0]) for r in rows] == list(range(len(rows)))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_waypoints_through_mavsdk_importer(doc, generic_importer, autopilot):
    content = render(doc, "waypoints", autopilot=autopilot, takeoff=False)[0]
    imported = generic_importer.import_mission_planner_mission_from_string(content).mission_items
    assert_same_items(imported, expected_waypoints_rows(doc, autopilot, takeoff=False))


def test_waypoints_ardupilot_through_ardupilot_importer(doc, ardupilot_importer):
    """MAVSDK reads every row as an item and, for ArduPilot, puts a copy of the first row
    in front as home (frame GLOBAL_INT): so row 0, our home, comes back twice."""
    content = render(doc, "waypoints", autopilot="ardupilot")[0]
    imported = ardupilot_importer.import_mission_planner_mission_from_string(content).mission_items
    rows = expected_waypoints_rows(doc, "ardupilot")
    items = build_mission(doc, autopilot="ardupilot")
    assert_same_items(imported[1:], rows, ignore=("seq", "current"))
    assert_same_items(imported[:1], items[:1])  # = our home item, exactly (frame 5, degE7, z 0)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_waypoints_through_pymavlink_loader(doc, tmp_path, autopilot):
    path = tmp_path / "m.waypoints"
    path.write_text(render(doc, "waypoints", autopilot=autopilot)[0])
    loader = mavwp.MAVWPLoader()
    want = expected_waypoints_rows(doc, autopilot)
    assert loader.load(str(path)) == len(want)
    for i, it in enumerate(want):
        w = loader.wp(i)
        assert (w.seq, w.frame, w.command, w.current, w.autocontinue) == (it.seq, it.frame, it.command, it.current,
                                                                          it.autocontinue)
        for a, b in zip((w.param1, w.param2, w.param3, w.param4, w.z),
                        (it.param1, it.param2, it.param3, it.param4, it.z)):
            assert same_float(a, b) or abs(a - b) < 1e-6, (i, a, b)
        if it.frame == mav.MAV_FRAME_MISSION:
            assert (w.x, w.y) == (it.x, it.y)
        else:  # degrees in the file, back to the same degE7
            assert round(w.x * 1e7) == it.x and round(w.y * 1e7) == it.y
            assert abs(w.x - it.x / 1e7) < 1e-9


# --------------------------------------------------------------- GPX / KML
def test_gpx_through_gpxpy(doc):
    content, media = render(doc, "gpx")
    assert media == "application/gpx+xml"
    g = gpxpy.parse(content)
    assert g.version == "1.1"
    spec = mission_spec(doc)
    wps = spec.waypoints
    assert len(g.waypoints) == len(wps) == len(g.routes[0].points)
    for pts in (g.waypoints, g.routes[0].points):
        for p, w in zip(pts, wps):
            assert abs(p.latitude - w.lat) < 1e-7 and abs(p.longitude - w.lon) < 1e-7
            assert p.time is None and p.elevation is None
    assert g.waypoints[0].name == "Start" and g.waypoints[2].name == "WP 2"
    assert f"t={wps[2].t_s:g} s" in g.waypoints[2].description
    assert f"leg speed {spec.speeds[1]:g} m/s" in g.waypoints[2].description
    track = [f for f in doc["features"] if f["properties"]["kind"] == "flown_track"]
    want = track[0]["geometry"]["coordinates"] if track else [[w.lon, w.lat] for w in wps]
    got = g.tracks[0].segments[0].points
    assert len(got) == len(want)
    assert all(abs(p.latitude - lat) < 1e-7 and abs(p.longitude - lon) < 1e-7 for p, (lon, lat, *_) in zip(got, want))


def test_kml_through_etree(doc):
    content, media = render(doc, "kml")
    assert media == "application/vnd.google-earth.kml+xml"
    root = ET.fromstring(content.encode())
    assert root.tag == KML + "kml"

    def coords(text):
        return [tuple(float(v) for v in c.split(",")) for c in text.split()]

    path_pm = root.find(f".//{KML}Placemark[@id='path']")
    line = coords(path_pm.find(f"{KML}LineString/{KML}coordinates").text)
    wps = mission_spec(doc).waypoints
    assert len(line) == len(wps)
    for (lon, lat, alt), w in zip(line, wps):
        assert abs(lon - w.lon) < 1e-7 and abs(lat - w.lat) < 1e-7 and alt == doc["plan"]["problem"]["altitude_m"]
    assert path_pm.find(f"{KML}LineString/{KML}altitudeMode").text == "relativeToGround"
    for w in wps:
        pm = root.find(f".//{KML}Placemark[@id='wp{w.index}']")
        (lon, lat, _alt), = coords(pm.find(f"{KML}Point/{KML}coordinates").text)
        assert abs(lon - w.lon) < 1e-7 and abs(lat - w.lat) < 1e-7
    footprints = [f for f in doc["features"] if f["properties"]["kind"] == "footprint"]
    assert footprints
    for f in footprints:
        pm = root.find(f".//{KML}Placemark[@id='fp{f['properties']['look']}']")
        ring = coords(pm.find(f".//{KML}LinearRing/{KML}coordinates").text)
        want = f["geometry"]["coordinates"][0]
        assert len(ring) == len(want) and ring[0] == ring[-1]
        assert all(abs(a[0] - b[0]) < 1e-7 and abs(a[1] - b[1]) < 1e-7 for a, b in zip(ring, want))
    assert root.find(f".//{KML}Placemark[@id='search_area']") is not None


# ---------------------------------------------------------------- CLI, errors
@pytest.mark.parametrize("fmt", ["plan", "waypoints", "gpx", "kml"])
def test_cli_export_writes_what_render_renders(doc, tmp_path, fmt):
    src = tmp_path / "plan.geojson"
    src.write_text(json.dumps(doc))
    out = tmp_path / f"out.{fmt}"
    assert cli.main(["export", str(src), "--format", fmt, "--autopilot", "ardupilot", "--out", str(out)]) == 0
    assert out.read_text() == render(doc, fmt, autopilot="ardupilot")[0]


def test_cli_export_bad_plan_is_a_clear_error(tmp_path, capsys):
    src = tmp_path / "plan.geojson"
    src.write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    assert cli.main(["export", str(src), "--format", "plan"]) == 2
    assert "plan.features" in capsys.readouterr().err


def test_render_errors_name_the_field(doc):
    for kwargs, field in (({"fmt": "csv"}, "format"), ({"fmt": "plan", "autopilot": "inav"}, "autopilot"),
                          ({"fmt": "plan", "loiter": 3}, "loiter"), ({"fmt": "gpx", "hold_s": 2}, "hold_s"),
                          ({"fmt": "plan", "fence_margin_m": -2}, "fence_margin_m")):
        with pytest.raises(InvalidParameter) as e:
            render(doc, **kwargs)
        assert e.value.field == field
    assert set(MEDIA_TYPES) == {"plan", "waypoints", "gpx", "kml", "wpml", "litchi", "caltopo"}


def test_no_nan_leaks_into_json(doc):
    text = render(doc, "plan")[0]
    assert "NaN" not in text
    items = json.loads(text)["mission"]["items"]
    gimbal = [j for j in items if j["command"] == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW][0]
    assert gimbal["params"][2] is None and gimbal["params"][3] is None  # QGC writes NaN as null
