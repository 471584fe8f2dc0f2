"""The service's limits on a request's work and sensor, shared by one plan's builder
(:mod:`pde_search.requests.planning`) and the fleet's (:mod:`pde_search.requests.fleet_planning`),
which import it and not each other: a request that would run for hours, or whose camera could
never see the target, is a 422 before it is queued.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from pde_search.model.fitness import runs_per_look
from pde_search.model.problem import Problem

from .request_errors import RequestInvalid, error


class Limits(Protocol):
    """What the builders read of their settings: the service's :class:`app.settings.Settings`
    (PDE_COMPUTE_BUDGET, PDE_ITERATION_BUDGET, PDE_DEM_PATH) or the CLI's :class:`Budgets`."""

    @property
    def compute_budget(self) -> float: ...

    @property
    def iteration_budget(self) -> float: ...

    @property
    def dem_path(self) -> str: ...


@dataclass(frozen=True)
class Budgets:
    """The compute limits a request is checked against (the service's come from
    :class:`app.settings.Settings`, PDE_COMPUTE_BUDGET / PDE_ITERATION_BUDGET); unlimited by default."""

    compute_budget: float = math.inf
    iteration_budget: float = math.inf
    #: a DEM to check the plan against (the CLI's --dem); empty: flat ground
    dem_path: str = ""


def check_budget(problem: Problem, population: int, iterations: int, settings: Limits) -> None:
    """Refuse work that would run for hours: looks x population x (iterations+1) x runs per look.

    The evaluator's work is proportional to runs (a look's covered cells on one grid row), about
    the footprint's extent across the rows / cell per look (``runs_per_look``), not to its cells.
    """
    rows = runs_per_look(problem)
    k = max(len(problem.scenarios), 1)  # a mixture target: one J per scenario
    per_iteration = problem.looks * population * rows * k
    total = per_iteration * (iterations + 1)
    per = f"runs per look {rows:.1f}" + (f" x scenarios {k}" if k > 1 else "")
    what = (f"looks {problem.looks} x population {population} x (iterations {iterations} + 1) x {per} = "
            f"{total:.3g}")
    if total > settings.compute_budget:
        raise RequestInvalid([error(
            ("body", "optimizer"),
            f"compute budget exceeded: {what} > budget {settings.compute_budget:.3g} (PDE_COMPUTE_BUDGET); "
            "use fewer iterations, a smaller population, fewer looks or a coarser grid.cell_m",
            "budget_exceeded")])
    if per_iteration > settings.iteration_budget:
        raise RequestInvalid([error(
            ("body", "optimizer", "population"),
            f"compute budget of one iteration exceeded: looks {problem.looks} x population {population} x "
            f"{per} = {per_iteration:.3g} > {settings.iteration_budget:.3g} "
            "(PDE_ITERATION_BUDGET); use a smaller population, fewer looks or a coarser grid.cell_m",
            "budget_exceeded")])


def check_sensor(problem: Problem) -> None:
    """The service's rules for a camera the core can compute but that cannot search (422)."""
    shape = problem.footprint
    if problem.camera.target_area_m2 > shape.area_m2:
        raise RequestInvalid([error(("body", "target", "area_m2"),
                                    f"the target ({problem.camera.target_area_m2:g} m^2) is larger than the camera "
                                    f"footprint it is to be seen in ({shape.area_m2:.4g} m^2 at "
                                    f"{problem.altitude_m:g} m)", "invalid_parameter")])
    if shape.area_m2 < problem.cell_m**2:
        raise RequestInvalid([error(("body", "grid", "cell_m"),
                                    f"a grid cell ({problem.cell_m:g} m x {problem.cell_m:g} m) is larger than the "
                                    f"camera footprint ({shape.area_m2:.3g} m^2 at {problem.altitude_m:g} m): no "
                                    "look could cover a cell; use a smaller cell_m or fly higher",
                                    "invalid_parameter")])
