"""Flight logs and sorties under hostile or careless input (issue 26): no frozen API, no wrong search record.

Each test reproduces one defect a probe of the searches API found; the parsing and timing ones run
against a real uvicorn server on 127.0.0.1, the rest in-process against a real SQLite file (or
PostgreSQL), with real log files (tests/log_writers.py, gpxpy's writer)."""
from __future__ import annotations

import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timedelta, timezone

import httpx
import numpy as np
import pytest
from sqlalchemy import create_engine, select

from app.search_tables import SortieRow
from tests.log_writers import FRAME, T0, Flight, write_tlog

from .conftest import TestClient, create_app, settings_for
from .test_searches import LAST_SEEN, SMALL, TAKEOFF, flown_rows, new_search, new_sortie, upload

#: a well-formed GPX that keeps gpxpy's namespace regex busy for seconds (64 ``xmlns`` runs, each scanned
#: over the ~16 MB of text after it) and holds the GIL while it does
STALLING_GPX = (b'<?xml version="1.0"?><gpx version="1.1" creator="x" xmlns="http://www.topografix.com/GPX/1/1">'
                b"<desc>" + b" xmlns" * 60 + b"a" * 16_000_000 + b"</desc></gpx>")


def gpx_bytes(times_utc, lat, lon, ele) -> bytes:
    """A GPX track (gpxpy's writer) of the given UTC times (s), positions (deg) and elevations (m)."""
    import gpxpy.gpx

    doc = gpxpy.gpx.GPX()
    trk = gpxpy.gpx.GPXTrack()
    doc.tracks.append(trk)
    seg = gpxpy.gpx.GPXTrackSegment()
    trk.segments.append(seg)
    for t, la, lo, e in zip(times_utc, lat, lon, ele):
        seg.points.append(gpxpy.gpx.GPXTrackPoint(float(la), float(lo), elevation=float(e),
                                                  time=datetime.fromtimestamp(float(t), tz=timezone.utc)))
    return doc.to_xml().encode()


def track_gpx(t0_s: float, t1_s: float, *, north_m: float = 0.0, alt: float = 10.0) -> bytes:
    """The log writers' flight line (s after T0), shifted ``north_m``, launched at 0 m then at ``alt``."""
    t = np.arange(t0_s, t1_s, 0.2)
    lon, lat = FRAME.to_lonlat(10.0 + 2.0 * (t - t0_s), 10.0 + 1.5 * (t - t0_s) + north_m)
    ele = np.where(np.arange(len(t)) == 0, 0.0, alt)
    return gpx_bytes(T0 + t, lat, lon, ele)


def sorties_in_db(url: str, sid: str) -> list[int]:
    eng = create_engine(url)
    with eng.connect() as conn:
        rows = conn.execute(select(SortieRow.number).where(SortieRow.search_id == sid).order_by(SortieRow.number))
        out = [int(r[0]) for r in rows]
    eng.dispose()
    return out


@pytest.fixture
def tlog(tmp_path) -> bytes:
    write_tlog(tmp_path / "f.tlog", Flight.default())
    return (tmp_path / "f.tlog").read_bytes()


# ------------------------------------------------------------------ 1. a log that stalls the parser
def test_a_stalling_log_does_not_freeze_the_api(start_api, sqlite_url):
    """The probe's 450 KB ``<gpx`` + `` xmlns`` x 75,000 is refused at once as malformed XML; a well-formed
    file that keeps the parser busy for seconds is parsed in a child process while /healthz answers."""
    server = start_api(sqlite_url)
    c = server.client
    sid = new_search(c)
    assert new_sortie(c, sid).status_code == 202
    t = time.monotonic()
    r = upload(c, sid, 1, b"<gpx" + b" xmlns" * 75_000, "x.gpx")
    assert r.status_code == 422 and "not well-formed XML" in r.json()["detail"][0]["msg"], r.text
    assert time.monotonic() - t < 5.0

    answer: dict = {}

    def post():
        with httpx.Client(base_url=server.url, timeout=120) as other:
            answer["r"] = upload(other, sid, 1, STALLING_GPX, "x.gpx")
            answer["done"] = time.monotonic()

    thread = threading.Thread(target=post)
    thread.start()
    latencies = []
    t_start = time.monotonic()
    while thread.is_alive() and time.monotonic() - t_start < 120:
        t = time.monotonic()
        assert c.get("/healthz").status_code in (200, 503)
        latencies.append(time.monotonic() - t)
        time.sleep(0.05)
    thread.join()
    r = answer["r"]
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "log"], r.text
    # the parse took a while (it is the slow file), and /healthz never waited for it
    assert answer["done"] - t_start > 0.5 and len(latencies) >= 3, (answer["done"] - t_start, latencies)
    assert max(latencies) < 1.0, latencies
    assert flown_rows(sqlite_url) == 0


def test_a_parse_past_the_time_limit_is_a_422_and_the_sortie_stays_open(tmp_path, tlog):
    url = f"sqlite:///{tmp_path / 'limit.db'}"
    with TestClient(create_app(settings_for(url, log_parse_timeout_s=0.2))) as c:
        sid = new_search(c)
        assert new_sortie(c, sid).status_code == 202
        t = time.monotonic()
        r = upload(c, sid, 1, STALLING_GPX, "x.gpx")
        assert r.status_code == 422, r.text
        (err,) = r.json()["detail"]
        assert err["loc"] == ["body", "log"] and "PDE_LOG_PARSE_TIMEOUT_S" in err["msg"], err
        assert time.monotonic() - t < 10.0
        assert flown_rows(url) == 0
    with TestClient(create_app(settings_for(url))) as c:
        assert upload(c, sid, 1, tlog, "f.tlog").status_code == 201
    assert flown_rows(url) == 1


def test_a_gpx_with_a_dtd_is_refused(client):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    bomb = (b'<?xml version="1.0"?><!DOCTYPE gpx [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;">]>'
            b"<gpx>&b;</gpx>")
    r = upload(client, sid, 1, bomb, "x.gpx")
    assert r.status_code == 422 and "DTD" in r.json()["detail"][0]["msg"], r.text


# ------------------------------------------------------------------ 2. one sortie from a burst
def test_a_burst_of_sortie_requests_creates_exactly_one(start_api, sqlite_url, tlog):
    server = start_api(sqlite_url)
    for _burst in range(4):
        sid = new_search(server.client)
        assert new_sortie(server.client, sid).status_code == 202
        assert upload(server.client, sid, 1, tlog, "f.tlog").status_code == 201

        def post(_):
            with httpx.Client(base_url=server.url, timeout=60) as c:
                return new_sortie(c, sid, takeoff="2024-05-01T10:00:30Z")

        with ThreadPoolExecutor(10) as pool:
            answers = list(pool.map(post, range(10)))
        codes = sorted(r.status_code for r in answers)
        assert codes == [202] + [409] * 9, [(r.status_code, r.text[:200]) for r in answers]
        assert sorties_in_db(sqlite_url, sid) == [1, 2]
        (created,) = [r.json() for r in answers if r.status_code == 202]
        assert created["number"] == 2 and created["fixed_looks"] > 0


# ------------------------------------------------------------------ 3. a cancelled sortie that flew after all
def test_a_cancelled_sortie_recorded_after_a_later_one_counts(client):
    sid = new_search(client)
    s1 = new_sortie(client, sid).json()
    assert client.post(f"/plans/{s1['plan_id']}/cancel").json()["status"] == "cancelled"
    assert new_sortie(client, sid, takeoff="2024-05-01T10:00:30Z").status_code == 202
    # sortie 2 flies and is recorded; then sortie 1's log turns up: it flew after all
    r2 = upload(client, sid, 2, track_gpx(30.0, 70.0), "s2.gpx")
    assert r2.status_code == 201, r2.text
    after_2 = client.get(f"/searches/{sid}").json()["standing"]
    r1 = upload(client, sid, 1, track_gpx(0.0, 35.0), "s1.gpx")
    assert r1.status_code == 201, r1.text
    view = client.get(f"/searches/{sid}").json()
    n1, n2 = r1.json()["flown"]["looks"], r2.json()["flown"]["looks"]
    assert view["standing"]["flown_looks"] == n1 + n2 == after_2["flown_looks"] + n1
    assert view["standing"]["cumulative_detection_probability"] > after_2["cumulative_detection_probability"]
    # the next sortie is planned against both flights
    r3 = new_sortie(client, sid, takeoff="2024-05-01T10:01:30Z")
    assert r3.status_code == 202 and r3.json()["fixed_looks"] == n1 + n2


# ------------------------------------------------------------------ 4. a log from somewhere else
@pytest.mark.parametrize("north_m, words", [(2000.0, "km north"), (8.8e6, "north")])
def test_a_log_from_elsewhere_is_refused_and_does_not_lock_the_sortie(client, sqlite_url, tlog, north_m, words):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    if north_m > 1e6:  # 8,800 km away: a GPX somewhere else on Earth at the sortie's look times
        t = np.arange(0.0, 30.0, 0.2)
        far = gpx_bytes(T0 + t, np.full(t.shape, -33.86), np.full(t.shape, 151.2) + 3e-5 * t,
                        np.where(t == 0, 0.0, 10.0))
    else:
        far = track_gpx(0.0, 30.0, north_m=north_m)
    r = upload(client, sid, 1, far, "far.gpx")
    assert r.status_code == 422, r.text
    (err,) = r.json()["detail"]
    assert err["loc"] == ["body", "log"] and "within 1000 m of the search area" in err["msg"], err
    assert flown_rows(sqlite_url) == 0
    assert upload(client, sid, 1, tlog, "f.tlog").status_code == 201


# ------------------------------------------------------------------ 5. NUL in ?filename=
@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_nul_in_a_query_string_is_a_422(request, backend, tlog):
    url = request.getfixturevalue("sqlite_url" if backend == "sqlite" else "pg_url")
    with TestClient(create_app(settings_for(url))) as c:
        sid = new_search(c)
        assert new_sortie(c, sid).status_code == 202
        for name in ("f%00.tlog", "%ED%A0%80.tlog", "%FF.tlog"):  # NUL, a lone surrogate, not UTF-8
            r = c.post(f"/searches/{sid}/sorties/1/log?filename={name}", content=tlog,
                       headers={"content-type": "application/octet-stream"})
            assert r.status_code == 422, r.text
            (err,) = r.json()["detail"]
            assert err["loc"] == ["query", "filename"] and err["type"] == "string_unicode", err
        r = c.get("/plans?status=%00")
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "status"]
        assert flown_rows(url) == 0
        assert upload(c, sid, 1, tlog, "f.tlog").status_code == 201


# ------------------------------------------------------------------ 6. the token before the body
def _raw_post(port: int, path: str, headers: str, timeout: float = 5.0) -> bytes:
    """Send a POST's headers announcing a 60 MiB body, and none of the body: what comes back before it."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall((f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/octet-stream\r\n"
                   f"Content-Length: {60 * 2**20}\r\n{headers}\r\n").encode())
        s.sendall(b"\0" * 65536)
        data = b""
        deadline = time.monotonic() + timeout
        while b"\r\n\r\n" not in data and time.monotonic() < deadline:
            try:
                chunk = s.recv(65536)
            except socket.timeout:
                break
            if not chunk:
                break
            data += chunk
        return data


def test_the_token_is_checked_before_the_body_is_read(start_api, sqlite_url):
    server = start_api(sqlite_url, PDE_API_TOKEN="s3cret")
    auth = {"Authorization": "Bearer s3cret"}
    r = server.client.post("/searches", json={"scenario": "experiment", "last_seen": LAST_SEEN}, headers=auth)
    sid = r.json()["id"]
    path = f"/searches/{sid}/sorties/1/log?filename=f.tlog"
    head = _raw_post(server.port, path, "")
    assert head.startswith(b"HTTP/1.1 401"), head[:200]
    assert b"www-authenticate: Bearer" in head.lower().replace(b"www-authenticate: bearer", b"www-authenticate: Bearer")
    head = _raw_post(server.port, path, "Authorization: Bearer wrong\r\n")
    assert head.startswith(b"HTTP/1.1 403"), head[:200]
    # with the token the server waits for the body (nothing comes back before it)
    assert _raw_post(server.port, path, "Authorization: Bearer s3cret\r\n", timeout=1.5) == b""
    # routes and methods it does not serve answer as before
    assert server.client.post("/healthz").status_code == 405
    r = server.client.post("/plans", json={"scenario": "experiment"})
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"


# ------------------------------------------------------------------ 7. photos a sortie could not have taken
def test_more_photos_than_a_sortie_could_take_is_a_422(client, sqlite_url, tmp_path, tlog):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    flight = Flight.default()
    flight.cam_t = np.linspace(1.05, 19.9, 8000)  # 8,000 photos in 20 s; the cap is 2 x 3600 s / dt = 7,200
    write_tlog(tmp_path / "many.tlog", flight)
    r = upload(client, sid, 1, (tmp_path / "many.tlog").read_bytes(), "many.tlog")
    assert r.status_code == 422, r.text
    (err,) = r.json()["detail"]
    assert err["loc"] == ["body", "log"] and "8000 camera events" in err["msg"] and "7200" in err["msg"], err
    assert flown_rows(sqlite_url) == 0
    assert upload(client, sid, 1, tlog, "f.tlog").status_code == 201


# ------------------------------------------------------------------ 8. last_seen no log could match
@pytest.mark.parametrize("when", ["0001-01-01T00:00:00Z", "1970-01-01T00:00:00Z", "9999-12-31T00:00:00Z"])
def test_an_implausible_last_seen_is_refused_at_creation(client, when):
    for body in ({"scenario": "experiment", "last_seen": when},
                 {"last_seen": when, "last_known": {"lat": 21.05, "lon": 105.77},
                  "search_area": {"center": {"lat": 21.05, "lon": 105.77}, "width_m": 80, "height_m": 80}}):
        r = client.post("/searches", json=body)
        assert r.status_code == 422, r.text
        (err,) = r.json()["detail"]
        assert err["loc"] == ["body", "last_seen"] and "between 2000" in err["msg"] and err["input"] == when, err


# ------------------------------------------------------------------ 10. messages that mislead
def test_messages_say_what_is_wrong(client):
    sid = new_search(client)
    assert new_sortie(client, sid).status_code == 202
    t = np.arange(0.0, 30.0, 0.2)
    lon, lat = FRAME.to_lonlat(10.0 + 2.0 * t, 10.0 + 1.5 * t)
    r = upload(client, sid, 1, gpx_bytes(T0 + t, lat, lon, np.where(t == 0, 0.0, 1e300)), "x.gpx")
    assert r.status_code == 422, r.text
    msg = r.json()["detail"][0]["msg"]
    assert "too low" not in msg and "1e+300 m above launch" in msg and "damaged" in msg, msg
    # a take-off before last seen is said of the take-off, with the take-off as its input
    early = (datetime.fromisoformat(LAST_SEEN.replace("Z", "+00:00")) - timedelta(minutes=5)).isoformat()
    r = client.post(f"/searches/{new_search(client)}/sorties", json={"takeoff": early, "optimizer": SMALL})
    assert r.status_code == 422, r.text
    (err,) = r.json()["detail"]
    assert err["loc"] == ["body", "takeoff"] and err["input"] == early, err
    assert err["msg"].startswith(early) and "300 s before the person was last seen" in err["msg"], err
    assert TAKEOFF  # the default take-off is after last seen (test_searches plans with it)
