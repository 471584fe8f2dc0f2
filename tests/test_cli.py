"""The pde-search command line, run as a user runs it."""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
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
    # the default plans what the vehicle flies: the population, plus every seed candidate it scores first
    assert doc["plan"]["algorithm"] == "flyable_pde" and doc["plan"]["seed"] == 2
    assert doc["plan"]["evaluations"] > 16 and doc["plan"]["detection_probability_ideal"] is None
    assert doc["plan"]["problem"]["looks"] == PRESETS[name].looks
    last = r.stderr.strip().splitlines()[-1]
    assert f"J={doc['plan']['detection_probability']:.6f} in flight" in last and " s " in last
    assert f"mission {doc['plan']['mission']['duration_s']:.1f} s" in last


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


def test_coarse_cell_scores_the_early_iterations_on_a_coarser_grid(tmp_path: Path):
    plain, coarse = tmp_path / "plain.geojson", tmp_path / "coarse.geojson"
    common = ("plan", "--scenario", "experiment", "--algorithm", "pde", "--cell-m", "0.25", "--population", "12",
              "--iterations", "3", "--seed", "1", "--quiet")
    run(*common, "--out", str(plain))
    run(*common, "--coarse-cell-m", "1", "--fine-iterations", "1", "--out", str(coarse))
    a, b = json.loads(plain.read_text())["plan"], json.loads(coarse.read_text())["plan"]
    assert b["problem"]["cell_m"] == 0.25  # the plan is the requested grid's
    assert b["evaluations"] == a["evaluations"] + 12  # the population re-scored at the switch
    r = run(*common, "--coarse-cell-m", "0.1", "--out", str(coarse), check=False)
    assert r.returncode == 2 and "optimizer.coarse_cell_m" in r.stderr and "grid.cell_m" in r.stderr
    assert "Traceback" not in r.stderr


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


def test_version():
    from importlib import metadata

    assert run("--version").stdout.strip() == f"pde-search {metadata.version('pde-search')}"


@pytest.mark.parametrize("case", ["missing folder", "a folder", "read-only folder"])
def test_bad_out_fails_at_once_with_a_clear_message(case, tmp_path: Path):
    if case == "missing folder":
        out, want = tmp_path / "no" / "such" / "plan.geojson", f"folder {tmp_path / 'no' / 'such'} does not exist"
    elif case == "a folder":
        out, want = tmp_path, f"{tmp_path} is a folder"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders: no read-only folder to test with")
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        out, want = ro / "plan.geojson", "cannot write to"
    t0 = time.monotonic()
    # the paper's full budget: would take a long time if the check came after planning
    r = run("plan", "--scenario", "6", "--out", str(out), check=False)
    elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("pde-search: invalid --out: ") and want in r.stderr and "Traceback" not in r.stderr
    assert elapsed < 1.0, f"took {elapsed:.2f} s"


def test_ctrl_c_prints_interrupted_and_exits_130(tmp_path: Path):
    out = tmp_path / "plan.geojson"
    p = subprocess.Popen([*CLI, "plan", "--scenario", "6", "--iterations", "10000", "--seed", "1", "--out", str(out)],
                         stderr=subprocess.PIPE, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    err = bytearray()

    def read():
        while chunk := os.read(p.stderr.fileno(), 4096):
            err.extend(chunk)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while not re.search(rb"\] [1-9]\d*/10000", bytes(err)):  # planning, past the first iteration
        assert p.poll() is None and time.monotonic() < deadline, bytes(err).decode()
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    assert p.wait(30) == 130
    reader.join(5)
    text = bytes(err).decode()
    assert text.rstrip().endswith("pde-search: interrupted") and "Traceback" not in text and "SystemError" not in text
    assert not out.exists() and list(tmp_path.iterdir()) == []  # nothing half-written


def test_coordinate_flags_are_the_same_search_as_the_request(tmp_path: Path):
    request = {"last_known": {"lat": 21.05, "lon": 105.77},
               "search_area": {"center": {"lat": 21.05, "lon": 105.77}, "width_m": 120, "height_m": 120},
               "target": {"speed_mps": 1.2, "course_deg": 90},
               "uav": {"start": {"lat": 21.0497, "lon": 105.7697}, "altitude_m": 10},
               "last_seen": 300, "optimizer": {"population": 8, "iterations": 2, "seed": 4}}
    (tmp_path / "req.json").write_text(json.dumps(request))
    run("plan", "--request", str(tmp_path / "req.json"), "--out", str(tmp_path / "a.geojson"), "--quiet")
    run("plan", "--lat", "21.05", "--lon", "105.77", "--start-lat", "21.0497", "--start-lon", "105.7697",
        "--area-m", "120", "--target-speed", "1.2", "--target-course", "90", "--altitude", "10",
        "--last-seen", "5min", "--population", "8", "--iterations", "2", "--seed", "4",
        "--out", str(tmp_path / "b.geojson"), "--quiet")
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.geojson", "b.geojson"))
    assert a["features"] == b["features"] and a["plan"]["problem"] == b["plan"]["problem"]
    assert a["plan"]["problem"]["t_start_s"] == 300.0 + 10 / 2.5 + 2.0  # + the climb to 10 m after take-off
    # a take-off may lie outside the area (issue 21), up to 20 km from it
    r = run("plan", "--lat", "21.05", "--lon", "105.77", "--start-lat", "21.26", "--start-lon", "105.77",
            "--out", str(tmp_path / "c.geojson"), check=False)
    assert r.returncode == 2
    assert re.fullmatch(r"pde-search: invalid uav\.start: \(21\.26, 105\.77\) lies \d+ m north of the search area, "
                        r"23\.2 km from it: a take-off must be at most 20 km from the area\n", r.stderr), r.stderr
    r = run("plan", "--lat", "21.05", "--lon", "105.77", "--out", str(tmp_path / "c.geojson"), check=False)
    assert r.returncode == 2 and "--start-lat" in r.stderr and "--start-lon" in r.stderr


@pytest.mark.parametrize("given", ["2400", "40min", "40 m", "0h40m", "2399s"])
def test_last_seen_durations(given):
    from pde_search.cli import parse_last_seen

    assert parse_last_seen(given) == (2399.0 if given.endswith("s") else 2400.0)
    assert parse_last_seen("2026-12-14T09:20:00+07:00") == "2026-12-14T09:20:00+07:00"

def test_looks_overrides_the_presets_number_of_looks(tmp_path: Path):
    out = tmp_path / "p.geojson"
    run("plan", "--scenario", "6", "--looks", "400", "--algorithm", "pde", "--population", "4", "--iterations", "0",
        "--seed", "3", "--out", str(out), "--quiet")
    doc = json.loads(out.read_text())
    assert doc["plan"]["problem"]["looks"] == 400
    assert len(doc["plan"]["cumulative_detection_ideal"]) == 400
    assert len(doc["plan"]["cumulative_detection"]) == doc["plan"]["mission"]["looks"] <= 400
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


def test_plan_starts_without_the_web_stack(tmp_path):
    """A plan on the command line validates with the service's schema but imports neither FastAPI
    nor SQLAlchemy (~0.5 s of start-up it does not need, issue 8)."""
    out = tmp_path / "plan.geojson"
    code = ("import sys\n"
            "from pde_search import cli\n"
            f"cli.main(['plan', '--scenario', '1', '--algorithm', 'pde', '--population', '4', '--iterations', '0', "
            f"'--out', {str(out)!r}, '--quiet'])\n"
            "print(sorted(m for m in ('fastapi', 'sqlalchemy', 'starlette', 'uvicorn') if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]" and json.loads(out.read_text())["plan"]["evaluations"] >= 4


def test_cli_lists_every_registered_algorithm():
    from pde_search.cli import ALGORITHM_NAMES
    from pde_search.optimizers import ALGORITHMS

    assert sorted(ALGORITHM_NAMES) == sorted(ALGORITHMS)


def test_the_program_exits_at_once_with_its_output_flushed_and_its_code(tmp_path: Path):
    """``pde-search`` ends with os._exit after the exit handlers (cli.exit_now): the plan written to a pipe
    arrives whole, the summary line too, an error still exits 2, and an exit handler still runs."""
    r = run("plan", "--scenario", "1", "--population", "4", "--iterations", "0", "--seed", "1", "--out", "-",
            "--quiet", "--compact")
    assert json.loads(r.stdout)["plan"]["seed"] == 1 and r.stdout.endswith("}\n")
    assert "J=" in r.stderr.strip().splitlines()[-1]
    assert run("plan", "--scenario", "1", "--population", "2", "--out", "-", check=False).returncode == 2
    code = ("import atexit, sys\n"
            "from pde_search import cli\n"
            "atexit.register(lambda: print('exit handler ran', flush=True))\n"
            "sys.argv = ['pde-search', 'scenarios']\n"
            "cli.run()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.rstrip().endswith("exit handler ran") and "experiment" in r.stdout
