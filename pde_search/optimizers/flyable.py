"""PDE on the legs of a flight plan, scored on the looks the vehicle will really take.

``flyable_pde`` is the planner's default. The paper's optimisers score an idealised
vehicle that is at waypoint k facing psi_k exactly at k dt; a real autopilot slows for
every waypoint and turns at a limited rate, so their paths deliver far less in flight
than they promise (bench/results/flight.md). This optimiser searches flight plans
instead (:mod:`pde_search.optimizers.legs`: K legs with their own speed, optional hovers
that turn the camera), and the fitness is J of the looks the flight model predicts along
the flown trajectory, within the sortie's time budget N dt.

The search is the paper's PDE (DE/rand/1, F ~ U[0.1, 0.4] per gene, CR 0.9, greedy
selection, clamping), with the initial population seeded as ``pde_seeded`` does: every
candidate of the parallel-track and expanding-square grids (laid out for the speed the
vehicle really flies), flown as legs, and straight runs to the drifted datum are scored,
and the best ``seed_fraction`` of the population is taken from them; the rest is
uniform. Greedy selection keeps the best individual, so the plan detects at least as
much in flight as the best of those patterns flown as legs.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidParameter
from ..flight.vehicle import ArduCopter, Vehicle
from .legs import LegEncoding, vehicle_max_speed
from .patterns import ExpandingSquare, ParallelTrack, _intercept_time
from .pde import PolarDE

#: fraction of the pattern's nominal speed the vehicle keeps on average (corners, acceleration)
FLOWN_SPEED_FRACTION = 0.8


#: regions of a prior whose centres the seeds also aim at (the most probable ones)
SEED_REGIONS = 4


class FlyablePDE(PolarDE):
    """PolarDE's operators on :class:`LegEncoding` genes, seeded with patterns flown as legs.

    vehicle: the autopilot parameters the flight model uses (default ArduCopter); legs: K
    (default from the budget); seed_fraction: share of the initial population taken from
    the best seeds.
    """

    name = "flyable_pde"
    uses_vehicle = True
    takeoff_outside = True  # the first leg flies in from a take-off outside the area (legs.py)

    def __init__(self, problem, *, vehicle: Vehicle | None = None, legs: int | None = None,
                 seed_fraction: float = 0.1, **kw):
        if not 0.0 < seed_fraction <= 1.0:
            raise InvalidParameter("seed_fraction", f"must be in (0, 1], got {seed_fraction}")
        if legs is not None and (isinstance(legs, bool) or not isinstance(legs, int) or not 1 <= legs <= 200):
            raise InvalidParameter("legs", f"must be an integer in [1, 200], got {legs!r}")
        self.vehicle = vehicle if vehicle is not None else ArduCopter()
        self.n_legs = legs
        self.seed_fraction = float(seed_fraction)
        super().__init__(problem, **kw)

    def make_encoding(self, problem, evaluator):
        return LegEncoding(problem, self.vehicle, legs=self.n_legs, evaluator=evaluator)

    # ------------------------------------------------------------------- seeds
    def seed_genes(self) -> np.ndarray:
        """Genes of every pattern candidate and straight run, flown as legs."""
        enc = self.encoding
        p = self.problem
        v = min(p.rho_max_m / p.dt_s, vehicle_max_speed(self.vehicle))
        flown = p.with_(rho_max_m=max(v * FLOWN_SPEED_FRACTION * p.dt_s, p.rho_min_m))
        genes = []
        for datum in self._datums(flown):
            for cls in (ParallelTrack, ExpandingSquare):
                pattern = cls(datum, population=self.population_size, evaluator=self.evaluator, seed=self.seed,
                              seeds_only=True)
                for _params, vertices in pattern.candidate_paths():
                    genes.append(enc.genes_of_polyline(vertices))
            genes.extend(enc.genes_of_polyline(pts) for pts in self._straight_runs(datum))
        return self.clip(np.array(genes))

    @staticmethod
    def _datums(flown) -> list:
        """The problems whose datum (mu0) the seeds aim at: the problem's own; with a prior of regions, also
        the centre of each of the SEED_REGIONS most probable regions (of its part inside the area; positive POA):
        the seeds then search the segments, not only round the last known position. Each datum adds one set of
        pattern candidates (about a thousand) to score once."""
        if not flown.regions:
            return [flown]
        from ..model.prior import clipped_polygons

        polys = clipped_polygons(flown.width_m, flown.height_m, flown.regions)
        ranked = sorted((k for k, r in enumerate(flown.regions) if r.poa > 0), key=lambda k: -flown.regions[k].poa)
        out = [flown]
        for k in ranked[:SEED_REGIONS]:
            c = polys[k].representative_point() if not polys[k].centroid.within(polys[k]) else polys[k].centroid
            out.append(flown.with_(mu0_xy=(float(c.x), float(c.y))))
        return out

    def _straight_runs(self, flown):
        """From the start through the drifted datum (where the UAV meets the belief's mean), on
        to the area's edge; and the same with a hover at the datum."""
        start = np.asarray(flown.start_xy, float)
        mu0 = np.asarray(flown.mu0_xy, float)
        vel = np.asarray(flown.target_velocity_xy_mps, float)
        speed = flown.rho_max_m / flown.dt_s
        t = _intercept_time(start, mu0 + vel * flown.t_start_s, vel, speed)
        datum = mu0 + vel * (flown.t_start_s + (t if math.isfinite(t) else 0.0))
        datum = np.clip(datum, 0.0, [flown.width_m, flown.height_m])
        d = datum - start
        runs = []
        if np.hypot(*d) > 1e-6:
            u = d / np.hypot(*d)
            far = datum + u * np.hypot(flown.width_m, flown.height_m)
            runs.append([start, datum, far])
            runs.append([start, datum])
        return runs

    def init_population(self) -> None:
        self.seeded_population(self.seed_genes(), self.seed_fraction)
