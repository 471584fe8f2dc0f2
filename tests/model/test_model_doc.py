"""docs/model.md states the model the code implements: its tables are checked against the code here."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from pde_search.geo import compass_deg, math_rad
from pde_search.model.camera import Camera, detection_probability, footprint_shape
from pde_search.presets import PRESETS

DOC = (Path(__file__).resolve().parents[2] / "docs" / "model.md").read_text()


def _table(after: str, end: str | None = None) -> list[list[str]]:
    """The rows (cells as text) of the first markdown table after ``after`` (up to ``end``)."""
    text = DOC[DOC.index(after):]
    if end:
        text = text[:text.index(end)]
    rows = []
    for line in text.splitlines():
        if not line.startswith("|"):
            if rows:
                break
            continue
        if not set(line) <= set("|- "):  # not the separator row
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows[1:]  # without the header


FOOTPRINT = _table("<!-- footprint-table:start -->", "<!-- footprint-table:end -->")


def test_the_doc_has_the_footprint_table():
    assert [float(r[0]) for r in FOOTPRINT] == [6.5, 10.0, 15.0]


@pytest.mark.parametrize("row", FOOTPRINT, ids=lambda r: f"h={r[0]}")
def test_footprint_table_is_what_the_code_computes(row):
    h, d2, w1, w2, area, p_d = (float(v) for v in row)
    s = footprint_shape(Camera(hfov_deg=80, vfov_deg=60, tilt_deg=30), h)
    assert (s.d2, s.w1, s.w2, s.area_m2) == pytest.approx((d2, w1, w2, area), abs=1e-4)
    assert detection_probability(Camera(), h) == pytest.approx(p_d, abs=1e-5)


def _pi(expr: str) -> float:
    return float(eval(expr.replace("pi", "math.pi"), {"math": math}))  # the doc's own short expressions


SCENARIOS = _table("## 7. Benchmark scenarios")


@pytest.mark.parametrize("row", SCENARIOS, ids=lambda r: f"scenario {r[0]}")
def test_scenario_table_is_the_presets(row):
    name, side, looks, start, mu0, heading, h = row
    p = PRESETS[name]
    assert p.side_m == float(side.split(" x ")[0]) and p.looks == int(looks) and p.altitude_m == float(h)
    assert tuple(p.start_xy) == tuple(float(v) for v in start.strip("()").split(","))
    assert tuple(p.mu0_xy) == tuple(float(v) for v in mu0.strip("()").split(","))
    assert p.target_heading_rad == pytest.approx(_pi(re.sub(r"(\d)pi", r"\1*pi", heading)))
    assert p.target_speed_mps == 5.0 and p.uav_speed_mps == 15.0 and p.default_sigma_fraction == 0.5


def test_every_paper_scenario_is_in_the_doc():
    assert sorted(r[0] for r in SCENARIOS) == sorted(n for n in PRESETS if n != "experiment")


def test_the_experiment_paragraph_is_the_preset():
    p = PRESETS["experiment"]
    text = DOC[DOC.index("The field experiment (paper 4.3)"):]
    nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", text.split("\n\n")[0])]
    assert p.side_m in nums and p.target_speed_mps in nums and p.altitude_m in nums and p.uav_speed_mps in nums
    assert tuple(p.start_xy) == (10, 10) and tuple(p.mu0_xy) == (50, 70) and "(10, 10)" in text and "(50, 70)" in text


@pytest.mark.parametrize("psi", [0.0, math.pi / 2, -math.pi / 2, 3.0])
def test_the_compass_convention(psi):
    """compass = (90 - deg(psi)) mod 360, and back."""
    assert compass_deg(psi) == pytest.approx((90 - math.degrees(psi)) % 360)
    assert math.cos(math_rad(compass_deg(psi))) == pytest.approx(math.cos(psi))
    assert math.sin(math_rad(compass_deg(psi))) == pytest.approx(math.sin(psi))
