import pytest

from pde_search.model.problem import Problem


@pytest.fixture
def small_problem() -> Problem:
    """A small moving-target problem that the reference evaluator handles in milliseconds."""
    return Problem(width_m=60, height_m=50, start_xy=(10, 10), mu0_xy=(35, 30), sigma_m=15,
                   target_velocity_xy_mps=(0.7, -0.4), looks=12, altitude_m=6.5, rho_max_m=5, cell_m=1.0)

