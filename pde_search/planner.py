"""One call from a problem to a plan: the function the CLI and the worker use.

Every plan reports what will really be flown. The optimiser returns either a flight plan
(``flyable_pde``, the default: its genes are legs, its fitness the flown J already) or the
paper's idealised path (every algorithm of the paper's comparison), which becomes the
flight plan of its turning points (:func:`pde_search.flight.paths.path_flight_plan`). The
flight model then predicts the trajectory and the camera's looks along it
(:func:`pde_search.flight.flown.predict_flight`), and their cumulative detection curve is
the plan's J in flight, beside the idealised J the paper's algorithms optimise.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .flight.flown import FlownPrediction, predict_flight
from .flight.paths import path_flight_plan
from .flight.vehicle import ArduCopter, Vehicle
from .flight.wind import check_wind
from .geo import LocalFrame
from .model.looks import Looks
from .model.mixture import make_evaluator, scenario_report
from .model.posterior import region_report
from .model.problem import Problem
from .optimizers import OptimizeResult, Progress, get_optimizer

#: the algorithm of the CLI and the API when none is named: the flyable planner
DEFAULT_ALGORITHM = "flyable_pde"


@dataclass
class Plan:
    """A solved problem, with the frame that places it on the Earth, the vehicle it was
    planned for, and what the flight model predicts that vehicle will fly.

    result: the optimiser's; flight: the flight plan, its predicted trajectory and looks;
    flown_curve: cumulative detection probability after each flown look (time order;
    counting the fixed looks first when there are any); fixed: looks that were already
    taken (earlier sorties, other vehicles), or None; scenarios: for a mixture target, what the
    flown looks found out per scenario (:func:`pde_search.model.mixture.scenario_report`), else None;
    regions: for a prior of regions, what they found out per region and outside them
    (:func:`pde_search.model.posterior.region_report`), else None.
    """

    problem: Problem
    frame: LocalFrame
    result: OptimizeResult
    vehicle: Vehicle
    flight: FlownPrediction
    flown_curve: np.ndarray
    fixed: Looks | None = None
    scenarios: list[dict] | None = None
    regions: dict | None = None

    @property
    def detection_probability(self) -> float:
        """J in flight: after the last flown look (the fixed looks included)."""
        if len(self.flown_curve):
            return float(self.flown_curve[-1])
        return 0.0 if self.fixed is None else float(self.result.fitness)

    @property
    def idealised(self) -> bool:
        """Whether the optimiser scored the paper's idealised looks (not the flown ones)."""
        return self.result.flight_plan is None


@contextlib.contextmanager
def numba_threads(threads: int | None):
    """numba's thread count for the block (None keeps it); restored afterwards."""
    if threads is None:
        yield
        return
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def make_plan(
    problem: Problem,
    frame: LocalFrame,
    *,
    algorithm: str = DEFAULT_ALGORITHM,
    population: int = 500,
    iterations: int = 100,
    seed: int | None = None,
    vehicle: Vehicle | None = None,
    fixed: Looks | None = None,
    callback: Callable[[Progress], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    threads: int | None = None,
    **options,
) -> Plan:
    """Optimise ``problem`` (paper budget by default) and predict what the plan flies.

    vehicle: the autopilot's parameters for the flight model (default ArduCopter with the
    logs' parameters); fixed: looks already taken, counted in every J; threads: planner
    threads (numba) for this call, None keeps numba's setting. Raises
    :class:`pde_search.optimizers.Cancelled` when ``cancel()`` turns True.
    """
    vehicle = vehicle if vehicle is not None else ArduCopter()
    check_wind(vehicle, problem.rho_min_m / problem.dt_s)  # a wind it cannot fly against: names wind.speed_mps
    cls = get_optimizer(algorithm)
    with numba_threads(threads):
        evaluator = make_evaluator(problem, fixed=fixed)  # a mixture target: J = sum of w_k J_k
        if cls.uses_vehicle:
            options["vehicle"] = vehicle
        solver = cls(problem, population=population, iterations=iterations, seed=seed, evaluator=evaluator,
                     callback=callback, cancel=cancel, **options)
        result = solver.solve()
        if result.flight_plan is not None:  # the optimiser planned the flight: its looks are the flown ones
            flight = result.flight  # predicted when the optimiser decoded its best genes: not twice
            if flight is None or not flight.predicts(problem, result.flight_plan, vehicle):
                flight = predict_flight(problem, result.flight_plan, vehicle)
            flown_curve = result.curve
        else:
            flight = predict_flight(problem, path_flight_plan(problem, result.path.xs, result.path.ys), vehicle)
            flown_curve = evaluator.looks_curve(flight.looks)
        scenarios = scenario_report(evaluator, flight.looks)
        regions = region_report(problem, flight.looks, fixed)  # a prior of regions: POD and posterior POA
    return Plan(problem, frame, result, vehicle, flight, flown_curve,
                fixed if fixed is not None and len(fixed) else None, scenarios, regions)
