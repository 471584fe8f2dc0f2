"""Optimisers, selectable by name (``algorithm`` in the CLI and the API)."""
from __future__ import annotations

from ..camera import InvalidParameter
from .base import Cancelled, OptimizeResult, Optimizer, Progress
from .pde import PolarDE

#: name -> optimiser class. Other algorithms register here beside PDE.
ALGORITHMS: dict[str, type[Optimizer]] = {PolarDE.name: PolarDE}


def get_optimizer(name: str) -> type[Optimizer]:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise InvalidParameter("algorithm", f"unknown algorithm {name!r}; choose one of {sorted(ALGORITHMS)}") from None


__all__ = ["ALGORITHMS", "Cancelled", "OptimizeResult", "Optimizer", "Progress", "PolarDE", "get_optimizer"]
