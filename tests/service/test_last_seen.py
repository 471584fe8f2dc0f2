"""Time since last seen (``last_seen``, ``takeoff``) and positions outside the area in the user's terms."""
from __future__ import annotations

import re
from datetime import datetime, timedelta, timezone

import pytest
from pyproj import Geod

from pde_search.flight.flown import takeoff_to_first_leg_s
from pde_search.flight.vehicle import ArduCopter

from .test_validation import LKP, mutated, valid_request

GEOD = Geod(ellps="WGS84")


def climb(body) -> float:
    """Take-off to the first leg: the climb to the request's altitude (the plan's t0 comes that much later)."""
    altitude = (body.get("uav") or {}).get("altitude_m", 6.5) if "scenario" not in body else 6.5
    return takeoff_to_first_leg_s(ArduCopter(), altitude)


def post(client, body):
    return client.post("/plans", json=body)


def problem_of(client, body) -> tuple[dict, dict]:
    r = post(client, body)
    assert r.status_code == 202, r.text
    plan = client.get(f"/plans/{r.json()['id']}").json()
    return plan["problem"], plan["request"]


def only_error(r) -> dict:
    assert r.status_code == 422, r.text
    (e,) = r.json()["detail"]
    return e


def test_seconds_before_takeoff(client):
    body = mutated(("last_seen", 1800))
    prob, req = problem_of(client, body)
    assert prob["t_start_s"] == 1800.0 + climb(body) and req["last_seen"] == 1800 and req["takeoff"] is None
    prob, req = problem_of(client, valid_request())
    assert prob["t_start_s"] == 0.0 and req["last_seen"] is None


def test_iso_time_with_takeoff_and_default_now(client):
    body = mutated(("last_seen", "2026-12-14T09:20:00+07:00"), ("takeoff", "2026-12-14T02:45:30Z"))
    prob, req = problem_of(client, body)
    assert prob["t_start_s"] == 25 * 60 + 30.0 + climb(body)
    assert req["takeoff"] == "2026-12-14T02:45:30+00:00"
    seen = datetime.now(timezone.utc) - timedelta(minutes=40)
    before = datetime.now(timezone.utc)
    prob, req = problem_of(client, mutated(("last_seen", seen.isoformat())))
    after = datetime.now(timezone.utc)
    takeoff = datetime.fromisoformat(req["takeoff"])  # "now" is recorded: posting it again reproduces the plan
    assert before <= takeoff <= after
    assert prob["t_start_s"] == pytest.approx((takeoff - seen).total_seconds() + climb(body), abs=1e-6)
    assert problem_of(client, mutated(("last_seen", req["last_seen"]), ("takeoff", req["takeoff"])))[0] == prob


def test_presets_take_it_too(client):
    r = post(client, {"scenario": "experiment", "last_seen": 600, "optimizer": {"population": 8, "iterations": 1}})
    assert r.status_code == 202
    # the experiment flies at 6.5 m: the climb to it comes after take-off
    assert client.get(f"/plans/{r.json()['id']}").json()["problem"]["t_start_s"] == 600.0 + climb({"scenario": 1})


@pytest.mark.parametrize("changes, field, pattern", [
    ((("last_seen", "2026-12-14T09:20:00"),), "last_seen", r"has no time zone"),
    ((("last_seen", "yesterday"),), "last_seen", r"must be an ISO 8601 time with a zone"),
    ((("last_seen", -5),), "last_seen", r"seconds before take-off must be in \[0, 604800\]"),
    ((("last_seen", 8 * 86400),), "last_seen", r"seconds before take-off must be in"),
    ((("last_seen", "2026-12-14T10:00:00Z"), ("takeoff", "2026-12-14T09:00:00Z")), "last_seen",
     r"is 3600 s after the take-off time"),
    ((("last_seen", "2026-12-01T10:00:00Z"), ("takeoff", "2026-12-14T09:00:00Z")), "last_seen",
     r"13\.0 days before .*at most 7 days"),
    ((("last_seen", 60), ("takeoff", "2026-12-14T09:00:00Z")), "takeoff", r"only used with a last_seen time"),
    ((("last_seen", "2026-12-14T10:00:00Z"), ("takeoff", "soon")), "takeoff", r"ISO 8601"),
])
def test_bad_last_seen_names_the_field(client, changes, field, pattern):
    e = only_error(post(client, mutated(*changes)))
    assert e["loc"] == ["body", field] and re.search(pattern, e["msg"]), e


@pytest.mark.parametrize("value", [True, [60], {"s": 60}])
def test_last_seen_type_is_checked(client, value):
    r = post(client, mutated(("last_seen", value)))
    assert r.status_code == 422 and all(e["loc"][:2] == ["body", "last_seen"] for e in r.json()["detail"])


def metres_north_of_area(lat: float) -> float:
    """Distance (m) along the meridian from the area's north edge (the area is 80 m x 80 m centred on LKP)."""
    _, _, d = GEOD.inv(LKP["lon"], LKP["lat"], LKP["lon"], lat)
    return d - 40.0


def test_positions_outside_the_area_in_lat_lon_and_metres(client):
    e = only_error(post(client, mutated(("uav.start.lat", 21.0528321 + 0.0079), ("uav.start.lon", LKP["lon"]))))
    assert e["loc"] == ["body", "uav", "start"] and e["type"] == "outside_area"
    # the algorithm of the request (pde) plans inside the area; the message says which one flies a transit in
    m = re.fullmatch(r"\(21\.0607321, 105\.7764591\) lies (\d+) m north of the search area: .*flyable_pde.*", e["msg"])
    assert m, e["msg"]
    assert int(m.group(1)) == pytest.approx(metres_north_of_area(21.0607321), abs=1)
    # both positions, both directions
    r = post(client, mutated(("uav.start.lat", 21.0518321), ("uav.start.lon", 105.7754591),
                             ("last_known.lon", 105.7769591)))
    assert r.status_code == 422
    msgs = {tuple(e["loc"]): e["msg"] for e in r.json()["detail"]}
    assert re.fullmatch(r"\(21\.0518321, 105\.7754591\) lies \d+ m south and \d+ m west of the search area: .*",
                        msgs[("body", "uav", "start")])
    assert re.fullmatch(r"\(21\.0528321, 105\.7769591\) lies 1\d m east of the search area",
                        msgs[("body", "last_known")])
