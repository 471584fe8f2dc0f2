"""A moving-target search problem in the local metric frame (x east, y north, metres).

The fields of :class:`Problem` are exactly the ``plan.problem`` member of the plan
GeoJSON (see :mod:`pde_search.geojson`), so a plan file always says what was solved.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..errors import InvalidParameter
from .camera import Camera, detection_probability, footprint_shape
from .region import Region, check_grid, check_regions

#: Largest number of looks a problem may have (a sanity bound, not a physical one).
MAX_LOOKS = 2000
#: Shortest and longest time between looks (s): 20 frames a second to an hour.
MIN_DT_S, MAX_DT_S = 0.05, 3600.0
#: Latest mission start after the person was last seen (s): 7 days.
MAX_START_S = 7 * 24 * 3600.0
#: Most grid cells along one side: the belief's 1-D masses and the evaluators' row counters have this length.
MAX_GRID_SIDE_CELLS = 1_000_000
#: Farthest the target may drift by the last look (m): beyond it the local frame (an azimuthal
#: projection centred on the area) no longer places the target track on the Earth faithfully.
MAX_DRIFT_M = 1_000_000.0
#: Most hypotheses of a mixture target (each costs one J per candidate path, docs/model.md section 9).
MAX_SCENARIOS = 64
#: Farthest a take-off point (``start_xy``) may lie from the search area (m): a team launching from a
#: road or a landing spot; beyond it the transit would be a flight of its own (and the local frame,
#: centred on the area, less faithful). Only planners that fly a transit accept a start outside the
#: area (``Optimizer.takeoff_outside``).
MAX_TAKEOFF_DISTANCE_M = 20_000.0


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidParameter(name, f"must be a finite number, got {value!r}")
    return v


def _metres(d: float) -> str:
    return f"{d:.0f} m" if d >= 10 else f"{d:.1f} m" if d >= 0.1 else f"{d:.2g} m"


def distance_to_area(x: float, y: float, width_m: float, height_m: float) -> float:
    """Distance (m) from (x, y) to the nearest point of [0, W] x [0, H] (0 inside or on its edge)."""
    dx = max(-x, 0.0, x - width_m)
    dy = max(-y, 0.0, y - height_m)
    return math.hypot(dx, dy)


def outside_by(x: float, y: float, width_m: float, height_m: float) -> str | None:
    """How far (x, y) lies outside [0, W] x [0, H], in words ("833 m north", "12 m south and 4.0 m west"),
    or None when it is inside (edges included)."""
    parts = []
    if y > height_m:
        parts.append(f"{_metres(y - height_m)} north")
    elif y < 0:
        parts.append(f"{_metres(-y)} south")
    if x > width_m:
        parts.append(f"{_metres(x - width_m)} east")
    elif x < 0:
        parts.append(f"{_metres(-x)} west")
    return " and ".join(parts) or None


@dataclass(frozen=True)
class Scenario:
    """One hypothesis of a mixture target (docs/model.md, "Mixture of scenarios"): with probability
    ``weight`` the person started from the problem's mu0 with a belief of standard deviation
    ``sigma_m`` (m) and drifts at ``velocity_xy_mps`` (m/s, x east / y north)."""

    weight: float
    sigma_m: float
    velocity_xy_mps: tuple[float, float]

    def to_dict(self) -> dict:
        return {"weight": float(self.weight), "sigma_m": float(self.sigma_m),
                "velocity_xy_mps": [float(v) for v in self.velocity_xy_mps]}

    @classmethod
    def from_dict(cls, d: dict) -> "Scenario":
        return cls(d["weight"], d["sigma_m"], tuple(d["velocity_xy_mps"]))


@dataclass(frozen=True)
class Problem:
    """Everything the planner needs, in local units.

    width_m, height_m: search area [0, W] x [0, H] (m). cell_m: grid cell side (m).
    start_xy: UAV start (take-off) position (m): inside the area, or, for planners that fly a transit
    in (``Optimizer.takeoff_outside``), up to ``MAX_TAKEOFF_DISTANCE_M`` outside it. mu0_xy: last
    known position of the target, centre of the initial belief (m). sigma_m: belief standard deviation (m).
    target_velocity_xy_mps: target drift velocity (m/s, x east / y north).
    dt_s: time between looks (s). looks: number of looks N. altitude_m: flight
    altitude (m). rho_min_m / rho_max_m: step length limits per look (m);
    rho_max_m = max UAV speed * dt. max_turn_deg: optional limit on the heading change
    between consecutive steps (degrees), None for no limit.

    scenarios: empty for the paper's single target (mu0, sigma_m, target velocity). Otherwise the
    target is the mixture of these hypotheses (:class:`Scenario`, weights summing to 1, each with
    its own sigma and velocity around the shared mu0; J = sum of w_k J_k, docs/model.md section 9),
    and ``sigma_m`` / ``target_velocity_xy_mps`` are only the mixture's reference (:meth:`with_scenarios`:
    the weighted-mean velocity, the weighted RMS sigma) that pattern seeds aim at and maps show.

    regions: empty for a Gaussian prior. Otherwise the prior is these polygons with their POA
    (:class:`pde_search.model.prior.Region`: uniform within each, the rest ``1 - sum POA`` uniform over
    the rest of the area; docs/model.md section 11), moved by ``target_velocity_xy_mps`` (0: stationary);
    ``mu0_xy`` and ``sigma_m`` are then only a reference for seeds and maps. Not with ``scenarios``.
    """

    width_m: float
    height_m: float
    start_xy: tuple[float, float]
    mu0_xy: tuple[float, float]
    sigma_m: float
    target_velocity_xy_mps: tuple[float, float]
    looks: int
    altitude_m: float
    rho_max_m: float
    rho_min_m: float = 0.0
    dt_s: float = 1.0
    cell_m: float = 1.0
    max_turn_deg: float | None = None
    camera: Camera = field(default_factory=Camera)
    t_start_s: float = 0.0
    scenarios: tuple[Scenario, ...] = ()
    regions: tuple[Region, ...] = ()

    def __post_init__(self):
        if not isinstance(self.scenarios, tuple):
            object.__setattr__(self, "scenarios", tuple(self.scenarios))
        if not isinstance(self.regions, tuple):
            object.__setattr__(self, "regions", tuple(self.regions))
        self.validate()

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Raise :class:`InvalidParameter` naming the first invalid field."""
        for name in ("width_m", "height_m", "sigma_m", "dt_s", "cell_m", "altitude_m", "rho_max_m"):
            v = _finite(name, getattr(self, name))
            if v <= 0:
                raise InvalidParameter(name, f"must be positive, got {v}")
        if not MIN_DT_S <= self.dt_s <= MAX_DT_S:
            raise InvalidParameter("dt_s", f"must be in [{MIN_DT_S:g}, {MAX_DT_S:g}] s between looks (a camera "
                                           f"interval), got {self.dt_s}")
        rmin = _finite("rho_min_m", self.rho_min_m)
        if rmin < 0 or rmin > self.rho_max_m:
            raise InvalidParameter("rho_min_m", f"must be in [0, rho_max_m={self.rho_max_m}], got {rmin}")
        if isinstance(self.looks, bool) or not isinstance(self.looks, int) or not (1 <= self.looks <= MAX_LOOKS):
            raise InvalidParameter("looks", f"must be an integer in [1, {MAX_LOOKS}], got {self.looks!r}")
        for name in ("start_xy", "mu0_xy", "target_velocity_xy_mps"):
            pair = getattr(self, name)
            if len(pair) != 2:
                raise InvalidParameter(name, "must be a pair (x, y)")
            for i, v in enumerate(pair):
                _finite(f"{name}[{i}]", v)
        x, y = self.mu0_xy
        where = outside_by(x, y, self.width_m, self.height_m)
        if where:
            raise InvalidParameter("mu0_xy", f"({x:.2f}, {y:.2f}) m lies {where} of the search area "
                                             f"[0, {self.width_m:g}] x [0, {self.height_m:g}] m")
        x, y = self.start_xy  # a take-off outside the area: within reach (planners that fly a transit)
        d = distance_to_area(x, y, self.width_m, self.height_m)
        if d > MAX_TAKEOFF_DISTANCE_M:
            where = outside_by(x, y, self.width_m, self.height_m)
            raise InvalidParameter("start_xy", f"({x:.2f}, {y:.2f}) m lies {where} of the search area, "
                                               f"{d / 1000:.3g} km from it; a take-off must be at most "
                                               f"{MAX_TAKEOFF_DISTANCE_M / 1000:g} km from the area")
        t0 = _finite("t_start_s", self.t_start_s)
        if not 0 <= t0 <= MAX_START_S:
            raise InvalidParameter("t_start_s", f"must be in [0, {MAX_START_S:g}] s after the person was last seen, "
                                                f"got {t0}")
        if self.max_turn_deg is not None:
            t = _finite("max_turn_deg", self.max_turn_deg)
            if not (0 < t <= 180):
                raise InvalidParameter("max_turn_deg", f"must be in (0, 180] degrees, got {t}")
        if self.cell_m > min(self.width_m, self.height_m):
            raise InvalidParameter("cell_m", f"must not exceed the area's shorter side, got {self.cell_m}")
        for side, extent in (("width_m", self.width_m), ("height_m", self.height_m)):
            if extent / self.cell_m > MAX_GRID_SIDE_CELLS:
                raise InvalidParameter("cell_m", f"{side} {extent:g} m / cell_m {self.cell_m:g} m = "
                                                 f"{extent / self.cell_m:.3g} cells; at most {MAX_GRID_SIDE_CELLS:g} "
                                                 "per side: use a larger cell_m")
        footprint_shape(self.camera, self.altitude_m)  # camera + altitude checks
        detection_probability(self.camera, self.altitude_m)  # the detection model's checks
        speed = math.hypot(*self.target_velocity_xy_mps)
        drift = speed * (t0 + self.looks * self.dt_s)
        if drift > MAX_DRIFT_M:
            raise InvalidParameter("target_velocity_xy_mps",
                                   f"the target would drift {drift / 1000:.4g} km by the last look ({speed:g} m/s x "
                                   f"{t0 + self.looks * self.dt_s:g} s); at most {MAX_DRIFT_M / 1000:g} km")
        from .belief import check_belief  # numpy: not for commands that only describe problems

        check_belief(self.width_m, self.height_m, self.mu0_xy, self.sigma_m)
        if self.scenarios:
            self._validate_scenarios(t0 + self.looks * self.dt_s, check_belief)
        if self.regions:
            if self.scenarios:
                raise InvalidParameter("regions", "a prior of regions with a mixture of scenarios is not supported "
                                                  "yet: give one or the other")
            check_regions(self.width_m, self.height_m, self.regions)
            check_grid(*self.grid_shape, self.cell_m)

    def _validate_scenarios(self, t_end: float, check_belief) -> None:
        if len(self.scenarios) > MAX_SCENARIOS:
            raise InvalidParameter("scenarios", f"at most {MAX_SCENARIOS} hypotheses, got {len(self.scenarios)}")
        total = 0.0
        for k, s in enumerate(self.scenarios):
            name = f"scenarios[{k}]"
            if not isinstance(s, Scenario):
                raise InvalidParameter(name, f"must be a Scenario, got {type(s).__name__}")
            w = _finite(f"{name}.weight", s.weight)
            if w <= 0:
                raise InvalidParameter(f"{name}.weight", f"must be positive, got {w}")
            total += w
            sigma = _finite(f"{name}.sigma_m", s.sigma_m)
            if sigma <= 0:
                raise InvalidParameter(f"{name}.sigma_m", f"must be positive, got {sigma}")
            if len(s.velocity_xy_mps) != 2:
                raise InvalidParameter(f"{name}.velocity_xy_mps", "must be a pair (x, y)")
            vx, vy = (_finite(f"{name}.velocity_xy_mps[{i}]", v) for i, v in enumerate(s.velocity_xy_mps))
            drift = math.hypot(vx, vy) * t_end
            if drift > MAX_DRIFT_M:
                raise InvalidParameter(f"{name}.velocity_xy_mps",
                                       f"the target would drift {drift / 1000:.4g} km by the last look; at most "
                                       f"{MAX_DRIFT_M / 1000:g} km")
            try:
                check_belief(self.width_m, self.height_m, self.mu0_xy, sigma)
            except InvalidParameter as exc:
                raise InvalidParameter(f"{name}.sigma_m", exc.reason) from None
        if abs(total - 1.0) > 1e-9:
            raise InvalidParameter("scenarios", f"the weights must sum to 1 (normalise them first), got {total!r}")

    # --------------------------------------------------------------- derived
    @property
    def detection_probability(self) -> float:
        """P_D, the same for every look of a constant-altitude path."""
        return detection_probability(self.camera, self.altitude_m)

    @property
    def footprint(self):
        return footprint_shape(self.camera, self.altitude_m)

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(nx, ny): number of cells along x and y (the last ones may be partial)."""
        return (math.ceil(self.width_m / self.cell_m - 1e-9), math.ceil(self.height_m / self.cell_m - 1e-9))

    @property
    def start_outside_m(self) -> float:
        """How far the take-off point lies outside the search area (m; 0 inside or on its edge)."""
        return distance_to_area(float(self.start_xy[0]), float(self.start_xy[1]), self.width_m, self.height_m)

    @property
    def start_heading_rad(self) -> float:
        """psi_0: heading at the start (rad, CCW from east), facing the last known position."""
        dx = self.mu0_xy[0] - self.start_xy[0]
        dy = self.mu0_xy[1] - self.start_xy[1]
        return math.atan2(dy, dx) if (dx or dy) else 0.0

    def with_(self, **changes) -> "Problem":
        return replace(self, **changes)

    # ------------------------------------------------------------ mixture
    def with_scenarios(self, scenarios) -> "Problem":
        """This problem with the target a mixture of ``scenarios`` (weights summing to 1), its
        reference target set to the mixture's weighted-mean velocity and weighted RMS sigma; no
        scenarios: the single target as it is."""
        sc = tuple(scenarios)
        if not sc:
            return replace(self, scenarios=())
        total = math.fsum(float(s.weight) for s in sc)
        vx = math.fsum(float(s.weight) * float(s.velocity_xy_mps[0]) for s in sc) / total
        vy = math.fsum(float(s.weight) * float(s.velocity_xy_mps[1]) for s in sc) / total
        sigma = math.sqrt(math.fsum(float(s.weight) * float(s.sigma_m) ** 2 for s in sc) / total)
        return replace(self, sigma_m=sigma, target_velocity_xy_mps=(vx, vy), scenarios=sc)

    def scenario_problems(self) -> tuple[tuple[float, "Problem"], ...]:
        """(weight, problem of that hypothesis alone) per scenario; ((1, self),) for a single target."""
        if not self.scenarios:
            return ((1.0, self),)
        return tuple((float(s.weight), replace(self, sigma_m=float(s.sigma_m), scenarios=(),
                                               target_velocity_xy_mps=(float(s.velocity_xy_mps[0]),
                                                                       float(s.velocity_xy_mps[1]))))
                     for s in self.scenarios)

    # --------------------------------------------------------- (de)serialise
    def to_dict(self) -> dict:
        """The ``plan.problem`` member: exactly the contract keys, JSON-ready."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("camera", "scenarios", "regions")}
        for k in ("start_xy", "mu0_xy", "target_velocity_xy_mps"):
            d[k] = [float(v) for v in d[k]]
        d["detection_probability_per_look"] = self.detection_probability
        d["camera"] = self.camera.to_dict()
        if self.scenarios:  # a mixture target only: a single target's dict is the paper's
            d["scenarios"] = [s.to_dict() for s in self.scenarios]
        if self.regions:  # a prior of regions only
            d["regions"] = [r.to_dict() for r in self.regions]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Problem":
        d = dict(d)
        d.pop("detection_probability_per_look", None)
        cam = d.pop("camera", None) or {}
        scenarios = tuple(Scenario.from_dict(s) for s in d.pop("scenarios", None) or ())
        regions = tuple(Region.from_dict(r) for r in d.pop("regions", None) or ())
        for k in ("start_xy", "mu0_xy", "target_velocity_xy_mps"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(camera=Camera(**cam), scenarios=scenarios, regions=regions, **d)
