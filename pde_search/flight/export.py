"""Files ground stations and mapping tools open, rendered from a plan GeoJSON dict.

``render(doc, fmt, autopilot=..., **mission_options) -> (content, media_type)``:

- ``plan``: QGroundControl plan JSON (fileType "Plan", version 1; mission version 2
  with plannedHomePosition and SimpleItems only; geoFence version 2 with the search
  area (grown by the fence margin) as one inclusion polygon; an empty rallyPoints
  block at version 2, which importers require). Items are
  :func:`pde_search.flight.mission.build_mission` without ArduPilot's seq-0 home item
  (a .plan carries home in plannedHomePosition).
- ``waypoints``: Mission Planner text (``QGC WPL 110``; row 0 the home position = the
  UAV start; 12 tab-separated columns: index, current, frame, command, param1..4,
  lat, lon, alt, autocontinue). For ArduPilot the rows are exactly the mission items
  (its item 0 is home); for PX4 a home row is put in front of them.
- ``gpx``: GPX 1.1: one ``wpt`` per mission waypoint (the start and the legs' ends),
  the mission route as ``rte``, and as ``trk`` the trajectory the flight model predicts
  (the plan's ``flown_track``; the route when the plan has none). GPX times are
  absolute, a plan has only relative times, so ``time`` is omitted; the planned time
  (s after the start of the first leg), speed and altitude above launch are in each
  point's ``desc``. No ``ele`` (that would be above sea level).
- ``kml``: KML 2.2: the route as a LineString (altitude relative to ground), the
  predicted flown track, a Point per waypoint, the camera footprints of the looks and
  the search area as polygons, the last known position.
- ``wpml``: DJI WPML mission, a KMZ (bytes) for DJI Pilot 2 (:mod:`pde_search.flight.wpml`);
  ``litchi``: Litchi mission CSV (:mod:`pde_search.flight.litchi`); ``caltopo``: the sortie as
  a GeoJSON for CalTopo / SARTopo (:mod:`pde_search.caltopo`). docs/drones.md.

Both mission files use the frame numbers ground stations write in their files:
MAV_FRAME_GLOBAL_RELATIVE_ALT (3) for the items that the MAVLink upload sends in
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6), and MAV_FRAME_GLOBAL (0) for home (wire: 5);
lat/lon are written as degE7 / 1e7 so that they read back to the same degE7 integers.
NaN parameters are ``null`` in the .plan (QGroundControl's convention) and ``NaN`` in
the .waypoints text.
"""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

from ..errors import InvalidParameter
from .mission import (
    FIRMWARE_TYPE,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_INT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MissionItem,
    MissionSpec,
    build_mission,
    degE7,
    mission_spec,
)

#: options that shape the mission files (see :func:`render`); drone: the DJI model (wpml);
#: segments: a CalTopo map's segments to score (caltopo); looks: flown looks (caltopo)
MISSION_OPTIONS = ("rtl", "takeoff", "fence_margin_m", "drone", "segments", "looks")

FORMATS = ("plan", "waypoints", "gpx", "kml", "wpml", "litchi", "caltopo")
MEDIA_TYPES = {
    "plan": "application/json",
    "waypoints": "text/plain; charset=utf-8",
    "gpx": "application/gpx+xml",
    "kml": "application/vnd.google-earth.kml+xml",
    "wpml": "application/vnd.google-earth.kmz",
    "litchi": "text/csv; charset=utf-8",
    "caltopo": "application/geo+json",
}
#: file name suffix of each format
EXTENSIONS = {"plan": ".plan", "waypoints": ".waypoints", "gpx": ".gpx", "kml": ".kml", "wpml": ".kmz",
              "litchi": ".litchi.csv", "caltopo": ".caltopo.json"}
#: the formats whose content is bytes (a zip), not text
BINARY_FORMATS = ("wpml",)

#: wire frame (MISSION_ITEM_INT) -> frame number written in ground-station files
FILE_FRAME = {MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 3, MAV_FRAME_GLOBAL_INT: 0}
MAV_TYPE_QUADROTOR = 2
GPX_NS = "http://www.topografix.com/GPX/1/1"
KML_NS = "http://www.opengis.net/kml/2.2"


def _generator(doc: dict) -> str:
    return str(((doc.get("plan") or {}).get("generator")) or "pde-search")


def _file_frame(item: MissionItem) -> int:
    return FILE_FRAME.get(item.frame, item.frame)


def _spec(doc: dict, options: dict) -> MissionSpec:
    return mission_spec(doc, **({"fence_margin_m": options["fence_margin_m"]} if "fence_margin_m" in options else {}))


def _mission_items(doc: dict, autopilot: str, options: dict, spec: MissionSpec) -> list[MissionItem]:
    return build_mission(doc, autopilot=autopilot, rtl=options.get("rtl", True),
                         takeoff=options.get("takeoff", True), spec=spec)


def _split_home(items: list[MissionItem], autopilot: str) -> list[MissionItem]:
    """Items without ArduPilot's home (seq 0)."""
    if autopilot == "ardupilot":
        assert items[0].command == MAV_CMD_NAV_WAYPOINT and items[0].frame == MAV_FRAME_GLOBAL_INT
        return items[1:]
    return items


# ----------------------------------------------------------------- QGC .plan
def _json_param(v: float):
    return None if math.isnan(v) else v


def render_qgc_plan(doc: dict, autopilot: str = "px4", **options) -> str:
    spec = _spec(doc, options)
    items = _split_home(_mission_items(doc, autopilot, options, spec), autopilot)
    lat, lon = spec.waypoints[0].lat, spec.waypoints[0].lon
    speed = spec.speeds[0]
    fence = []
    if spec.fence:
        fence = [{"inclusion": True, "polygon": [[degE7(a) / 1e7, degE7(b) / 1e7] for a, b in spec.fence],
                  "version": 1}]
    out_items = []
    for n, it in enumerate(items, start=1):
        params = it.params()
        if it.has_position:  # degrees exactly as the degE7 integers say
            params[4], params[5] = it.x / 1e7, it.y / 1e7
        else:
            params[4], params[5] = it.x, it.y
        out_items.append({
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": n,
            "frame": _file_frame(it),
            "params": [_json_param(float(p)) for p in params],
            "type": "SimpleItem",
        })
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": _generator(doc),
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPE[autopilot],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "cruiseSpeed": speed,
            "hoverSpeed": speed,
            "plannedHomePosition": [degE7(lat) / 1e7, degE7(lon) / 1e7, 0],
            "items": out_items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": fence},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


# -------------------------------------------------------- Mission Planner text
def _fmt(v: float) -> str:
    if math.isnan(v):
        return "NaN"
    return f"{v:.8f}"


def render_waypoints(doc: dict, autopilot: str = "px4", **options) -> str:
    spec = _spec(doc, options)
    items = _mission_items(doc, autopilot, options, spec)
    if autopilot == "px4":  # row 0 is always home in a Mission Planner file
        lat, lon = spec.waypoints[0].lat, spec.waypoints[0].lon
        home = MissionItem(seq=0, frame=MAV_FRAME_GLOBAL_INT, command=MAV_CMD_NAV_WAYPOINT, current=1,
                           autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                           x=degE7(lat), y=degE7(lon), z=0.0)
        items = [home] + items
    lines = ["QGC WPL 110"]
    for i, it in enumerate(items):
        p = it.params()
        cols = [str(i), "1" if i == 0 else "0", str(_file_frame(it)), str(it.command)]
        cols += [_fmt(p[0]), _fmt(p[1]), _fmt(p[2]), _fmt(p[3])]
        if it.has_position:
            cols += [f"{it.x / 1e7:.8f}", f"{it.y / 1e7:.8f}"]
        else:
            cols += [_fmt(float(it.x)), _fmt(float(it.y))]
        cols += [_fmt(it.z), str(it.autocontinue)]
        lines.append("\t".join(cols))
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- GPX / KML
def _features(doc: dict, kind: str) -> list[dict]:
    return [f for f in doc.get("features", []) if ((f or {}).get("properties") or {}).get("kind") == kind]


def _point_label(index: int) -> str:
    return "Start" if index == 0 else f"WP {index}"


def _point_desc(w, speed: float | None = None) -> str:
    if w.index == 0:
        return f"UAV start, {w.altitude_m:g} m above launch"
    text = f"waypoint {w.index}, reached at t={w.t_s:g} s, leg heading {w.heading_deg:.1f} deg"
    if speed is not None:
        text += f", leg speed {speed:g} m/s"
    if w.hold_s:
        text += f", hold {w.hold_s:g} s"
    if w.yaw is not None:
        text += f", yaw to {w.yaw.heading_deg:.1f} deg"
    return text + f", {w.altitude_m:g} m above launch"


def _flown_track(doc: dict) -> list[list[float]] | None:
    """[lon, lat] of the predicted flown trajectory (feature kind ``flown_track``), if any."""
    for f in _features(doc, "flown_track"):
        coords = (f.get("geometry") or {}).get("coordinates")
        if isinstance(coords, list) and len(coords) >= 2:
            return coords
    return None


def _deg(v: float) -> str:
    return f"{v:.9f}"


def render_gpx(doc: dict, autopilot: str = "px4", **options) -> str:
    spec = _spec(doc, options)
    wps = spec.waypoints
    speeds = [None] + list(spec.speeds)
    ET.register_namespace("", GPX_NS)
    q = lambda tag: f"{{{GPX_NS}}}{tag}"  # noqa: E731
    gpx = ET.Element(q("gpx"), {"version": "1.1", "creator": _generator(doc)})
    meta = ET.SubElement(gpx, q("metadata"))
    ET.SubElement(meta, q("name")).text = "pde-search plan"
    plan = doc.get("plan") or {}
    pd = plan.get("detection_probability")
    ET.SubElement(meta, q("desc")).text = (
        f"{len(wps) - 1} waypoints, camera every {spec.camera_interval_s:g} s, algorithm "
        f"{plan.get('algorithm', '?')}, seed {plan.get('seed', '?')}"
        + (f", cumulative detection probability {pd:.4f}" if isinstance(pd, (int, float)) else "")
        + "; times are seconds after the start of the first leg (GPX times are absolute, so none are given)"
    )

    def fill(el, w, speed):
        ET.SubElement(el, q("name")).text = _point_label(w.index)
        ET.SubElement(el, q("desc")).text = _point_desc(w, speed)
        ET.SubElement(el, q("type")).text = "start" if w.index == 0 else "waypoint"

    for w, v in zip(wps, speeds):
        fill(ET.SubElement(gpx, q("wpt"), {"lat": _deg(w.lat), "lon": _deg(w.lon)}), w, v)
    rte = ET.SubElement(gpx, q("rte"))
    ET.SubElement(rte, q("name")).text = "mission route"
    for w, v in zip(wps, speeds):
        fill(ET.SubElement(rte, q("rtept"), {"lat": _deg(w.lat), "lon": _deg(w.lon)}), w, v)
    trk = ET.SubElement(gpx, q("trk"))
    track = _flown_track(doc)
    ET.SubElement(trk, q("name")).text = "predicted flown track" if track else "mission route"
    seg = ET.SubElement(trk, q("trkseg"))
    for lon, lat, *_ in (track or [[w.lon, w.lat] for w in wps]):
        ET.SubElement(seg, q("trkpt"), {"lat": _deg(lat), "lon": _deg(lon)})
    ET.indent(gpx)
    return ET.tostring(gpx, encoding="unicode", xml_declaration=True) + "\n"


def _kml_coords(ring, alt: float | None = None) -> str:
    if alt is None:
        return " ".join(f"{_deg(lon)},{_deg(lat)}" for lon, lat, *_ in ring)
    return " ".join(f"{_deg(lon)},{_deg(lat)},{alt:g}" for lon, lat, *_ in ring)


def render_kml(doc: dict, autopilot: str = "px4", **options) -> str:
    spec = _spec(doc, options)
    wps = spec.waypoints
    speeds = [None] + list(spec.speeds)
    ET.register_namespace("", KML_NS)
    q = lambda tag: f"{{{KML_NS}}}{tag}"  # noqa: E731
    kml = ET.Element(q("kml"))
    d = ET.SubElement(kml, q("Document"))
    ET.SubElement(d, q("name")).text = "pde-search plan"
    for sid, color, width, fill in (("path", "ff0000ff", "3", None), ("flown", "ffff8000", "2", None),
                                     ("footprint", "ff00ffff", "1", "4000ffff"), ("area", "ffffffff", "2", "00000000")):
        st = ET.SubElement(d, q("Style"), {"id": sid})
        ls = ET.SubElement(st, q("LineStyle"))
        ET.SubElement(ls, q("color")).text = color
        ET.SubElement(ls, q("width")).text = width
        if fill:
            ET.SubElement(ET.SubElement(st, q("PolyStyle")), q("color")).text = fill

    alt = wps[0].altitude_m
    pm = ET.SubElement(d, q("Placemark"), {"id": "path"})
    ET.SubElement(pm, q("name")).text = "mission route"
    ET.SubElement(pm, q("styleUrl")).text = "#path"
    ls = ET.SubElement(pm, q("LineString"))
    ET.SubElement(ls, q("altitudeMode")).text = "relativeToGround"
    ET.SubElement(ls, q("coordinates")).text = _kml_coords([(w.lon, w.lat) for w in wps], alt)
    track = _flown_track(doc)
    if track:
        pm = ET.SubElement(d, q("Placemark"), {"id": "flown_track"})
        ET.SubElement(pm, q("name")).text = "predicted flown track"
        ET.SubElement(pm, q("styleUrl")).text = "#flown"
        ls = ET.SubElement(pm, q("LineString"))
        ET.SubElement(ls, q("altitudeMode")).text = "relativeToGround"
        ET.SubElement(ls, q("coordinates")).text = _kml_coords(track, alt)

    folder = ET.SubElement(d, q("Folder"))
    ET.SubElement(folder, q("name")).text = "waypoints"
    for w, v in zip(wps, speeds):
        pm = ET.SubElement(folder, q("Placemark"), {"id": f"wp{w.index}"})
        ET.SubElement(pm, q("name")).text = _point_label(w.index)
        ET.SubElement(pm, q("description")).text = _point_desc(w, v)
        pt = ET.SubElement(pm, q("Point"))
        ET.SubElement(pt, q("altitudeMode")).text = "relativeToGround"
        ET.SubElement(pt, q("coordinates")).text = _kml_coords([(w.lon, w.lat)], alt)

    def polygon(parent, name, ring, style, pid):
        pm = ET.SubElement(parent, q("Placemark"), {"id": pid})
        ET.SubElement(pm, q("name")).text = name
        ET.SubElement(pm, q("styleUrl")).text = style
        pg = ET.SubElement(pm, q("Polygon"))
        ET.SubElement(pg, q("altitudeMode")).text = "clampToGround"
        lr = ET.SubElement(ET.SubElement(pg, q("outerBoundaryIs")), q("LinearRing"))
        ET.SubElement(lr, q("coordinates")).text = _kml_coords(ring)

    fps = _features(doc, "footprint")
    if fps:
        folder = ET.SubElement(d, q("Folder"))
        ET.SubElement(folder, q("name")).text = "camera footprints"
        for f in fps:
            k = f["properties"].get("look")
            polygon(folder, f"footprint {k}", f["geometry"]["coordinates"][0], "#footprint", f"fp{k}")
    for f in _features(doc, "search_area"):
        polygon(d, "search area", f["geometry"]["coordinates"][0], "#area", "search_area")
    for f in _features(doc, "last_known_position"):
        pm = ET.SubElement(d, q("Placemark"), {"id": "last_known_position"})
        ET.SubElement(pm, q("name")).text = "last known position"
        sigma = f["properties"].get("sigma_m")
        if sigma is not None:
            ET.SubElement(pm, q("description")).text = f"sigma {sigma:g} m"
        lon, lat = f["geometry"]["coordinates"][:2]
        ET.SubElement(ET.SubElement(pm, q("Point")), q("coordinates")).text = _kml_coords([(lon, lat)])
    ET.indent(kml)
    return ET.tostring(kml, encoding="unicode", xml_declaration=True) + "\n"


def render_wpml(doc: dict, autopilot: str = "px4", **options) -> bytes:
    from .wpml import DEFAULT_DRONE, render_kmz

    return render_kmz(doc, options.get("drone") or DEFAULT_DRONE, rtl=options.get("rtl", True))


def render_litchi_csv(doc: dict, autopilot: str = "px4", **options) -> str:
    from .litchi import render_litchi

    return render_litchi(doc)


def render_caltopo_json(doc: dict, autopilot: str = "px4", **options) -> str:
    from ..caltopo import render_caltopo

    return render_caltopo(doc, segments=options.get("segments"), looks=options.get("looks"))


_RENDERERS = {"plan": render_qgc_plan, "waypoints": render_waypoints, "gpx": render_gpx, "kml": render_kml,
              "wpml": render_wpml, "litchi": render_litchi_csv, "caltopo": render_caltopo_json}


def render(doc: dict, fmt: str, *, autopilot: str = "px4", **mission_options) -> tuple[str | bytes, str]:
    """(content, media_type) of the plan ``doc`` in ``fmt`` (plan | waypoints | gpx | kml | wpml |
    litchi | caltopo); content is bytes for wpml (a KMZ), text otherwise.

    mission_options: ``rtl`` and ``takeoff`` (see :func:`pde_search.flight.mission.build_mission`)
    shape the two mission files (``rtl`` also the WPML finish action); ``fence_margin_m`` the
    .plan's geofence; ``drone`` the DJI model of the WPML file (:data:`pde_search.flight.wpml.DRONES`);
    ``segments`` (a CalTopo map's, :func:`pde_search.caltopo.read_caltopo`) and ``looks`` (flown
    looks) the CalTopo sortie file. Speeds, holds and yaw come from the plan itself: what the
    plan's flown numbers were predicted for.
    """
    if fmt not in _RENDERERS:
        raise InvalidParameter("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if autopilot not in FIRMWARE_TYPE:
        raise InvalidParameter("autopilot", f"must be one of px4, ardupilot, got {autopilot!r}")
    unknown = set(mission_options) - set(MISSION_OPTIONS)
    if unknown:
        raise InvalidParameter(sorted(unknown)[0], "unknown mission option")
    if fmt in ("gpx", "kml"):  # same validation for every format
        build_mission(doc, autopilot=autopilot, spec=_spec(doc, mission_options))
    return _RENDERERS[fmt](doc, autopilot, **mission_options), MEDIA_TYPES[fmt]
