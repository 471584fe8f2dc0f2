"""Mission upload over MAVLink 2 against MAVSDK 4.1.0 running in-process as the vehicle."""
from __future__ import annotations

import time

import pytest
from mavsdk.plugins.mission_raw_server import MissionRawServerResult
from pymavlink.dialects.v20 import common as mav

from pde_search.flight.mavlink_upload import MissionRejected, VehicleNotResponding, upload_mission
from pde_search.flight.mission import build_fence, build_mission, mission_spec
from pde_search.geojson import plan_geojson
from pde_search.planner import make_plan
from pde_search.presets import get_preset

from mavsdk_peer import LossyRelay, MavsdkAutopilot, ScriptedVehicle, assert_same_items, free_udp_port


@pytest.fixture(scope="module")
def doc() -> dict:
    p = get_preset("experiment")
    return plan_geojson(make_plan(p.problem(), p.frame, population=16, iterations=2, seed=5))


@pytest.fixture
def vehicle():
    v = MavsdkAutopilot()
    yield v
    v.close()


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_mavsdk_vehicle_receives_exactly_the_plan(doc, vehicle, autopilot):
    items = build_mission(doc, autopilot=autopilot)
    report = upload_mission(items, vehicle.url, timeout_s=15)
    result, got = vehicle.wait_mission()
    assert result == MissionRawServerResult.SUCCESS
    assert_same_items(got, items)  # every field; lat/lon exact in degE7, params as float32
    assert report.result == "MAV_MISSION_ACCEPTED" and report.count == len(items)
    assert (report.vehicle_system, report.vehicle_component) == (1, 1)
    assert report.requests == list(range(len(items))) and report.resent == 0
    # and the things the issue names, read back from what the vehicle holds: the mission's
    # waypoints (turns only), the camera timer of dt, the gimbal
    spec = mission_spec(doc)
    nav = [g for g in got if g.command == mav.MAV_CMD_NAV_WAYPOINT and g.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT]
    assert len(nav) == len(spec.waypoints) - 1
    for g, w in zip(nav, spec.waypoints[1:]):
        assert (g.x, g.y) == (round(w.lat * 1e7), round(w.lon * 1e7))
        assert g.z == w.altitude_m
    dt = doc["plan"]["problem"]["dt_s"]
    cmds = [g.command for g in got]
    if autopilot == "ardupilot":
        start = got[cmds.index(mav.MAV_CMD_IMAGE_START_CAPTURE)]
        assert start.param2 == dt
        assert cmds.index(mav.MAV_CMD_IMAGE_START_CAPTURE) < cmds.index(mav.MAV_CMD_NAV_WAYPOINT, 1)
        assert mav.MAV_CMD_IMAGE_STOP_CAPTURE in cmds
    else:
        assert got[cmds.index(mav.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL)].param1 == 1000 * dt
        assert cmds.index(mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE) < cmds.index(mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW)


def test_upload_survives_a_lossy_link(doc, vehicle):
    """Drop the first MISSION_COUNT, two items and a request: retries and re-requests cover it."""
    items = build_mission(doc)
    rules = {("up", "MISSION_COUNT", None), ("up", "MISSION_ITEM_INT", 3), ("up", "MISSION_ITEM_INT", 10),
             ("down", "MISSION_REQUEST_INT", 5)}

    def drop(direction, msg, n):
        seq = getattr(msg, "seq", None) if msg.get_type() != "MISSION_COUNT" else None
        return n == 0 and (direction, msg.get_type(), seq) in rules

    with LossyRelay(vehicle.port, drop) as relay:
        t0 = time.monotonic()
        report = upload_mission(items, relay.url, timeout_s=20)
        elapsed = time.monotonic() - t0
    result, got = vehicle.wait_mission()
    assert result == MissionRawServerResult.SUCCESS
    assert_same_items(got, items)
    assert sorted(relay.dropped, key=str) == sorted(rules, key=str)
    assert report.count_sent >= 2  # the first count was lost
    assert report.requests.count(3) == 2 and report.requests.count(10) == 2  # MAVSDK asked again
    assert report.resent >= 2
    assert elapsed < 10
    # everything the uploader sent was MAVLink 2 (magic 0xFD)
    up = [raw for d, _t, _s, _dr, raw in relay.log if d == "up"]
    assert up and all(raw[0] == 0xFD for raw in up)


def test_lost_ack_restarts_the_transfer(doc, vehicle):
    """The vehicle's only MISSION_ACK is lost: after ~3 s of silence the upload starts over."""
    items = build_mission(doc, rtl=False)

    def drop(direction, msg, n):
        return direction == "down" and msg.get_type() == "MISSION_ACK" and n == 0

    with LossyRelay(vehicle.port, drop) as relay:
        report = upload_mission(items, relay.url, timeout_s=20)
    first, second = vehicle.wait_mission(), vehicle.wait_mission()
    for result, got in (first, second):
        assert result == MissionRawServerResult.SUCCESS
        assert_same_items(got, items)
    assert report.count_sent == 2 and report.requests == list(range(len(items))) * 2
    assert relay.dropped == [("down", "MISSION_ACK", None)]


def test_no_vehicle_is_reported_within_the_deadline():
    port = free_udp_port()  # nobody listens there
    t0 = time.monotonic()
    with pytest.raises(VehicleNotResponding, match="no heartbeat"):
        upload_mission(build_mission_small(), f"udpout:127.0.0.1:{port}", timeout_s=5, heartbeat_timeout_s=1.5)
    assert 1.4 < time.monotonic() - t0 < 2.5


def test_silent_vehicle_is_reported_within_the_deadline():
    with ScriptedVehicle() as v:  # heartbeats, never answers MISSION_COUNT
        t0 = time.monotonic()
        with pytest.raises(VehicleNotResponding, match="no MISSION_REQUEST"):
            upload_mission(build_mission_small(), v.url, timeout_s=2.5)
        assert 2.4 < time.monotonic() - t0 < 3.5
        counts = [m for m in v.received if m.get_type() == "MISSION_COUNT"]
    assert len(counts) >= 2  # MISSION_COUNT was retried


def test_rejection_names_the_ack_reason():
    def on_count(conn, msg):
        conn.mav.mission_request_int_send(msg.get_srcSystem(), msg.get_srcComponent(), 0, 0)

    def on_item(conn, msg):
        conn.mav.mission_ack_send(msg.get_srcSystem(), msg.get_srcComponent(), mav.MAV_MISSION_UNSUPPORTED_FRAME, 0)

    with ScriptedVehicle(on_count=on_count, on_item=on_item) as v:
        with pytest.raises(MissionRejected) as e:
            upload_mission(build_mission_small(), v.url, timeout_s=5)
    assert e.value.reason == "MAV_MISSION_UNSUPPORTED_FRAME" and e.value.code == mav.MAV_MISSION_UNSUPPORTED_FRAME
    assert "MAV_MISSION_UNSUPPORTED_FRAME" in str(e.value)


class FenceVehicle(ScriptedVehicle):
    """A pymavlink vehicle that takes a geofence upload (MAV_MISSION_TYPE_FENCE) by the
    mission protocol: requests every item of the announced type, then ACKs it."""

    def __init__(self):
        self.fence: list = []
        self.count = 0

        def on_count(conn, msg):
            self.count, self.fence[:] = msg.count, []
            self.mission_type = msg.mission_type
            conn.mav.mission_request_int_send(msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type)

        def on_item(conn, msg):
            self.fence.append(msg)
            src, comp = msg.get_srcSystem(), msg.get_srcComponent()
            if msg.seq + 1 < self.count:
                conn.mav.mission_request_int_send(src, comp, msg.seq + 1, msg.mission_type)
            else:
                conn.mav.mission_ack_send(src, comp, mav.MAV_MISSION_ACCEPTED, msg.mission_type)

        super().__init__(on_count=on_count, on_item=on_item)


def test_geofence_upload_uses_the_fence_mission_type(doc):
    fence = build_fence(doc)
    with FenceVehicle() as v:
        report = upload_mission(fence, v.url, timeout_s=5)
    assert report.result == "MAV_MISSION_ACCEPTED" and v.mission_type == mav.MAV_MISSION_TYPE_FENCE
    assert [(m.seq, m.command, m.mission_type, m.x, m.y, m.param1) for m in v.fence] == [
        (it.seq, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, mav.MAV_MISSION_TYPE_FENCE, it.x, it.y, 4.0)
        for it in fence]
    with pytest.raises(ValueError, match="mission type"):
        upload_mission(build_mission(doc)[:2] + fence[2:], "udpout:127.0.0.1:9", timeout_s=1)


def test_items_must_be_numbered(doc):
    items = build_mission(doc)
    with pytest.raises(ValueError, match="seq"):
        upload_mission(items[1:], "udpout:127.0.0.1:9", timeout_s=1)


_SMALL = None


def build_mission_small():
    global _SMALL
    if _SMALL is None:
        p = get_preset("experiment")
        _SMALL = build_mission(plan_geojson(make_plan(p.problem(), p.frame, population=8, iterations=1, seed=3)))
    return _SMALL
