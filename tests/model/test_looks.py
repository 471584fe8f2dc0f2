"""Looks with their own pose, time, footprint and P_D (SPEC section 4, "Looks in general")."""
import numpy as np
import pytest

from pde_search.model.belief import Belief
from pde_search.model.camera import Camera, detection_probability, footprint_polygon, footprint_shape
from pde_search.model.looks import Looks, path_looks
from pde_search.model.path import Path, uniform_genes
from pde_search.model.reference import looks_curve, looks_first_detection, looks_survival


def test_path_looks_are_the_papers_looks(small_problem):
    p = small_problem.with_(t_start_s=30.0)
    path = Path.from_genes(p, uniform_genes(p, np.random.default_rng(1)))
    looks = path_looks(p, path.xs, path.ys, path.psis)
    assert len(looks) == p.looks
    np.testing.assert_array_equal(looks.t_s, 30.0 + np.arange(1, p.looks + 1) * p.dt_s)
    assert np.all(looks.p_d == p.detection_probability)
    for k in (1, p.looks):
        np.testing.assert_allclose(looks.polygon(k - 1),
                                   footprint_polygon(p.footprint, path.xs[k], path.ys[k], path.psis[k]), atol=1e-12)


def test_mixed_altitudes_compound_per_cell(small_problem):
    """Two looks at different altitudes on the same cells of a static target: 1 - (1 - p1)(1 - p2)."""
    p = small_problem.with_(target_velocity_xy_mps=(0.0, 0.0), sigma_m=200.0)
    cam = Camera()
    a = Looks.from_poses([30.0], [25.0], [0.3], [1.0], camera=cam, altitude_m=4.0)
    b = Looks.from_poses([30.0], [25.0], [0.3], [2.0], camera=cam, altitude_m=6.0)
    pa, pb = detection_probability(cam, 4.0), detection_probability(cam, 6.0)
    assert pa != pb
    belief = Belief(p)
    both = Looks.concat([a, b])
    surv = looks_survival(belief, both)
    inner = looks_survival(belief, a) < 1  # cells of the smaller (lower) footprint
    assert inner.any()
    np.testing.assert_allclose(surv[inner], (1 - pa) * (1 - pb), rtol=1e-12)
    # the curve is over looks ordered by time, whatever order they are given in
    np.testing.assert_array_equal(looks_curve(belief, Looks.concat([b, a])), looks_curve(belief, both))
    first = looks_first_detection(belief, both)
    assert first.sum() == pytest.approx(looks_curve(belief, both)[-1], abs=1e-14)


def test_conditional_detection_equals_the_renormalised_posterior(small_problem):
    """P(B detects | A did not) = [J(A+B) - J(A)] / (1 - J(A)), against an explicit posterior grid."""
    rng = np.random.default_rng(3)
    p = small_problem
    belief = Belief(p)
    cams = [Camera(), Camera(hfov_deg=60, vfov_deg=40, tilt_deg=10)]

    def random_looks(n, t0):
        return Looks.concat([
            Looks.from_poses(rng.uniform(0, p.width_m, 1), rng.uniform(0, p.height_m, 1), rng.uniform(-3, 3, 1),
                             [t0 + i], camera=cams[i % 2], altitude_m=rng.uniform(3, 9), vehicle=i % 2)
            for i in range(n)])

    a, b = random_looks(8, 0.0), random_looks(6, 8.0)
    j_a = looks_curve(belief, a)[-1]
    j_ab = looks_curve(belief, Looks.concat([a, b]))[-1]
    posterior = belief.grid() * looks_survival(belief, a) / (1 - j_a)
    assert posterior.sum() == pytest.approx(1.0, abs=1e-12)
    # B on the posterior: every cell's mass times the probability B sees it
    seen_by_b = 1 - looks_survival(belief, b)
    assert (j_ab - j_a) / (1 - j_a) == pytest.approx(float(np.sum(posterior * seen_by_b)), abs=1e-12)


def test_looks_round_trip_and_selection():
    cam = Camera()
    looks = Looks.from_poses([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [0.1, 0.2, 0.3], [3.0, 1.0, 2.0], camera=cam,
                             altitude_m=[5.0, 6.0, 5.0], vehicle=2)
    back = Looks.from_dict(looks.to_dict())
    for f in Looks.FIELDS:
        np.testing.assert_array_equal(getattr(back, f), getattr(looks, f))
    np.testing.assert_array_equal(looks.by_time().t_s, [1.0, 2.0, 3.0])
    assert looks.geom[0, 2] == footprint_shape(cam, 5.0).r2 and looks.geom[1, 2] == footprint_shape(cam, 6.0).r2
    assert len(Looks.concat([looks, Looks.empty(), looks.take([0])])) == 4
    with pytest.raises(ValueError):
        Looks.from_poses([1.0], [1.0, 2.0], [0.0], [0.0], camera=cam, altitude_m=5.0)
