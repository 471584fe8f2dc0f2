"""A target that is a weighted mixture of hypotheses (docs/model.md section 9, "Mixture of scenarios").

A search manager rarely knows the person's course: they know several weighted scenarios
("probably walking downhill at 0.5-1.5 m/s, any direction, a fifth of such subjects stay put").
Each scenario k is a belief the core already moves (SPEC section 4: a truncated Gaussian around
the shared mu0 with its own sigma_k, drifting at its own v_k), with probability w_k. Given the
scenario every look detects independently, so for any set of looks

    J = P(detected) = sum_k w_k J_k,    J_k = J of the looks against scenario k alone,

exactly, on the same grid and the same covering rule (the reference oracle's J per scenario,
weighted: ``tests/model/test_mixture.py``). After looks that found nothing the scenarios' weights are
``w_k (1 - J_k) / (1 - J)`` (Bayes), what :func:`scenario_report` tells the search manager.

- :func:`make_evaluator` is what every planner calls: a :class:`FastEvaluator` for a single
  target (today's code path, bit for bit), a :class:`MixtureEvaluator` otherwise.
- :class:`MixtureEvaluator` is a drop-in for :class:`FastEvaluator` (the optimisers' encodings
  call ``population_fitness``, ``looks_fitness``, ``looks_curve``...): one fast evaluator per
  scenario, weighted sum in scenario order. The looks' geometry is shared, the runs are not: a
  look covers other cells of b0 under each scenario's drift (cell centre + v_k t), so the run
  sweep runs once per scenario; the polar genes are decoded once per scenario (a few
  trigonometric calls per look, <2 % of a J), the flight-plan genes are flown once for all
  scenarios (:func:`pde_search.optimizers.legs._population_flown_j_mix`: the flight model is
  most of a flown J). A mixture of K scenarios costs at most K times one scenario per
  evaluation (bench/results/mixture.md).
- :func:`expand_target` turns the shorthands a search manager gives (an unknown course, a fan of
  courses, a speed range, a stationary share, a random-walk growth of sigma) into scenarios.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter
from .fitness import FastEvaluator
from .looks import Looks, path_looks
from .posterior import conditional_detection
from .problem import MAX_SCENARIOS, Problem, Scenario
from .regions import coarse_grid

#: course hypotheses of an unknown course (a full circle), when course_count is not given
DEFAULT_COURSES = 8
#: speed hypotheses of a speed range, when speed_count is not given
DEFAULT_SPEEDS = 3
#: a fan of courses narrower than a full circle gets one hypothesis per this many degrees (at least 3)
FAN_DEG_PER_COURSE = 45.0


def make_evaluator(problem: Problem, fixed: Looks | None = None):
    """The evaluator of ``problem``: :class:`FastEvaluator` for a single target (one scenario
    included), :class:`MixtureEvaluator` for a mixture of two or more."""
    if not problem.scenarios:
        return FastEvaluator(problem, fixed=fixed)
    if len(problem.scenarios) == 1:
        return FastEvaluator(problem.scenario_problems()[0][1], fixed=fixed)
    return MixtureEvaluator(problem, fixed=fixed)


class MixtureEvaluator:
    """J of looks and paths against a mixture target: sum_k w_k J_k, J in [0, 1].

    The same interface as :class:`FastEvaluator` (``looks_fitness``, ``looks_curve``, ``curve``,
    ``path_fitness``, ``population_fitness``, ``fixed_fitness``, ``fixed_looks``, ``n_reachable``,
    ``evaluations``, ``problem``, ``cell``), plus ``parts`` (one FastEvaluator per scenario),
    ``weights`` and :meth:`scenario_fitness`. ``evaluations`` counts mixture evaluations (one per
    candidate, whatever the number of scenarios).
    """

    def __init__(self, problem: Problem, fixed: Looks | None = None):
        if not problem.scenarios:
            raise ValueError("MixtureEvaluator needs a problem with scenarios (make_evaluator picks the evaluator)")
        self.problem = problem
        pairs = problem.scenario_problems()
        self.weights = np.array([w for w, _ in pairs], dtype=np.float64)
        self.parts = [FastEvaluator(p, fixed=fixed) for _, p in pairs]
        first = self.parts[0]
        self.cell = first.cell
        self.fixed_looks = first.fixed_looks
        #: the looks that can cover a cell under some scenario (the polar genes of the others cannot change J)
        self.n_reachable = max(e.n_reachable for e in self.parts)
        self.evaluations = 0
        self._stacked = None

    def __len__(self) -> int:
        return len(self.parts)

    def _sum(self, values):
        total = 0.0 * values[0]
        for w, v in zip(self.weights, values):
            total = total + w * v
        return total

    @property
    def fixed_fitness(self) -> float:
        """J(A) of the fixed looks alone (0 without any)."""
        return float(self._sum([e.fixed_fitness for e in self.parts]))

    def scenario_fitness(self, looks: Looks) -> np.ndarray:
        """J_k(A + looks) of each scenario alone (not weighted)."""
        self.evaluations += 1
        return np.array([e.looks_fitness(looks) for e in self.parts])

    def looks_fitness(self, looks: Looks) -> float:
        self.evaluations += 1
        return float(self._sum([e.looks_fitness(looks) for e in self.parts]))

    def looks_curve(self, looks: Looks) -> np.ndarray:
        """J(A + the first k looks in time order), k = 1..n: the weighted sum of the scenarios' curves."""
        self.evaluations += 1
        return self._sum([e.looks_curve(looks) for e in self.parts])

    def curve(self, xs, ys, psis) -> np.ndarray:
        return self.looks_curve(path_looks(self.problem, xs, ys, psis))

    def path_fitness(self, xs, ys, psis) -> float:
        return self.looks_fitness(path_looks(self.problem, xs, ys, psis))

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        """J for each row of a (P, 2N) array of polar genes: each scenario's parallel kernel, weighted."""
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = self._sum([e.population_fitness(genes) for e in self.parts])
        self.evaluations += genes.shape[0]
        return out

    def stacked(self) -> tuple:
        """The scenarios' beliefs for kernels that loop over them: (weights (K,), mass_x (K, nx), cum_x
        (K, nx + 1), mass_y (K, ny), vx (K,), vy (K,), fixed (a numba typed List of the K fixed sets))."""
        if self._stacked is None:
            from numba.typed import List

            fixed = List()
            for e in self.parts:
                fixed.append(e.fixed)
            self._stacked = (
                self.weights,
                np.ascontiguousarray(np.stack([e.mass_x for e in self.parts])),
                np.ascontiguousarray(np.stack([e.cum_x for e in self.parts])),
                np.ascontiguousarray(np.stack([e.mass_y for e in self.parts])),
                np.array([e.vx for e in self.parts], dtype=np.float64),
                np.array([e.vy for e in self.parts], dtype=np.float64),
                fixed,
            )
        return self._stacked


# ------------------------------------------------------------------ what the search found out
def scenario_report(evaluator, looks: Looks) -> list[dict] | None:
    """Per scenario, what ``looks`` (a sortie, after the evaluator's fixed looks A) found out; None for a
    single target.

    Rows in scenario order: ``weight`` (w_k, before any look), ``pod`` (the sortie's probability of
    detection if the person is in that scenario: [J_k(A + B) - J_k(A)] / (1 - J_k(A)), = J_k(B)
    without A), ``posterior_weight`` (the probability the person is in that scenario after the
    looks found nothing: w_k (1 - J_k(A + B)) / (1 - J(A + B)); null if J(A + B) = 1), and with a
    fixed set ``weight_before`` (the same after A alone).
    """
    if not isinstance(evaluator, MixtureEvaluator):
        return None
    w = evaluator.weights
    j_a = np.array([e.fixed_fitness for e in evaluator.parts])
    j_ab = evaluator.scenario_fitness(looks) if len(looks) else j_a.copy()
    left_ab = 1.0 - float(np.dot(w, j_ab))
    left_a = 1.0 - float(np.dot(w, j_a))
    rows = []
    for k in range(len(w)):
        row = {"weight": float(w[k]), "pod": conditional_detection(j_a[k], j_ab[k]),
               "posterior_weight": float(w[k] * (1.0 - j_ab[k]) / left_ab) if left_ab > 1e-15 else None}
        if len(evaluator.fixed_looks):
            row["weight_before"] = float(w[k] * (1.0 - j_a[k]) / left_a) if left_a > 1e-15 else None
        rows.append(row)
    return rows


def mixture_coarse_grid(problem: Problem, t_s: float | None = None) -> dict:
    """The mixture's belief at ``t_s`` (default mission start) on the coarse grid of
    :func:`pde_search.model.regions.coarse_grid`: ``mass[j][i]`` = sum_k w_k mass_x_k[i] mass_y_k[j]
    (j north, i east), and each scenario's separable masses (``scenarios``: weight, mass_x, mass_y)."""
    parts = [(w, coarse_grid(p, t_s)) for w, p in problem.scenario_problems()]
    g0 = parts[0][1]
    mass = np.zeros((g0["ny"], g0["nx"]))
    for w, g in parts:
        mass += w * np.outer(g["mass_y"], g["mass_x"])
    return {"t_since_last_seen_s": g0["t_since_last_seen_s"], "nx": g0["nx"], "ny": g0["ny"],
            "cell_x_m": g0["cell_x_m"], "cell_y_m": g0["cell_y_m"],
            "mass": [[float(v) for v in row] for row in mass], "mass_in_area": float(mass.sum()),
            "scenarios": [{"weight": float(w), "mass_x": g["mass_x"], "mass_y": g["mass_y"]} for w, g in parts]}


# ------------------------------------------------------------------ the search manager's shorthands
@dataclass(frozen=True)
class Hypothesis:
    """One scenario in a person's terms: weight, speed (m/s), compass course (degrees clockwise from north;
    any for a stationary one), sigma (m) when last seen."""

    weight: float
    speed_mps: float
    course_deg: float
    sigma_m: float

    def velocity_xy_mps(self) -> tuple[float, float]:
        """(east, north) m/s: speed x (sin course, cos course), the arithmetic of a single target's request."""
        course = math.radians(self.course_deg)
        return (self.speed_mps * math.sin(course), self.speed_mps * math.cos(course))


def course_hypotheses(course_deg: float | None, spread_deg: float | None, count: int | None) -> list[float]:
    """The compass courses of a target whose course is ``course_deg`` (None: unknown), spread over a fan of
    ``spread_deg`` degrees (None: no spread; >= 360 or an unknown course: the full circle), ``count`` of them
    (default 8 for the full circle, one per 45 degrees, at least 3, for a fan).

    Full circle: course_deg (or north) + i 360 / n. A fan: the centres of n equal sectors of the fan centred
    on course_deg, course_deg + spread ((i + 0.5) / n - 0.5): a uniform distribution over the fan."""
    if spread_deg is not None and not (math.isfinite(spread_deg) and spread_deg > 0):
        raise InvalidParameter("course_spread_deg", f"must be in (0, 360] degrees, got {spread_deg}")
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise InvalidParameter("course_count", f"must be an integer >= 1, got {count!r}")
    full = course_deg is None or (spread_deg is not None and spread_deg >= 360.0)
    if course_deg is None and spread_deg is not None and spread_deg < 360.0:
        raise InvalidParameter("course_spread_deg", f"a fan of {spread_deg:g} degrees needs its centre, course_deg "
                                                    "(omit both, or give 360, for an unknown course)")
    if full:
        n = DEFAULT_COURSES if count is None else count
        c0 = 0.0 if course_deg is None else float(course_deg)
        return [c0 + i * 360.0 / n for i in range(n)]
    if spread_deg is None:
        if count is not None:
            raise InvalidParameter("course_count", "needs an unknown course (course_deg omitted) or a fan "
                                                   "(course_spread_deg)")
        return [float(course_deg)]
    n = max(3, math.ceil(spread_deg / FAN_DEG_PER_COURSE - 1e-9)) if count is None else count
    return [float(course_deg) + spread_deg * ((i + 0.5) / n - 0.5) for i in range(n)]


def speed_hypotheses(speed_mps, count: int | None) -> list[float]:
    """A speed (m/s) or a range [lo, hi] with lo < hi split into ``count`` (default 3) equal shares, each
    at its centre: lo + (hi - lo)(i + 0.5) / n (a uniform distribution over the range)."""
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise InvalidParameter("speed_count", f"must be an integer >= 1, got {count!r}")
    if isinstance(speed_mps, (list, tuple)):
        if len(speed_mps) != 2:
            raise InvalidParameter("speed_mps", f"a range is [lo, hi] (two numbers), got {len(speed_mps)} numbers")
        lo, hi = (float(v) for v in speed_mps)
        if not lo < hi:
            raise InvalidParameter("speed_mps", f"a range [lo, hi] must be increasing (lo < hi), got [{lo:g}, {hi:g}]")
        n = DEFAULT_SPEEDS if count is None else count
        return [lo + (hi - lo) * (i + 0.5) / n for i in range(n)]
    if count is not None:
        raise InvalidParameter("speed_count", "needs a speed range, speed_mps: [lo, hi]")
    return [float(speed_mps)]


def expand_target(speed_mps, course_deg: float | None, sigma_m: float, *, course_spread_deg: float | None = None,
                  course_count: int | None = None, speed_count: int | None = None,
                  stationary_fraction: float = 0.0) -> list[Hypothesis]:
    """The hypotheses of the shorthands (docs/model.md section 9): every speed of :func:`speed_hypotheses` with
    every course of :func:`course_hypotheses`, sharing 1 - stationary_fraction equally (speed-major order), then
    a stationary one with the stationary fraction. A stationary target (speed 0) is one hypothesis. Raises
    :class:`InvalidParameter` naming the shorthand (``speed_mps``, ``course_spread_deg``, ...)."""
    speeds = speed_hypotheses(speed_mps, speed_count)
    f = float(stationary_fraction)
    if not (math.isfinite(f) and 0.0 <= f < 1.0):
        raise InvalidParameter("stationary_fraction", f"must be in [0, 1), got {stationary_fraction}")
    moving = any(s > 0 for s in speeds)
    if not moving:
        for name, v in (("course_spread_deg", course_spread_deg), ("course_count", course_count)):
            if v is not None:
                raise InvalidParameter(name, "needs a moving target (speed_mps > 0)")
        if f > 0:
            raise InvalidParameter("stationary_fraction", "needs a moving target (speed_mps > 0) to share with")
        return [Hypothesis(1.0, 0.0, 0.0 if course_deg is None else float(course_deg), float(sigma_m))]
    courses = course_hypotheses(course_deg, course_spread_deg, course_count)
    n = len(speeds) * len(courses) + (1 if f > 0 else 0)
    if n > MAX_SCENARIOS:
        raise InvalidParameter("scenarios", f"{len(speeds)} speeds x {len(courses)} courses"
                                            f"{' + 1 stationary' if f > 0 else ''} = {n} scenarios; at most "
                                            f"{MAX_SCENARIOS}: use fewer course_count / speed_count")
    share = (1.0 - f) / (len(speeds) * len(courses))
    hyps = [Hypothesis(share, s, c, float(sigma_m)) for s in speeds for c in courses]
    if f > 0:
        hyps.append(Hypothesis(f, 0.0, 0.0, float(sigma_m)))
    return hyps


def normalised_weights(weights) -> list[float]:
    """Relative weights (each > 0) scaled to sum 1."""
    ws = [float(w) for w in weights]
    for k, w in enumerate(ws):
        if not (math.isfinite(w) and w > 0):
            raise InvalidParameter(f"scenarios[{k}].weight", f"must be a positive number, got {w}")
    total = math.fsum(ws)
    return [w / total for w in ws]


def diffused_sigma(sigma_m: float, diffusion_m2ps: float, t_s: float) -> float:
    """sigma (m) of a belief that was ``sigma_m`` when the person was last seen and spreads as a 2-D random walk
    with diffusion coefficient D (m^2/s: each axis' variance grows by 2 D t), ``t_s`` seconds later:
    sqrt(sigma^2 + 2 D t). D = 0 gives sigma itself (no arithmetic)."""
    if diffusion_m2ps == 0:
        return float(sigma_m)
    return math.sqrt(float(sigma_m) ** 2 + 2.0 * float(diffusion_m2ps) * float(t_s))


def reference_time_s(problem: Problem) -> float:
    """The time (s after last seen) a diffusing belief's sigma is held at during the sortie: the mean look
    time t0 + (N + 1) dt / 2 (docs/model.md section 9)."""
    return float(problem.t_start_s) + 0.5 * (problem.looks + 1) * float(problem.dt_s)


def scenarios_of(hypotheses: list[Hypothesis], diffusion_m2ps: float, t_ref_s: float) -> tuple[Scenario, ...]:
    """The core's scenarios of the hypotheses, sigma grown by diffusion to ``t_ref_s``."""
    return tuple(Scenario(h.weight, diffused_sigma(h.sigma_m, diffusion_m2ps, t_ref_s), h.velocity_xy_mps())
                 for h in hypotheses)
