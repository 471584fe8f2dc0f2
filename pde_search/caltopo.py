"""CalTopo / SARTopo exchange: a map's GeoJSON export in, a sortie's GeoJSON out.

**In** (:func:`read_caltopo`, :func:`plan_request`): the GeoJSON that CalTopo writes for a
map (Export > GeoJSON): an RFC 7946 FeatureCollection whose features carry CalTopo's
``properties.class`` ("Assignment" for search segments, "Shape" for drawn lines and
polygons, "Marker" for markers, "Clue", "AppTrack"/"LiveTrack" for recorded tracks,
"Folder" without geometry), ``title`` and ``description``; an Assignment adds ``number``,
``letter``, ``resourceType``, ``status`` and the qualitative ``responsivePOD``,
``unresponsivePOD``, ``cluePOD``.

- Segments: every Polygon / MultiPolygon feature (but recorded tracks), and the
  LineString / MultiLineString features of class Assignment (a segment along a trail).
  Each keeps its title, assignment number (letter + number), and its POA / POD where the
  file has them: a numeric ``poa`` / ``pod`` property (any case; 0..1, or a percentage
  when above 1) and CalTopo's qualitative PODs as written. They are reported (and can be
  scored afterwards: :func:`sortie_geojson`). The polygon segments with a POA become the
  request's prior of regions (``prior.regions``, docs/model.md section 11; :func:`prior_regions`):
  the planner then plans for where the search manager thinks the person is.
- The last known position: the marker titled LKP, PLS, IPP, LSP, "last known" or "last
  seen" (the only marker, when just one is untitled so); the UAV start: a marker titled
  launch, takeoff, UAV, drone, UAS, LZ, ICP, CP or base (else the last known position).
- The search area: the bounding box of the segment polygons (grown to take in the last
  known position and the start, which the planner needs inside it), grown by
  ``MARGIN_M`` on each side, as ``search_area`` {center, width_m, height_m}.

Refused, naming the member (:class:`CalTopoInvalid`, a 422 in the API): not a
FeatureCollection, a ``crs`` other than WGS84 longitude/latitude (RFC 7946 has no ``crs``;
a legacy one must name CRS84 / EPSG:4326), coordinates that are not degrees (a projected
file), no polygon, no last known position or several candidates.

**Out** (:func:`sortie_geojson`): the sortie as a GeoJSON that CalTopo imports (Import >
GeoJSON), in CalTopo's own property names (``class`` "Shape", ``title``, ``description``,
``stroke``, ``stroke-width``, ``stroke-opacity``, ``fill``, ``fill-opacity``): the track
(the plan's predicted flown track, or the photo positions of flown looks) as a line, the
camera coverage (the union of the footprints) as polygons, and each segment (the map's,
or the plan's search area) with the POD the sortie achieved in its description: the
probability of detecting a subject who stays anywhere in the segment with equal
probability, 1 - prod(1 - P_D) over the footprints that cover each point, averaged over
the segment (points every ~0.5 m or finer than 1/20000 of its area; a line segment: along
the line), and the share of the segment seen at least once.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidParameter

#: a legacy GeoJSON ``crs`` that names WGS84 longitude/latitude
WGS84_CRS = {"urn:ogc:def:crs:ogc:1.3:crs84", "urn:ogc:def:crs:ogc::crs84", "crs84", "ogc:crs84", "epsg:4326",
             "urn:ogc:def:crs:epsg::4326", "urn:ogc:def:crs:epsg:6.6:4326", "http://www.opengis.net/def/crs/ogc/1.3/crs84",
             "http://www.opengis.net/def/crs/epsg/0/4326", "wgs84"}
LKP_TITLE = re.compile(r"\b(LKP|PLS|IPP|LSP|last[\s_-]*known|last[\s_-]*seen|point[\s_-]*last[\s_-]*seen)\b", re.I)
LAUNCH_TITLE = re.compile(r"\b(launch|take[\s_-]?off|uav|uas|suas|drone|lz|icp|cp|base)\b", re.I)
TRACK_CLASSES = {"apptrack", "livetrack", "track"}
POLYGONS = ("Polygon", "MultiPolygon")
LINES = ("LineString", "MultiLineString")
#: the search area is the segments' bounding box grown by this on each side (m)
MARGIN_M = 1.0
MEDIA_TYPE = "application/geo+json"
#: at most this many sample points per segment for its POD
MAX_SAMPLES = 20000
#: the finest sample spacing (m)
MIN_SPACING_M = 0.5


class CalTopoInvalid(InvalidParameter):
    """A CalTopo file that cannot be planned: ``loc`` the path of the member in the file."""

    def __init__(self, loc: tuple, message: str):
        self.loc = tuple(loc)
        super().__init__(_dotted(("caltopo",) + self.loc), message)


def _dotted(loc) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + str(p))
    return out


@dataclass
class Segment:
    """A search segment of the map: ``feature`` its index in the file's features."""

    feature: int
    title: str
    geometry: dict
    cls: str | None = None
    number: str | None = None  # CalTopo's assignment number
    letter: str | None = None  # and letter
    poa: float | None = None
    pod: float | None = None
    pods: dict = field(default_factory=dict)  # CalTopo's qualitative PODs, as written
    area_m2: float | None = None
    length_m: float | None = None

    def to_dict(self) -> dict:
        return {"feature": self.feature, "title": self.title, "class": self.cls, "number": self.number,
                "letter": self.letter, "geometry_type": self.geometry["type"], "poa": self.poa, "pod": self.pod,
                "pods": self.pods, "area_m2": self.area_m2, "length_m": self.length_m}


@dataclass
class Marker:
    feature: int
    title: str
    lat: float
    lon: float

    def to_dict(self) -> dict:
        return {"feature": self.feature, "title": self.title, "lat": self.lat, "lon": self.lon}


@dataclass
class CalTopoMap:
    title: str | None
    segments: list[Segment]
    last_known: Marker
    launch: Marker | None
    bbox: tuple[float, float, float, float]  # of the segment polygons: min_lon, min_lat, max_lon, max_lat
    notes: list[str] = field(default_factory=list)

    def report(self) -> dict:
        return {"title": self.title, "segments": [s.to_dict() for s in self.segments],
                "last_known": self.last_known.to_dict(), "launch": self.launch.to_dict() if self.launch else None,
                "segments_bbox": list(self.bbox), "notes": list(self.notes)}


# ----------------------------------------------------------------------------- in
def _positions(coords, depth: int, loc: tuple):
    """Every position of a GeoJSON coordinates array nested ``depth`` deep, checked as lon/lat degrees."""
    if depth == 0:
        if not isinstance(coords, list) or len(coords) < 2:
            raise CalTopoInvalid(loc, f"a position must be [longitude, latitude], got {str(coords)[:60]}")
        lon, lat = coords[0], coords[1]
        for v in (lon, lat):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CalTopoInvalid(loc, f"a position must be two finite numbers, got {str(coords)[:60]}")
        if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
            raise CalTopoInvalid(loc, f"({lon}, {lat}) is not a longitude/latitude in degrees: the file looks "
                                      "projected (metres); export WGS84 GeoJSON from CalTopo")
        yield float(lon), float(lat)
        return
    if not isinstance(coords, list) or not coords:
        raise CalTopoInvalid(loc, "must be a non-empty array of coordinates")
    for c in coords:
        yield from _positions(c, depth - 1, loc)


_DEPTH = {"Point": 0, "LineString": 1, "MultiPoint": 1, "Polygon": 2, "MultiLineString": 2, "MultiPolygon": 3}


def _number(v) -> float | None:
    if isinstance(v, str):
        try:
            v = float(v.strip().rstrip("%"))
        except ValueError:
            return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        return None
    v = float(v)
    return v / 100.0 if 1.0 < v <= 100.0 else (v if v <= 1.0 else None)


def _prop(props: dict, name: str):
    for k, v in props.items():
        if isinstance(k, str) and k.lower() == name:
            return v
    return None


def _check_crs(doc: dict) -> None:
    crs = doc.get("crs")
    if crs is None:
        return
    name = None
    if isinstance(crs, dict):
        props = crs.get("properties") or {}
        name = props.get("name") or props.get("code") or props.get("href")
        if crs.get("type") == "EPSG" and props.get("code") is not None:
            name = f"EPSG:{props['code']}"
    if not isinstance(name, (str, int)) or str(name).strip().lower() not in WGS84_CRS:
        raise CalTopoInvalid(("crs",), f"must be WGS84 longitude/latitude (RFC 7946; CRS84 or EPSG:4326), got "
                                       f"{json.dumps(crs)[:120]}: export the map from CalTopo as GeoJSON, which "
                                       "writes WGS84")


def read_caltopo(data) -> CalTopoMap:
    """The segments, markers and area of a CalTopo GeoJSON export (dict, or its JSON text / bytes)."""
    if isinstance(data, (bytes, bytearray, str)):
        try:
            data = json.loads(data)
        except (ValueError, UnicodeDecodeError) as exc:
            raise CalTopoInvalid((), f"is not JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        got = data.get("type") if isinstance(data, dict) else type(data).__name__
        raise CalTopoInvalid(("type",), f"must be a GeoJSON FeatureCollection (CalTopo: Export > GeoJSON), got {got!r}")
    _check_crs(data)
    features = data.get("features")
    if not isinstance(features, list):
        raise CalTopoInvalid(("features",), "must be an array of GeoJSON features")
    segments: list[Segment] = []
    markers: list[tuple[Marker, str | None]] = []
    bounds = []
    notes: list[str] = []
    for i, f in enumerate(features):
        if not isinstance(f, dict):
            raise CalTopoInvalid(("features", i), "must be a GeoJSON Feature object")
        geom = f.get("geometry")
        props: dict = f["properties"] if isinstance(f.get("properties"), dict) else {}
        if geom is None:  # CalTopo folders, operational periods
            continue
        if not isinstance(geom, dict) or geom.get("type") not in _DEPTH:
            raise CalTopoInvalid(("features", i, "geometry"), "must be a GeoJSON geometry (Point, LineString, "
                                                              "Polygon, or their Multi- forms)")
        gtype = geom["type"]
        loc = ("features", i, "geometry", "coordinates")
        pts = list(_positions(geom.get("coordinates"), _DEPTH[gtype], loc))
        cls = props.get("class") if isinstance(props.get("class"), str) else None
        title = str(props.get("title") or props.get("name") or "").strip()
        if gtype in ("Point", "MultiPoint"):
            if gtype == "Point":
                markers.append((Marker(i, title, pts[0][1], pts[0][0]), cls))
            continue
        if cls and cls.lower() in TRACK_CLASSES:
            continue
        if gtype in LINES and (cls or "").lower() != "assignment":
            continue
        if gtype in POLYGONS:
            for ring in ([geom["coordinates"]] if gtype == "Polygon" else geom["coordinates"]):
                for r in ring:
                    if not isinstance(r, list) or len(r) < 4:
                        raise CalTopoInvalid(loc, "a polygon ring needs at least 4 positions (closed)")
        letter, number = (str(props[k]).strip() if props.get(k) not in (None, "") else None
                          for k in ("letter", "number"))
        label = " ".join(v for v in (letter, number) if v) or None
        if gtype in POLYGONS and not _shape(geom).is_valid:
            notes.append(f"segment {title or i!r} (feature {i}) is not a valid polygon (it crosses itself); "
                         "its POD is scored on its repaired outline")
        seg = Segment(feature=i, title=title or (label and f"Assignment {label}") or f"segment {len(segments) + 1}",
                      geometry=geom, cls=cls, number=number, letter=letter, poa=_number(_prop(props, "poa")),
                      pod=_number(_prop(props, "pod")),
                      pods={k: props[k] for k in ("responsivePOD", "unresponsivePOD", "cluePOD") if props.get(k)})
        segments.append(seg)
        if gtype in POLYGONS:
            lons, lats = zip(*pts)
            bounds.append((min(lons), min(lats), max(lons), max(lats)))
    if not bounds:
        raise CalTopoInvalid(("features",), "has no polygon: draw the search segments (or the search area) as "
                                            "polygons in CalTopo and export the map again")
    bbox = (min(b[0] for b in bounds), min(b[1] for b in bounds), max(b[2] for b in bounds),
            max(b[3] for b in bounds))
    last_known = _pick(markers, LKP_TITLE, "the last known position", required=True)
    assert last_known is not None  # (required: _pick raised otherwise)
    launch = _pick([m for m in markers if m[0] is not last_known], LAUNCH_TITLE, "the UAV launch point",
                   required=False)
    _measure(segments, bbox)
    map_title = data["title"] if isinstance(data.get("title"), str) else None
    return CalTopoMap(title=map_title, segments=segments, last_known=last_known, launch=launch, bbox=bbox, notes=notes)


def _pick(markers, pattern, what: str, required: bool) -> Marker | None:
    named = [m for m, _cls in markers if pattern.search(m.title or "")]
    if len(named) > 1:
        raise CalTopoInvalid(("features", named[1].feature), f"{what}: markers {named[0].title!r} (feature "
                                                             f"{named[0].feature}) and {named[1].title!r} (feature "
                                                             f"{named[1].feature}) both look like it; keep one")
    if named:
        return named[0]
    if not required:
        return None
    plain = [m for m, cls in markers if (cls or "Marker").lower() == "marker"]
    if len(plain) == 1:
        return plain[0]
    if not plain:
        raise CalTopoInvalid(("features",), f"has no marker for {what}: add a marker titled LKP (or PLS / IPP) "
                                            "in CalTopo")
    raise CalTopoInvalid(("features",), f"has {len(plain)} markers and none titled LKP, PLS or IPP: title the "
                                        f"marker of {what} 'LKP'")


def _local_frame(bbox):
    from .geo import LocalFrame

    return LocalFrame.from_bbox(*bbox)[0] if bbox[0] < bbox[2] and bbox[1] < bbox[3] else \
        LocalFrame((bbox[1] + bbox[3]) / 2, (bbox[0] + bbox[2]) / 2, (0.0, 0.0))


def _flat(coords, depth: int):
    """GeoJSON coordinates with every position cut to [lon, lat] (CalTopo may add elevation and time)."""
    return [float(coords[0]), float(coords[1])] if depth == 0 else [_flat(c, depth - 1) for c in coords]


def _shape(geom: dict):
    from shapely.geometry import shape

    return shape({"type": geom["type"], "coordinates": _flat(geom["coordinates"], _DEPTH[geom["type"]])})


def _to_local(geom: dict, frame):
    """The shapely geometry of a lon/lat GeoJSON geometry in ``frame``'s metres."""
    import shapely

    def tf(coords):
        x, y = frame.to_xy(coords[:, 0], coords[:, 1])
        return np.column_stack([np.asarray(x, float), np.asarray(y, float)])

    return shapely.transform(_shape(geom), tf)


def _measure(segments: list[Segment], bbox) -> None:
    frame = _local_frame(bbox)
    for s in segments:
        g = _to_local(s.geometry, frame)
        if s.geometry["type"] in POLYGONS:
            s.area_m2 = round(float(g.buffer(0).area if not g.is_valid else g.area), 1)
        else:
            s.length_m = round(float(g.length), 1)


def plan_request(m: CalTopoMap, *, start: tuple[float, float] | None = None, name: str | None = None) -> dict:
    """The body of ``POST /plans`` for the map: last known position, UAV start, search area; ``start``
    (lat, lon) overrides the map's launch marker. Everything else takes the request's defaults."""
    from .geo import LocalFrame

    lkp = (m.last_known.lat, m.last_known.lon)
    if start is None:
        if m.launch is not None:
            start = (m.launch.lat, m.launch.lon)
        else:
            start = lkp
            m.notes.append("no launch marker (titled launch, takeoff, UAV, LZ, ICP...): the UAV starts at the last "
                           "known position")
    min_lon, min_lat, max_lon, max_lat = m.bbox
    for what, (lat, lon) in (("the last known position", lkp), ("the UAV start", start)):
        if not (min_lon <= lon <= max_lon and min_lat <= lat <= max_lat):
            m.notes.append(f"{what} ({lat:.6f}, {lon:.6f}) lies outside the segments: the search area is grown "
                           "to take it in")
            min_lon, max_lon = min(min_lon, lon), max(max_lon, lon)
            min_lat, max_lat = min(min_lat, lat), max(max_lat, lat)
    clat, clon = (min_lat + max_lat) / 2.0, (min_lon + max_lon) / 2.0
    if min_lon < max_lon and min_lat < max_lat:
        _frame, w, h = LocalFrame.from_bbox(min_lon, min_lat, max_lon, max_lat)
    else:
        w = h = 0.0
    req: dict = {
        "name": name or m.title or "CalTopo map: " + ", ".join(s.title for s in m.segments[:4])
        + (" ..." if len(m.segments) > 4 else ""),
        "last_known": {"lat": lkp[0], "lon": lkp[1]},
        "search_area": {"center": {"lat": clat, "lon": clon}, "width_m": math.ceil(w + 2 * MARGIN_M),
                        "height_m": math.ceil(h + 2 * MARGIN_M)},
        "uav": {"start": {"lat": start[0], "lon": start[1]}},
    }
    req["name"] = req["name"][:200]
    regions = prior_regions(m)
    if regions is not None:
        req["prior"] = {"regions": regions}
    return req


def prior_regions(m: CalTopoMap) -> dict | None:
    """``prior.regions`` of the request (a FeatureCollection of Polygon features with ``properties.poa`` and
    ``name``) from the map's polygon segments that have a POA; None when none has. Segments without a POA
    are not regions: their share is the mass outside every region, 1 - sum POA. Noted in ``m.notes``: POAs
    that sum above 1 (scaled to sum to 1, as a consensus of percentages that overshoots is meant), holes
    (left out: a region is its outer ring), a MultiPolygon (one region per part, the POA shared by area)
    and line segments with a POA (not regions: a line has no area)."""
    import shapely
    from shapely.geometry import shape

    parts: list[tuple[str, list, float]] = []  # (name, outer ring, poa)
    for s in m.segments:
        if s.poa is None:
            continue
        kind = s.geometry.get("type")
        if kind not in ("Polygon", "MultiPolygon"):
            m.notes.append(f"segment {s.title!r} has a POA but is a line: not a region of the prior")
            continue
        polys = [s.geometry["coordinates"]] if kind == "Polygon" else list(s.geometry["coordinates"])
        if any(len(p) > 1 for p in polys):
            m.notes.append(f"segment {s.title!r} has holes: its region is the outer ring")
        areas = [shapely.area(shape({"type": "Polygon", "coordinates": [p[0]]})) for p in polys]
        total = sum(areas) or 1.0
        if len(polys) > 1:
            m.notes.append(f"segment {s.title!r} is a MultiPolygon: {len(polys)} regions sharing its POA by area")
        for k, (p, a) in enumerate(zip(polys, areas)):
            name = s.title if len(polys) == 1 else f"{s.title} ({k + 1})"
            parts.append((name, [list(c[:2]) for c in p[0]], s.poa * a / total))
    if not parts:
        return None
    total_poa = sum(poa for _, _, poa in parts)
    if total_poa > 1.0 + 1e-9:
        m.notes.append(f"the segments' POAs sum to {total_poa:.3f}: scaled to sum to 1")
        parts = [(n, ring, poa / total_poa) for n, ring, poa in parts]
    return {"type": "FeatureCollection",
            "features": [{"type": "Feature", "properties": {"name": n, "poa": round(float(poa), 12)},
                          "geometry": {"type": "Polygon", "coordinates": [ring]}} for n, ring, poa in parts]}


# ---------------------------------------------------------------------------- out
def _samples(g, is_line: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sample points (x, y) of a segment in metres: a grid inside a polygon, points along a line."""
    import shapely

    if is_line:
        length = g.length
        if length <= 0:
            c = g.representative_point()
            return np.array([c.x]), np.array([c.y])
        step = max(length / MAX_SAMPLES, MIN_SPACING_M / 2)
        d = np.arange(step / 2, length, step)
        pts = [g.interpolate(float(v)) for v in d]
        return np.array([p.x for p in pts]), np.array([p.y for p in pts])
    if not g.is_valid:
        g = g.buffer(0)
    area = g.area
    if area <= 0:
        c = g.representative_point()
        return np.array([c.x]), np.array([c.y])
    step = max(math.sqrt(area / MAX_SAMPLES), MIN_SPACING_M)
    x0, y0, x1, y1 = g.bounds
    xs, ys = np.meshgrid(np.arange(x0 + step / 2, x1, step), np.arange(y0 + step / 2, y1, step))
    xs, ys = xs.ravel(), ys.ravel()
    inside = shapely.contains_xy(g, xs, ys)
    if not inside.any():
        c = g.representative_point()
        return np.array([c.x]), np.array([c.y])
    return xs[inside], ys[inside]


def _miss(xs: np.ndarray, ys: np.ndarray, looks) -> np.ndarray:
    """prod over the looks of (1 - P_D) where the point lies in the look's footprint (closed, the
    evaluators' rule: every edge cross product >= 0 on the counter-clockwise polygon)."""
    miss = np.ones(xs.shape)
    for i in range(len(looks)):
        poly = looks.polygon(i)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        sel = np.nonzero((xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1]))[0]
        if not sel.size:
            continue
        px, py = xs[sel], ys[sel]
        inside = np.ones(sel.size, bool)
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            inside &= (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0]) >= 0.0
        miss[sel[inside]] *= 1.0 - float(looks.p_d[i])
    return miss


def segment_pod(geom: dict, frame, looks) -> dict:
    """POD and coverage of ``looks`` (local metres of ``frame``) over a lon/lat segment geometry."""
    g = _to_local(geom, frame)
    xs, ys = _samples(g, geom["type"] in LINES)
    miss = _miss(xs, ys, looks)
    return {"pod": float(np.mean(1.0 - miss)), "coverage": float(np.mean(miss < 1.0)), "samples": int(xs.size)}


def _ll(frame, xs, ys) -> list[list[float]]:
    lon, lat = frame.to_lonlat(np.asarray(xs, float), np.asarray(ys, float))
    return [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]


def _shape_feature(geometry: dict, title: str, description: str, *, stroke: str, width: int = 2,
                   fill: str | None = None, fill_opacity: float = 0.0, **extra) -> dict:
    props = {"class": "Shape", "title": title, "description": description, "stroke": stroke,
             "stroke-opacity": 1, "stroke-width": width}
    if geometry["type"] in POLYGONS:
        props.update({"fill": fill or stroke, "fill-opacity": fill_opacity})
    props.update(extra)
    return {"type": "Feature", "geometry": geometry, "properties": props}


def _pod_colour(pod: float) -> str:
    return "#00A000" if pod >= 0.5 else "#E0A000" if pod >= 0.2 else "#E00000"


def sortie_geojson(doc: dict, segments: list[Segment] | None = None, *, looks=None, label: str | None = None) -> dict:
    """The sortie of the plan ``doc`` as a GeoJSON that CalTopo imports. ``looks``: the looks flown
    (:class:`pde_search.model.looks.Looks` in the plan's frame) instead of the plan's predicted ones;
    ``segments``: the map's (:func:`read_caltopo`), else the plan's search area is the one segment."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from .geo import LocalFrame
    from .search.geojson import predicted_looks, predicted_track

    plan = doc.get("plan") if isinstance(doc, dict) else None
    if not isinstance(plan, dict) or not isinstance(plan.get("frame"), dict) or "problem" not in plan:
        raise InvalidParameter("plan", "must be a plan GeoJSON (with plan.frame and plan.problem)")
    if "fleet" in plan:
        raise InvalidParameter("plan", "is a fleet plan: take one vehicle's document "
                                       "(GET /plans/{id}/vehicles/{i}/...)")
    frame = LocalFrame.from_dict(plan["frame"])
    flown = looks is not None
    if looks is None:
        looks = predicted_looks(doc)
    label = label or "pde-search sortie"
    j = plan.get("detection_probability")
    features = []
    if flown:
        order = np.argsort(looks.t_s, kind="stable")
        track = _ll(frame, looks.x_m[order], looks.y_m[order])
        what = f"flown: through the {len(looks)} photo positions"
    else:
        track = [c[:2] for c in predicted_track(doc)]
        what = "planned: the trajectory the flight model predicts"
    if len(track) >= 2:
        duration = (plan.get("mission") or {}).get("duration_s")
        features.append(_shape_feature(
            {"type": "LineString", "coordinates": track}, f"{label}: UAV track", f"UAV track ({what}); "
            + (f"mission {duration:.0f} s; " if isinstance(duration, (int, float)) else "")
            + f"{len(looks)} photos" + (f"; planned J {j:.4f}" if isinstance(j, (int, float)) else ""),
            stroke="#FF0000", width=3))
    polys = [Polygon(looks.polygon(i)) for i in range(len(looks))]
    if polys:
        cover = unary_union(polys).simplify(0.05)
        parts = list(getattr(cover, "geoms", [cover]))
        area = sum(p.area for p in parts)
        for n, p in enumerate(parts, start=1):
            rings = [_ll(frame, *np.asarray(p.exterior.coords).T)] + [_ll(frame, *np.asarray(r.coords).T)
                                                                     for r in p.interiors]
            features.append(_shape_feature(
                {"type": "Polygon", "coordinates": rings},
                f"{label}: camera coverage" + (f" {n}/{len(parts)}" if len(parts) > 1 else ""),
                f"ground seen by the UAV camera in this sortie ({what}): {area:.0f} m2 in all", stroke="#FF00FF",
                width=1, fill_opacity=0.15))
    if segments is None:
        area_feature = next((f for f in doc.get("features", [])
                             if ((f or {}).get("properties") or {}).get("kind") == "search_area"), None)
        if area_feature is None:
            raise InvalidParameter("plan.features", "has no search_area feature")
        segments = [Segment(feature=-1, title="search area", geometry=area_feature["geometry"])]
    for s in segments:
        r = segment_pod(s.geometry, frame, looks)
        desc = (f"POD of this UAV sortie {100 * r['pod']:.1f} % (a subject anywhere in the segment, staying put; "
                f"{what}); seen at least once: {100 * r['coverage']:.1f} % of the segment")
        if s.number or s.letter:
            desc += "; assignment " + " ".join(v for v in (s.letter, s.number) if v)
        if s.poa is not None:
            desc += f"; POA (map) {100 * s.poa:.1f} %, POA x POD {100 * s.poa * r['pod']:.2f} %"
        features.append(_shape_feature(
            s.geometry, f"{s.title}: UAV POD {100 * r['pod']:.0f} %",
            desc, stroke=_pod_colour(r["pod"]), width=2, fill_opacity=0.0,
            pod=round(r["pod"], 6), coverage=round(r["coverage"], 6), segment=s.title, number=s.number,
            letter=s.letter))
    return {"type": "FeatureCollection", "features": features}


def render_caltopo(doc: dict, *, segments=None, looks=None, **_ignored) -> str:
    """:func:`sortie_geojson` as JSON text; ``segments`` a :class:`CalTopoMap`, its segments, or a map's GeoJSON."""
    if isinstance(segments, CalTopoMap):
        segments = segments.segments
    elif isinstance(segments, (dict, str, bytes, bytearray)):
        segments = read_caltopo(segments).segments
    return json.dumps(sortie_geojson(doc, segments, looks=looks), allow_nan=False) + "\n"
