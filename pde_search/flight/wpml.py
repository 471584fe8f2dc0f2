"""DJI WPML mission (KMZ) of a plan, for DJI Pilot 2 (Matrice 30 / 30T, Mavic 3 Enterprise series).

``render_kmz(doc, drone="m30t", rtl=True) -> bytes``: a zip holding ``wpmz/template.kml``
(the route as DJI Pilot 2 shows and edits it), ``wpmz/waylines.wpml`` (the route as the
aircraft executes it) and an empty ``wpmz/res/``, in DJI's Waypoint Markup Language 1.0.2
(KML 2.2 with the ``wpml`` namespace ``http://www.dji.com/wpmz/1.0.2``).

What is written (the waypoints are :func:`pde_search.flight.drone_route.drone_route`'s):

- ``missionConfig``: ``flyToWaylineMode`` safely (climb to ``takeOffSecurityHeight`` = the
  plan's altitude above the take-off point, at least 1.2 m, then fly to waypoint 0, the plan's start),
  ``finishAction`` goHome (``rtl``; noAction otherwise: hover at the last waypoint),
  ``exitOnRCLost`` executeLostAction with ``executeRCLostAction`` goBack (return home when
  the remote controller's link is lost), ``globalTransitionalSpeed`` the first leg's speed,
  ``droneInfo`` / ``payloadInfo`` the enum values of the chosen model (:data:`DRONES`).
- heights: ``relativeToStartPoint`` (template ``heightMode``, waylines
  ``executeHeightMode``): the plan's altitude above launch, as in the MAVLink missions.
- per waypoint: ``waypointSpeed`` = the ground speed of the leg that leaves it (the last
  waypoint: the last leg's); ``waypointHeadingParam`` ``followWayline`` (face the direction
  of travel: the plan's camera heading along every leg), or ``fixed`` for a moving leg with
  a yaw (the heading the rotation set is held); ``waypointHeadingAngle`` carries the
  segment's bearing (-180..180, north 0, clockwise); ``waypointTurnMode``
  toPointAndStopWithDiscontinuityCurvature (straight legs, a stop at every waypoint, as
  the autopilots fly the plan's legs).
- actions: waypoint 0 turns the gimbal to the plan's pitch (``gimbalRotate``,
  absoluteAngle, pitch = tilt from nadir - 90) and carries the photo timer, an action
  group from waypoint 0 to the last waypoint triggered ``multipleTiming`` every
  ``dt_s`` with ``takePhoto``: the plan's camera, a photo every dt from the start of the
  first leg. A hover leg becomes ``rotateYaw`` (its yaw, in its direction) then ``hover``
  (its hold, s) at the waypoint where the aircraft is (``reachPoint``); a moving leg's
  hold a ``hover`` where it ends. The template also sets ``gimbalPitchMode``
  usePointSetting with the same ``gimbalPitchAngle`` on every waypoint.

The drone models' enum values (DJI Cloud API, "Product Supported" / droneEnumValue,
payloadEnumValue): see :data:`DRONES`; the lenses photographed are the wide camera, and
the thermal one too on the T models.
"""
from __future__ import annotations

import io
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass

from ..errors import InvalidParameter
from .drone_route import DroneRoute, DroneWaypoint, Hover, Rotate, drone_route, heading_pm180
from .mission import MissionSpec, mission_spec

WPML_VERSION = "1.0.2"
WPML_NS = f"http://www.dji.com/wpmz/{WPML_VERSION}"
KML_NS = "http://www.opengis.net/kml/2.2"
MEDIA_TYPE = "application/vnd.google-earth.kmz"
#: fastest waypoint speed of DJI's waypoint missions on these models (m/s)
MAX_SPEED_MPS = 15.0
#: lowest takeOffSecurityHeight DJI takes (m): a plan flown lower climbs to this first
MIN_SAFE_HEIGHT_M = 1.2
#: zip entries, as DJI Pilot 2 writes them
TEMPLATE = "wpmz/template.kml"
WAYLINES = "wpmz/waylines.wpml"
RESOURCES = "wpmz/res/"
TURN_MODE = "toPointAndStopWithDiscontinuityCurvature"
#: the date of every zip entry: the same plan gives the same file (but for createTime)
ZIP_DATE = (2020, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class DroneModel:
    key: str
    name: str
    drone_enum: int
    drone_sub_enum: int
    payload_enum: int
    lenses: str  # payloadLensIndex of takePhoto


#: the models DJI Pilot 2 flies WPML missions with, by the names the API and CLI take
DRONES: dict[str, DroneModel] = {m.key: m for m in (
    DroneModel("m30", "DJI Matrice 30", 67, 0, 52, "wide"),
    DroneModel("m30t", "DJI Matrice 30T", 67, 1, 53, "wide,ir"),
    DroneModel("m3e", "DJI Mavic 3 Enterprise (M3E)", 77, 0, 66, "wide"),
    DroneModel("m3t", "DJI Mavic 3 Thermal (M3T)", 77, 1, 67, "wide,ir"),
    DroneModel("m3m", "DJI Mavic 3 Multispectral (M3M)", 77, 2, 68, "visable"),
)}
DEFAULT_DRONE = "m30t"


def drone_model(name: str) -> DroneModel:
    model = DRONES.get(name) if isinstance(name, str) else None
    if model is None:
        raise InvalidParameter("drone", f"must be one of {', '.join(DRONES)} (DJI WPML drone models: "
                                        + "; ".join(f"{k} {m.name}" for k, m in DRONES.items()) + f"), got {name!r}")
    return model


def _num(v: float) -> str:
    """The shortest text that reads back to the same float (whole numbers without '.0')."""
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


class _Writer:
    def __init__(self):
        ET.register_namespace("wpml", WPML_NS)

    @staticmethod
    def kml(tag: str) -> str:
        return f"{{{KML_NS}}}{tag}"

    @staticmethod
    def w(tag: str) -> str:
        return f"{{{WPML_NS}}}{tag}"

    def sub(self, parent, tag: str, text=None):
        el = ET.SubElement(parent, self.w(tag))
        if text is not None:
            el.text = text if isinstance(text, str) else _num(text)
        return el

    def many(self, parent, pairs):
        for tag, text in pairs:
            self.sub(parent, tag, text)


def _mission_config(x: _Writer, parent, route: DroneRoute, model: DroneModel, rtl: bool) -> None:
    mc = x.sub(parent, "missionConfig")
    x.many(mc, (("flyToWaylineMode", "safely"), ("finishAction", "goHome" if rtl else "noAction"),
                ("exitOnRCLost", "executeLostAction"), ("executeRCLostAction", "goBack"),
                ("takeOffSecurityHeight", min(max(route.altitude_m, MIN_SAFE_HEIGHT_M), 1500.0)),
                ("globalTransitionalSpeed", route.waypoints[0].speed_mps)))
    di = x.sub(mc, "droneInfo")
    x.many(di, (("droneEnumValue", model.drone_enum), ("droneSubEnumValue", model.drone_sub_enum)))
    pi = x.sub(mc, "payloadInfo")
    x.many(pi, (("payloadEnumValue", model.payload_enum), ("payloadPositionIndex", 0)))


def _heading_param(x: _Writer, parent, wp: DroneWaypoint, waylines: bool) -> None:
    hp = x.sub(parent, "waypointHeadingParam")
    x.many(hp, (("waypointHeadingMode", wp.heading_mode), ("waypointHeadingAngle", heading_pm180(wp.heading_deg)),
                ("waypointPoiPoint", "0.000000,0.000000,0.000000")))
    if waylines:
        x.sub(hp, "waypointHeadingAngleEnable", 0)
    x.sub(hp, "waypointHeadingPathMode", "followBadArc")
    if waylines:
        x.sub(hp, "waypointHeadingPoiIndex", 0)


def _turn_param(x: _Writer, parent) -> None:
    tp = x.sub(parent, "waypointTurnParam")
    x.many(tp, (("waypointTurnMode", TURN_MODE), ("waypointTurnDampingDist", 0)))


def _action(x: _Writer, group, action_id: int, func: str, params) -> None:
    a = x.sub(group, "action")
    x.sub(a, "actionId", action_id)
    x.sub(a, "actionActuatorFunc", func)
    x.many(x.sub(a, "actionActuatorFuncParam"), params)


def _group(x: _Writer, parent, group_id: int, start: int, end: int, trigger: str, param=None):
    g = x.sub(parent, "actionGroup")
    x.many(g, (("actionGroupId", group_id), ("actionGroupStartIndex", start), ("actionGroupEndIndex", end),
               ("actionGroupMode", "sequence")))
    t = x.sub(g, "actionTrigger")
    x.sub(t, "actionTriggerType", trigger)
    if param is not None:
        x.sub(t, "actionTriggerParam", param)
    return g


def _gimbal(pitch: float):
    return (("gimbalHeadingYawBase", "north"), ("gimbalRotateMode", "absoluteAngle"),
            ("gimbalPitchRotateEnable", 1), ("gimbalPitchRotateAngle", pitch),
            ("gimbalRollRotateEnable", 0), ("gimbalRollRotateAngle", 0),
            ("gimbalYawRotateEnable", 0), ("gimbalYawRotateAngle", 0),
            ("gimbalRotateTimeEnable", 0), ("gimbalRotateTime", 0), ("payloadPositionIndex", 0))


def _actions(x: _Writer, placemark, i: int, wp: DroneWaypoint, route: DroneRoute, model: DroneModel,
             ids: list[int]) -> None:
    arrival = []
    if i == 0:
        arrival.append(("gimbalRotate", _gimbal(route.gimbal_pitch_deg)))
    for act in wp.actions:
        if isinstance(act, Rotate):
            arrival.append(("rotateYaw", (("aircraftHeading", heading_pm180(act.heading_deg)),
                                          ("aircraftPathMode", "clockwise" if act.clockwise else "counterClockwise"))))
        elif isinstance(act, Hover):
            arrival.append(("hover", (("hoverTime", act.seconds),)))
    if arrival:
        g = _group(x, placemark, ids[0], i, i, "reachPoint")
        ids[0] += 1
        for n, (func, params) in enumerate(arrival):
            _action(x, g, n, func, params)
    if i == 0:  # the camera timer: from the start of the first leg to the last waypoint
        g = _group(x, placemark, ids[0], 0, len(route.waypoints) - 1, "multipleTiming", route.camera_interval_s)
        ids[0] += 1
        _action(x, g, 0, "takePhoto", (("payloadPositionIndex", 0), ("fileSuffix", "pde-search"),
                                       ("useGlobalPayloadLensIndex", 0), ("payloadLensIndex", model.lenses)))


def _point(x: _Writer, placemark, wp: DroneWaypoint) -> None:
    pt = ET.SubElement(placemark, x.kml("Point"))
    ET.SubElement(pt, x.kml("coordinates")).text = f"{_num(wp.lon)},{_num(wp.lat)}"


def _serialise(root) -> bytes:
    ET.indent(root)
    text = ET.tostring(root, encoding="unicode", default_namespace=KML_NS)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n").encode("utf-8")


def render_template(route: DroneRoute, model: DroneModel, *, rtl: bool = True, created_ms: int) -> bytes:
    x = _Writer()
    kml = ET.Element(x.kml("kml"))
    d = ET.SubElement(kml, x.kml("Document"))
    x.many(d, (("author", "pde-search"), ("createTime", created_ms), ("updateTime", created_ms)))
    _mission_config(x, d, route, model, rtl)
    f = ET.SubElement(d, x.kml("Folder"))
    x.many(f, (("templateType", "waypoint"), ("templateId", 0)))
    cs = x.sub(f, "waylineCoordinateSysParam")
    x.many(cs, (("coordinateMode", "WGS84"), ("heightMode", "relativeToStartPoint"), ("positioningType", "GPS")))
    x.many(f, (("autoFlightSpeed", route.waypoints[0].speed_mps), ("globalHeight", route.altitude_m),
               ("caliFlightEnable", 0), ("gimbalPitchMode", "usePointSetting")))
    gh = x.sub(f, "globalWaypointHeadingParam")
    x.many(gh, (("waypointHeadingMode", "followWayline"), ("waypointHeadingAngle", 0),
                ("waypointPoiPoint", "0.000000,0.000000,0.000000"), ("waypointHeadingPathMode", "followBadArc")))
    x.many(f, (("globalWaypointTurnMode", TURN_MODE), ("globalUseStraightLine", 1)))
    ids = [0]
    for i, wp in enumerate(route.waypoints):
        pm = ET.SubElement(f, x.kml("Placemark"))
        _point(x, pm, wp)
        x.many(pm, (("index", i), ("ellipsoidHeight", wp.altitude_m), ("height", wp.altitude_m),
                    ("useGlobalHeight", 0), ("useGlobalSpeed", 0), ("waypointSpeed", wp.speed_mps),
                    ("useGlobalHeadingParam", 0)))
        _heading_param(x, pm, wp, waylines=False)
        x.sub(pm, "useGlobalTurnParam", 0)
        _turn_param(x, pm)
        x.many(pm, (("useStraightLine", 1), ("gimbalPitchAngle", route.gimbal_pitch_deg)))
        _actions(x, pm, i, wp, route, model, ids)
    return _serialise(kml)


def render_waylines(route: DroneRoute, model: DroneModel, *, rtl: bool = True) -> bytes:
    x = _Writer()
    kml = ET.Element(x.kml("kml"))
    d = ET.SubElement(kml, x.kml("Document"))
    _mission_config(x, d, route, model, rtl)
    f = ET.SubElement(d, x.kml("Folder"))
    x.many(f, (("templateId", 0), ("executeHeightMode", "relativeToStartPoint"), ("waylineId", 0),
               ("distance", round(route.distance_m, 3)), ("duration", round(route.duration_s, 3)),
               ("autoFlightSpeed", route.waypoints[0].speed_mps)))
    ids = [0]
    for i, wp in enumerate(route.waypoints):
        pm = ET.SubElement(f, x.kml("Placemark"))
        _point(x, pm, wp)
        x.many(pm, (("index", i), ("executeHeight", wp.altitude_m), ("waypointSpeed", wp.speed_mps)))
        _heading_param(x, pm, wp, waylines=True)
        _turn_param(x, pm)
        x.sub(pm, "useStraightLine", 1)
        _actions(x, pm, i, wp, route, model, ids)
    return _serialise(kml)


def wpml_route(doc: dict, spec: MissionSpec | None = None) -> DroneRoute:
    spec = spec if spec is not None else mission_spec(doc)
    return drone_route(doc, spec, max_speed_mps=MAX_SPEED_MPS, who="DJI waypoint missions")


def render_kmz(doc: dict, drone: str = DEFAULT_DRONE, *, rtl: bool = True, created_ms: int | None = None,
               spec: MissionSpec | None = None) -> bytes:
    """The KMZ of the plan ``doc`` for the DJI model ``drone`` (a key of :data:`DRONES`)."""
    model = drone_model(drone)
    route = wpml_route(doc, spec)
    created = int(time.time() * 1000) if created_ms is None else int(created_ms)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in ((TEMPLATE, render_template(route, model, rtl=rtl, created_ms=created)),
                           (WAYLINES, render_waylines(route, model, rtl=rtl)), (RESOURCES, b"")):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_STORED if name.endswith("/") else zipfile.ZIP_DEFLATED
            info.external_attr = (0o40755 << 16 | 0x10) if name.endswith("/") else (0o644 << 16)
            z.writestr(info, data)
    return buf.getvalue()
