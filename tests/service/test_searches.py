"""/searches: an incident, its sorties (each planned against everything already flown) and what they
flew, in-process against a real SQLite file; the flight logs are real files written by pymavlink's
writer, a DataFlash writer and gpxpy (tests/log_writers.py). End to end with a real worker:
tests/service/test_search_worker.py."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest
from sqlalchemy import create_engine, func, select

from app.search_tables import FlownRow, SortieRow
from pde_search.model.looks import Looks
from tests.log_writers import FRAME, T0, Flight, latlon, write_dataflash, write_gpx, write_tlog, write_ulog

from .conftest import TestClient, create_app, settings_for

LAST_SEEN = "2024-05-01T09:59:50Z"  # the log writers' flight starts at 10:00:00Z
TAKEOFF = "2024-05-01T09:59:55Z"  # first leg 4.6 s later (climb to 6.5 m), looks at 10:00:00.6 .. 10:00:29.6
SMALL = {"population": 20, "iterations": 2, "seed": 1}
LKP = {"lat": 21.0528321, "lon": 105.7764591}


def new_search(client, **extra) -> str:
    r = client.post("/searches", json={"scenario": "experiment", "last_seen": LAST_SEEN, **extra})
    assert r.status_code == 201, r.text
    assert r.headers["location"] == f"/searches/{r.json()['id']}"
    return r.json()["id"]


def new_sortie(client, sid, takeoff=TAKEOFF, **extra):
    return client.post(f"/searches/{sid}/sorties", json={"takeoff": takeoff, "optimizer": SMALL, **extra})


def upload(client, sid, n, data, filename):
    return client.post(f"/searches/{sid}/sorties/{n}/log", params={"filename": filename}, content=data,
                       headers={"content-type": "application/octet-stream"})


def flown_rows(url) -> int:
    eng = create_engine(url)
    with eng.connect() as conn:
        n = conn.execute(select(func.count()).select_from(FlownRow.__table__)).scalar()
    eng.dispose()
    return int(n)


@pytest.fixture
def files(tmp_path):
    flight = Flight.default()
    out = {}
    write_tlog(tmp_path / "f.tlog", flight)
    write_tlog(tmp_path / "nopos.tlog", flight, position=False)
    write_dataflash(tmp_path / "f.bin", flight)
    write_gpx(tmp_path / "f.gpx", flight.pos_t)
    write_ulog(tmp_path / "f.ulg", flight)
    for name in ("f.tlog", "nopos.tlog", "f.bin", "f.gpx", "f.ulg"):
        out[name] = (tmp_path / name).read_bytes()
    return out


def test_a_search_and_its_sorties(client, files):
    sid = new_search(client)
    view = client.get(f"/searches/{sid}").json()
    assert view["last_seen"] == LAST_SEEN and view["sorties"] == []
    assert view["standing"]["cumulative_detection_probability"] == 0 and view["standing"]["p_undetected"] == 1
    assert view["request"]["sigma_fraction"] == 0.25 and view["problem"]["mu0_xy"] == [50.0, 70.0]

    r = new_sortie(client, sid)
    assert r.status_code == 202, r.text
    s1 = r.json()
    assert s1["number"] == 1 and s1["status"] == "queued" and s1["fixed_looks"] == 0 and s1["flown"] is None
    assert r.headers["location"] == f"/plans/{s1['plan_id']}"
    plan = client.get(f"/plans/{s1['plan_id']}").json()
    # an ordinary plan of the queue: take-off 5 s after last seen + the 4.6 s climb
    assert plan["status"] == "queued" and plan["problem"]["t_start_s"] == pytest.approx(9.6)

    # the next sortie needs to know what the first one flew
    r = new_sortie(client, sid)
    assert r.status_code == 409 and "sortie 1" in r.json()["detail"] and "/flown" in r.json()["detail"]
    # "as planned" needs the plan's prediction
    r = client.post(f"/searches/{sid}/sorties/1/flown", json={"as_planned": True})
    assert r.status_code == 409 and "queued" in r.json()["detail"]

    r = upload(client, sid, 1, files["f.tlog"], "f.tlog")
    assert r.status_code == 201, r.text
    body = r.json()
    rep = body["report"]
    assert rep["samples"] == 101 and rep["looks"] == 19 and rep["gaps"] == []
    assert rep["time_span_utc"] == ["2024-05-01T10:00:00Z", "2024-05-01T10:00:20Z"]
    assert rep["source"] == "camera events (CAMERA_FEEDBACK)"
    assert body["flown"]["sha256"] == hashlib.sha256(files["f.tlog"]).hexdigest() == rep["sha256"]
    assert body["flown"]["source"] == "tlog" and body["flown"]["filename"] == "f.tlog" and body["flown"]["looks"] == 19
    st1 = body["flown"]["standing"]
    assert 0 < st1["cumulative_detection_probability"] < 1 and st1["flown_looks"] == 19
    assert st1["p_undetected"] == pytest.approx(1 - st1["cumulative_detection_probability"], abs=1e-15)
    assert 0 < st1["p_undetected_in_area"] <= st1["p_undetected"]

    # append-only: a second record of the same sortie is refused
    r = upload(client, sid, 1, files["f.gpx"], "f.gpx")
    assert r.status_code == 409 and "append-only" in r.json()["detail"]

    r = new_sortie(client, sid, takeoff="2024-05-01T10:00:30Z")
    assert r.status_code == 202, r.text
    s2 = r.json()
    assert s2["number"] == 2 and s2["fixed_looks"] == 19
    view = client.get(f"/searches/{sid}").json()
    assert [s["number"] for s in view["sorties"]] == [1, 2] and view["standing"] == st1
    assert view["sorties"][0]["flown"]["sha256"] == body["flown"]["sha256"]
    # the sortie's plan carries the flown looks as its fixed prefix, exactly as they were stored
    from app.models import PlanRow

    eng = create_engine(client.app.state.settings.database_url)
    with eng.connect() as conn:
        spec = conn.execute(select(PlanRow.spec).where(PlanRow.id == s2["plan_id"])).scalar()
        stored = conn.execute(select(FlownRow.looks)).scalar()
    eng.dispose()
    assert spec["fixed"] == stored and spec["search"]["sortie"] == 2
    assert [e["sortie"] for e in spec["search"]["earlier"]] == [1] and len(spec["search"]["earlier"][0]["track"]) > 50
    fixed = Looks.from_dict(spec["fixed"])
    lat, lon = latlon(np.arange(1.05, 20, 1.0))  # the photos' positions, in the plan's frame
    x, y = FRAME.to_xy(lon, lat)
    np.testing.assert_allclose(fixed.x_m, x, atol=0.02)
    np.testing.assert_allclose(fixed.y_m, y, atol=0.02)
    np.testing.assert_allclose(fixed.t_s, T0 + np.arange(1.05, 20, 1.0) - (T0 - 10.0), atol=1e-3)


@pytest.mark.parametrize("name", ["f.bin", "f.gpx", "f.ulg"])
def test_dataflash_ulog_and_gpx_logs(client, files, name):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    r = upload(client, sid, 1, files[name], name)
    assert r.status_code == 201, r.text
    rep = r.json()["report"]
    if name == "f.bin":
        assert rep["format"] == "dataflash" and rep["source"] == "camera events (CAM)" and rep["looks"] == 19
    elif name == "f.ulg":
        assert rep["format"] == "ulog" and rep["source"] == "camera events (camera_capture)" and rep["looks"] == 19
    else:  # no camera events: the track at the planned look times that lie inside it (10:00:00.6 .. 10:00:19.6)
        assert rep["format"] == "gpx" and rep["source"] == "planned look times" and rep["looks"] == 20
        assert rep["skipped"] == {"planned time outside the log": 10}
    assert r.json()["flown"]["sha256"] == hashlib.sha256(files[name]).hexdigest()


def _bad_logs(files) -> dict:
    tlog = files["f.tlog"]
    mid = len(tlog) // 2
    return {
        "truncated": (tlog[: int(len(tlog) * 0.6) + 1], "f.tlog", "truncated"),
        "corrupt": (tlog[:mid] + b"\x55" * 200 + tlog[mid + 200:], "f.tlog", "corrupt"),
        "random": (bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8)), "f.tlog",
                   "not a tlog file"),
        "no position": (files["nopos.tlog"], "nopos.tlog", "position"),
        "gpx cut": (files["f.gpx"][: len(files["f.gpx"]) // 2], "f.gpx", "GPX corrupt or truncated"),
    }


def test_bad_logs_are_422_and_nothing_is_stored(client, files, sqlite_url):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    for what, (data, name, words) in _bad_logs(files).items():
        r = upload(client, sid, 1, data, name)
        assert r.status_code == 422, (what, r.text)
        (err,) = r.json()["detail"]
        assert err["loc"] == ["body", "log"] and words in err["msg"], (what, err)
    r = upload(client, sid, 1, b"", "f.tlog")
    assert r.status_code == 422 and "empty" in r.json()["detail"][0]["msg"]
    assert flown_rows(sqlite_url) == 0
    assert client.get(f"/searches/{sid}").json()["sorties"][0]["flown"] is None
    # a log of another flight: the sortie taking off an hour later does not overlap it
    sid2 = new_search(client)
    assert new_sortie(client, sid2, takeoff="2024-05-01T11:00:00Z").status_code == 202
    r = upload(client, sid2, 1, files["f.tlog"], "f.tlog")
    assert r.status_code == 422 and "does not overlap the planned sortie" in r.json()["detail"][0]["msg"]
    assert flown_rows(sqlite_url) == 0
    # and after all that, the right log is taken
    assert upload(client, sid, 1, files["f.tlog"], "f.tlog").status_code == 201
    assert flown_rows(sqlite_url) == 1


def test_request_errors_name_the_field(client):
    r = client.post("/searches", json={"scenario": "experiment", "last_seen": "2024-05-01T09:59:50"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "last_seen"]
    assert "zone" in r.json()["detail"][0]["msg"]
    r = client.post("/searches", json={"scenario": "experiment"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "last_seen"]
    custom = {"last_seen": LAST_SEEN, "last_known": LKP,
              "search_area": {"center": LKP, "width_m": 100, "height_m": 100},
              "target": {"speed_mps": 0.5, "course_deg": 0}}
    r = client.post("/searches", json={**custom, "last_known": {"lat": 21.06, "lon": 105.7764591}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "last_known"]
    assert "north of the search area" in r.json()["detail"][0]["msg"]
    r = client.post("/searches", json=custom)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    r = new_sortie(client, sid)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "uav"]
    r = new_sortie(client, sid, takeoff="2024-05-01T09:00:00Z", uav={"start": LKP})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "takeoff"]
    r = new_sortie(client, sid, uav={"start": {"lat": 21.30, "lon": LKP["lon"]}})  # > 20 km (issue 21)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "uav", "start"]
    r = new_sortie(client, sid, uav={"start": LKP}, looks=40, dt_s=2.0)
    assert r.status_code == 202, r.text
    plan = client.get(r.json()["links"]["plan"]).json()
    assert plan["problem"]["looks"] == 40 and plan["problem"]["dt_s"] == 2.0 and plan["problem"]["sigma_m"] == 25.0
    assert client.get("/searches/0123456789abcdef0123456789abcdef").status_code == 404
    assert client.get("/searches/nope").status_code == 404
    assert client.post(f"/searches/{sid}/sorties/7/flown", json={"as_planned": True}).status_code == 404
    assert client.post(f"/searches/{sid}/sorties/1/flown", json={"as_planned": False}).status_code == 422
    # a preset sortie flown from another start and altitude
    sid = new_search(client)
    r = new_sortie(client, sid, uav={"start": {"lat": 21.0528321, "lon": 105.7764591}, "altitude_m": 10})
    assert r.status_code == 202, r.text
    prob = client.get(r.json()["links"]["plan"]).json()["problem"]
    assert prob["start_xy"] == pytest.approx([50.0, 70.0], abs=1e-6) and prob["altitude_m"] == 10
    assert prob["t_start_s"] == pytest.approx(5 + 10 / 2.5 + 2)


def test_a_log_may_be_larger_than_a_json_body(tmp_path, files):
    url = f"sqlite:///{tmp_path / 'big.db'}"
    with TestClient(create_app(settings_for(url, max_body_bytes=1000, max_log_bytes=len(files["f.tlog"])))) as c:
        sid = new_search(c)
        assert new_sortie(c, sid).status_code == 202
        r = upload(c, sid, 1, files["f.tlog"] + b"\0", "f.tlog")
        assert r.status_code == 413 and "PDE_MAX_LOG_BYTES" in r.json()["detail"]
        assert upload(c, sid, 1, files["f.tlog"], "f.tlog").status_code == 201
        assert len(files["f.tlog"]) > 1000
    assert flown_rows(url) == 1
    eng = create_engine(url)
    with eng.connect() as conn:
        assert conn.execute(select(func.count()).select_from(SortieRow.__table__)).scalar() == 1
    eng.dispose()


def test_a_cancelled_sortie_was_not_flown(client, files):
    sid = new_search(client)
    s1 = new_sortie(client, sid).json()
    assert client.post(f"/plans/{s1['plan_id']}/cancel").json()["status"] == "cancelled"
    r = new_sortie(client, sid, takeoff="2024-05-01T10:00:30Z")
    assert r.status_code == 202, r.text
    assert r.json()["number"] == 2 and r.json()["fixed_looks"] == 0
    # sortie 2 has no record yet: it blocks sortie 3; once its log is in, sortie 3 counts its looks only
    assert new_sortie(client, sid).status_code == 409
    assert upload(client, sid, 1, files["f.tlog"], "f.tlog").status_code == 201  # sortie 1 flew after all
    r = new_sortie(client, sid)
    assert r.status_code == 409 and "sortie 2" in r.json()["detail"]
