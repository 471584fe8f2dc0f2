"""Terrain from a DEM (issue 24, the safety slice): elevations from GeoTIFFs and SRTM tiles, the clear errors of
bad DEMs, the minimum clearance check before planning, and the clearance a plan reports along its flown track."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from pde_search import cli
from pde_search.errors import InvalidParameter
from pde_search.geo import LocalFrame
from pde_search.terrain import MAX_DEM_BYTES, Dem, check_clearance
from tests.terrain_dems import CENTER, FLOOR_M, SLOPE, valley_m, write_geotiff, write_hgt

LAT, LON = CENTER
#: a 400 m x 300 m area on the valley floor, take-off on the axis: the highest ground checked is the slopes at
#: 200 m + 15 m (REACH_M) east and west, about 800 + 0.3 x 215 = 864.5 m; at 100 m the clearance is ~35 m
REQUEST = {"last_known": {"lat": LAT, "lon": LON},
           "search_area": {"center": {"lat": LAT, "lon": LON}, "width_m": 400.0, "height_m": 300.0},
           "uav": {"start": {"lat": LAT, "lon": LON}, "altitude_m": 100.0, "max_speed_mps": 10.0},
           "looks": 20, "optimizer": {"population": 8, "iterations": 1, "seed": 3}}


@pytest.fixture(scope="module")
def dems(tmp_path_factory):
    d = tmp_path_factory.mktemp("dems")
    os.mkdir(d / "srtm")
    write_hgt(d / "srtm", 46, 7)
    write_hgt(d / "srtm", 46, 8)
    return {"wgs84": write_geotiff(d / "valley_wgs84.tif"), "utm": write_geotiff(d / "valley_utm.tif", "EPSG:32632"),
            "srtm": str(d / "srtm"), "dir": d}


def _points(n=2000, half_deg=0.012, seed=0):
    rng = np.random.default_rng(seed)
    return LAT + rng.uniform(-half_deg, half_deg, n), LON + rng.uniform(-half_deg, half_deg, n)


def _axis_distance_m(lat, lon):
    x, _ = LocalFrame(LAT, LON).to_xy(lon, lat)
    return np.abs(np.asarray(x, float))


@pytest.mark.parametrize("which, pixel_m", [("wgs84", 11.1), ("utm", 10.0)])
def test_geotiff_elevations_match_the_valley(dems, which, pixel_m):
    """Bilinear between pixel centres is exact on a plane: off the valley's axis the error is round-off (the
    float32 file), within a pixel of the axis at most the slope x a pixel."""
    dem = Dem(dems[which])
    lat, lon = _points()
    z = dem.elevation(lat, lon)
    err = np.abs(z - valley_m(lat, lon))
    far = _axis_distance_m(lat, lon) > 2 * pixel_m
    assert far.sum() > 1000 and err[far].max() < 0.01
    assert err.max() <= SLOPE * pixel_m
    assert z.shape == lat.shape and dem.describe()["crs"] == ("EPSG:4326" if which == "wgs84" else "EPSG:32632")


def test_srtm_tiles_across_a_seam(dems):
    """A folder of .hgt tiles (3 arc-second, whole metres): read with GDAL's SRTMHGT driver and merged where an
    area crosses two tiles; the error is the rounding and, near the axis, the 90 m pixels' kink."""
    dem = Dem(dems["srtm"])
    assert dem.describe()["kind"] == "hgt_folder" and dem.describe()["files"] == 2
    lat = np.full(200, 46.6)
    lon = np.linspace(7.98, 8.02, 200)  # tile N46E007 to N46E008
    err = np.abs(dem.elevation(lat, lon) - valley_m(lat, lon))
    assert err.max() < 0.6
    lat, lon = _points(seed=1)
    err = np.abs(dem.elevation(lat, lon) - valley_m(lat, lon))
    far = _axis_distance_m(lat, lon) > 200
    assert err[far].max() < 0.6 and err.max() <= SLOPE * 90


def test_bad_dems_are_clear_errors(dems, tmp_path):
    def reason(path):
        with pytest.raises(InvalidParameter) as e:
            Dem(str(path))
        assert e.value.field == "dem_path"
        return e.value.reason

    assert "does not exist" in reason(tmp_path / "missing.tif")
    (tmp_path / "notes.tif").write_text("not a raster")
    assert "not a GeoTIFF" in reason(tmp_path / "notes.tif")
    os.mkdir(tmp_path / "empty")
    assert "no SRTM .hgt tiles" in reason(tmp_path / "empty")
    assert "local files only" in reason("https://example.org/dem.tif")
    assert "local files only" in reason("/vsicurl/https://example.org/dem.tif")
    big = tmp_path / "huge.tif"
    with open(big, "wb") as f:  # a sparse 2 GB file: refused by its size, never read
        f.truncate(2 * 1024**3)
    assert f"larger than the {MAX_DEM_BYTES // 1024 // 1024} MB" in reason(big)

    import rasterio
    from rasterio.crs import CRS
    from rasterio.transform import from_origin

    for name, crs in (("nocrs", None), ("local", CRS.from_wkt('LOCAL_CS["arbitrary",UNIT["metre",1]]'))):
        path = tmp_path / f"{name}.tif"
        with rasterio.open(path, "w", driver="GTiff", width=4, height=4, count=1, dtype="float32", crs=crs,
                           transform=from_origin(0, 40, 10, 10)) as ds:
            ds.write(np.zeros((4, 4), "float32"), 1)
        assert ("no CRS" if crs is None else "cannot transform WGS84") in reason(path)


def test_area_not_covered_and_nodata_holes(dems, tmp_path):
    dem = Dem(dems["utm"])  # +-2 km around CENTER
    frame = LocalFrame.centred(LAT + 0.05, LON, 400, 300)  # 5.5 km north
    with pytest.raises(InvalidParameter) as e:
        check_clearance(dem, frame, 400, 300, (200, 150), 100)
    assert e.value.field == "area" and "does not cover the area" in e.value.reason
    holed = Dem(write_geotiff(tmp_path / "holed.tif", "EPSG:32632", nodata_hole=(LAT + 0.001, LON + 0.001)))
    with pytest.raises(InvalidParameter) as e:
        check_clearance(holed, LocalFrame.centred(LAT, LON, 400, 300), 400, 300, (200, 150), 100)
    assert e.value.field == "area" and "nodata" in e.value.reason


@pytest.mark.parametrize("which", ["wgs84", "utm"])
def test_clearance_check_names_the_highest_ground_and_the_altitude_needed(dems, which):
    dem = Dem(dems[which])
    frame = LocalFrame.centred(LAT, LON, 400, 300)
    ok = check_clearance(dem, frame, 400, 300, (200, 150), 100.0, 20.0)
    expected_top = FLOOR_M + SLOPE * 215  # the area's east/west edges + REACH_M, to a pixel or two
    assert abs(ok["takeoff_ground_m"] - FLOOR_M) < 2 and expected_top - 1 < ok["highest_ground_m"] < expected_top + 8
    assert ok["area_clearance_m"] >= 20
    with pytest.raises(InvalidParameter) as e:
        check_clearance(dem, frame, 400, 300, (200, 150), 80.0, 20.0)
    need = ok["highest_ground_m"] + 20 - ok["takeoff_ground_m"]
    assert e.value.field == "altitude_m"
    assert f"{ok['highest_ground_m']:.1f} m AMSL" in e.value.reason and f">= {need:.1f} m" in e.value.reason
    assert "uav.min_clearance_m = 20 m" in e.value.reason
    # the same altitude with a smaller minimum clearance passes (it clears the top by 80 - (need - 20) m)
    assert check_clearance(dem, frame, 400, 300, (200, 150), 80.0, 100.0 - need - 0.01)["area_clearance_m"] > 0


def _plan(tmp_path, req, *extra):
    (tmp_path / "req.json").write_text(json.dumps(req))
    out = tmp_path / "plan.geojson"
    rc = cli.main(["plan", "--request", str(tmp_path / "req.json"), "--out", str(out), "--quiet", *extra])
    return rc, (json.loads(out.read_text()) if rc == 0 else None)


def test_cli_plan_over_the_valley_reports_its_clearance(dems, tmp_path, capsys):
    rc, doc = _plan(tmp_path, REQUEST, "--dem", dems["utm"])
    assert rc == 0
    terrain = doc["plan"]["terrain"]
    assert terrain["model"] == "dem" and terrain["dem"]["name"] == "valley_utm.tif"
    assert "dem_path" not in terrain  # no server paths in the plan
    track = terrain["track_clearance"]
    assert track["min_m"] >= terrain["min_clearance_m"] == 20.0 and track["step_m"] == 1.0
    flown = next(f for f in doc["features"] if f["properties"]["kind"] == "flown_track")
    lon, lat = np.array(flown["geometry"]["coordinates"]).T
    worst = terrain["flight_amsl_m"] - valley_m(lat, lon).max()  # the analytic ground under the 2 Hz track
    assert track["min_m"] <= worst + 1.0  # the 1 m samples see at least as high ground (to the DEM's error)
    assert doc["plan"]["problem"]["altitude_m"] == 100.0


def test_cli_refuses_too_low_and_says_flat_without_a_dem(dems, tmp_path, capsys):
    low = {**REQUEST, "uav": {**REQUEST["uav"], "altitude_m": 50.0}}
    rc, _ = _plan(tmp_path, low, "--dem", dems["wgs84"])
    err = capsys.readouterr().err
    assert rc == 2 and "invalid uav.altitude_m" in err and "min_clearance_m = 20 m" in err
    rc, _ = _plan(tmp_path, low, "--dem", str(tmp_path / "nope.tif"))
    assert rc == 2 and "invalid --dem" in capsys.readouterr().err
    rc, _ = _plan(tmp_path, low, "--dem", dems["wgs84"], "--min-clearance", "0")  # 50 m over a 64.5 m rise
    assert rc == 2
    rc, doc = _plan(tmp_path, low)  # no DEM: flat ground, as before
    assert rc == 0 and doc["plan"]["terrain"]["model"] == "flat"
    assert "min_clearance_m" not in doc["plan"]["problem"]
