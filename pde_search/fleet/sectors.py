"""The field teams' baseline for several drones: the area split into K sectors, one IAMSAR
pattern each.

The search area [0, W] x [0, H] is cut into K equal strips (across x or across y, both
tried). Each vehicle flies one pattern in one sector, from its own start:

- a parallel track (IAMSAR PS) covering the sector: tracks along either side of the strip,
  track spacing 1, 1.5 or 2 footprint widths, from any of the sector's four corners (the
  first and last tracks half a spacing inside the sector);
- or an expanding square (IAMSAR SS) from the sector's point nearest the drifted datum
  (the last known position moved by the drift to mid-sortie), legs S, S, 2S, 2S, ...,
  first leg along each of the four axes, either turn side, S 1, 1.5 or 2 footprint widths.

Every candidate is flown as legs at the vehicle's top speed by the flight model, cut at the
time budget, and scored on its predicted looks (:class:`pde_search.optimizers.legs.LegEncoding`,
the same J in flight as the planner's); each vehicle takes the best pattern of its sector,
and the vehicles are assigned to the sectors by the permutation with the largest sum of
their J (all K! are tried). The fleet's J is J of the union of the chosen patterns' looks.
The sectors are disjoint, but the transits from the starts are not: the baseline's smallest
separation is reported, not enforced.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..flight.flown import FlownPrediction, predict_flight
from ..model.fitness import FastEvaluator
from ..model.looks import Looks
from ..model.problem import Problem
from ..optimizers.legs import LegEncoding
from ..optimizers.patterns import expanding_square_polyline
from .spec import FleetSpec, vehicle_problem
from .timeline import Timeline, separation_report, time_grid, track_of

SPACING_FACTORS = (1.0, 1.5, 2.0)
#: legs of a sector pattern's flight plan (a parallel track over a long strip has many turns)
PATTERN_LEGS = 200


def sectors(problem: Problem, k: int, axis: str) -> list[tuple[float, float, float, float]]:
    """K equal strips (x0, y0, x1, y1) of the area, cut across ``axis`` ('x': side by side in x)."""
    w, h = problem.width_m, problem.height_m
    if axis == "x":
        return [(w * i / k, 0.0, w * (i + 1) / k, h) for i in range(k)]
    return [(0.0, h * i / k, w, h * (i + 1) / k) for i in range(k)]


def parallel_track_in(sector, spacing: float, along_x: bool, corner: int) -> np.ndarray:
    """Vertices of a boustrophedon over ``sector``, tracks along x (or y), from ``corner``
    (0 SW, 1 SE, 2 NW, 3 NE)."""
    x0, y0, x1, y1 = sector
    if along_x:
        lo, hi, a0, a1 = y0, y1, x0, x1
    else:
        lo, hi, a0, a1 = x0, x1, y0, y1
    inset = min(spacing / 2.0, (hi - lo) / 2.0)
    n = max(1, int(math.floor((hi - lo - 2 * inset) / spacing + 1e-9)) + 1)
    across = lo + inset + spacing * np.arange(n)
    across = across[across <= hi - inset + 1e-9] if n > 1 else np.array([(lo + hi) / 2.0])
    flip_along = corner in (1, 3) if along_x else corner in (2, 3)
    flip_across = corner in (2, 3) if along_x else corner in (1, 3)
    if flip_across:
        across = across[::-1]
    ends = (a1, a0) if flip_along else (a0, a1)
    pts = []
    for q, c in enumerate(across):
        e0, e1 = ends if q % 2 == 0 else ends[::-1]
        pts.extend([(e0, c), (e1, c)])
    pts = np.array(pts)
    return pts if along_x else pts[:, ::-1].copy()


@dataclass
class SectorPlan:
    """The baseline's result: fleet J, each vehicle's sector, pattern, standalone J and flight,
    and the smallest separation its tracks reach."""

    detection_probability: float
    axis: str
    assignment: list[int]
    patterns: list[dict]
    standalone: list[float]
    flights: list[FlownPrediction]
    min_separation_m: float | None

    @property
    def looks(self) -> Looks:
        return Looks.concat([f.looks for f in self.flights])


def _candidates(problem: Problem, sector, datum) -> list[tuple[dict, np.ndarray]]:
    fp = problem.footprint
    swath = 0.5 * (fp.w1 + fp.w2)
    start = np.asarray(problem.start_xy, float)
    out = []
    for sf in SPACING_FACTORS:
        s = sf * swath
        for along_x in (True, False):
            for corner in range(4):
                verts = parallel_track_in(sector, s, along_x, corner)
                out.append(({"pattern": "parallel_track", "spacing_m": s, "along": "x" if along_x else "y",
                             "corner": corner}, np.vstack([start, verts])))
        x0, y0, x1, y1 = sector
        csp = np.array([min(max(datum[0], x0), x1), min(max(datum[1], y0), y1)])
        total = problem.looks * problem.rho_max_m
        for theta in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
            for side in (1, -1):
                verts = expanding_square_polyline(csp, theta, side, s, total)
                verts[:, 0] = np.clip(verts[:, 0], x0, x1)
                verts[:, 1] = np.clip(verts[:, 1], y0, y1)
                out.append(({"pattern": "expanding_square", "spacing_m": s, "orientation_deg": math.degrees(theta),
                             "side": side, "csp": csp.tolist()}, np.vstack([start, verts])))
    return out


def sector_baseline(problem: Problem, spec: FleetSpec) -> SectorPlan:
    """The best sector split, assignment and patterns of the module doc."""
    spec.validate(problem)
    k = len(spec)
    problems = [vehicle_problem(problem, spec, i) for i in range(k)]
    vehicles = [v.vehicle for v in spec.vehicles]
    base = FastEvaluator(problem)
    t_mid = problem.t_start_s + 0.5 * problem.looks * problem.dt_s
    datum = np.asarray(problem.mu0_xy, float) + np.asarray(problem.target_velocity_xy_mps, float) * t_mid
    best = None
    for axis in (("x", "y") if k > 1 else ("x",)):
        secs = sectors(problem, k, axis)
        score = np.zeros((k, k))
        choice: dict = {}
        for i in range(k):
            enc = LegEncoding(problems[i], vehicles[i], legs=PATTERN_LEGS, evaluator=FastEvaluator(problems[i]))
            for s, sec in enumerate(secs):
                cands = _candidates(problems[i], sec, datum)
                genes = np.array([enc.genes_of_polyline(v) for _p, v in cands])
                fit = enc.population_fitness(genes)
                b = int(np.argmax(fit))
                score[i, s] = fit[b]
                choice[(i, s)] = (dict(cands[b][0], sector=list(sec)), genes[b], enc)
        perm = max(itertools.permutations(range(k)), key=lambda pm: sum(score[i, pm[i]] for i in range(k)))
        flights = []
        for i in range(k):
            _prm, g, enc = choice[(i, perm[i])]
            flights.append(predict_flight(problems[i], enc.flight_plan(g), vehicles[i], vehicle_index=i))
        j = base.looks_fitness(Looks.concat([f.looks for f in flights]))
        if best is None or j > best.detection_probability:
            best = SectorPlan(float(j), axis, list(perm), [choice[(i, perm[i])][0] for i in range(k)],
                              [base.looks_fitness(f.looks) for f in flights], flights, None)
    timelines = [Timeline.of(p, v) for p, v in zip(problems, vehicles)]
    T = time_grid(timelines, math.hypot(problem.width_m, problem.height_m), spec.deconfliction.sample_s)
    tracks = [track_of(T, tl, f.trajectory) for tl, f in zip(timelines, best.flights)]
    best.min_separation_m = separation_report(tracks, timelines, spec.deconfliction).min_horizontal_m if k > 1 else None
    return best
