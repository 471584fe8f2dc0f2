"""One call from a problem to a plan: the function the CLI and the worker use."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numba

from .geo import LocalFrame
from .optimizers import OptimizeResult, Progress, get_optimizer
from .model.problem import Problem


@dataclass
class Plan:
    """A solved problem, with the frame that places it on the Earth."""

    problem: Problem
    frame: LocalFrame
    result: OptimizeResult


def make_plan(
    problem: Problem,
    frame: LocalFrame,
    *,
    algorithm: str = "pde",
    population: int = 500,
    iterations: int = 100,
    seed: int | None = None,
    callback: Callable[[Progress], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    threads: int | None = None,
    **options,
) -> Plan:
    """Optimise a path for ``problem`` (paper defaults) and return the :class:`Plan`.

    threads: planner threads (numba) for this call; None keeps numba's setting.
    Raises :class:`pde_search.optimizers.Cancelled` when ``cancel()`` turns True.
    """
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    cls = get_optimizer(algorithm)
    solver = cls(problem, population=population, iterations=iterations, seed=seed, callback=callback,
                 cancel=cancel, **options)
    return Plan(problem, frame, solver.solve())
