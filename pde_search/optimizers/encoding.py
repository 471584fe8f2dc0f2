"""What an optimiser's genes mean: an encoding.

Every optimiser searches a box of genes; the encoding says which box, scores a whole
population in parallel (J, by the run sweep), and turns the best genes into what the
plan reports. Two encodings exist:

- :class:`PolarEncoding`, the paper's (SPEC section 5): (rho_k, psi_k) per look, the
  vehicle at waypoint k facing psi_k at ``t_start + k dt``; J of those idealised looks.
  Every algorithm of the paper's comparison uses it.
- :class:`pde_search.optimizers.legs.LegEncoding`: legs of a flight plan, J of the looks
  the flight model predicts the camera takes along the flown trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..flight.flown import FlownPrediction
from ..flight.trajectory import FlightPlan
from ..model.fitness import FastEvaluator
from ..model.looks import Looks, path_looks
from ..model.mixture import make_evaluator
from ..model.path import Path, gene_bounds, uniform_genes
from ..model.problem import Problem


@dataclass
class Decoded:
    """What genes decode to: the paper's path (polar encoding) or a flight plan (legs), the
    looks J is computed on, and the cumulative detection curve over them (time order); flight: the
    flight model's prediction of the flight plan (its looks are ``looks``), when it made one."""

    looks: Looks
    curve: np.ndarray
    path: Path | None = None
    flight_plan: FlightPlan | None = None
    flight: FlownPrediction | None = None


class Encoding:
    """Interface: ``lower``/``upper`` gene bounds, ``evaluator`` (a :class:`FastEvaluator`, whose
    ``evaluations`` counter every evaluation increments), :meth:`random`,
    :meth:`population_fitness`, :meth:`decode`."""

    lower: np.ndarray
    upper: np.ndarray
    evaluator: FastEvaluator

    @property
    def active_genes(self) -> int:
        """How many leading genes can change J (all, unless the encoding knows better); an
        optimiser may leave the others as they are."""
        return int(self.lower.size)

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, D) genes drawn uniformly within the bounds."""
        return rng.uniform(self.lower, self.upper, size=(n, self.lower.size))

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def decode(self, genes: np.ndarray) -> Decoded:
        raise NotImplementedError


class PolarEncoding(Encoding):
    """The paper's polar genes (pde_search.model.path) scored on their idealised looks."""

    def __init__(self, problem: Problem, evaluator: FastEvaluator | None = None):
        self.problem = problem
        self.evaluator = evaluator if evaluator is not None else make_evaluator(problem)
        self.lower, self.upper = gene_bounds(problem)

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return uniform_genes(self.problem, rng, n)

    @property
    def active_genes(self) -> int:
        """The genes of the looks the drift leaves within reach of the map
        (:func:`pde_search.model.fitness.reachable_looks`): the later looks' genes cannot change J."""
        return 2 * int(self.evaluator.n_reachable)

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        return self.evaluator.population_fitness(genes)

    def decode(self, genes: np.ndarray) -> Decoded:
        path = Path.from_genes(self.problem, genes)
        looks = path_looks(self.problem, path.xs, path.ys, path.psis)
        return Decoded(looks=looks, curve=self.evaluator.looks_curve(looks), path=path)
