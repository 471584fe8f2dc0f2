"""bench/campaign.py: the three strategies on one scenario with a tiny budget (smoke test), and the
bookkeeping that makes its numbers mean what the report says."""
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "bench" / "campaign.py"


def load():
    spec = importlib.util.spec_from_file_location("campaign", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_campaign_strategies_and_report(tmp_path):
    bench = load()
    r = bench.campaign("experiment", 0, population=8, iterations=1, cell_m=4.0, gap_s=0.0, speed_factor=0.1)
    seq, prior, long = r["sequential"], r["from prior"], r["one long sortie"]
    assert seq["cumulative"][0] == prior["cumulative"][0]  # the same first sortie
    for s in (seq, prior, long):
        c = s["cumulative"]
        assert len(c) == 3 and 0 < c[0] <= c[1] <= c[2] < 1
    for s in (seq, prior):  # P after k = P after k-1 + (1 - P after k-1) x conditional J of sortie k
        c, q = s["cumulative"], s["conditional"]
        assert q[0] == pytest.approx(c[0], abs=1e-9)
        for k in (1, 2):
            assert c[k] == pytest.approx(c[k - 1] + (1 - c[k - 1]) * q[k], abs=1e-9)
    out = tmp_path / "campaign.md"
    assert bench.main(["--quick", "--scenarios", "experiment", "--speed-factors", "0.1", "--out", str(out)]) == 0
    assert not out.exists()  # --quick prints only
