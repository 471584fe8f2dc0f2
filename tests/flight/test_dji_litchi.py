"""DJI WPML (.kmz) and Litchi CSV missions, read back by independent parsers and compared with
the plan's legs and looks: the KMZ's XML against XSD 1.1 schemas written from DJI's WPML element
tables (tests/wpml/*.xsd, validated by the xmlschema package), its values read with xml.etree;
the CSV with the csv module against Litchi's column list."""
from __future__ import annotations

import copy
import csv
import io
import json
import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
import xmlschema

from pde_search import cli
from pde_search.errors import InvalidParameter
from pde_search.flight.export import MEDIA_TYPES, render
from pde_search.flight.mission import mission_spec
from pde_search.geo import LocalFrame
from pde_search.geojson import plan_geojson
from pde_search.planner import make_plan
from pde_search.presets import PRESETS, get_preset

HERE = Path(__file__).resolve().parent.parent  # tests/: its wpml/ schemas and data/
W = "{http://www.dji.com/wpmz/1.0.2}"
K = "{http://www.opengis.net/kml/2.2}"
#: DJI's enum tables: model -> (droneEnumValue, droneSubEnumValue, payloadEnumValue)
SPEC_MODELS = {"m30": (67, 0, 52), "m30t": (67, 1, 53), "m3e": (77, 0, 66), "m3t": (77, 1, 67), "m3m": (77, 2, 68)}
#: Litchi Mission Hub's CSV header
LITCHI_HEADER = (
    "latitude,longitude,altitude(m),heading(deg),curvesize(m),rotationdir,gimbalmode,gimbalpitchangle,"
    "actiontype1,actionparam1,actiontype2,actionparam2,actiontype3,actionparam3,actiontype4,actionparam4,"
    "actiontype5,actionparam5,actiontype6,actionparam6,actiontype7,actionparam7,actiontype8,actionparam8,"
    "actiontype9,actionparam9,actiontype10,actionparam10,actiontype11,actionparam11,actiontype12,actionparam12,"
    "actiontype13,actionparam13,actiontype14,actionparam14,actiontype15,actionparam15,altitudemode,speed(m/s),"
    "poi_latitude,poi_longitude,poi_altitude(m),poi_altitudemode,photo_timeinterval,photo_distinterval")
TOP_SPEED = 15.0


@pytest.fixture(scope="module")
def schemas():
    return (xmlschema.XMLSchema11(str(HERE / "wpml" / "template.xsd")),
            xmlschema.XMLSchema11(str(HERE / "wpml" / "waylines.xsd")))


@pytest.fixture(scope="module")
def preset_docs() -> dict:
    """The default plan (flyable_pde, the preset's own settings; a small budget) of every benchmark preset."""
    return {name: plan_geojson(make_plan(p.problem(), p.frame, population=16, iterations=2, seed=5))
            for name, p in PRESETS.items()}


@pytest.fixture(scope="module")
def paper_doc() -> dict:
    p = get_preset("6")  # the paper's pde: one waypoint per turn, ~190 of them
    return plan_geojson(make_plan(p.problem(), p.frame, algorithm="pde", population=16, iterations=2, seed=2))


def waypoint_features(doc):
    return sorted((f for f in doc["features"] if f["properties"]["kind"] == "waypoint"),
                  key=lambda f: f["properties"]["index"])


def legs_doc(doc, legs):
    """A copy of ``doc`` flying the start then ``legs``: (x, y, speed, hold, yaw, direction) in metres."""
    d = copy.deepcopy(doc)
    start = waypoint_features(d)[0]
    frame = LocalFrame.from_dict(d["plan"]["frame"])
    d["features"] = [f for f in d["features"] if f["properties"]["kind"] != "waypoint"] + [start]
    for i, (x, y, speed, hold, yaw, direction) in enumerate(legs, start=1):
        lon, lat = frame.to_lonlat(x, y)
        props = {"kind": "waypoint", "index": i, "x_m": x, "y_m": y, "heading_deg": 0.0,
                 "altitude_m": start["properties"]["altitude_m"], "t_s": float(10 * i), "speed_mps": speed,
                 "hold_s": hold}
        if yaw is not None:
            props.update(yaw_deg=yaw, yaw_rate_dps=0.0, yaw_direction=direction)
        d["features"].append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]},
                              "properties": props})
    return d


@pytest.fixture(scope="module")
def hover_doc(preset_docs) -> dict:
    """Hovers that turn the camera (the planner's hover-and-yaw legs), a hold on a moving leg, and a leg
    that moves while holding a yaw."""
    return legs_doc(preset_docs["experiment"], [
        (30.0, 10.0, 4.0, 0.0, None, 0),
        (30.0, 10.0, 4.0, 6.0, 200.0, 0),      # hover 6 s, turning to 200 the short way
        (30.0, 10.0, 4.0, 3.0, 90.0, -1),      # then to 90 counter-clockwise (the long way)
        (30.0, 50.0, 3.0, 2.0, None, 0),       # a leg with a 2 s hold at its end
        (60.0, 50.0, 5.0, 0.0, 135.0, 0),      # a leg that moves facing 135
        (60.0, 20.0, 5.0, 0.0, None, 0),
    ])


# ------------------------------------------------------- what the files must say
def _bearing(a, b) -> float:
    return (90.0 - math.degrees(math.atan2(b.y_m - a.y_m, b.x_m - a.x_m))) % 360.0


def expected_route(doc) -> list[dict]:
    """The DJI / Litchi waypoints the plan's legs make: the start and the end of every leg that moves;
    on each, the speed and heading of the segment leaving it, and the actions on arrival (a hover leg's
    rotation and hold where the aircraft is, a moving leg's hold where it ends, a moving leg's yaw where
    it starts)."""
    spec = mission_spec(doc)
    wps, speeds = spec.waypoints, spec.speeds
    route = [{"w": wps[0], "actions": []}]
    for w, v in zip(wps[1:], speeds):
        prev = route[-1]
        if w.yaw is not None:
            prev["actions"].append(("rotate", w.yaw.heading_deg, w.yaw.direction))
        if math.hypot(w.x_m - prev["w"].x_m, w.y_m - prev["w"].y_m) < 0.01:
            if w.hold_s:
                prev["actions"].append(("hover", w.hold_s))
            continue
        prev.update(speed=min(v, TOP_SPEED), mode="fixed" if w.yaw is not None else "followWayline",
                    heading=w.yaw.heading_deg if w.yaw is not None else _bearing(prev["w"], w))
        route.append({"w": w, "actions": [("hover", w.hold_s)] if w.hold_s else []})
    last, before = route[-1], route[-2]
    turns = [a[1] for a in last["actions"] if a[0] == "rotate"]
    last.update(speed=before["speed"], mode="followWayline",  # the heading it ends with
                heading=turns[-1] if turns else before["heading"])
    return route


def looks(doc) -> list[dict]:
    return sorted((f["properties"] for f in doc["features"] if f["properties"]["kind"] == "look"),
                  key=lambda p: p["index"])


def same_heading(a: float, b: float) -> bool:
    return abs((a - b + 180.0) % 360.0 - 180.0) < 1e-9


# ---------------------------------------------------------------------- WPML
def read_kmz(content: bytes) -> tuple[ET.Element, ET.Element, str, str]:
    z = zipfile.ZipFile(io.BytesIO(content))
    assert z.testzip() is None
    assert set(z.namelist()) == {"wpmz/template.kml", "wpmz/waylines.wpml", "wpmz/res/"}
    t, w = z.read("wpmz/template.kml").decode("utf-8"), z.read("wpmz/waylines.wpml").decode("utf-8")
    return ET.fromstring(t), ET.fromstring(w), t, w


def num(el, path: str) -> float:
    node = el.find(path)
    assert node is not None, path
    return float(node.text)


def groups(placemark) -> list[dict]:
    out = []
    for g in placemark.findall(f"{W}actionGroup"):
        actions = []
        for a in g.findall(f"{W}action"):
            params = {c.tag[len(W):]: c.text for c in a.find(f"{W}actionActuatorFuncParam")}
            actions.append((a.find(f"{W}actionActuatorFunc").text, params))
        trig = g.find(f"{W}actionTrigger")
        param = trig.find(f"{W}actionTriggerParam")
        out.append({"start": int(g.find(f"{W}actionGroupStartIndex").text),
                    "end": int(g.find(f"{W}actionGroupEndIndex").text),
                    "trigger": trig.find(f"{W}actionTriggerType").text,
                    "param": None if param is None else float(param.text), "actions": actions})
    return out


def arrival_actions(g: dict) -> list[tuple]:
    out = []
    for func, p in g["actions"]:
        if func == "rotateYaw":
            out.append(("rotate", float(p["aircraftHeading"]), p["aircraftPathMode"]))
        elif func == "hover":
            out.append(("hover", float(p["hoverTime"])))
    return out


def check_wpml(doc, content: bytes, schemas, drone: str = "m30t", rtl: bool = True) -> None:
    tschema, wschema = schemas
    troot, wroot, ttext, wtext = read_kmz(content)
    tschema.validate(ttext)
    wschema.validate(wtext)
    spec = mission_spec(doc)
    route = expected_route(doc)
    pitch = spec.tilt_deg - 90.0
    for root in (troot, wroot):
        mc = root.find(f"{K}Document/{W}missionConfig")
        assert mc.find(f"{W}finishAction").text == ("goHome" if rtl else "noAction")
        assert mc.find(f"{W}flyToWaylineMode").text == "safely"
        assert num(mc, f"{W}takeOffSecurityHeight") == spec.altitude_m
        assert (int(mc.find(f"{W}droneInfo/{W}droneEnumValue").text),
                int(mc.find(f"{W}droneInfo/{W}droneSubEnumValue").text),
                int(mc.find(f"{W}payloadInfo/{W}payloadEnumValue").text)) == SPEC_MODELS[drone]
    tf, wf = troot.find(f"{K}Document/{K}Folder"), wroot.find(f"{K}Document/{K}Folder")
    assert tf.find(f"{W}waylineCoordinateSysParam/{W}heightMode").text == "relativeToStartPoint"
    assert wf.find(f"{W}executeHeightMode").text == "relativeToStartPoint"
    assert tf.find(f"{W}gimbalPitchMode").text == "usePointSetting"
    for folder, waylines in ((tf, False), (wf, True)):
        pms = folder.findall(f"{K}Placemark")
        assert len(pms) == len(route)
        photo = []
        for i, (pm, e) in enumerate(zip(pms, route)):
            w = e["w"]
            lon, lat = map(float, pm.find(f"{K}Point/{K}coordinates").text.split(","))
            assert (lon, lat) == (w.lon, w.lat)  # the plan's own coordinates, read back to the same floats
            assert int(pm.find(f"{W}index").text) == i
            assert num(pm, f"{W}executeHeight" if waylines else f"{W}height") == spec.altitude_m
            assert num(pm, f"{W}waypointSpeed") == e["speed"]
            hp = pm.find(f"{W}waypointHeadingParam")
            assert hp.find(f"{W}waypointHeadingMode").text == e["mode"]
            assert same_heading(num(hp, f"{W}waypointHeadingAngle"), e["heading"])
            assert pm.find(f"{W}waypointTurnParam/{W}waypointTurnMode").text == \
                "toPointAndStopWithDiscontinuityCurvature"
            if not waylines:
                assert num(pm, f"{W}gimbalPitchAngle") == pitch
            gs = groups(pm)
            reach = [g for g in gs if g["trigger"] == "reachPoint"]
            photo += [g for g in gs if g["trigger"] != "reachPoint"]
            got = []
            for g in reach:
                assert g["start"] == g["end"] == i
                got += g["actions"]
            if i == 0:  # the gimbal first, at the start
                func, p = got.pop(0)
                assert func == "gimbalRotate" and float(p["gimbalPitchRotateAngle"]) == pitch
                assert p["gimbalRotateMode"] == "absoluteAngle" and p["gimbalPitchRotateEnable"] == "1"
            want = []
            for a in e["actions"]:
                if a[0] == "hover":
                    want.append(("hover", a[1]))
                else:
                    want.append(("rotate", a[1], a[2]))
            have = arrival_actions({"actions": got})
            assert len(have) == len(want) == len(got)
            for h, x in zip(have, want):
                assert h[0] == x[0]
                if x[0] == "hover":
                    assert h[1] == x[1]
                else:
                    assert same_heading(h[1], x[1])
                    if x[2]:  # the plan's direction; 0 = the short way (checked in the hover test)
                        assert h[2] == ("clockwise" if x[2] > 0 else "counterClockwise")
        # the camera: a photo every dt from the start of the first leg to the last waypoint
        assert len(photo) == 1
        g = photo[0]
        assert (g["trigger"], g["param"], g["start"], g["end"]) == ("multipleTiming", spec.camera_interval_s, 0,
                                                                    len(route) - 1)
        assert [f for f, _ in g["actions"]] == ["takePhoto"]
        for look in looks(doc):  # every planned look is a tick of that timer, within the mission
            assert look["t_s"] == look["index"] * g["param"]
            assert look["t_s"] <= doc["plan"]["mission"]["duration_s"] + 1e-9


def test_every_preset_default_plan_exports_to_wpml(preset_docs, schemas):
    for name, doc in preset_docs.items():
        content, media = render(doc, "wpml")
        assert media == "application/vnd.google-earth.kmz"
        check_wpml(doc, content, schemas)


def test_wpml_for_every_drone_model_and_without_return(preset_docs, schemas):
    doc = preset_docs["experiment"]
    for drone in SPEC_MODELS:
        check_wpml(doc, render(doc, "wpml", drone=drone)[0], schemas, drone=drone)
    check_wpml(doc, render(doc, "wpml", rtl=False)[0], schemas, rtl=False)


def test_wpml_of_the_paper_algorithm(paper_doc, schemas):
    content = render(paper_doc, "wpml")[0]
    check_wpml(paper_doc, content, schemas)
    assert len(read_kmz(content)[1].findall(f"{K}Document/{K}Folder/{K}Placemark")) > 99


def test_wpml_hovers_turn_and_hold_where_the_aircraft_is(hover_doc, schemas):
    content = render(hover_doc, "wpml")[0]
    check_wpml(hover_doc, content, schemas)
    wf = read_kmz(content)[1].find(f"{K}Document/{K}Folder")
    pms = wf.findall(f"{K}Placemark")
    assert len(pms) == 5  # start, (30, 10) with its two hovers, (30, 50), (60, 50), (60, 20)
    at = [arrival_actions({"actions": [a for g in groups(pm) if g["trigger"] == "reachPoint"
                                       for a in g["actions"]]}) for pm in pms]
    # arrived facing 90 (east): to 200 the short way is clockwise; then to 90 counter-clockwise as asked
    assert at[1] == [("rotate", -160.0, "clockwise"), ("hover", 6.0), ("rotate", 90.0, "counterClockwise"),
                     ("hover", 3.0)]
    assert at[2] == [("hover", 2.0), ("rotate", 135.0, "clockwise")]  # the moving leg's yaw before it starts
    heading_modes = [pm.find(f"{W}waypointHeadingParam/{W}waypointHeadingMode").text for pm in pms]
    assert heading_modes == ["followWayline", "followWayline", "fixed", "followWayline", "followWayline"]
    assert [num(pm, f"{W}waypointSpeed") for pm in pms] == [4.0, 3.0, 5.0, 5.0, 5.0]


def test_wpml_refusals_name_the_field(preset_docs):
    doc = preset_docs["experiment"]
    with pytest.raises(InvalidParameter) as e:
        render(doc, "wpml", drone="m300")
    assert e.value.field == "drone" and "m30t" in e.value.reason
    fast = legs_doc(doc, [(60.0, 60.0, 16.0, 0.0, None, 0)])
    for fmt in ("wpml", "litchi"):
        with pytest.raises(InvalidParameter) as e:
            render(fast, fmt)
        assert e.value.field == "speed_mps" and "16.00 m/s" in e.value.reason
    still = legs_doc(doc, [(10.0, 10.0, 3.0, 5.0, 90.0, 0)])  # the start is (10, 10): never moves
    with pytest.raises(InvalidParameter) as e:
        render(still, "wpml")
    assert "never moves" in e.value.reason


# --------------------------------------------------------------------- Litchi
def read_litchi(text: str) -> list[dict]:
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == LITCHI_HEADER.split(",")
    assert all(len(r) == len(rows[0]) for r in rows)
    return [dict(zip(rows[0], r)) for r in rows[1:]]


def check_litchi(doc, text: str) -> None:
    spec = mission_spec(doc)
    route = expected_route(doc)
    rows = read_litchi(text)
    assert len(rows) == len(route)
    for i, (r, e) in enumerate(zip(rows, route)):
        w = e["w"]
        assert (float(r["latitude"]), float(r["longitude"])) == (w.lat, w.lon)
        assert float(r["altitude(m)"]) == spec.altitude_m and r["altitudemode"] == "0"
        assert float(r["speed(m/s)"]) == e["speed"] > 0
        h = float(r["heading(deg)"])
        assert 0 <= h < 360 and same_heading(h, e["heading"])
        assert r["curvesize(m)"] == "0" and r["rotationdir"] in ("0", "1")
        assert r["gimbalmode"] == "2" and float(r["gimbalpitchangle"]) == spec.tilt_deg - 90.0
        interval = float(r["photo_timeinterval"])
        assert interval == (spec.camera_interval_s if i < len(route) - 1 else -1.0)
        assert r["photo_distinterval"] == "-1"
        assert [r[k] for k in ("poi_latitude", "poi_longitude", "poi_altitude(m)", "poi_altitudemode")] == ["0"] * 4
        actions = [(int(r[f"actiontype{n}"]), float(r[f"actionparam{n}"])) for n in range(1, 16)]
        used = [a for a in actions if a[0] != -1]
        assert actions[len(used):] == [(-1, 0.0)] * (15 - len(used))  # used ones first
        want = []
        for a in e["actions"]:
            if a[0] == "rotate":
                want.append((4, a[1] % 360.0))
            else:
                ms = round(a[1] * 1000)
                while ms > 0:
                    want.append((0, float(min(ms, 32000))))
                    ms -= 32000
        assert len(used) == len(want)
        for (t, p), (wt, wp) in zip(used, want):
            assert t == wt and (same_heading(p, wp) if t == 4 else p == wp)
    for look in looks(doc):  # the timer runs from the start of the first leg
        assert look["t_s"] == look["index"] * spec.camera_interval_s


def test_every_preset_default_plan_exports_to_litchi(preset_docs):
    for name, doc in preset_docs.items():
        text, media = render(doc, "litchi")
        assert media == "text/csv; charset=utf-8"
        check_litchi(doc, text)


def test_litchi_hovers(hover_doc):
    doc = legs_doc(hover_doc, [(30.0, 10.0, 4.0, 0.0, None, 0), (30.0, 10.0, 4.0, 40.0, 200.0, 0),
                               (30.0, 50.0, 3.0, 2.0, None, 0), (60.0, 50.0, 5.0, 0.0, None, 0)])
    text = render(doc, "litchi")[0]
    check_litchi(doc, text)
    rows = read_litchi(text)
    assert [(rows[1][f"actiontype{n}"], rows[1][f"actionparam{n}"]) for n in (1, 2, 3, 4)] == [
        ("4", "200"), ("0", "32000"), ("0", "8000"), ("-1", "0")]  # a 40 s hold: two stays


def test_litchi_refuses_what_it_cannot_fly(hover_doc, paper_doc):
    with pytest.raises(InvalidParameter) as e:  # a leg that moves holding a yaw (Litchi's Auto heading)
        render(hover_doc, "litchi")
    assert e.value.field == "plan.features.waypoint[5].yaw_deg"
    long_way = legs_doc(hover_doc, [(30.0, 10.0, 4.0, 0.0, None, 0), (30.0, 10.0, 4.0, 3.0, 80.0, 1),
                                    (30.0, 50.0, 3.0, 0.0, None, 0)])
    with pytest.raises(InvalidParameter) as e:  # facing 90, clockwise to 80 is 350 degrees round
        render(long_way, "litchi")
    assert e.value.field == "plan.features.waypoint[2].yaw_direction"
    with pytest.raises(InvalidParameter) as e:
        render(paper_doc, "litchi")
    assert "at most 99 waypoints" in e.value.reason


# ------------------------------------------------------------------------ CLI
def _unzipped(content: bytes) -> dict:
    z = zipfile.ZipFile(io.BytesIO(content))
    out = {}
    for n in z.namelist():
        text = z.read(n).decode()
        out[n] = "\n".join(line for line in text.splitlines() if "Time>" not in line)  # createTime / updateTime
    return out


@pytest.mark.parametrize("fmt,drone", [("wpml", "m3t"), ("litchi", None)])
def test_cli_export_writes_what_render_renders(preset_docs, tmp_path, fmt, drone):
    doc = preset_docs["1"]
    src = tmp_path / "plan.geojson"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out"
    argv = ["export", str(src), "--format", fmt, "--out", str(out)] + (["--drone", drone] if drone else [])
    assert cli.main(argv) == 0
    if fmt == "wpml":
        assert _unzipped(out.read_bytes()) == _unzipped(render(doc, "wpml", drone=drone)[0])
    else:
        assert out.read_text() == render(doc, "litchi")[0]


def test_cli_export_errors(preset_docs, tmp_path, capsys):
    src = tmp_path / "plan.geojson"
    src.write_text(json.dumps(preset_docs["1"]))
    assert cli.main(["export", str(src), "--format", "litchi", "--drone", "m30"]) == 2
    assert "--drone" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: not one of the models
        cli.main(["export", str(src), "--format", "wpml", "--drone", "m300"])
    assert "m300" in capsys.readouterr().err
    assert {"wpml", "litchi", "caltopo"} <= set(MEDIA_TYPES)
