"""bench/compare.py --quick: the benchmark script runs end to end, resumes, and reports (CI smoke test)."""
import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "bench" / "compare.py"


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), "--quick", *args], capture_output=True, text=True,
                          timeout=120, check=True)


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_quick_runs_resumes_and_reports(tmp_path):
    out = tmp_path / "res"
    r = run("--out-dir", str(out), "--max-runs", "5")
    csv_path = out / "compare_runs_quick.csv"  # quick never writes the full results' file names
    first = rows(csv_path)
    assert len(first) == 5 and "0 already" in r.stderr

    r = run("--out-dir", str(out))
    # 2 scenarios x 9 methods (Tables 3/4) + 2 scenarios x 2 sigma levels x 4 methods (Table 1)
    assert "5 already" in r.stderr and "29 to go" in r.stderr
    allr = rows(csv_path)
    assert len(allr) == 34 and allr[:5] == first
    keys = {(x["table"], x["scenario"], x["sigma_fraction"], x["method"], x["seed"]) for x in allr}
    assert len(keys) == 34
    for x in allr:
        j = float(x["J"])
        assert 0.0 < j <= 1.0 and float(x["elapsed_s"]) >= 0
        hist = [float(v) for v in x["history"].split()]
        assert abs(hist[-1] - j) <= 1e-9 * j and hist == sorted(hist)
        assert len(x["genes"].split()) == 2 * 30  # scenarios 1 and 2 have 30 looks
        expected_iters = 0 if x["method"] in ("parallel_track", "expanding_square") else 3
        assert len(hist) == expected_iters + 1

    r = run("--out-dir", str(out))  # nothing left to do
    assert "0 to go" in r.stderr and len(rows(csv_path)) == 34

    md = (out / "compare_quick.md").read_text()
    assert "Status: complete" in md and "## Table 3 shape" in md and "## Table 1 shape" in md
    assert "PDE has the best mean J on" in md and "PDE seeded (`pde_seeded`" in md
    for s in ("1", "2"):
        for name in (f"convergence_s{s}_quick.png", f"best_path_s{s}_quick.png"):
            data = (out / name).read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert not (out / "compare_runs.csv").exists() and not (out / "compare.md").exists()
