"""The command line of a search: `pde-search flown` and `pde-search plan --after`."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pde_search.cli import main
from pde_search.model.looks import Looks
from pde_search.model.posterior import sortie_outlook
from pde_search.model.problem import Problem
from pde_search.search.geojson import predicted_looks

PLAN = ["plan", "--scenario", "experiment", "--population", "10", "--iterations", "2", "--cell-m", "2", "--quiet"]


def test_plan_flown_and_plan_after(tmp_path, capsys):
    s1, a1, s2 = (str(tmp_path / n) for n in ("s1.geojson", "s1.json", "s2.geojson"))
    assert main(PLAN + ["--last-seen", "5", "--seed", "1", "--out", s1]) == 0
    assert main(["flown", s1, "--out", a1]) == 0
    doc1 = json.load(open(s1))
    a = Looks.from_dict(json.load(open(a1)))
    assert len(a) == doc1["plan"]["mission"]["looks"] and json.load(open(a1))["ingestion"]["looks"] == len(a)
    np.testing.assert_allclose(a.t_s, predicted_looks(doc1).t_s)
    assert main(PLAN + ["--last-seen", "35", "--seed", "2", "--after", a1, "--out", s2]) == 0
    assert "sortie 2: conditional J=" in capsys.readouterr().err
    doc2 = json.load(open(s2))
    s = doc2["plan"]["search"]
    out = sortie_outlook(Problem.from_dict(doc2["plan"]["problem"]), a, predicted_looks(doc2))
    assert s["sortie"] == 2 and s["flown_looks_before"] == len(a)
    assert s["conditional_detection_probability"] == pytest.approx(out.conditional, abs=1e-9)
    assert s["cumulative_detection_probability"] == pytest.approx(doc2["plan"]["detection_probability"], abs=1e-9)
    assert s["detection_probability_before"] == pytest.approx(doc1["plan"]["detection_probability"], abs=1e-9)
    assert [f["properties"]["kind"] for f in doc2["features"]].count("earlier_footprint") == len(a)


def test_bad_after_files(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"x_m": [1]}')
    assert main(PLAN + ["--after", str(bad), "--out", str(tmp_path / "x.geojson")]) == 2
    assert "invalid --after" in capsys.readouterr().err
    assert main(PLAN + ["--after", str(tmp_path / "none.json"), "--out", str(tmp_path / "x.geojson")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert not (tmp_path / "x.geojson").exists()
    assert main(["flown", str(bad), "--out", str(tmp_path / "y.json")]) == 2
