"""Polar path encoding (SPEC section 5)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pde_search.model.path import Path, uniform_genes, wrap_angle
from pde_search.model.problem import Problem


def make_problem(max_turn, rho_min=0.0):
    return Problem(width_m=100, height_m=60, start_xy=(95, 5), mu0_xy=(50, 30), sigma_m=20,
                   target_velocity_xy_mps=(0, 1), looks=40, altitude_m=8, rho_max_m=12, rho_min_m=rho_min,
                   max_turn_deg=max_turn)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), max_turn=st.one_of(st.none(), st.floats(1, 180)),
       rho_min=st.floats(0, 12), wild=st.booleans())
def test_decoded_paths_satisfy_every_limit(seed, max_turn, rho_min, wild):
    prob = make_problem(max_turn, rho_min)
    rng = np.random.default_rng(seed)
    genes = uniform_genes(prob, rng)
    if wild:  # genes far outside their bounds are clamped, not trusted
        genes = genes * 10 - 3
    p = Path.from_genes(prob, genes)
    assert p.looks == prob.looks
    assert np.all((p.xs >= 0) & (p.xs <= prob.width_m) & (p.ys >= 0) & (p.ys <= prob.height_m))
    steps = np.hypot(np.diff(p.xs), np.diff(p.ys))
    assert np.all(steps <= prob.rho_max_m + 1e-9)  # the area clamp only shortens a step
    assert np.all((p.psis >= -math.pi) & (p.psis <= math.pi))
    assert p.psis[0] == pytest.approx(prob.start_heading_rad)
    if max_turn is not None:
        turns = np.array([wrap_angle(a - b) for a, b in zip(p.psis[1:], p.psis[:-1])])
        assert np.all(np.abs(turns) <= math.radians(max_turn) + 1e-12)


def test_unclamped_path_round_trips_through_genes():
    prob = Problem(width_m=1000, height_m=1000, start_xy=(500, 500), mu0_xy=(500, 500), sigma_m=100,
                   target_velocity_xy_mps=(0, 0), looks=10, altitude_m=10, rho_max_m=15)
    genes = uniform_genes(prob, np.random.default_rng(2))
    p = Path.from_genes(prob, genes)
    np.testing.assert_allclose(p.to_genes(), genes, atol=1e-9)
    # waypoint k = waypoint k-1 + rho_k (cos psi_k, sin psi_k)
    np.testing.assert_allclose(np.diff(p.xs), genes[0::2] * np.cos(genes[1::2]))
    np.testing.assert_allclose(np.diff(p.ys), genes[0::2] * np.sin(genes[1::2]))


def test_waypoints_clamped_at_the_area_edge():
    prob = make_problem(None)
    genes = np.tile([12.0, 0.0], prob.looks)  # always east, from x=95
    p = Path.from_genes(prob, genes)
    assert p.xs[1] == 100 and np.all(p.xs[1:] == 100)
    assert np.all(p.psis[1:] == 0.0)  # the camera keeps facing the planned heading


def test_wrong_gene_count_is_rejected():
    with pytest.raises(ValueError, match="genes"):
        Path.from_genes(make_problem(None), np.zeros(7))
