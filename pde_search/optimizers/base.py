"""The interface every optimiser of the planner implements.

An optimiser is a solver object with clear state, in the style of scipy's
``DifferentialEvolutionSolver``: ``init_population()`` then one ``step()`` per
iteration, ``solve()`` running the whole budget with a progress callback after every
iteration and a cancel check. Every optimiser searches the same gene space (see
:mod:`pde_search.model.path`) with the same fast evaluator, so the worker and the CLI need
no special case for any of them.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, ClassVar, NamedTuple

import numpy as np

from ..errors import InvalidParameter
from ..flight.flown import FlownPrediction
from ..flight.trajectory import FlightPlan
from ..model.fitness import FastEvaluator
from ..model.looks import Looks
from ..model.mixture import make_evaluator
from ..model.path import Path
from ..model.problem import Problem
from .encoding import Encoding, PolarEncoding


class Progress(NamedTuple):
    """What the progress callback receives after each iteration (0 = initial population)."""

    iteration: int
    iterations: int
    best_fitness: float
    evaluations: int


class Cancelled(Exception):
    """Raised by :meth:`Optimizer.solve` when the cancel check returned True."""


@dataclass
class OptimizeResult:
    """Best genes found and what they decode to. path: the paper's path (polar encoding), or
    flight_plan: the legs (flight-plan encoding); looks: the looks J is computed on (the
    idealised looks of a path, the predicted flown looks of a flight plan); fitness = J;
    curve = the cumulative detection probability after each look (time order); elapsed_s
    wall time (s); flight: the flight model's prediction of flight_plan, made by the decoding
    (:meth:`FlownPrediction.predicts` says for which vehicle), or None."""

    algorithm: str
    seed: int
    genes: np.ndarray
    path: Path | None
    fitness: float
    curve: np.ndarray
    evaluations: int
    iterations: int
    elapsed_s: float
    history: list[float] = field(default_factory=list)
    looks: Looks | None = None
    flight_plan: FlightPlan | None = None
    flight: FlownPrediction | None = None


def _subclasses(cls: type) -> list[type]:
    """Every subclass of ``cls``, however deep."""
    out = []
    for sub in cls.__subclasses__():
        out += [sub] + _subclasses(sub)
    return out


class Optimizer:
    """Base class. Subclasses set ``name`` and implement ``init_population`` and ``step``.

    population, iterations: budget; seed: integer seed of numpy's PCG64 generator
    (a random one is drawn and recorded when None); callback(Progress) is called after
    every iteration; cancel() is polled after every iteration and stops the run with
    :class:`Cancelled` when it returns True.

    coarse_cell_m (m, optional; optimisers with ``supports_coarse``): score the initial
    population and all but the last ``fine_iterations`` iterations on a grid of this cell side
    (>= the problem's), then re-score the population on the problem's own grid (J of the same
    looks, the same fixed set) and run the last iterations there. The returned path, its J and
    its curve are always the problem's grid's; ``history`` and progress before the switch are
    the coarse grid's J. None (the default) scores every iteration on the problem's grid.
    Measured on a 1,500-look sortie at 0.25 m cells with 1 m coarse cells: about half the time;
    J within noise for ``pde``, 0.6 % lower for ``flyable_pde`` (bench/results/coarse_to_fine.md).
    """

    name: ClassVar[str] = "base"
    #: whether this optimiser uses ``population`` and ``iterations`` (patterns do not)
    iterative: ClassVar[bool] = True
    #: whether it plans for a vehicle's flight model (takes ``vehicle=``): its genes are a flight plan
    uses_vehicle: ClassVar[bool] = False
    #: whether it can score its early iterations on a coarser grid (``coarse_cell_m``): it keeps a
    #: population in ``genes`` / ``fitness`` that :meth:`rescore` re-scores at the switch
    supports_coarse: ClassVar[bool] = False
    #: whether the take-off (``problem.start_xy``) may lie outside the search area: the optimiser's
    #: first leg is then the transit in (a flight plan's legs; the paper's steps of at most rho_max
    #: per look start inside the area)
    takeoff_outside: ClassVar[bool] = False

    def __init__(
        self,
        problem: Problem,
        *,
        population: int = 500,
        iterations: int = 100,
        seed: int | None = None,
        evaluator: FastEvaluator | None = None,
        encoding: Encoding | None = None,
        callback: Callable[[Progress], None] | None = None,
        cancel: Callable[[], bool] | None = None,
        coarse_cell_m: float | None = None,
        fine_iterations: int = 10,
    ):
        if isinstance(population, bool) or not isinstance(population, int) or population < 4:
            raise InvalidParameter("population", f"must be an integer >= 4, got {population!r}")
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 0:
            raise InvalidParameter("iterations", f"must be an integer >= 0, got {iterations!r}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63):
            raise InvalidParameter("seed", f"must be an integer in [0, 2**63), got {seed!r}")
        if not getattr(self, "seeds_only", False):  # a pattern laying out another planner's seeds: no check
            self.check_takeoff(problem)
        self.problem = problem
        self.population_size = int(population)
        self.iterations = int(iterations)
        self.seed = int(np.random.SeedSequence().entropy % (2**31)) if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.encoding = encoding if encoding is not None else self.make_encoding(problem, evaluator)
        self.evaluator = self.encoding.evaluator
        self.lower, self.upper = self.encoding.lower, self.encoding.upper
        self.callback = callback
        self.cancel = cancel
        self.iteration = 0
        self.best_genes: np.ndarray | None = None
        self.best_fitness = -np.inf
        self.history: list[float] = []
        self._evaluations0 = self.evaluator.evaluations
        self._evaluations_before = 0  # evaluations of stages already left (the coarse grid's)
        self.coarse_cell_m, self.fine_iterations = self.check_coarse(problem, coarse_cell_m, fine_iterations)
        self._fine_encoding: Encoding | None = None  # set while the coarse grid scores
        #: a seeded population's candidates while the coarse grid scores (re-scored at the switch)
        self.seed_candidates: np.ndarray | None = None
        if self.coarse_cell_m is not None and self.fine_iterations < self.iterations:
            self._use_coarse_grid()

    @classmethod
    def check_takeoff(cls, problem: Problem) -> None:
        """:class:`InvalidParameter` naming ``start_xy`` when the take-off lies outside the search area
        and this optimiser does not fly a transit in (``takeoff_outside``)."""
        outside = problem.start_outside_m
        if outside > 0 and not cls.takeoff_outside:
            raise InvalidParameter("start_xy", f"lies {outside:.0f} m outside the search area: {cls.takeoff_refusal()}")

    @classmethod
    def takeoff_refusal(cls) -> str | None:
        """Why this optimiser cannot plan from a take-off outside the area (None when it can)."""
        if cls.takeoff_outside:
            return None
        # the registry's algorithms (pde_search.optimizers.ALGORITHMS, not imported here: it imports this module)
        # are this package's subclasses; the fleet planner's own subclass (pde_search.fleet) is not one
        ok = sorted({c.name for c in _subclasses(Optimizer)
                     if c.takeoff_outside and c.__module__.startswith(__package__ + ".")})
        return (f"{cls.name} plans steps that start inside it; a take-off outside the area is planned by "
                f"{', '.join(ok)} (the first leg is the transit in)")

    @classmethod
    def check_coarse(cls, problem: Problem, coarse_cell_m, fine_iterations=10) -> tuple[float | None, int]:
        """(coarse_cell_m as a float or None, fine_iterations) if this optimiser can score ``problem``'s
        early iterations on that grid; else :class:`InvalidParameter` naming the parameter. The rules:
        an optimiser with ``supports_coarse``, a finite cell no finer than the problem's, and the grid's
        own rules for it (no larger than the area, not too many cells per side)."""
        if isinstance(fine_iterations, bool) or not isinstance(fine_iterations, int) or fine_iterations < 0:
            raise InvalidParameter("fine_iterations", f"must be an integer >= 0, got {fine_iterations!r}")
        if coarse_cell_m is None:
            return None, fine_iterations
        if not cls.supports_coarse:
            raise InvalidParameter("coarse_cell_m", f"is not supported by {cls.name} (only by optimisers that "
                                                    "keep a population: pde, pde_seeded, flyable_pde)")
        if isinstance(coarse_cell_m, bool) or not isinstance(coarse_cell_m, (int, float)) \
                or not np.isfinite(coarse_cell_m) or coarse_cell_m < problem.cell_m:
            raise InvalidParameter("coarse_cell_m", f"must be a finite cell side >= the grid's (grid.cell_m, "
                                                    f"{problem.cell_m:g} m): the early iterations are scored on a "
                                                    f"coarser grid, never a finer one; got {coarse_cell_m!r}")
        try:
            problem.with_(cell_m=float(coarse_cell_m))  # the coarse grid's own rules (area, cells per side)
        except InvalidParameter as exc:
            raise InvalidParameter("coarse_cell_m", exc.reason) from None
        return float(coarse_cell_m), fine_iterations

    def _use_coarse_grid(self) -> None:
        """Score on the coarse grid from now on; the problem's own encoding waits for the switch."""
        fine = self.encoding
        coarse_problem = self.problem.with_(cell_m=self.coarse_cell_m)
        coarse = self.make_encoding(coarse_problem, make_evaluator(coarse_problem, fixed=fine.evaluator.fixed_looks))
        if not (np.array_equal(coarse.lower, fine.lower) and np.array_equal(coarse.upper, fine.upper)):
            raise AssertionError("the coarse grid's genes differ from the problem's")  # the cell never shapes genes
        self._fine_encoding = fine
        self._set_encoding(coarse)

    def _set_encoding(self, encoding: Encoding) -> None:
        self._evaluations_before += self.evaluator.evaluations - self._evaluations0
        self.encoding = encoding
        self.evaluator = encoding.evaluator
        self._evaluations0 = self.evaluator.evaluations

    def to_fine_grid(self) -> None:
        """The switch: the problem's own grid scores from now on; the population is re-scored there
        (:meth:`rescore`) and the best is tracked anew. Nothing happens on the problem's grid already."""
        if self._fine_encoding is None:
            return
        self._set_encoding(self._fine_encoding)
        self._fine_encoding = None
        self.best_fitness, self.best_genes = -np.inf, None
        self.rescore()

    def rescore(self) -> None:
        """Re-score the population on the current grid (optimisers with ``supports_coarse``)."""
        raise NotImplementedError

    def make_encoding(self, problem: Problem, evaluator: FastEvaluator | None) -> Encoding:
        """The encoding used when none is given: the paper's polar genes."""
        return PolarEncoding(problem, evaluator)

    # ---------------------------------------------------------------- helpers
    @property
    def evaluations(self) -> int:
        """J evaluations of this run, on every grid it used."""
        return self._evaluations_before + self.evaluator.evaluations - self._evaluations0

    def evaluate(self, genes: np.ndarray) -> np.ndarray:
        """Fitness of a (P, D) gene array, in parallel; tracks the best seen."""
        fit = self.encoding.population_fitness(genes)
        b = int(np.argmax(fit))
        if fit[b] > self.best_fitness:
            self.best_fitness = float(fit[b])
            self.best_genes = np.array(genes[b], dtype=float)
        return fit

    def random_genes(self, n: int) -> np.ndarray:
        return self.encoding.random(self.rng, n)

    def clip(self, genes: np.ndarray) -> np.ndarray:
        return np.clip(genes, self.lower, self.upper)

    def seeded_population(self, candidates: np.ndarray, seed_fraction: float) -> None:
        """The initial population: the best ``seed_fraction`` of the population size taken from
        ``candidates`` (genes, e.g. the IAMSAR patterns; at least one), the rest uniform."""
        fitness = self.evaluate(candidates)
        if self._fine_encoding is not None:  # scored on the coarse grid: kept for the switch (rescore)
            self.seed_candidates = candidates
        n_seed = max(1, min(len(candidates), int(round(seed_fraction * self.population_size))))
        best = np.argsort(-fitness, kind="stable")[:n_seed]
        uniform = self.random_genes(self.population_size - n_seed)
        self.genes = np.vstack([candidates[best], uniform])
        self.fitness = np.concatenate([fitness[best], self.evaluate(uniform)])

    # --------------------------------------------------------------- protocol
    def init_population(self) -> None:
        raise NotImplementedError

    def step(self) -> None:
        """One iteration of the algorithm."""
        raise NotImplementedError

    def _report(self) -> None:
        self.history.append(self.best_fitness)
        if self.callback is not None:
            self.callback(Progress(self.iteration, self.iterations, self.best_fitness, self.evaluations))
        if self.cancel is not None and self.cancel():
            raise Cancelled(f"cancelled after iteration {self.iteration}")

    def solve(self) -> OptimizeResult:
        t0 = time.perf_counter()
        self.init_population()
        self._report()
        while self.iteration < self.iterations:
            if self.iteration >= self.iterations - self.fine_iterations:
                self.to_fine_grid()
            self.step()
            self.iteration += 1
            self._report()
        self.to_fine_grid()  # fine_iterations = 0: the last population's best on the problem's grid
        evaluations = self.evaluations
        decoded = self.encoding.decode(self.best_genes)
        curve = decoded.curve
        return OptimizeResult(
            algorithm=self.name,
            seed=self.seed,
            genes=self.best_genes,
            path=decoded.path,
            fitness=float(curve[-1]) if len(curve) else float(self.evaluator.fixed_fitness),
            curve=curve,
            evaluations=evaluations,
            iterations=self.iteration,
            elapsed_s=time.perf_counter() - t0,
            history=list(self.history),
            looks=decoded.looks,
            flight_plan=decoded.flight_plan,
            flight=decoded.flight,
        )
