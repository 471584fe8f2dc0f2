"""Request and response schemas of the API (pydantic), kept apart from the tables.

Every request model is strict (JSON types only: no "30" for 30, no true for 1),
rejects unknown fields (a typo is an error, not a silently ignored field) and rejects
NaN and infinities. Defaults are the paper's (field experiment, SPEC section 7).
"""
from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, PlainValidator, Tag, WithJsonSchema
from pydantic_core import PydanticCustomError

from pde_search.model.problem import MAX_LOOKS, MAX_SCENARIOS
from pde_search.presets import PRESETS

from .tags import (  # the two request shapes' tags (pde_search.requests.request_errors strips them)
    CUSTOM_TAG,
    PRESET_TAG,
)

MAX_SIDE_M = 100_000.0
MAX_POPULATION = 10_000
MAX_ITERATIONS = 10_000
MAX_SEED = 2**63 - 1
#: largest GET /plans offset: a database's 64-bit signed integer
MAX_OFFSET = 2**63 - 1
#: the preset names (GET /scenarios), listed in the request schema as an enum
ScenarioName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]


class RequestModel(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class LatLon(RequestModel):
    lat: float = Field(ge=-90, le=90, description="latitude, degrees WGS84")
    lon: float = Field(ge=-180, le=180, description="longitude, degrees WGS84")


class SearchArea(RequestModel):
    """Either ``center`` + ``width_m`` + ``height_m``, or ``bbox``."""

    center: LatLon | None = Field(None, description="centre of a width_m x height_m rectangle")
    width_m: float | None = Field(None, gt=0, le=MAX_SIDE_M, description="east-west side (m)")
    height_m: float | None = Field(None, gt=0, le=MAX_SIDE_M, description="north-south side (m)")
    bbox: list[float] | None = Field(None, min_length=4, max_length=4,
                                     description="[min_lon, min_lat, max_lon, max_lat], degrees")


MAX_TARGET_SPEED_MPS = 100.0
SPEED_DOC = ("the person's drift speed (m/s, [0, 100]): a number, or a range [lo, hi] with lo < hi, split into "
             "speed_count equal shares, one scenario at the centre of each (docs/model.md section 9)")


def _target_speed(v: Any) -> float | list[float]:
    """target.speed_mps: a number in [0, 100] m/s or an increasing range [lo, hi] of two such numbers (strict JSON
    types: no strings, no booleans)."""
    def number(x: Any) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise PydanticCustomError("speed_type", "must be a speed in m/s (a number) or a range [lo, hi] of two "
                                                    "numbers")
        if not 0.0 <= x <= MAX_TARGET_SPEED_MPS:
            raise PydanticCustomError("speed_range", f"speeds must be in [0, {MAX_TARGET_SPEED_MPS:g}] m/s, got {{x}}",
                                      {"x": x})
        return float(x)

    if isinstance(v, (list, tuple)):
        if len(v) != 2:
            raise PydanticCustomError("speed_range", "a speed range is [lo, hi]: two numbers, got {n}", {"n": len(v)})
        lo, hi = number(v[0]), number(v[1])
        if not lo < hi:
            raise PydanticCustomError("speed_range", "a speed range [lo, hi] must be increasing (lo < hi), got "
                                                     "[{lo}, {hi}]", {"lo": lo, "hi": hi})
        return [lo, hi]
    return number(v)


TargetSpeed = Annotated[Any, PlainValidator(_target_speed), WithJsonSchema({
    "anyOf": [{"type": "number", "minimum": 0, "maximum": MAX_TARGET_SPEED_MPS},
              {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": MAX_TARGET_SPEED_MPS},
               "minItems": 2, "maxItems": 2}],
    "description": SPEED_DOC, "default": 0.0})]


class ScenarioSpec(RequestModel):
    """One hypothesis of where the person went: the belief around the last known position drifting at this
    speed and course, with this probability."""

    weight: float = Field(gt=0, le=1e6, description="relative probability of the scenario (> 0); the weights are "
                          "normalised to sum 1 (e.g. 50, 30, 20 or 0.5, 0.3, 0.2)")
    speed_mps: float = Field(0.0, ge=0, le=MAX_TARGET_SPEED_MPS, description="drift speed (m/s)")
    course_deg: float | None = Field(None, ge=-360, le=360, description="compass course (degrees clockwise from "
                                     "north); required when speed_mps > 0")
    sigma_m: float | None = Field(None, gt=0, le=1e7, description="belief standard deviation when last seen (m); "
                                  "default target.sigma_m")


class Target(RequestModel):
    """The missing person: one known drift (speed_mps + course_deg), the shorthands of what a search manager
    knows (an unknown course, a fan of courses, a speed range, a stationary share), or explicit weighted
    scenarios; each hypothesis is a Gaussian belief around the last known position drifting at its own
    velocity, and J is exact for the mixture (docs/model.md section 9)."""

    speed_mps: TargetSpeed = 0.0
    course_deg: float | None = Field(None, ge=-360, le=360, description="compass course, degrees clockwise from "
                                     "north. Omitted with a moving target: the course is unknown, course_count "
                                     "(default 8) courses round the compass, equally likely")
    course_spread_deg: float | None = Field(None, gt=0, le=360, description="a fan of courses (degrees, full "
                                            "width) centred on course_deg: course_count hypotheses at the centres of "
                                            "equal sectors; 360 is the full circle (an unknown course)")
    course_count: int | None = Field(None, ge=1, le=36, description="course hypotheses of an unknown course or a "
                                     "fan; default 8 for the full circle, one per 45 degrees (at least 3) for a fan")
    speed_count: int | None = Field(None, ge=1, le=16, description="speed hypotheses of a speed range; default 3")
    stationary_fraction: float = Field(0.0, ge=0, lt=1, description="share of the probability on the person "
                                       "staying put (a scenario with speed 0); the moving scenarios share the rest "
                                       "equally")
    diffusion_m2ps: float = Field(0.0, ge=0, le=1e4, description="random-walk growth of the belief (m^2/s): each "
                                  "scenario's sigma grows as sqrt(sigma_m^2 + 2 D t), t the time since last seen, and "
                                  "is held during the sortie at its value at the mean look time")
    sigma_m: float | None = Field(None, gt=0, le=1e7, description="belief standard deviation when last seen (m); "
                                  "default 25% of the area's shorter side")
    area_m2: float = Field(0.25, gt=0, le=1e4, description="target area seen from above (m^2); not larger than "
                           "the camera footprint")
    scenarios: list[ScenarioSpec] | None = Field(
        None, min_length=1, max_length=MAX_SCENARIOS,
        description="explicit weighted scenarios (SAROPS style) instead of speed_mps / course_deg and their "
                    "shorthands; sigma_m and diffusion_m2ps apply to each")


PRIOR_REGIONS_DOC = (
    "a prior from the map (docs/model.md section 11): a GeoJSON FeatureCollection (RFC 7946: lon, lat, WGS84) of "
    "Polygon features, each with properties.poa, its probability of area in [0, 1] (what CalTopo / SARTopo "
    "segments export; properties.name or properties.title names it). The person is uniformly likely anywhere in a "
    "polygon (overlapping polygons add up), and the rest, 1 - the POAs' sum, is spread uniformly over the area "
    "outside every polygon (0 when the POAs sum to 1). Polygons are clipped to the search area; each must be "
    "valid (not self-intersecting), without holes, and reach into the area. The prior drifts with a single "
    "target.speed_mps + course_deg (default 0: stationary); not with target.scenarios or the course/speed "
    "shorthands. Replaces the Gaussian around last_known (which stays the map's reference).")


class Prior(RequestModel):
    """Where the person probably is, from the map instead of the Gaussian around the last known position."""

    regions: dict[str, Any] = Field(description=PRIOR_REGIONS_DOC)


class UAV(RequestModel):
    start: LatLon = Field(description="take-off point: inside the search area, or (flyable_pde, the default) up "
                          "to 20 km outside it, the first leg then being the transit in (camera running)")
    altitude_m: float = Field(6.5, ge=0.5, le=10_000, description="flight altitude above the take-off point (m): "
                              "the ground is flat at the take-off height, unless the server has a DEM "
                              "(PDE_DEM_PATH), against which min_clearance_m is checked")
    min_clearance_m: float = Field(20.0, ge=0, le=1000, description="with the server's DEM (PDE_DEM_PATH): the "
                                   "least height above the ground kept everywhere under the search area (and 15 m "
                                   "around it); a plan that cannot keep it is a 422 naming uav.altitude_m. Unused "
                                   "without a DEM (docs/service.md, Terrain)")
    max_speed_mps: float = Field(5.0, gt=0, le=200, description="largest ground speed (m/s)")
    min_speed_mps: float = Field(0.0, ge=0, le=200, description="smallest ground speed (m/s)")
    max_turn_deg: float | None = Field(None, gt=0, le=180, description="largest heading change per look "
                                       "(degrees); none by default")
    endurance_s: float | None = Field(None, gt=0, le=36_000, description="usable flight time on a full battery "
                                      "(s): the whole sortie (climb, transit, search, return, descent) must fit "
                                      "endurance_s - reserve_s, and looks defaults to the photos the time left "
                                      "takes at dt_s; none: looks as given")
    reserve_s: float | None = Field(None, ge=0, le=36_000, description="flight time to land with (s), only with "
                                    "endurance_s; default 20 % of endurance_s")


class CameraSpec(RequestModel):
    hfov_deg: float = Field(80.0, ge=0.1, lt=180, description="horizontal field of view (degrees)")
    vfov_deg: float = Field(60.0, ge=0.1, lt=180, description="vertical field of view (degrees)")
    tilt_deg: float = Field(30.0, ge=0, lt=90, description="gimbal tilt from nadir (degrees); "
                            "tilt_deg + vfov_deg/2 must be < 90")
    ttp: float = Field(47.327, gt=0, le=1e4, description="NVESD target task performance")
    v50: float = Field(2.7, ge=1e-3, le=1e3, description="NVESD cycles for 50% detection")


class OptimizerSpec(RequestModel):
    algorithm: str = Field("flyable_pde", min_length=1, max_length=64,
                           description="one of pde_search.optimizers.ALGORITHMS (see GET /scenarios); default "
                                       "flyable_pde, which plans what the vehicle will really fly")
    population: int = Field(500, ge=4, le=MAX_POPULATION)
    iterations: int = Field(100, ge=0, le=MAX_ITERATIONS)
    seed: int | None = Field(None, ge=0, le=MAX_SEED, description="random seed; drawn and recorded if omitted")
    coarse_cell_m: float | None = Field(
        None, gt=0, le=1000,
        description="score the initial population and all but the last fine_iterations iterations on a grid of "
                    "this cell side (m, >= grid.cell_m), then the rest on grid.cell_m: about half the time on fine "
                    "grids, J within noise for pde, 0.6 % lower for flyable_pde (bench/results/coarse_to_fine.md); "
                    "the plan, its J and its curve are always grid.cell_m's. For pde, pde_seeded and flyable_pde "
                    "(a search's sorties too); not for fleets yet. "
                    "Default: every iteration on grid.cell_m")
    fine_iterations: int = Field(10, ge=0, le=MAX_ITERATIONS,
                                 description="with coarse_cell_m: the last iterations, scored on grid.cell_m")


class VehicleSpec(RequestModel):
    """The autopilot the mission is planned for: its flight model predicts what is flown."""

    autopilot: Literal["ardupilot", "px4"] = Field(
        "ardupilot", description="ardupilot (ArduCopter 4.x: the flight model validated against real autopilot "
                                 "flights) or px4 (modelled from its documentation, unvalidated)")
    params: dict[str, float] = Field(
        default_factory=dict, max_length=64,
        description="the autopilot's parameters that shape the flight, by their own names and units, over the "
                    "defaults (e.g. {\"WPNAV_SPEED\": 800, \"WPNAV_ACCEL\": 250, \"WPNAV_RADIUS\": 200} for "
                    "ArduCopter, {\"MPC_XY_VEL_MAX\": 12} for PX4); an unknown name is an error")


class Wind(RequestModel):
    """The wind at the flight altitude (pde_search.flight.wind): steady, the same at every height."""

    speed_mps: float = Field(0.0, ge=0, le=50, description="wind speed at the flight altitude (m/s); 0 = calm "
                             "(the default)")
    from_deg: float = Field(0.0, ge=0, lt=360, description="compass direction the wind blows FROM (degrees "
                            "clockwise from north, [0, 360): 90 = from the east)")
    gust_mps: float = Field(0.0, ge=0, le=50, description="gusts above speed_mps (m/s): a margin in the check that "
                            "the vehicle can make headway into the wind, not in the predicted path")


WIND_DOC = ("the wind the plan is made for (ArduCopter; PX4 plans are calm-air only): the flight model flies every "
            "leg at the ground speed the airframe holds in it; a wind it cannot make headway against is a 422")


class Grid(RequestModel):
    cell_m: float = Field(1.0, gt=0, le=1000, description="belief grid cell side (m)")


FLEET_DOC = ("several vehicles in one search (docs/fleet.md): {\"vehicles\": [{\"start\": {lat, lon}, "
             "\"altitude_m\", \"max_speed_mps\", \"camera\", \"vehicle\", \"takeoff_delay_s\", \"name\"}, ...], "
             "\"deconfliction\": {\"mode\": \"separation\"|\"altitude\", \"min_separation_m\", "
             "\"vertical_separation_m\", \"stagger_s\", \"sample_s\"}, \"rounds\"}; checked as "
             "pde_search.requests.fleet_schemas.FleetRequest")
LAST_SEEN_DOC = ("when the person was last seen: seconds before take-off (a number >= 0), or an ISO 8601 time "
                 "with a zone (e.g. 2026-12-14T09:20:00+07:00); default: at take-off. The belief at mission start "
                 "is the last known position's, moved by the target's drift for that long")
TAKEOFF_DOC = "take-off time, ISO 8601 with a zone, when last_seen is a time; default: now (recorded)"


class CustomPlanRequest(RequestModel):
    """A search described by coordinates."""

    name: str | None = Field(None, max_length=200)
    last_seen: float | str | None = Field(None, description=LAST_SEEN_DOC)
    takeoff: str | None = Field(None, max_length=64, description=TAKEOFF_DOC)
    last_known: LatLon = Field(description="last known position of the missing person")
    search_area: SearchArea
    target: Target = Field(default_factory=Target)
    prior: Prior | None = Field(None, description="a prior of POA regions (prior.regions) instead of the Gaussian "
                                "around last_known")
    uav: UAV
    camera: CameraSpec = Field(default_factory=CameraSpec)
    looks: int = Field(30, ge=1, le=MAX_LOOKS, description="number of looks N: the camera takes a photo every "
                       "dt_s from the start of the first leg, N at most (the sortie's time budget N dt_s)")
    dt_s: float = Field(1.0, ge=0.05, le=3600, description="time between looks (s): the camera's interval")
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    wind: Wind = Field(default_factory=Wind, description=WIND_DOC)
    optimizer: OptimizerSpec = Field(default_factory=OptimizerSpec)
    grid: Grid = Field(default_factory=Grid)
    fleet: dict[str, Any] | None = Field(None, description=FLEET_DOC)


def _scenario_name(v: Any) -> Any:
    return str(v) if isinstance(v, int) and not isinstance(v, bool) else v


class PresetPlanRequest(RequestModel):
    """One of the paper's scenarios ("1".."6") or its field experiment ("experiment")."""

    name: str | None = Field(None, max_length=200)
    scenario: Annotated[ScenarioName, BeforeValidator(_scenario_name)] = Field(
        description="preset name, see GET /scenarios")
    sigma_fraction: float | None = Field(None, gt=0, le=10, description="belief sigma as a fraction of the "
                                         "map side (preset default if omitted)")
    looks: int | None = Field(None, ge=1, le=MAX_LOOKS, description="number of looks N, overriding the preset's "
                              "(e.g. 1500 for a 25-minute sortie at 1 s)")
    last_seen: float | str | None = Field(None, description=LAST_SEEN_DOC)
    takeoff: str | None = Field(None, max_length=64, description=TAKEOFF_DOC)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    wind: Wind = Field(default_factory=Wind, description=WIND_DOC)
    optimizer: OptimizerSpec = Field(default_factory=OptimizerSpec)
    grid: Grid = Field(default_factory=Grid)
    fleet: dict[str, Any] | None = Field(None, description=FLEET_DOC)


def _request_kind(v: Any) -> str:
    return PRESET_TAG if isinstance(v, dict) and "scenario" in v else CUSTOM_TAG


PlanRequest = Annotated[
    Union[Annotated[PresetPlanRequest, Tag(PRESET_TAG)], Annotated[CustomPlanRequest, Tag(CUSTOM_TAG)]],
    Discriminator(_request_kind),
]


# ------------------------------------------------------------------ responses
class ResponseModel(BaseModel):
    """A response body: its validator and serializer are built at first use (the service's), not at import,
    so that the command line, which validates requests only, does not build them (~15 ms of every plan)."""

    model_config = ConfigDict(defer_build=True)


class Links(ResponseModel):
    self: str
    geojson: str
    cancel: str


class PlanCreated(ResponseModel):
    id: str
    status: str
    links: Links


class ProgressView(ResponseModel):
    iteration: int | None = Field(description="last reported iteration (0 = initial population)")
    iterations: int
    best_detection_probability: float | None
    updated_at: datetime | None


class MissionView(ResponseModel):
    duration_s: float = Field(description="predicted flight time from the first leg to the last waypoint (s)")
    budget_s: float = Field(description="the sortie's time budget, looks x dt_s (s)")
    looks: int = Field(description="photos taken along the predicted flight (at most the planned looks)")
    legs: int = Field(description="waypoints of the mission after the start")
    dt_s: float
    camera: str
    t0_after_last_seen_s: float = Field(description="when the first leg starts, seconds after the person was "
                                                    "last seen")
    climb_s: float | None = Field(None, description="the whole sortie: climb at the take-off point to the "
                                  "mission altitude (s)")
    transit_s: float | None = Field(None, description="transit in from a take-off outside the area: from the "
                                    "first leg's start until the vehicle enters the area (s; 0 from inside it); "
                                    "part of duration_s, camera running")
    search_s: float | None = Field(None, description="the rest of the mission, the search legs (s)")
    return_s: float | None = Field(None, description="return to launch from the mission's end (s)")
    descent_s: float | None = Field(None, description="descent and landing at the take-off point (s)")
    total_s: float | None = Field(None, description="take-off to landing: climb + duration_s + return + "
                                  "descent (s)")
    transit_m: float | None = Field(None, description="distance flown in transit to the area (m)")
    return_m: float | None = Field(None, description="length of the return to launch (m)")
    takeoff_outside_m: float | None = Field(None, description="how far the take-off lies outside the area (m)")
    endurance_s: float | None = Field(None, description="uav.endurance_s the sortie was planned for (s)")
    reserve_s: float | None = Field(None, description="uav.reserve_s (s)")
    endurance_left_s: float | None = Field(None, description="endurance_s - total_s: flight time left on "
                                           "landing (s), at least reserve_s")


class ScenarioResult(ResponseModel):
    index: int = Field(description="the scenario's place in the plan's scenarios (problem.scenarios)")
    weight: float = Field(description="probability of the scenario before the sortie")
    speed_mps: float = Field(description="drift speed (m/s)")
    course_deg: float | None = Field(description="compass course (degrees clockwise from north); null when "
                                                 "stationary")
    sigma_m: float = Field(description="belief standard deviation during the sortie (m; grown by diffusion_m2ps)")
    pod: float = Field(description="probability that the sortie detects the person if this scenario is true")
    posterior_weight: float | None = Field(description="probability of the scenario after the sortie found nothing: "
                                                       "weight x (1 - pod) / (1 - J)")


class ResultSummary(ResponseModel):
    detection_probability: float = Field(description="J in flight: cumulative detection probability after the last "
                                                     "look the flight model predicts the camera takes")
    detection_probability_flown: float = Field(description="the same (named for what it is)")
    detection_probability_ideal: float | None = Field(
        description="J of the paper's idealised looks (vehicle at waypoint k facing psi_k at k dt), for the "
                    "algorithms that optimise it; null for flight plans (flyable_pde)")
    cumulative_detection: list[float] = Field(description="after each flown look, in time order")
    mission: MissionView | None = None
    elapsed_s: float
    evaluations: int
    algorithm: str
    seed: int
    looks: int = Field(description="looks planned (N)")
    scenarios: list[ScenarioResult] | None = Field(None, description="a mixture target (two or more scenarios) "
                                                   "only: what this sortie found out per scenario (plan.scenarios "
                                                   "of the GeoJSON)")
    prior: dict | None = Field(None, description="a prior of regions only: what this sortie found out per region "
                               "and outside them (plan.prior of the GeoJSON: poa, pod, posterior_poa = poa (1 - pod) "
                               "/ (1 - J))")
    search: dict | None = Field(None, description="a sortie of a search (POST /searches/{id}/sorties): its "
                                "conditional and cumulative detection probability, P(undetected) (plan.search "
                                "of the GeoJSON without the heat map)")


class UploadView(ResponseModel):
    id: int
    created_at: datetime
    vehicle: str
    autopilot: str
    items: int
    result: str
    detail: str | None


class AttemptView(ResponseModel):
    attempt: int
    worker: str
    started_at: datetime
    ended_at: datetime | None
    outcome: str
    error: str | None


class PlanSummary(ResponseModel):
    id: str
    name: str | None
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    attempts: int
    progress: ProgressView
    detection_probability: float | None
    links: Links


class PlanView(PlanSummary):
    max_attempts: int
    cancel_requested: bool
    request: dict
    problem: dict
    result: ResultSummary | None
    error: str | None
    uploads: list[UploadView]
    attempt_log: list[AttemptView]
    waiting: Literal["worker_warming_up", "no_worker"] | None = Field(
        None, description="a queued plan: why no worker has claimed it yet, when none is ready (`note` says more)")
    note: str | None = Field(None, description="a queued plan waiting for a worker: what it waits for")


class PlanList(ResponseModel):
    items: list[PlanSummary]
    total: int
    limit: int
    offset: int


class WorkerView(ResponseModel):
    id: str | None = Field(None, description="host:pid:tag; with protected reads, only shown with the token")
    state: str
    plan_id: str | None = Field(None, description="the plan it runs; with protected reads, only with the token")
    threads: int
    heartbeat_age_s: float
    started_at: str | None = Field(None, description="when the worker started (ISO 8601, UTC): with state "
                                                     "`starting`, since when it warms up")


class HealthFault(ResponseModel):
    fault: Literal["read_only", "disk_full", "busy", "io_error", "cannot_open", "no_schema", "replaced",
                   "unreachable", "corrupt", "pool_timeout", "error"]
    detail: str


class Health(ResponseModel):
    status: Literal["ok", "starting", "degraded", "unavailable"] = Field(
        description="ok (200): a worker is ready; starting (503): no worker ready yet, one is warming up (loading "
                    "or compiling the planner; plans are queued until it is ready); degraded (503): no live worker; "
                    "unavailable (503): a database fault")
    database: str = Field(description='"ok", or the faults')
    faults: list[HealthFault] = []
    workers: list[WorkerView]
    queue: dict[str, int]
    load: dict[str, int] | None = Field(None, description="database slots of the API: slots, running, waiting")
    note: str | None = Field(None, description="the last database recovery (a deleted or replaced file restored)")
    detail: str | None = None
    checked_s_ago: float | None = Field(None, description="age of this result (s): fresh unless the check took "
                                        "longer than 0.25 s, then the previous one")
    check_s: float | None = Field(None, description="how long the check took (s)")
