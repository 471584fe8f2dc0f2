"""Upload a mission to a vehicle over MAVLink 2 with pymavlink (the mission protocol).

``upload_mission(items, connection)``: open ``connection`` (a pymavlink connection
string such as ``udpin:127.0.0.1:14551`` or ``udpout:10.0.0.2:14550``), wait for the
vehicle's HEARTBEAT (sending our own GCS heartbeat once a second, so that a vehicle
that listens learns our address), send MISSION_COUNT, answer every
MISSION_REQUEST_INT -- and the deprecated MISSION_REQUEST, also with MISSION_ITEM_INT
-- re-sending on duplicate requests, and finish on MISSION_ACK. Everything runs under
one overall deadline (``timeout_s``).

Retries (the protocol's, for lossy links): MISSION_COUNT is re-sent while no request
arrives; if the vehicle falls silent mid-transfer the last item is re-sent, and after
a few silent retries (a vehicle such as MAVSDK abandons a transfer after ~2.5 s
without telling us) the transfer is restarted with MISSION_COUNT.

Errors: :class:`VehicleNotResponding` (no heartbeat, no request or no ACK before the
deadline; the service maps it to 504) and :class:`MissionRejected` (a MISSION_ACK with
a result other than MAV_MISSION_ACCEPTED, named e.g. ``MAV_MISSION_UNSUPPORTED_FRAME``;
502). The connection is always closed.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: MAVLink 2 framing

from pymavlink import mavutil  # noqa: E402

from .mission import MissionItem  # noqa: E402

DIALECT = "common"
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
#: seconds without a mission message from the vehicle before we re-send what we sent last
RETRY_S = 1.0
#: silent periods mid-transfer before the transfer restarts from MISSION_COUNT (3 s: longer
#: than MAVSDK's ~2.5 s before it abandons a transfer)
RESTART_AFTER = 3


class UploadError(Exception):
    """Base class of upload failures."""


class VehicleNotResponding(UploadError):
    """No heartbeat, no mission request or no ACK before the deadline."""


class MissionRejected(UploadError):
    """The vehicle answered with a MISSION_ACK that is not MAV_MISSION_ACCEPTED."""

    def __init__(self, reason: str, code: int | None = None):
        super().__init__(f"vehicle rejected the mission: {reason}")
        self.reason = reason
        self.code = code


@dataclass
class UploadReport:
    connection: str
    count: int
    vehicle_system: int
    vehicle_component: int
    autopilot: int  # MAV_AUTOPILOT from the vehicle's heartbeat
    vehicle_type: int  # MAV_TYPE
    result: str = "MAV_MISSION_ACCEPTED"
    items_sent: int = 0  # MISSION_ITEM_INT messages sent, re-sends included
    resent: int = 0  # items sent again (duplicate requests or our retries)
    count_sent: int = 0  # MISSION_COUNT messages sent
    elapsed_s: float = 0.0
    requests: list[int] = field(default_factory=list, repr=False)  # every requested seq, in order

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d.pop("requests")
        return d


def _mission_result_name(code: int) -> str:
    entry = mavutil.mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {code}"


def _validate(items: list[MissionItem]) -> None:
    if not items:
        raise ValueError("empty mission")
    for i, it in enumerate(items):
        if it.seq != i:
            raise ValueError(f"item {i} has seq {it.seq}: items must be numbered 0..n-1 in order")
        if it.mission_type != items[0].mission_type:
            raise ValueError(f"item {i} is of mission type {it.mission_type}, item 0 of {items[0].mission_type}: "
                             "one upload carries one mission type")


def upload_mission(items: list[MissionItem], connection: str, *, timeout_s: float = 30.0,
                   heartbeat_timeout_s: float = 10.0, source_system: int = GCS_SYSTEM_ID,
                   source_component: int = GCS_COMPONENT_ID, target_system: int | None = None,
                   dialect: str = DIALECT) -> UploadReport:
    """Upload ``items`` (seq 0..n-1, all of one mission type: the mission, or the geofence
    with MAV_MISSION_TYPE_FENCE) over ``connection``; returns an :class:`UploadReport`.

    timeout_s: overall deadline for everything; heartbeat_timeout_s: the part of it
    allowed for the first vehicle heartbeat. target_system: only talk to this system
    id (default: the first vehicle whose heartbeat arrives).
    """
    _validate(items)
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    hb_deadline = min(deadline, t0 + heartbeat_timeout_s)
    conn = mavutil.mavlink_connection(connection, source_system=source_system,
                                      source_component=source_component, dialect=dialect,
                                      autoreconnect=False)
    try:
        mav = conn.mav
        mavlink = mavutil.mavlink

        def send_heartbeat():
            mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)

        # 1. the vehicle's heartbeat
        hb = None
        next_hb = 0.0
        while hb is None:
            now = time.monotonic()
            if now >= hb_deadline:
                raise VehicleNotResponding(
                    f"no heartbeat from a vehicle on {connection} within {hb_deadline - t0:.1f} s")
            if now >= next_hb:
                send_heartbeat()
                next_hb = now + 1.0
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(0.2, hb_deadline - now))
            if msg is None:
                continue
            sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                continue
            if sysid == source_system and compid == source_component:
                continue
            if target_system is not None and sysid != target_system:
                continue
            hb = msg
        tsys, tcomp = hb.get_srcSystem(), hb.get_srcComponent()
        report = UploadReport(connection=connection, count=len(items), vehicle_system=tsys,
                              vehicle_component=tcomp, autopilot=int(hb.autopilot), vehicle_type=int(hb.type))

        # 2. the transfer
        n = len(items)
        mission_type = items[0].mission_type
        sent_once: set[int] = set()
        last_sent: int | None = None  # None: MISSION_COUNT was the last thing we sent
        silent = 0

        def send_count():
            nonlocal last_sent
            mav.mission_count_send(tsys, tcomp, n, mission_type)
            report.count_sent += 1
            last_sent = None

        def send_item(seq: int):
            nonlocal last_sent
            it = items[seq]
            mav.mission_item_int_send(tsys, tcomp, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                      it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                                      it.mission_type)
            report.items_sent += 1
            if seq in sent_once:
                report.resent += 1
            sent_once.add(seq)
            last_sent = seq

        send_count()
        last_activity = time.monotonic()
        next_hb = last_activity + 1.0
        wanted = ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"]
        while True:
            now = time.monotonic()
            if now >= deadline:
                if not report.requests:
                    raise VehicleNotResponding(
                        f"vehicle {tsys}/{tcomp} sent no MISSION_REQUEST within {timeout_s:.1f} s")
                raise VehicleNotResponding(
                    f"mission transfer to vehicle {tsys}/{tcomp} did not finish within {timeout_s:.1f} s "
                    f"({len(sent_once)}/{n} items sent, no MISSION_ACK)")
            if now >= next_hb:
                send_heartbeat()
                next_hb = now + 1.0
            if now - last_activity >= RETRY_S:  # the vehicle fell silent
                silent += 1
                last_activity = now
                if last_sent is None or silent >= RESTART_AFTER:
                    send_count()  # (re)start the transfer
                    silent = 0
                else:
                    send_item(last_sent)  # our last item (or the vehicle's ACK) may have been lost
            msg = conn.recv_match(type=wanted, blocking=True,
                                  timeout=max(0.01, min(RETRY_S, deadline - now, next_hb - now)))
            if msg is None:
                continue
            if msg.get_srcSystem() != tsys or msg.target_system not in (source_system, 0):
                continue
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            last_activity = time.monotonic()
            silent = 0
            kind = msg.get_type()
            if kind == "MISSION_ACK":
                if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                    if len(sent_once) < n:
                        continue  # a stale ACK from an earlier transfer
                    report.result = _mission_result_name(msg.type)
                    report.elapsed_s = time.monotonic() - t0
                    return report
                raise MissionRejected(_mission_result_name(msg.type), int(msg.type))
            seq = int(msg.seq)
            if not 0 <= seq < n:
                continue  # not ours to answer; the vehicle will time out or NACK
            report.requests.append(seq)
            send_item(seq)
    finally:
        conn.close()
