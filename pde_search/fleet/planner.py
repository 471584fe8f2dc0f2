"""Plan a fleet: one search, K paths, one J, no conflicts.

J of the fleet is J of the union of every vehicle's looks (a cell seen by two vehicles is
seen twice), scored by one evaluator. J is monotone submodular in the looks, so

1. **sequential greedy**: plan vehicle 0, then vehicle 1 against vehicle 0's looks (they are
   the fixed looks of its evaluator), and so on, is within a factor 1/2 of the best fleet
   plan for the vehicles' planners' own results;
2. **coordinate ascent**: for ``rounds`` rounds re-plan every vehicle with all the others
   fixed, warm-started from its current genes (never worse: the best genes ever scored are
   kept; each round's fleet J is recorded in ``history``);
3. optionally (``joint=True``) the joint check: one DE over all vehicles' genes at once,
   warm-started from that fleet (:mod:`pde_search.fleet.joint`);
4. the best fleet found is returned (ascent and the joint check only replace plans when the
   fleet J rises).

Every vehicle is planned by :class:`pde_search.fleet.encoding.FleetFlyablePDE`, whose
candidates must keep the deconfliction against the tracks of the vehicles already planned
and the climbs of those not yet planned (:mod:`pde_search.fleet.timeline`). The returned
fleet is checked once more with the flight model's ``Trajectory`` of every vehicle; a
violation there, or a vehicle that found no feasible plan, raises
:class:`pde_search.errors.InvalidParameter` (field ``fleet``): no plan with a violation
is ever returned.

Shares (:class:`FleetPlan`): ``standalone`` J_i is J of vehicle i's looks alone;
``marginal`` is J(fleet) - J(fleet without i), what i adds to the others; ``overlap`` of a
pair is J_i + J_j - J({i, j}), the probability both would claim (the double counting of
adding standalone shares); ``redundancy`` = sum of standalone J_i - J(fleet).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InvalidParameter
from ..flight.flown import FlownPrediction, predict_flight
from ..geo import LocalFrame
from ..model.fitness import FastEvaluator
from ..model.looks import Looks
from ..model.problem import Problem
from ..optimizers import Progress
from ..optimizers.legs import LegEncoding
from ..planner import numba_threads
from .encoding import Constraint, FleetFlyablePDE
from .joint import JointEncoding, JointPDE
from .spec import FleetSpec, vehicle_problem
from .timeline import (
    SeparationReport,
    Timeline,
    climb_track,
    pair_conflict,
    required_m,
    separation_report,
    time_grid,
    track_of,
    unavoidable_conflict,
)


@dataclass
class VehiclePlan:
    """One vehicle's part of a fleet plan: its problem, parameters, genes and predicted flight;
    standalone and marginal J (module doc)."""

    index: int
    name: str
    problem: Problem
    flight: FlownPrediction
    genes: np.ndarray
    vehicle: object
    standalone: float = 0.0
    marginal: float = 0.0
    seed: int = 0

    @property
    def looks(self) -> Looks:
        return self.flight.looks


@dataclass
class FleetPlan:
    """A planned fleet: the search problem and frame, the spec, one :class:`VehiclePlan` per
    vehicle, the fleet's J and cumulative curve over all looks (time order), the pairwise
    overlap and redundancy, the separation report, and fleet J after the greedy pass and each
    ascent round (``history``)."""

    problem: Problem
    frame: LocalFrame | None
    spec: FleetSpec
    vehicles: list[VehiclePlan]
    detection_probability: float
    curve: np.ndarray
    overlap: dict
    redundancy: float
    separation: SeparationReport
    history: list[float] = field(default_factory=list)
    seed: int = 0
    evaluations: int = 0
    elapsed_s: float = 0.0

    @property
    def looks(self) -> Looks:
        return Looks.concat([v.looks for v in self.vehicles])

    def summary(self) -> dict:
        """JSON-ready fleet summary (what the GeoJSON and the API report)."""
        return {
            "vehicles": len(self.vehicles),
            "detection_probability": self.detection_probability,
            "shares": [{"vehicle": v.index, "name": v.name, "standalone": v.standalone, "marginal": v.marginal,
                        "looks": len(v.looks), "altitude_m": v.problem.altitude_m,
                        "t0_after_last_seen_s": v.problem.t_start_s, "seed": v.seed} for v in self.vehicles],
            "overlap": [{"vehicles": list(k), "probability": val} for k, val in self.overlap.items()],
            "redundancy": self.redundancy,
            "deconfliction": {"mode": self.spec.deconfliction.mode,
                              "min_separation_m": self.spec.deconfliction.min_separation_m,
                              "vertical_separation_m": self.spec.deconfliction.vertical_separation_m,
                              "stagger_s": self.spec.deconfliction.stagger_s,
                              "sample_s": self.spec.deconfliction.sample_s,
                              **self.separation.to_dict()},
            "history": list(self.history),
            "seed": self.seed,
            "evaluations": self.evaluations,
            "elapsed_s": self.elapsed_s,
            "share_definitions": {
                "standalone": "J of the vehicle's looks alone",
                "marginal": "J(fleet) - J(fleet without the vehicle)",
                "overlap": "J_i + J_j - J(looks of i and j): probability both claim",
                "redundancy": "sum of standalone J - J(fleet)",
            },
        }


def _names(spec: FleetSpec) -> list[str]:
    return [v.name or f"uav{i + 1}" for i, v in enumerate(spec.vehicles)]


class _Fleet:
    """Problems, timelines, time grid and the current plan of every vehicle."""

    def __init__(self, problem: Problem, spec: FleetSpec):
        spec.validate(problem)
        self.problem = problem
        self.spec = spec
        self.dec = spec.deconfliction
        self.problems = [vehicle_problem(problem, spec, i) for i in range(len(spec))]
        self.vehicles = [v.vehicle for v in spec.vehicles]
        self.timelines = [Timeline.of(p, v) for p, v in zip(self.problems, self.vehicles)]
        self.T = time_grid(self.timelines, math.hypot(problem.width_m, problem.height_m), self.dec.sample_s)
        self.climbs = [climb_track(self.T, tl) for tl in self.timelines]
        self.genes: list[np.ndarray | None] = [None] * len(spec)
        self.flights: list[FlownPrediction | None] = [None] * len(spec)
        self.tracks: list[np.ndarray | None] = [None] * len(spec)
        self._check_climbs()

    def _check_climbs(self) -> None:
        """Climbs are fixed by the spec: two that conflict make the fleet infeasible whatever the plan; so do
        the conflicts :func:`~pde_search.fleet.timeline.unavoidable_conflict` finds."""
        d_v = self.dec.vertical_gap_m
        for j in range(len(self.spec)):
            for i in range(j):
                r = required_m(self.dec, self.timelines[i], self.timelines[j])
                v, dmin = pair_conflict(*self.climbs[i], *self.climbs[j], r, d_v)
                if v > 0:
                    raise InvalidParameter(
                        f"fleet.vehicles[{j}].start_xy",
                        f"vehicles[{j}] and vehicles[{i}] climb at the same time {dmin:.1f} m apart; they need "
                        f"{r:.1f} m (min_separation_m {self.dec.min_separation_m:g} m plus "
                        f"{r - self.dec.min_separation_m:.1f} m "
                        "for the sampling): move a start, or delay one take-off (takeoff_delay_s or "
                        "deconfliction.stagger_s)")
        # what every plan has in common besides the climbs: a vehicle that can be neither down nor far
        # enough when another climbs, two descents at one launch point that no order of landings keeps apart
        found = unavoidable_conflict(self.dec, self.T, self.timelines,
                                     math.hypot(self.problem.width_m, self.problem.height_m))
        if found is not None:
            k, name, reason = found
            raise InvalidParameter(f"fleet.vehicles[{k}].{name}", reason)

    def constraint(self, i: int) -> Constraint:
        """What vehicle i must avoid: the planned vehicles' tracks and the others' climbs."""
        others, req = [], []
        for j in range(len(self.spec)):
            if j == i:
                continue
            others.append(self.tracks[j] if self.tracks[j] is not None else self.climbs[j])
            req.append(required_m(self.dec, self.timelines[i], self.timelines[j]))
        arr = np.array(others) if others else np.zeros((0, 3, self.T.shape[0]))
        return Constraint(self.T, arr, np.array(req), self.dec.vertical_gap_m, self.timelines[i])

    def fixed(self, i: int) -> Looks:
        return Looks.concat([f.looks for j, f in enumerate(self.flights) if j != i and f is not None])


def _seed_for(seed: int, round_: int, i: int) -> int:
    return int((seed + 1_000_003 * round_ + 7_919 * i) % (2**63))


def plan_fleet(
    problem: Problem,
    spec: FleetSpec,
    *,
    frame: LocalFrame | None = None,
    population: int = 500,
    iterations: int = 100,
    seed: int | None = None,
    rounds: int = 1,
    joint: bool = False,
    legs: int | None = None,
    callback: Callable[[Progress], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    threads: int | None = None,
) -> FleetPlan:
    """Plan every vehicle of ``spec`` for the search ``problem`` (module doc).

    population, iterations: each vehicle's planner budget per pass; rounds: coordinate-ascent
    rounds after the greedy pass (0-3); seed: recorded, every vehicle's planner seed derives
    from it; callback: Progress over the whole fleet (iteration = passes done x (iterations + 1)
    + the planner's iteration). Raises InvalidParameter for a bad spec or an infeasible fleet,
    :class:`pde_search.optimizers.Cancelled` when ``cancel()`` turns True.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, int) or not 0 <= rounds <= 3:
        raise InvalidParameter("fleet.rounds", f"must be an integer in [0, 3], got {rounds!r}")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**31))
    t_begin = time.perf_counter()
    fleet = _Fleet(problem, spec)
    k = len(spec)
    names = _names(spec)
    joint = bool(joint) and k > 1
    passes = k * (1 + (rounds if k > 1 else 0)) + (1 if joint else 0)
    per_pass = iterations + 1
    evaluations = 0
    seeds = [0] * k
    history: list[float] = []
    state = {"pass": 0}

    def progress(p: Progress):
        if callback is not None:
            callback(Progress(state["pass"] * per_pass + p.iteration, passes * per_pass - 1, p.best_fitness,
                              evaluations + p.evaluations))

    base_evaluator = FastEvaluator(problem)

    def fleet_j() -> float:
        return base_evaluator.looks_fitness(Looks.concat([f.looks for f in fleet.flights]))

    def plan_one(i: int, round_: int) -> tuple[np.ndarray, FlownPrediction, float, int]:
        nonlocal evaluations
        p = fleet.problems[i]
        s = _seed_for(seed, round_, i)
        evaluator = FastEvaluator(p, fixed=fleet.fixed(i))
        solver = FleetFlyablePDE(p, constraint=fleet.constraint(i), warm_start=fleet.genes[i], vehicle_index=i,
                                 vehicle=fleet.vehicles[i], legs=legs, population=population, iterations=iterations,
                                 seed=s, evaluator=evaluator, callback=progress, cancel=cancel)
        result = solver.solve()
        evaluations += result.evaluations
        state["pass"] += 1
        if solver.best_fitness < 0:
            raise InvalidParameter(
                "fleet", f"vehicles[{i}] ({names[i]}) found no plan that keeps the deconfliction "
                         f"({spec.deconfliction.mode}, min_separation_m "
                         f"{spec.deconfliction.min_separation_m:g} m) from "
                         "the other vehicles; separate the starts or altitude bands, or stagger the take-offs")
        flight = result.flight  # the decoding's prediction, when it is this one: not twice
        if flight is None or not flight.predicts(p, result.flight_plan, fleet.vehicles[i], i):
            flight = predict_flight(p, result.flight_plan, fleet.vehicles[i], vehicle_index=i)
        return result.genes, flight, solver.best_fitness, s

    with numba_threads(threads):
        for i in range(k):  # sequential greedy
            fleet.genes[i], fleet.flights[i], _, seeds[i] = plan_one(i, 0)
            fleet.tracks[i] = track_of(fleet.T, fleet.timelines[i], fleet.flights[i].trajectory)
        history.append(fleet_j())
        for r in range(1, rounds + 1 if k > 1 else 1):  # coordinate ascent
            for i in range(k):
                before = (fleet.genes[i], fleet.flights[i], fleet.tracks[i])
                j_before = fleet_j()
                fleet.genes[i], fleet.flights[i], _, s = plan_one(i, r)
                fleet.tracks[i] = track_of(fleet.T, fleet.timelines[i], fleet.flights[i].trajectory)
                if fleet_j() <= j_before:  # keep the better fleet
                    fleet.genes[i], fleet.flights[i], fleet.tracks[i] = before
                else:
                    seeds[i] = s
            history.append(fleet_j())
        if joint:  # the joint check over every vehicle's genes at once
            j_before = fleet_j()
            genes, j_joint, evals = _joint_check(fleet, population, iterations, _seed_for(seed, 99, 0), progress,
                                                 cancel, legs)
            evaluations += evals
            state["pass"] += 1
            if j_joint > j_before:
                for i, g in enumerate(genes):
                    enc = LegEncoding(fleet.problems[i], fleet.vehicles[i], legs=legs,
                                      evaluator=FastEvaluator(fleet.problems[i]), vehicle_index=i)
                    fleet.genes[i] = g
                    fleet.flights[i] = predict_flight(fleet.problems[i], enc.flight_plan(g), fleet.vehicles[i],
                                                      vehicle_index=i)
                    fleet.tracks[i] = track_of(fleet.T, fleet.timelines[i], fleet.flights[i].trajectory)
            history.append(fleet_j())
        report = separation_report(fleet.tracks, fleet.timelines, spec.deconfliction)
        if report.violations:
            i, j = report.violations[0]
            raise InvalidParameter("fleet", f"vehicles[{i}] and vehicles[{j}] come {report.pairs[(i, j)]:.1f} m "
                                            f"close; the plan is refused (required {report.required_m[(i, j)]:.1f} m)")
        plans = [VehiclePlan(i, names[i], fleet.problems[i], fleet.flights[i], fleet.genes[i], fleet.vehicles[i],
                             seed=seeds[i]) for i in range(k)]
        all_looks = Looks.concat([v.looks for v in plans])
        j_fleet = base_evaluator.looks_fitness(all_looks)
        curve = base_evaluator.looks_curve(all_looks) if len(all_looks) else np.zeros(0)
        for v in plans:
            v.standalone = base_evaluator.looks_fitness(v.looks)
            v.marginal = j_fleet - base_evaluator.looks_fitness(
                Looks.concat([w.looks for w in plans if w.index != v.index]))
        overlap = {}
        for j in range(k):
            for i in range(j):
                pair = base_evaluator.looks_fitness(Looks.concat([plans[i].looks, plans[j].looks]))
                overlap[(i, j)] = plans[i].standalone + plans[j].standalone - pair
        redundancy = sum(v.standalone for v in plans) - j_fleet
    return FleetPlan(problem, frame, spec, plans, float(j_fleet), curve, overlap, float(redundancy), report, history,
                     int(seed), evaluations, time.perf_counter() - t_begin)


def _joint_check(fleet: _Fleet, population: int, iterations: int, seed: int, callback, cancel, legs):
    """Run JointPDE from the current fleet: (genes per vehicle, best fleet J, evaluations)."""
    encs = [LegEncoding(p, v, legs=legs, evaluator=FastEvaluator(p), vehicle_index=i)
            for i, (p, v) in enumerate(zip(fleet.problems, fleet.vehicles))]
    k = len(encs)
    req = np.zeros((k, k))
    for j in range(k):
        for i in range(j):
            req[i, j] = req[j, i] = required_m(fleet.dec, fleet.timelines[i], fleet.timelines[j])
    enc = JointEncoding(fleet.problem, encs, fleet.T, fleet.timelines, req, fleet.dec.vertical_gap_m)
    solver = JointPDE(fleet.problem, encoding=enc, warm_start=np.concatenate(fleet.genes), population=population,
                      iterations=iterations, seed=seed, callback=callback, cancel=cancel)
    result = solver.solve()
    return enc.split(solver.best_genes), float(solver.best_fitness), result.evaluations


def check_fleet(problem: Problem, spec: FleetSpec) -> None:
    """Every check :func:`plan_fleet` makes before planning (fields, altitude bands, climbs that
    conflict whatever the plan), without planning: raises InvalidParameter."""
    _Fleet(problem, spec)
