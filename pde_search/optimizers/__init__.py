"""Optimisers, selectable by name (``algorithm`` in the CLI and the API)."""
from __future__ import annotations

from ..errors import InvalidParameter
from .base import Cancelled, Optimizer, OptimizeResult, Progress
from .de import CartesianDE
from .flyable import FlyablePDE
from .ga import GA
from .gsk import GSK
from .gwo import GWO
from .patterns import ExpandingSquare, ParallelTrack
from .pde import PolarDE
from .pso import PSO
from .seeded import PatternSeededPDE

#: name -> optimiser class. Other algorithms register here beside PDE.
ALGORITHMS: dict[str, type[Optimizer]] = {
    cls.name: cls
    for cls in (FlyablePDE, PolarDE, CartesianDE, PSO, GA, GWO, GSK, ParallelTrack, ExpandingSquare,
                PatternSeededPDE)
}


def get_optimizer(name: str) -> type[Optimizer]:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise InvalidParameter("algorithm", f"unknown algorithm {name!r}; choose one of {sorted(ALGORITHMS)}") from None


__all__ = [
    "ALGORITHMS", "Cancelled", "ExpandingSquare", "FlyablePDE", "OptimizeResult", "Optimizer", "ParallelTrack",
    "PatternSeededPDE", "PolarDE", "Progress", "get_optimizer",
]
