"""CalTopo / SARTopo exchange: a hand-written CalTopo map export (tests/data/caltopo_three_segments.json:
three Assignments, an LKP and a launch marker, a folder, a recorded track and a road line) becomes a
plan request that plans without editing; the sortie goes back as a GeoJSON read by the geojson
package and shapely, with each segment's POD checked against an independent Monte Carlo estimate."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import geojson
import numpy as np
import pytest
from shapely.geometry import Point, shape

from pde_search import cli
from pde_search.caltopo import CalTopoInvalid, plan_request, read_caltopo, sortie_geojson
from pde_search.errors import InvalidParameter
from pde_search.flight.export import render
from pde_search.geo import LocalFrame

MAP = Path(__file__).parent / "data" / "caltopo_three_segments.json"


@pytest.fixture(scope="module")
def caltopo() -> dict:
    return json.loads(MAP.read_text())


@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> dict:
    """``pde-search plan --caltopo MAP.json``: the map planned as it is (a small budget)."""
    out = tmp_path_factory.mktemp("caltopo") / "plan.geojson"
    assert cli.main(["plan", "--caltopo", str(MAP), "--population", "16", "--iterations", "2", "--seed", "3",
                     "--quiet", "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_the_map_is_read(caltopo):
    m = read_caltopo(caltopo)
    assert [(s.title, s.letter, s.number, s.cls, s.geometry["type"]) for s in m.segments] == [
        ("A 101", "A", "101", "Assignment", "Polygon"), ("A 102", "A", "102", "Assignment", "Polygon"),
        ("B 201", "B", "201", "Assignment", "Polygon")]  # not the folder, the team's track or the road
    assert [s.poa for s in m.segments] == [0.35, 0.45, 0.2]
    assert m.segments[0].pods == {"responsivePOD": "HIGH", "unresponsivePOD": "MEDIUM", "cluePOD": "LOW"}
    assert all(11900 < s.area_m2 < 12100 for s in m.segments)  # 100 m x 120 m each
    lkp = next(f for f in caltopo["features"] if (f["properties"] or {}).get("title") == "LKP")
    launch = next(f for f in caltopo["features"] if (f["properties"] or {}).get("title") == "UAV launch")
    assert (m.last_known.lon, m.last_known.lat) == tuple(lkp["geometry"]["coordinates"])
    assert (m.launch.lon, m.launch.lat) == tuple(launch["geometry"]["coordinates"])
    rings = [c for f in caltopo["features"] if (f["geometry"] or {}).get("type") == "Polygon"
             for c in f["geometry"]["coordinates"][0]]
    assert m.bbox == (min(c[0] for c in rings), min(c[1] for c in rings), max(c[0] for c in rings),
                      max(c[1] for c in rings))
    assert read_caltopo(MAP.read_bytes()).report() == m.report()  # the file's bytes, as the API gets them


def test_the_request_covers_every_segment_and_names_the_points(caltopo):
    m = read_caltopo(caltopo)
    req = plan_request(m)
    job = cli.job_from_request(req)  # the service's own validation
    assert req["last_known"] == {"lat": m.last_known.lat, "lon": m.last_known.lon}
    assert req["uav"]["start"] == {"lat": m.launch.lat, "lon": m.launch.lon}
    w, h = job.problem.width_m, job.problem.height_m
    assert (w, h) == (req["search_area"]["width_m"], req["search_area"]["height_m"]) == (302, 122)
    for f in caltopo["features"]:
        if (f["geometry"] or {}).get("type") == "Polygon":
            for lon, lat in f["geometry"]["coordinates"][0]:
                x, y = job.frame.to_xy(lon, lat)
                assert 0 <= x <= w and 0 <= y <= h
    # a start given by the team, outside the segments: the area grows to take it in, and says so
    m2 = read_caltopo(caltopo)
    lon, lat = LocalFrame(m2.last_known.lat, m2.last_known.lon, (0.0, 0.0)).to_lonlat(0.0, 150.0)
    req2 = plan_request(m2, start=(float(lat), float(lon)))
    assert req2["search_area"]["height_m"] > 122 and any("grown" in n for n in m2.notes)
    cli.job_from_request(req2)


def test_the_segments_poa_is_the_prior_of_regions(caltopo, planned):
    """Issue 25/23: the map's POAs become prior.regions; the plan reports each segment's POD and posterior POA."""
    m = read_caltopo(caltopo)
    req = plan_request(m)
    feats = req["prior"]["regions"]["features"]
    assert [(f["properties"]["name"], f["properties"]["poa"]) for f in feats] == [
        ("A 101", 0.35), ("A 102", 0.45), ("B 201", 0.2)]
    segs = [f for f in caltopo["features"] if (f["geometry"] or {}).get("type") == "Polygon"]
    assert [f["geometry"]["coordinates"] for f in feats] == [s["geometry"]["coordinates"] for s in segs]
    assert len(cli.job_from_request(req).problem.regions) == 3
    table = planned["plan"]["prior"]
    assert [r["poa"] for r in table["regions"]] == pytest.approx([0.35, 0.45, 0.2])
    assert table["outside"]["poa"] == pytest.approx(0.0, abs=1e-9)
    post = [r["posterior_poa"] for r in table["regions"]] + [table["outside"]["posterior_poa"]]
    assert sum(post) == pytest.approx(1.0) and all(0 <= r["pod"] <= 1 for r in table["regions"])


def test_poas_that_overshoot_are_scaled_and_a_line_is_not_a_region(caltopo):
    d = copy.deepcopy(caltopo)
    polys = [f for f in d["features"] if (f["geometry"] or {}).get("type") == "Polygon"]
    for f, poa in zip(polys, (60, 50, 40)):  # percentages summing to 150
        f["properties"]["poa"] = poa
    ring = polys[0]["geometry"]["coordinates"][0]
    d["features"].append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": ring[:2]},
                          "properties": {"class": "Assignment", "title": "trail", "poa": 0.1}})
    m = read_caltopo(d)
    req = plan_request(m)
    poas = [f["properties"]["poa"] for f in req["prior"]["regions"]["features"]]
    assert poas == pytest.approx([0.6 / 1.5, 0.5 / 1.5, 0.4 / 1.5]) and sum(poas) == pytest.approx(1.0)
    assert any("sum to 1.500" in n for n in m.notes) and any("'trail' has a POA but is a line" in n for n in m.notes)
    cli.job_from_request(req)  # a valid request
    del_poa = copy.deepcopy(caltopo)
    for f in del_poa["features"]:
        (f.get("properties") or {}).pop("poa", None)
    assert "prior" not in plan_request(read_caltopo(del_poa))  # no POA on the map: the Gaussian as before


def test_without_a_launch_marker_the_uav_starts_at_the_last_known_position(caltopo):
    d = copy.deepcopy(caltopo)
    d["features"] = [f for f in d["features"] if (f["properties"] or {}).get("title") != "UAV launch"]
    m = read_caltopo(d)
    req = plan_request(m)
    assert m.launch is None and req["uav"]["start"] == req["last_known"]
    assert any("no launch marker" in n for n in m.notes)
    cli.job_from_request(req)


def test_the_map_plans_without_editing_and_exports(planned, caltopo, tmp_path):
    m = read_caltopo(caltopo)
    assert planned["plan"]["problem"]["width_m"] == 302
    lkp = next(f for f in planned["features"] if f["properties"]["kind"] == "last_known_position")
    assert np.allclose(lkp["geometry"]["coordinates"], [m.last_known.lon, m.last_known.lat], atol=1e-9)
    src = tmp_path / "plan.geojson"
    src.write_text(json.dumps(planned))
    for fmt in ("wpml", "litchi", "caltopo"):
        assert cli.main(["export", str(src), "--format", fmt, "--out", str(tmp_path / fmt)]) == 0
    assert cli.main(["export", str(src), "--format", "caltopo", "--caltopo", str(MAP),
                     "--out", str(tmp_path / "segments.json")]) == 0
    out = json.loads((tmp_path / "segments.json").read_text())
    assert [f["properties"].get("segment") for f in out["features"][-3:]] == ["A 101", "A 102", "B 201"]


def _mc_pod(doc: dict, segment_geometry: dict, n: int = 4000, seed: int = 0) -> float:
    """POD by Monte Carlo with shapely, from the plan's own footprint and look features (lon/lat)."""
    seg = shape(segment_geometry)
    p_d = {f["properties"]["index"]: f["properties"]["p_d"] for f in doc["features"]
           if f["properties"]["kind"] == "look"}
    fps = [(shape(f["geometry"]), p_d[f["properties"]["look"]]) for f in doc["features"]
           if f["properties"]["kind"] == "footprint"]
    rng = np.random.default_rng(seed)  # (in degrees: uniform enough over a few hundred metres)
    x0, y0, x1, y1 = seg.bounds
    pts = []
    while len(pts) < n:
        p = Point(rng.uniform(x0, x1), rng.uniform(y0, y1))
        if seg.contains(p):
            pts.append(p)
    miss = np.ones(n)
    for fp, pd in fps:
        inside = np.array([fp.covers(p) for p in pts])
        miss[inside] *= 1.0 - pd
    return float(np.mean(1.0 - miss))


def test_the_sortie_goes_back_to_caltopo(planned, caltopo):
    m = read_caltopo(caltopo)
    text = render(planned, "caltopo", segments=m.segments)[0]
    assert geojson.loads(text).is_valid  # (geojson rounds coordinates to 6 decimals: the values from json)
    fc = json.loads(text)
    assert fc["type"] == "FeatureCollection" and "crs" not in fc
    kinds = [f["properties"]["title"] for f in fc["features"]]
    assert kinds[0].endswith("UAV track") and "camera coverage" in kinds[1]
    track = fc["features"][0]
    assert track["geometry"]["type"] == "LineString" and track["properties"]["class"] == "Shape"
    flown = next(f for f in planned["features"] if f["properties"]["kind"] == "flown_track")
    assert track["geometry"]["coordinates"] == [c[:2] for c in flown["geometry"]["coordinates"]]
    cover = [f for f in fc["features"] if "camera coverage" in f["properties"]["title"]]
    union = shape(cover[0]["geometry"]) if len(cover) == 1 else None
    assert all(shape(f["geometry"]).is_valid for f in cover)
    if union is not None:  # every footprint lies in the coverage
        for f in planned["features"]:
            if f["properties"]["kind"] == "footprint":
                assert union.buffer(1e-6).covers(shape(f["geometry"]))
    segs = fc["features"][-3:]
    for s, seg in zip(segs, m.segments):
        p = s["properties"]
        assert p["segment"] == seg.title and s["geometry"] == seg.geometry
        assert f"UAV POD {100 * p['pod']:.0f} %" in p["title"] and "POD of this UAV sortie" in p["description"]
        assert f"assignment {seg.letter} {seg.number}" in p["description"] and "POA (map)" in p["description"]
        assert 0.0 <= p["pod"] <= p["coverage"] <= 1.0
        mc = _mc_pod(planned, seg.geometry)
        assert abs(p["pod"] - mc) < 0.03, (seg.title, p["pod"], mc)
    assert max(s["properties"]["pod"] for s in segs) > 0.01  # the sortie searched somewhere


def test_a_segment_away_from_the_track_has_no_pod_and_the_area_is_the_default(planned):
    frame = LocalFrame.from_dict(planned["plan"]["frame"])
    far = [[float(v) for v in frame.to_lonlat(x, y)] for x, y in ((1000, 1000), (1100, 1000), (1100, 1100),
                                                                  (1000, 1100), (1000, 1000))]
    m = read_caltopo({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [far]},
         "properties": {"title": "far", "class": "Shape"}},
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": far[0]},
         "properties": {"title": "IPP", "class": "Marker"}}]})
    out = sortie_geojson(planned, m.segments)
    assert out["features"][-1]["properties"]["pod"] == 0.0 and out["features"][-1]["properties"]["coverage"] == 0.0
    area = sortie_geojson(planned)["features"][-1]  # no map: the plan's search area
    assert area["properties"]["segment"] == "search area" and 0 < area["properties"]["pod"] < 1


def test_flown_looks_instead_of_the_plan(planned):
    from pde_search.model.looks import Looks
    from pde_search.search.geojson import predicted_looks

    looks = predicted_looks(planned)
    first = Looks(*(getattr(looks, f)[:5] for f in Looks.FIELDS))  # a sortie cut short after 5 photos
    out = sortie_geojson(planned, looks=first)
    assert "flown: through the 5 photo positions" in out["features"][0]["properties"]["description"]
    assert len(out["features"][0]["geometry"]["coordinates"]) == 5
    assert out["features"][-1]["properties"]["pod"] <= sortie_geojson(planned)["features"][-1]["properties"]["pod"]


def _without(caltopo, kind):
    d = copy.deepcopy(caltopo)
    d["features"] = [f for f in d["features"] if (f["geometry"] or {}).get("type") != kind]
    return d


@pytest.mark.parametrize("mutate,loc,words", [
    (lambda d: _without(d, "Polygon"), ("features",), "has no polygon"),
    (lambda d: {**d, "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32648"}}}, ("crs",),
     "WGS84"),
    (lambda d: {**d, "crs": {"type": "EPSG", "properties": {"code": 3857}}}, ("crs",), "EPSG"),
    (lambda d: {**d, "features": [{**f, "geometry": {"type": "Polygon", "coordinates": [[
        [585000.0, 2328000.0], [585100.0, 2328000.0], [585100.0, 2328100.0], [585000.0, 2328000.0]]]}}
        if (f["geometry"] or {}).get("type") == "Polygon" else f for f in d["features"]]},
     ("features", 1, "geometry", "coordinates"), "projected"),
    (lambda d: _without(d, "Point"), ("features",), "no marker"),
    (lambda d: {**d, "features": d["features"] + [{"type": "Feature", "geometry": {"type": "Point",
                                                                                  "coordinates": [105.776, 21.053]},
                                                   "properties": {"title": "PLS", "class": "Marker"}}]},
     ("features", 8), "both look like it"),
    (lambda d: {"type": "Feature", "geometry": None, "properties": {}}, ("type",), "FeatureCollection"),
])
def test_bad_maps_name_what_is_wrong(caltopo, mutate, loc, words):
    with pytest.raises(CalTopoInvalid) as e:
        read_caltopo(mutate(caltopo))
    assert e.value.loc == loc and words in e.value.reason
    assert isinstance(e.value, InvalidParameter) and e.value.field.startswith("caltopo")


def test_cli_names_a_bad_map(caltopo, tmp_path, capsys):
    bad = tmp_path / "map.json"
    bad.write_text(json.dumps(_without(caltopo, "Polygon")))
    assert cli.main(["plan", "--caltopo", str(bad), "--quiet", "--out", str(tmp_path / "p.geojson")]) == 2
    assert "pde-search: invalid caltopo.features: has no polygon" in capsys.readouterr().err
    assert cli.main(["plan", "--caltopo", str(MAP), "--scenario", "1", "--out", str(tmp_path / "p.geojson")]) == 2
    assert "exactly one of" in capsys.readouterr().err
