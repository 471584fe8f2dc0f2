"""GPX tracks with times (GPX 1.0/1.1), read by gpxpy.

Every ``trkpt`` of every track and segment with a ``time`` is a position sample (GPX
times are UTC; a time without a zone is taken as UTC, as the GPX schema says). A GPX
track has no attitude: the heading is the course over ground, the direction of travel
between consecutive points (geodesic azimuth; steps under 0.5 m, i.e. hovering, give
none and the heading holds). The altitude above launch is ``ele`` minus the first
point's ``ele``: the track is taken to start at the launch point (noted in the report);
without ``ele`` the track has no altitude. A GPX file has no camera events.
"""
from __future__ import annotations

from datetime import timezone

import numpy as np

from ...errors import InvalidParameter
from .track import Track

#: the most ``xmlns`` a GPX file may contain (real ones declare a handful of extension namespaces)
MAX_XMLNS = 64


def looks_like_gpx(data: bytes) -> bool:
    head = data[:512].lstrip(b"\xef\xbb\xbf \t\r\n").lower()
    return head.startswith(b"<?xml") and b"<gpx" in data[:4096].lower() or head.startswith(b"<gpx")


def check_xml(data: bytes) -> None:
    """Refuse, in linear time and before any regex sees the text, a GPX file that is not well-formed XML
    (expat, C), declares a DTD (no GPX needs one: entities are how XXE and billion-laughs files work), or
    names more than :data:`MAX_XMLNS` namespaces (gpxpy's namespace regex runs once per ``xmlns``, over the
    rest of the file)."""
    from xml.parsers import expat

    def no_dtd(*_args):
        raise InvalidParameter("log", "GPX corrupt: it declares a DTD (<!DOCTYPE ...>), which no GPX file needs; "
                                      "refused")

    parser = expat.ParserCreate()
    parser.StartDoctypeDeclHandler = no_dtd
    parser.EntityDeclHandler = no_dtd
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise InvalidParameter("log", f"GPX corrupt or truncated: not well-formed XML "
                                      f"({expat.errors.messages[exc.code]}, line {exc.lineno}, column "
                                      f"{exc.offset})") from None
    n = data.count(b"xmlns")
    if n > MAX_XMLNS:
        raise InvalidParameter("log", f"GPX has 'xmlns' {n} times, more than the {MAX_XMLNS} namespaces any GPX "
                                      "file declares; refused")


def read_gpx(data: bytes, sha256: str) -> Track:
    import gpxpy

    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InvalidParameter("log", "GPX corrupt: the file is not UTF-8 text") from None
    check_xml(data)
    try:
        doc = gpxpy.parse(text)
    except Exception as exc:  # gpxpy raises GPXXMLSyntaxException, GPXException, ...
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise InvalidParameter("log", f"GPX corrupt or truncated: {reason}") from None
    t, lat, lon, ele = [], [], [], []
    untimed = 0
    for trk in doc.tracks:
        for seg in trk.segments:
            for p in seg.points:
                if p.time is None:
                    untimed += 1
                    continue
                when = p.time if p.time.tzinfo is not None else p.time.replace(tzinfo=timezone.utc)
                t.append(when.timestamp())
                lat.append(p.latitude)
                lon.append(p.longitude)
                ele.append(np.nan if p.elevation is None else p.elevation)
    counts = {"trkpt": len(t) + untimed, "trkpt_without_time": untimed, "trk": len(doc.tracks),
              "wpt": len(doc.waypoints), "rtept": sum(len(r.points) for r in doc.routes)}
    if not t:
        if untimed:
            raise InvalidParameter("log", f"GPX has no times: none of its {untimed} track points has a <time>")
        raise InvalidParameter("log", "GPX has no position: no track points (<trkpt>) "
                                      + ("(it has waypoints or a route, which are a plan, not a flight)"
                                         if counts["wpt"] or counts["rtept"] else ""))
    t, lat, lon, ele = (np.asarray(v, np.float64) for v in (t, lat, lon, ele))
    order = np.argsort(t, kind="stable")
    t, lat, lon, ele = t[order], lat[order], lon[order], ele[order]
    notes = []
    alt = None
    alt_source = ""
    if np.any(np.isfinite(ele)):
        first = ele[np.isfinite(ele)][0]
        alt = ele - first
        alt_source = "GPX ele - the first point's ele (the track is taken to start at the launch point)"
    if untimed:
        notes.append(f"{untimed} track points without a time were skipped")
    return Track.build(t_utc=t, lat_deg=lat, lon_deg=lon, alt_m=alt, format="gpx", sha256=sha256,
                       message_counts=counts, time_source="GPX trkpt time (UTC)", alt_source=alt_source, notes=notes)
