"""Real MAVLink peers for the mission tests (not a test module).

- :class:`MavsdkAutopilot`: the ``mavsdk`` 4.1.0 package in-process as the vehicle
  (component type AUTOPILOT, MissionRawServer), listening on a free loopback UDP port.
- :func:`mavsdk_ground_station`: a second in-process Mavsdk (GROUND_STATION) connected
  to a vehicle over loopback, and its MissionRaw plugin (for the file importers).
- :class:`FakeHeartbeat`: a pymavlink peer that only sends heartbeats (as an
  ArduPilot, say), so that MAVSDK's importers take the ArduPilot code path.
- :class:`LossyRelay`: a UDP relay between uploader and vehicle that drops chosen
  packets, deterministically, and records every datagram it forwards.
- :func:`same_item`: field-by-field comparison of a MAVSDK item with ours (params
  compared as the float32 that the wire carries, NaN equal to NaN).

Only 127.0.0.1 is used.
"""
from __future__ import annotations

import math
import os
import queue
import socket
import struct
import threading
import time
from contextlib import contextmanager

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

# if mavutil was imported before MAVLINK20 was set, it still holds the MAVLink 1 dialect,
# which mavwp would then mix with MAVLink 2 message signatures: load the v2 dialect now
mavutil.set_dialect("common")

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

LOOPBACK = "127.0.0.1"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def same_float(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return f32(a) == f32(b)


FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
          "x", "y", "z", "mission_type")


def item_diff(got, want, *, ignore=()) -> list[str]:
    """Differences between a received item (any object with MISSION_ITEM_INT fields) and ours."""
    out = []
    for name in FIELDS:
        if name in ignore:
            continue
        a, b = getattr(got, name), getattr(want, name)
        ok = same_float(float(a), float(b)) if name.startswith("param") or name == "z" else int(a) == int(b)
        if not ok:
            out.append(f"seq {want.seq} {name}: got {a!r}, want {b!r}")
    return out


def assert_same_items(got: list, want: list, *, ignore=()) -> None:
    assert len(got) == len(want), f"{len(got)} items received, {len(want)} planned"
    diffs = [d for g, w in zip(got, want) for d in item_diff(g, w, ignore=ignore)]
    assert not diffs, "\n".join(diffs[:20])


class MavsdkAutopilot:
    """MAVSDK as the vehicle, on udpin://127.0.0.1:<port>; missions it receives queue up."""

    def __init__(self, port: int | None = None):
        self.port = port or free_udp_port()
        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
        result = self.mavsdk.add_any_connection(f"udpin://{LOOPBACK}:{self.port}")
        assert result == ConnectionResult.SUCCESS, result
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.missions: queue.Queue = queue.Queue()
        self.server.subscribe_incoming_mission(self._on_mission)

    def _on_mission(self, result, plan, _user_data):
        self.missions.put((result, list(plan.mission_items)))

    def wait_mission(self, timeout_s: float = 5.0):
        """(MissionRawServerResult, [MissionItem]) of the next mission MAVSDK accepted."""
        return self.missions.get(timeout=timeout_s)

    @property
    def url(self) -> str:
        """pymavlink connection string that reaches this vehicle."""
        return f"udpout:{LOOPBACK}:{self.port}"

    def close(self):
        self.mavsdk.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@contextmanager
def mavsdk_ground_station(connection_url: str, timeout_s: float = 5.0):
    """A GROUND_STATION Mavsdk on ``connection_url``; yields (Mavsdk, System, MissionRaw)."""
    gs = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert gs.add_any_connection(connection_url) == ConnectionResult.SUCCESS
        deadline = time.monotonic() + timeout_s
        system = None
        while system is None:
            systems = [s for s in gs.get_systems() if s.has_autopilot()]
            if systems:
                system = systems[0]
                break
            assert time.monotonic() < deadline, "ground station saw no autopilot"
            time.sleep(0.05)
        yield gs, system, MissionRaw(system)
    finally:
        gs.destroy()


class PeerThread(threading.Thread):
    """A test peer running in a thread: ``with Peer(...) as p:`` starts it and closes it."""

    def close(self):
        raise NotImplementedError

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()


class FakeHeartbeat(PeerThread):
    """A pymavlink peer that sends HEARTBEATs (system 1, component 1) to ``url`` every 0.2 s."""

    def __init__(self, url: str, autopilot: int, vehicle_type: int = mavlink2.MAV_TYPE_QUADROTOR):
        super().__init__(daemon=True)
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(url, source_system=1, source_component=1, dialect="common")
        self.autopilot, self.vehicle_type = autopilot, vehicle_type
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            self.conn.mav.heartbeat_send(self.vehicle_type, self.autopilot, 0, 0, mavlink2.MAV_STATE_STANDBY)
            self.stop.wait(0.2)

    def close(self):
        self.stop.set()
        self.join(2)
        self.conn.close()


class LossyRelay(PeerThread):
    """UDP relay uploader <-> vehicle that drops what ``drop(direction, msg, n)`` says.

    The uploader sends to ``127.0.0.1:<self.port>``; the relay forwards to the vehicle
    at ``vehicle_port`` and sends the vehicle's answers back to the uploader's address.
    direction is "up" (uploader -> vehicle) or "down"; msg the parsed MAVLink message;
    n how many messages of that direction, type and seq were seen before it (0 = first).
    Every forwarded or dropped datagram is logged in ``self.log``.
    """

    def __init__(self, vehicle_port: int, drop):
        super().__init__(daemon=True)
        self.drop = drop
        self.vehicle = (LOOPBACK, vehicle_port)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind((LOOPBACK, 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind((LOOPBACK, 0))
        self.port = self.front.getsockname()[1]
        self.client = None
        self.seen: dict = {}
        self.log: list[tuple[str, str, int | None, bool, bytes]] = []  # direction, type, seq, dropped, raw
        self.dropped: list[tuple[str, str, int | None]] = []
        self._halt = threading.Event()
        self._parsers = {"up": mavlink2.MAVLink(None), "down": mavlink2.MAVLink(None)}
        for p in self._parsers.values():
            p.robust_parsing = True

    @property
    def url(self) -> str:
        return f"udpout:{LOOPBACK}:{self.port}"

    def _decide(self, direction: str, data: bytes) -> bool:
        msgs = self._parsers[direction].parse_buffer(data) or []
        drop = False
        for m in msgs:
            seq = getattr(m, "seq", None) if m.get_type().startswith("MISSION") else None
            key = (direction, m.get_type(), seq)
            n = self.seen.get(key, 0)
            self.seen[key] = n + 1
            d = bool(self.drop(direction, m, n))
            self.log.append((direction, m.get_type(), seq, d, data))
            if d:
                self.dropped.append(key)
                drop = True
        return drop

    def run(self):
        import select

        while not self._halt.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for s in ready:
                data, addr = s.recvfrom(65535)
                if s is self.front:
                    self.client = addr
                    if not self._decide("up", data):
                        self.back.sendto(data, self.vehicle)
                elif self.client is not None:
                    if not self._decide("down", data):
                        self.front.sendto(data, self.client)

    def close(self):
        self._halt.set()
        self.join(2)
        self.front.close()
        self.back.close()


class ScriptedVehicle(PeerThread):
    """A pymavlink vehicle on udpin:127.0.0.1:<port> that heartbeats and answers a
    mission upload by ``on_count(conn, msg)`` / ``on_item(conn, msg)`` (for the NACK
    and silent-vehicle cases MAVSDK cannot produce)."""

    def __init__(self, on_count=None, on_item=None):
        super().__init__(daemon=True)
        from pymavlink import mavutil

        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:{LOOPBACK}:{self.port}", source_system=1,
                                               source_component=1, dialect="common")
        self.on_count, self.on_item = on_count, on_item
        self.stop = threading.Event()
        self.received: list = []

    @property
    def url(self) -> str:
        return f"udpout:{LOOPBACK}:{self.port}"

    def run(self):
        next_hb = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_hb and self.conn.clients:  # once an uploader has written to us
                self.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, 0, 0,
                                             mavlink2.MAV_STATE_STANDBY)
                next_hb = now + 0.2
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            self.received.append(msg)
            if msg.get_type() == "MISSION_COUNT" and self.on_count:
                self.on_count(self.conn, msg)
            elif msg.get_type() == "MISSION_ITEM_INT" and self.on_item:
                self.on_item(self.conn, msg)

    def close(self):
        self.stop.set()
        self.join(2)
        self.conn.close()
