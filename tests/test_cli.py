"""The pde-search command line, run as a user runs it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pde_search.presets import PRESETS

CLI = [sys.executable, "-m", "pde_search.cli"]


def run(*args, check=True):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, check=check, timeout=300,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


@pytest.mark.parametrize("name", list(PRESETS))
def test_plan_writes_a_plan_for_every_preset(name, tmp_path: Path):
    out = tmp_path / f"{name}.geojson"
    r = run("plan", "--scenario", name, "--population", "8", "--iterations", "1", "--seed", "2", "--out", str(out))
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    assert doc["plan"]["seed"] == 2 and doc["plan"]["evaluations"] == 16
    assert doc["plan"]["problem"]["looks"] == PRESETS[name].looks
    last = r.stderr.strip().splitlines()[-1]
    assert f"J={doc['plan']['detection_probability']:.6f}" in last and " s " in last


def test_seeded_cli_runs_are_identical(tmp_path: Path):
    a, b = tmp_path / "a.geojson", tmp_path / "b.geojson"
    for out in (a, b):
        run("plan", "--scenario", "1", "--population", "12", "--iterations", "2", "--seed", "77", "--out", str(out))
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da["features"] == db["features"]


def test_sigma_fraction_and_cell(tmp_path: Path):
    out = tmp_path / "p.geojson"
    run("plan", "--scenario", "2", "--sigma-fraction", "0.1", "--cell-m", "2", "--population", "8",
        "--iterations", "1", "--seed", "1", "--out", str(out), "--quiet")
    prob = json.loads(out.read_text())["plan"]["problem"]
    assert prob["sigma_m"] == pytest.approx(60) and prob["cell_m"] == 2


def test_bad_input_is_a_clear_error(tmp_path: Path):
    r = run("plan", "--scenario", "1", "--sigma-fraction", "-1", "--out", str(tmp_path / "x"), check=False)
    assert r.returncode == 2 and "sigma_fraction" in r.stderr and "Traceback" not in r.stderr
    r = run("plan", "--scenario", "1", "--population", "2", "--out", str(tmp_path / "x"), check=False)
    assert r.returncode == 2 and "population" in r.stderr and "Traceback" not in r.stderr
    r = run("plan", "--scenario", "9", "--out", str(tmp_path / "x"), check=False)
    assert r.returncode == 2 and "scenario" in r.stderr


def test_scenarios_lists_the_presets():
    r = run("scenarios")
    for name in PRESETS:
        assert name in r.stdout
    assert len(json.loads(run("scenarios", "--json").stdout)) == len(PRESETS)


def test_looks_overrides_the_presets_number_of_looks(tmp_path: Path):
    out = tmp_path / "p.geojson"
    run("plan", "--scenario", "6", "--looks", "400", "--population", "4", "--iterations", "0", "--seed", "3",
        "--out", str(out), "--quiet")
    doc = json.loads(out.read_text())
    assert doc["plan"]["problem"]["looks"] == 400
    assert len(doc["plan"]["cumulative_detection"]) == 400
    r = run("plan", "--scenario", "1", "--looks", "0", "--out", str(tmp_path / "x"), check=False)
    assert r.returncode == 2 and "invalid looks" in r.stderr and "Traceback" not in r.stderr


def test_help_and_scenarios_start_without_numba_or_pyproj():
    """The commands that plan nothing import neither the planner's compiler nor the projection library."""
    code = ("import sys, contextlib, io\n"
            "from pde_search import cli\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    cli.main(['scenarios', '--json'])\n"
            "    try:\n"
            "        cli.main(['--help'])\n"
            "    except SystemExit:\n"
            "        pass\n"
            "print(sorted(m for m in ('numba', 'pyproj', 'numpy', 'app') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cli_lists_every_registered_algorithm():
    from pde_search.cli import ALGORITHM_NAMES
    from pde_search.optimizers import ALGORITHMS

    assert sorted(ALGORITHM_NAMES) == sorted(ALGORITHMS)
