"""Finite, in-range inputs at the edge of floating point: the core either computes a meaningful
value or raises InvalidParameter naming the field; never OverflowError / ZeroDivisionError / nan."""
import math

import numpy as np
import pytest

from pde_search.errors import InvalidParameter
from pde_search.model.belief import Belief, axis_mass_inside
from pde_search.model.camera import Camera, detection_probability, footprint_shape
from pde_search.model.problem import MAX_DRIFT_M, Problem

TINY = 5e-324  # the smallest positive double


def _problem(**kw) -> Problem:
    base = dict(width_m=60, height_m=50, start_xy=(10, 10), mu0_xy=(35, 30), sigma_m=15,
                target_velocity_xy_mps=(0.7, -0.4), looks=12, altitude_m=6.5, rho_max_m=5, cell_m=1.0)
    base.update(kw)
    return Problem(**base)


@pytest.mark.parametrize("camera,altitude,field", [
    (Camera(), TINY, "altitude_m"),  # was ZeroDivisionError
    (Camera(), 1e-300, "altitude_m"),
    (Camera(hfov_deg=TINY, vfov_deg=TINY), 6.5, "camera.hfov_deg"),  # was ZeroDivisionError
    (Camera(vfov_deg=TINY), 6.5, "camera.vfov_deg"),
    (Camera(ttp=1e308, v50=TINY), 6.5, "camera.v50"),  # was nan -> "expected 60 genes" in the worker
    (Camera(ttp=1e308), 1e-150, "camera.ttp"),
])
def test_degenerate_inputs_name_the_field(camera, altitude, field):
    with pytest.raises(InvalidParameter) as exc:
        detection_probability(camera, altitude)
    assert exc.value.field == field


@pytest.mark.parametrize("camera,altitude", [
    (Camera(), 0.001),  # was OverflowError in ratio ** gamma
    (Camera(), 1e-5),
    (Camera(target_area_m2=1e6), 6.5),  # was OverflowError
    (Camera(hfov_deg=1e-10, vfov_deg=1e-10), 6.5),
    (Camera(ttp=1e-300), 6.5),
])
def test_extreme_but_meaningful_inputs_give_a_probability(camera, altitude):
    shape = footprint_shape(camera, altitude)
    assert shape.area_m2 > 0 and all(math.isfinite(v) for v in (shape.r1, shape.r2, shape.delta1, shape.delta2))
    p = detection_probability(camera, altitude)
    assert 0.0 <= p <= 1.0


def test_detection_probability_is_the_papers_formula_bit_for_bit_where_it_does_not_overflow():
    for h in (0.3, 1.0, 6.5, 10.0, 100.0, 1000.0):
        cam = Camera()
        s = footprint_shape(cam, h)
        a, b, phi = (math.radians(v) for v in (cam.hfov_deg, cam.vfov_deg, cam.tilt_deg))
        g = (math.tan(phi + b / 2) - math.tan(phi - b / 2)) * (1 / math.cos(phi + b / 2) - 1 / math.cos(phi - b / 2))
        r = cam.ttp * math.sqrt(cam.target_area_m2 * math.cos(phi) ** 2 * math.tan(a / 2) * g / s.area_m2) / cam.v50
        gamma = 1.51 + 0.24 * r
        assert detection_probability(cam, h) == r**gamma / (1 + r**gamma)
    # where r^gamma overflows, P is 1 (the limit, and what 1 / (1 + r^-gamma) rounds to)
    assert detection_probability(Camera(), 0.001) == 1.0


def test_belief_without_mass_inside_the_area_is_refused():
    with pytest.raises(InvalidParameter) as exc:
        _problem(sigma_m=1e300)  # was "belief has no mass inside the search area" in the worker
    assert exc.value.field == "sigma_m" and "no mass inside the search area" in exc.value.reason
    # a wide but computable belief is accepted: nearly uniform, its masses summing to 1 within 1e-10
    p = _problem(sigma_m=1e6)
    b = Belief(p)
    np.testing.assert_allclose(b.mass_x, np.full(60, 1 / 60), rtol=1e-6)
    assert abs(b.mass_x.sum() - 1) < 1e-10 and np.all(b.mass_x > 0)
    assert axis_mass_inside(60, 35, 15) == pytest.approx(math.erf(25 / 15 / math.sqrt(2)) / 2
                                                         + math.erf(35 / 15 / math.sqrt(2)) / 2, abs=1e-15)


def test_grid_and_drift_limits_name_the_field():
    with pytest.raises(InvalidParameter) as exc:
        _problem(width_m=100_000, height_m=100_000, start_xy=(0, 0), mu0_xy=(1, 1), cell_m=0.05)
    assert exc.value.field == "cell_m" and "cells" in exc.value.reason
    speed = MAX_DRIFT_M / 12 / 3600 * 1.01
    with pytest.raises(InvalidParameter) as exc:
        _problem(target_velocity_xy_mps=(speed, 0.0), dt_s=3600.0, rho_max_m=5)
    assert exc.value.field == "target_velocity_xy_mps" and "km" in exc.value.reason
    _problem(target_velocity_xy_mps=(speed / 1.02, 0.0), dt_s=3600.0)  # just inside
