"""A sortie's GeoJSON: plan.search (conditional J, cumulative P(success), P(undetected), the posterior
heat map at the sortie's start) and the earlier sorties' flown tracks and footprints."""
from __future__ import annotations

import json

import numpy as np
import pytest
from shapely.geometry import shape

from pde_search.geojson import plan_geojson
from pde_search.model.belief import Belief
from pde_search.model.looks import Looks
from pde_search.model.posterior import posterior_heat_map
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve, looks_survival
from pde_search.planner import make_plan
from pde_search.presets import get_preset
from pde_search.search.geojson import SEARCH_FEATURE_KINDS, add_search, search_summary


def _problem(t_start_s: float) -> Problem:
    return get_preset("experiment").problem(cell_m=2.0).with_(target_velocity_xy_mps=(0.2, -0.1), t_start_s=t_start_s)


def _track(frame, looks: Looks) -> list:
    lon, lat = frame.to_lonlat(looks.x_m, looks.y_m)
    return [[float(a), float(b)] for a, b in zip(lon, lat)]


def test_second_sortie_geojson():
    frame = get_preset("experiment").frame
    first = make_plan(_problem(5.0), frame, population=12, iterations=2, seed=3)
    a = first.flight.looks
    earlier = [{"sortie": 1, "looks": len(a), "source": "as_planned", "track": _track(frame, a)}]
    second_problem = _problem(60.0)
    plan = make_plan(second_problem, frame, population=12, iterations=2, seed=4, fixed=a)
    doc = json.loads(json.dumps(add_search(plan_geojson(plan), plan, sortie=2, earlier=earlier)))
    s = doc["plan"]["search"]
    b = plan.flight.looks

    belief = Belief(second_problem)
    post = belief.grid() * looks_survival(belief, a)
    post /= post.sum()
    assert s["sortie"] == 2 and s["flown_looks_before"] == len(a)
    assert s["conditional_detection_probability"] == pytest.approx(
        float(np.sum(post * (1 - looks_survival(belief, b)))), abs=1e-9)
    j_a = looks_curve(belief, a)[-1]
    j_ab = looks_curve(belief, Looks.concat([a, b]))[-1]
    assert s["detection_probability_before"] == pytest.approx(j_a, abs=1e-9)
    assert s["cumulative_detection_probability"] == pytest.approx(j_ab, abs=1e-9)
    assert doc["plan"]["detection_probability"] == pytest.approx(j_ab, abs=1e-9)
    assert s["cumulative_by_sortie"] == pytest.approx([j_a, j_ab], abs=1e-9)
    assert s["p_undetected"] == pytest.approx(1 - j_ab, abs=1e-12)
    assert 0 < s["p_undetected_in_area"] <= s["p_undetected"]
    assert s["at_s"] == pytest.approx(float(np.max(b.t_s)))
    assert s["posterior"] == json.loads(json.dumps(posterior_heat_map(second_problem, a, 60.0)))
    assert search_summary(doc) == {k: v for k, v in s.items() if k != "posterior"}

    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("earlier_track") == 1 and kinds.count("earlier_footprint") == len(a)
    for f in doc["features"]:
        if f["properties"]["kind"] in SEARCH_FEATURE_KINDS:
            assert shape(f["geometry"]).is_valid
            assert f["properties"]["sortie"] == 1
    fp = [f for f in doc["features"] if f["properties"]["kind"] == "earlier_footprint"]
    ring = np.array(fp[0]["geometry"]["coordinates"][0])
    assert ring.shape == (5, 2) and np.all(ring[0] == ring[-1])
    x, y = frame.to_xy(ring[:4, 0], ring[:4, 1])
    np.testing.assert_allclose(np.c_[x, y], a.polygon(0), atol=1e-6)
    assert fp[0]["properties"]["t_s"] == pytest.approx(float(a.t_s[0]))


def test_first_sortie_and_a_wrong_prefix():
    frame = get_preset("experiment").frame
    plan = make_plan(_problem(5.0), frame, population=8, iterations=1, seed=1)
    doc = add_search(plan_geojson(plan), plan, sortie=1, earlier=[])
    s = doc["plan"]["search"]
    assert s["detection_probability_before"] == 0
    assert s["conditional_detection_probability"] == pytest.approx(plan.detection_probability, abs=1e-9)
    assert s["posterior"]["p_undetected"] == pytest.approx(1.0, abs=1e-12)
    assert not any(f["properties"]["kind"] in SEARCH_FEATURE_KINDS for f in doc["features"])
    with pytest.raises(ValueError, match="fixed prefix"):
        add_search(plan_geojson(plan), plan, sortie=2, earlier=[{"sortie": 1, "looks": 3, "track": []}])
