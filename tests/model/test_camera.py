import math

import pytest

from pde_search.errors import InvalidParameter
from pde_search.model.camera import Camera, detection_probability, footprint_polygon, footprint_shape

# SPEC section 2 table (alpha=80, beta=60, phi=30; TTP 47.327, V50 2.7, S_t 0.25)
SPEC_TABLE = [
    (6.5, 11.2583, 10.9083, 21.8166, 184.2138, 0.34093),
    (10, 17.3205, 16.7820, 33.5640, 436.0090, 0.20873),
    (15, 25.9808, 25.1730, 50.3460, 981.0202, 0.12517),
]


@pytest.mark.parametrize("h,d2,w1,w2,area,p_d", SPEC_TABLE)
def test_spec_table(h, d2, w1, w2, area, p_d):
    s = footprint_shape(Camera(), h)
    assert s.d2 == pytest.approx(d2, abs=1e-4)
    assert s.w1 == pytest.approx(w1, abs=1e-4)
    assert s.w2 == pytest.approx(w2, abs=1e-4)
    assert s.area_m2 == pytest.approx(area, abs=1e-4)
    assert detection_probability(Camera(), h) == pytest.approx(p_d, abs=1e-5)


@pytest.mark.parametrize("psi", [0.0, 0.3, 2.0, -2.9])
def test_polygon_is_ccw_trapezoid_with_spec_area(psi):
    cam = Camera(tilt_deg=40)  # near edge ahead of the UAV (d1 > 0)
    s = footprint_shape(cam, 12.0)
    v = footprint_polygon(s, 3.0, -4.0, psi)
    # shoelace: positive for counter-clockwise
    area = 0.5 * sum(v[i, 0] * v[(i + 1) % 4, 1] - v[(i + 1) % 4, 0] * v[i, 1] for i in range(4))
    assert area == pytest.approx(s.area_m2, rel=1e-12)
    # far edge BC has length w2 and near edge DA has length w1
    assert math.dist(v[1], v[2]) == pytest.approx(s.w2)
    assert math.dist(v[3], v[0]) == pytest.approx(s.w1)
    # footprint centre lies ahead of the UAV along psi
    cx, cy = v[:, 0].mean() - 3.0, v[:, 1].mean() + 4.0
    assert cx * math.cos(psi) + cy * math.sin(psi) > 0


def test_negative_near_distance_allowed():
    s = footprint_shape(Camera(tilt_deg=10, vfov_deg=60), 10)
    assert s.d1 < 0 < s.d2
    assert s.area_m2 > 0


@pytest.mark.parametrize(
    "camera,altitude,field",
    [
        (Camera(tilt_deg=60, vfov_deg=60), 10, "camera.tilt_deg"),  # 60 + 30 = 90
        (Camera(tilt_deg=70, vfov_deg=50), 10, "camera.tilt_deg"),
        (Camera(), 0.0, "altitude_m"),
        (Camera(), -5.0, "altitude_m"),
        (Camera(), float("nan"), "altitude_m"),
        (Camera(hfov_deg=0), 10, "camera.hfov_deg"),
        (Camera(hfov_deg=180), 10, "camera.hfov_deg"),
        (Camera(vfov_deg=-1), 10, "camera.vfov_deg"),
        (Camera(vfov_deg=200), 10, "camera.vfov_deg"),
        (Camera(ttp=0), 10, "camera.ttp"),
        (Camera(v50=-1), 10, "camera.v50"),
        (Camera(target_area_m2=0), 10, "camera.target_area_m2"),
    ],
)
def test_invalid_parameters_name_the_field(camera, altitude, field):
    with pytest.raises(InvalidParameter) as exc:
        detection_probability(camera, altitude)
    assert exc.value.field == field
    assert field in str(exc.value)
