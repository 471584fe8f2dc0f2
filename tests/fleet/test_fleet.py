"""The fleet planner (issue 12): fleet J against the reference oracle on the union of every
vehicle's looks, reproducibility, the deconfliction constraints on every returned plan (a
property test over random fleets, checked on a grid finer than the planner's), and refusals."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pde_search.errors import InvalidParameter
from pde_search.fleet import Deconfliction, FleetSpec, FleetVehicle, check_fleet, plan_fleet, vehicle_problem
from pde_search.fleet.encoding import Constraint, SeparatedLegEncoding
from pde_search.fleet.sectors import sector_baseline
from pde_search.fleet.timeline import Timeline, separation_report, time_grid, track_of
from pde_search.flight.flown import predict_flight
from pde_search.flight.vehicle import PX4, ArduCopter
from pde_search.model.belief import Belief
from pde_search.model.camera import Camera
from pde_search.model.looks import Looks
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve

TOL = 1e-9
BUDGET = dict(population=10, iterations=3)


def area(**kw) -> Problem:
    """A 120 m x 100 m search, 25 looks 1 s apart: small enough for the reference oracle."""
    d = dict(width_m=120, height_m=100, start_xy=(10, 10), mu0_xy=(60, 60), sigma_m=20,
             target_velocity_xy_mps=(0.0, -0.8), looks=25, altitude_m=8.0, rho_max_m=6.0, cell_m=1.0)
    d.update(kw)
    return Problem(**d)


def mixed_fleet(mode="separation") -> FleetSpec:
    """Three different vehicles: cameras, altitudes, autopilots, speeds, a delayed take-off."""
    return FleetSpec((
        FleetVehicle((10, 10), altitude_m=8.0, vehicle=ArduCopter(), name="a"),
        FleetVehicle((110, 10), altitude_m=20.0, speed_mps=4.0, camera=Camera(hfov_deg=60, vfov_deg=45, tilt_deg=10),
                     vehicle=PX4(), name="b"),
        FleetVehicle((60, 95), altitude_m=32.0, takeoff_delay_s=3.0, vehicle=ArduCopter(WPNAV_SPEED=700), name="c"),
    ), Deconfliction(mode=mode, min_separation_m=15.0, vertical_separation_m=10.0))


@pytest.fixture(scope="module")
def mixed_plan():
    return plan_fleet(area(), mixed_fleet(), seed=3, rounds=1, **BUDGET)


def test_fleet_j_is_the_reference_on_the_union_of_looks(mixed_plan):
    plan = mixed_plan
    looks = Looks.concat([v.flight.looks for v in plan.vehicles])
    assert sorted(set(looks.vehicle.tolist())) == [0, 1, 2]
    assert len(set(np.round(looks.p_d, 12))) == 3  # three sensors, three P_D
    ref = looks_curve(Belief(plan.problem), looks)
    assert abs(plan.detection_probability - ref[-1]) < TOL
    assert np.max(np.abs(plan.curve - ref)) < TOL
    # every vehicle's looks are its own predicted flight's
    for v in plan.vehicles:
        again = predict_flight(v.problem, v.flight.plan, v.vehicle, vehicle_index=v.index).looks
        assert np.array_equal(again.x_m, v.looks.x_m) and np.array_equal(again.t_s, v.looks.t_s)


def test_shares_and_overlap_are_what_they_say(mixed_plan):
    plan = mixed_plan
    belief = Belief(plan.problem)
    j = lambda parts: looks_curve(belief, Looks.concat(parts))[-1] if sum(map(len, parts)) else 0.0  # noqa: E731
    vs = plan.vehicles
    for v in vs:
        assert abs(v.standalone - j([v.looks])) < TOL
        others = [w.looks for w in vs if w.index != v.index]
        assert abs(v.marginal - (plan.detection_probability - j(others))) < TOL
        assert -TOL <= v.marginal <= v.standalone + TOL  # submodular: adds at most what it finds alone
    for (a, b), o in plan.overlap.items():
        assert abs(o - (vs[a].standalone + vs[b].standalone - j([vs[a].looks, vs[b].looks]))) < TOL
    assert abs(plan.redundancy - (sum(v.standalone for v in vs) - plan.detection_probability)) < TOL
    # greedy, then ascent never loses J
    assert plan.history == sorted(plan.history)
    assert abs(plan.history[-1] - plan.detection_probability) < TOL


def test_seeded_runs_reproduce():
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 10))))
    a = plan_fleet(area(), spec, seed=11, rounds=1, **BUDGET)
    b = plan_fleet(area(), spec, seed=11, rounds=1, **BUDGET)
    assert a.detection_probability == b.detection_probability
    for va, vb in zip(a.vehicles, b.vehicles):
        assert np.array_equal(va.genes, vb.genes)
        assert va.flight.plan == vb.flight.plan
    c = plan_fleet(area(), spec, seed=12, rounds=1, **BUDGET)  # another seed: other planner seeds, recorded
    assert c.seed == 12 and all(va.seed != vc.seed for va, vc in zip(a.vehicles, c.vehicles))


def fine_min_separation(plan, step=0.02):
    """Smallest horizontal distance of two airborne vehicles within the vertical gap, on a grid
    five times finer than the planner's (the constraint must hold between its samples too)."""
    spec = plan.spec
    tls = [Timeline.of(v.problem, v.vehicle) for v in plan.vehicles]
    T = time_grid(tls, math.hypot(plan.problem.width_m, plan.problem.height_m), step)
    tracks = [track_of(T, tl, v.flight.trajectory) for tl, v in zip(tls, plan.vehicles)]
    d_v = spec.deconfliction.vertical_gap_m
    best = math.inf
    for j in range(len(tracks)):
        for i in range(j):
            a, b = tracks[i], tracks[j]
            both = ~np.isnan(a[0]) & ~np.isnan(b[0]) & (np.abs(a[2] - b[2]) < d_v)
            if both.any():
                best = min(best, float(np.min(np.hypot(a[0] - b[0], a[1] - b[1])[both])))
    return best


def test_mixed_fleet_keeps_its_separation(mixed_plan):
    assert not mixed_plan.separation.violations
    assert fine_min_separation(mixed_plan) >= 15.0
    assert mixed_plan.separation.min_horizontal_m >= 15.0


#: take-off points of the random fleets, 55 m or more apart (closer starts are refused, tested below)
STARTS = ((5, 5), (60, 5), (115, 5), (5, 95), (60, 95), (115, 95))


@st.composite
def fleets(draw):
    k = draw(st.integers(2, 3))
    mode = draw(st.sampled_from(["separation", "altitude"]))
    sep = draw(st.sampled_from([5.0, 15.0, 30.0]))
    gap = draw(st.sampled_from([5.0, 10.0]))
    starts = draw(st.permutations(STARTS))[:k]
    vehicles = []
    for i in range(k):
        alt = 6.0 + i * (gap + 2.0) + draw(st.floats(0, 2)) if mode == "altitude" else draw(st.floats(6, 20))
        x, y = starts[i]
        start = (min(max(x + draw(st.floats(-5, 5)), 0), 120), min(max(y + draw(st.floats(-5, 5)), 0), 100))
        vehicles.append(FleetVehicle(start, altitude_m=alt,
                                     speed_mps=draw(st.floats(3, 10)),
                                     vehicle=draw(st.sampled_from([ArduCopter(), PX4()])),
                                     takeoff_delay_s=draw(st.sampled_from([0.0, 0.0, 4.0]))))
    return FleetSpec(tuple(vehicles), Deconfliction(mode=mode, min_separation_m=sep, vertical_separation_m=gap,
                                                    stagger_s=draw(st.sampled_from([0.0, 5.0]))))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(spec=fleets(), seed=st.integers(0, 1000))
def test_every_returned_plan_meets_its_constraints(spec, seed):
    problem = area(looks=15)
    try:
        plan = plan_fleet(problem, spec, seed=seed, rounds=1, population=8, iterations=2)
    except InvalidParameter as exc:  # refused: it must say why, naming the fleet
        assert exc.field.startswith("fleet")
        assert "vehicles[" in str(exc)
        return
    dec = spec.deconfliction
    assert not plan.separation.violations
    assert fine_min_separation(plan) >= dec.min_separation_m
    if dec.mode == "altitude":
        alts = [v.problem.altitude_m for v in plan.vehicles]
        assert min(abs(a - b) for i, a in enumerate(alts) for b in alts[:i]) >= dec.vertical_separation_m - 1e-9
    ref = looks_curve(Belief(problem), plan.looks)
    assert abs(plan.detection_probability - (ref[-1] if len(ref) else 0.0)) < TOL


def test_kernel_constraint_agrees_with_the_timeline_check():
    """The population kernel's verdict (fitness < 0) is the final check's, candidate by candidate."""
    problem = area(looks=20)
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 10))), Deconfliction(min_separation_m=40.0))
    other = plan_fleet(problem, FleetSpec(spec.vehicles[:1], spec.deconfliction), seed=1, rounds=0, **BUDGET)
    p1 = vehicle_problem(problem, spec, 1)
    tls = [Timeline.of(vehicle_problem(problem, spec, i), spec.vehicles[i].vehicle) for i in range(2)]
    T = time_grid(tls, math.hypot(120, 100), 0.1)
    track0 = track_of(T, tls[0], other.vehicles[0].flight.trajectory)
    req = 40.0 + 0.5 * (tls[0].top_speed_mps + tls[1].top_speed_mps) * 0.1
    constraint = Constraint(T, track0[None], np.array([req]), math.inf, tls[1])
    enc = SeparatedLegEncoding(p1, ArduCopter(), constraint=constraint)
    rng = np.random.default_rng(5)
    genes = enc.random(rng, 60)
    fit = enc.population_fitness(genes)
    verdicts = []
    for g, f in zip(genes, fit):
        flight = predict_flight(p1, enc.flight_plan(g), ArduCopter(), vehicle_index=1)
        rep = separation_report([track0, track_of(T, tls[1], flight.trajectory)], tls, spec.deconfliction)
        verdicts.append(bool(rep.violations))
        assert (f < 0) == bool(rep.violations)
        if f >= 0:
            assert abs(f - enc.evaluator.looks_fitness(flight.looks)) < TOL
    assert any(verdicts) and not all(verdicts)  # both kinds were drawn


def test_same_start_same_time_is_refused():
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((12, 10))), Deconfliction(min_separation_m=10.0))
    with pytest.raises(InvalidParameter) as e:
        plan_fleet(area(), spec, seed=1, **BUDGET)
    assert e.value.field == "fleet.vehicles[1].start_xy"
    assert "climb at the same time" in str(e.value) and "stagger" in str(e.value)
    # staggered take-offs make it feasible
    staggered = FleetSpec(spec.vehicles, Deconfliction(min_separation_m=10.0, stagger_s=12.0))
    plan = plan_fleet(area(), staggered, seed=1, rounds=0, **BUDGET)
    assert fine_min_separation(plan) >= 10.0


def test_unreachable_separation_is_refused():
    """Vehicle 1 climbs while vehicle 0 flies (it cannot be down yet), and no point of the area is 400 m
    from vehicle 1's start: refused before planning, naming the delay."""
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 90), takeoff_delay_s=10.0)),
                     Deconfliction(min_separation_m=400.0))
    with pytest.raises(InvalidParameter) as e:
        check_fleet(area(), spec)
    assert e.value.field == "fleet.vehicles[1].takeoff_delay_s"
    assert "cannot be down before" in str(e.value) and "whatever the plan" in str(e.value)


#: fleets whose conflict every plan has (pde_search.fleet.timeline.unavoidable_conflict): the field, words
UNAVOIDABLE = [
    # one launch point, the second take-off 6 s later: vehicle 0 has flown 0.8 s of its first leg
    (FleetSpec((FleetVehicle((10, 10)), FleetVehicle((10, 10), takeoff_delay_s=6.0)),
               Deconfliction(min_separation_m=10.0)),
     "fleet.vehicles[1].takeoff_delay_s", "can be at most"),
    # one launch point at 60 m, 30 s apart: each descent takes 86 s, no order of landings fits
    (FleetSpec((FleetVehicle((10, 10), altitude_m=60), FleetVehicle((12, 10), altitude_m=60, takeoff_delay_s=30.0)),
               Deconfliction(min_separation_m=10.0)),
     "fleet.vehicles[1].takeoff_delay_s", "no order of their landings fits"),
    # altitude bands: vehicle 1 climbs through vehicle 0's band 4 m from where vehicle 0 has just left
    (FleetSpec((FleetVehicle((10, 10), altitude_m=8), FleetVehicle((14, 10), altitude_m=20, takeoff_delay_s=5.5)),
               Deconfliction(mode="altitude", min_separation_m=10.0, vertical_separation_m=10.0)),
     "fleet.vehicles[1].takeoff_delay_s", "can be at most"),
]


def random_tracks(problem, spec, T, tls, rng, n):
    """Tracks on T of n random routes of each vehicle (and of its empty route: the shortest flight)."""
    from pde_search.model.fitness import FastEvaluator
    from pde_search.optimizers.legs import LegEncoding

    out = []
    for i, v in enumerate(spec.vehicles):
        p = vehicle_problem(problem, spec, i)
        enc = LegEncoding(p, v.vehicle, evaluator=FastEvaluator(p), vehicle_index=i)
        tracks = []
        for g in enc.random(rng, n):
            flight = predict_flight(p, enc.flight_plan(g), v.vehicle, vehicle_index=i)
            tracks.append(track_of(T, tls[i], flight.trajectory))
        empty = np.full((3, T.shape[0]), np.nan)  # climb, then straight down
        from pde_search.fleet.timeline import fill_track
        fill_track(T, tls[i].array(), 0.0, *tls[i].start_xy, np.zeros(T.shape[0]), np.zeros(T.shape[0]), *empty)
        tracks.append(empty)
        out.append(tracks)
    return out


@pytest.mark.parametrize("spec,field,words", UNAVOIDABLE)
def test_conflicts_every_plan_has_are_refused_before_planning(spec, field, words):
    problem = area()
    with pytest.raises(InvalidParameter) as e:
        check_fleet(problem, spec)
    assert e.value.field == field and words in e.value.reason, e.value.reason
    # the same rule as the planner's check: every pair of routes, random or empty, breaks the constraint
    tls = [Timeline.of(vehicle_problem(problem, spec, i), v.vehicle) for i, v in enumerate(spec.vehicles)]
    T = time_grid(tls, math.hypot(problem.width_m, problem.height_m), spec.deconfliction.sample_s)
    a, b = random_tracks(problem, spec, T, tls, np.random.default_rng(3), 12)
    for ta in a:
        for tb in b:
            assert separation_report([ta, tb], tls, spec.deconfliction).violations == ((0, 1),)


def test_one_launch_point_with_time_between_the_flights_is_planned():
    """30 s between the take-offs from one point at 8 m: vehicle 0 can be down (or away) in time."""
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((10, 10), takeoff_delay_s=30.0)),
                     Deconfliction(min_separation_m=10.0))
    check_fleet(area(), spec)
    plan = plan_fleet(area(), spec, seed=1, rounds=0, **BUDGET)
    assert fine_min_separation(plan) >= 10.0


def test_a_fleet_the_door_cannot_refuse_fails_saying_why():
    """One point, 30 m up, 30 s apart: no check before planning proves it (a mission may last up to the
    budget plus MISSION_TAIL_S), and the planner finds no plan for vehicle 1."""
    spec = FleetSpec((FleetVehicle((10, 10), altitude_m=30), FleetVehicle((10, 10), altitude_m=30,
                                                                         takeoff_delay_s=30.0)),
                     Deconfliction(min_separation_m=10.0))
    check_fleet(area(), spec)
    with pytest.raises(InvalidParameter, match=r"vehicles\[1\].*found no plan that keeps the deconfliction"):
        plan_fleet(area(), spec, seed=1, **BUDGET)


def test_altitude_bands_must_be_distinct():
    spec = FleetSpec((FleetVehicle((10, 10), altitude_m=10), FleetVehicle((110, 10), altitude_m=14)),
                     Deconfliction(mode="altitude", vertical_separation_m=5.0))
    with pytest.raises(InvalidParameter) as e:
        plan_fleet(area(), spec, seed=1, **BUDGET)
    assert e.value.field == "fleet.vehicles[1].altitude_m" and "4 m from vehicles[0]" in str(e.value)


@pytest.mark.parametrize("field,vehicle,dec", [
    ("fleet.vehicles[0].altitude_m", FleetVehicle((10, 10), altitude_m=-3), Deconfliction()),
    ("fleet.vehicles[0].start_xy", FleetVehicle((500, 10)), Deconfliction()),
    ("fleet.vehicles[0].speed_mps", FleetVehicle((10, 10), speed_mps=0), Deconfliction()),
    ("fleet.deconfliction.mode", FleetVehicle((10, 10)), Deconfliction(mode="ring")),
    ("fleet.deconfliction.sample_s", FleetVehicle((10, 10)), Deconfliction(sample_s=5.0)),
])
def test_bad_fields_are_named(field, vehicle, dec):
    with pytest.raises(InvalidParameter) as e:
        plan_fleet(area(), FleetSpec((vehicle,), dec), seed=1, **BUDGET)
    assert e.value.field == field


def test_altitude_band_mode_lets_paths_cross():
    """Bands 15 m apart need no horizontal separation at mission altitude: paths may cross."""
    spec = FleetSpec((FleetVehicle((10, 10), altitude_m=8), FleetVehicle((110, 10), altitude_m=25)),
                     Deconfliction(mode="altitude", min_separation_m=30.0, vertical_separation_m=15.0))
    plan = plan_fleet(area(), spec, seed=2, rounds=0, **BUDGET)
    assert plan.separation.min_vertical_m is not None and plan.separation.min_vertical_m >= 15.0 - 1e-9
    assert fine_min_separation(plan) >= 30.0  # whenever they were within 15 m vertically (climbs)


def test_sector_baseline_scores_its_flown_looks():
    problem = area()
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 10))))
    base = sector_baseline(problem, spec)
    ref = looks_curve(Belief(problem), base.looks)
    assert abs(base.detection_probability - ref[-1]) < TOL
    assert sorted(base.assignment) == [0, 1]
    assert base.axis in ("x", "y")


def test_joint_check_never_loses_and_keeps_the_constraints():
    problem = area()
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 10), vehicle=PX4())),
                     Deconfliction(min_separation_m=25.0))
    ascent = plan_fleet(problem, spec, seed=4, rounds=1, **BUDGET)
    joint = plan_fleet(problem, spec, seed=4, rounds=1, joint=True, **BUDGET)
    assert joint.history[:2] == ascent.history  # the same greedy and ascent, then the joint check
    assert len(joint.history) == 3 and joint.history[2] >= joint.history[1]
    assert joint.detection_probability >= ascent.detection_probability
    ref = looks_curve(Belief(problem), joint.looks)
    assert abs(joint.detection_probability - ref[-1]) < TOL
    assert not joint.separation.violations and fine_min_separation(joint) >= 25.0


def test_joint_kernel_scores_the_union_of_flown_looks():
    """JointEncoding's fitness of a feasible candidate is J of the vehicles' predicted looks together."""
    from pde_search.fleet.joint import JointEncoding
    from pde_search.optimizers.legs import LegEncoding

    problem = area()
    spec = FleetSpec((FleetVehicle((10, 10)), FleetVehicle((110, 90), altitude_m=15.0)),
                     Deconfliction(min_separation_m=5.0))
    probs = [vehicle_problem(problem, spec, i) for i in range(2)]
    vehicles = [v.vehicle for v in spec.vehicles]
    encs = [LegEncoding(p, v, vehicle_index=i) for i, (p, v) in enumerate(zip(probs, vehicles))]
    tls = [Timeline.of(p, v) for p, v in zip(probs, vehicles)]
    T = time_grid(tls, math.hypot(120, 100), 0.1)
    req = np.array([[0, 5.5], [5.5, 0]])
    joint = JointEncoding(problem, encs, T, tls, req, math.inf)
    genes = joint.random(np.random.default_rng(2), 30)
    fit = joint.population_fitness(genes)
    from pde_search.model.fitness import FastEvaluator
    ev = FastEvaluator(problem)
    checked = 0
    for g, f in zip(genes, fit):
        parts = joint.split(g)
        flights = [predict_flight(p, e.flight_plan(x), v, vehicle_index=i)
                   for i, (p, e, x, v) in enumerate(zip(probs, encs, parts, vehicles))]
        rep = separation_report([track_of(T, tl, fl.trajectory) for tl, fl in zip(tls, flights)], tls,
                                Deconfliction(min_separation_m=5.0))
        assert (f < 0) == bool(rep.violations)
        if f >= 0:
            assert abs(f - ev.looks_fitness(Looks.concat([fl.looks for fl in flights]))) < TOL
            checked += 1
    assert checked > 0


def test_cli_plans_the_fleet_of_a_request(tmp_path, capsys):
    """`pde-search plan --request` with a fleet member writes the fleet document (not one vehicle's)."""
    import json

    from pde_search import cli
    from pde_search.presets import get_preset

    frame = get_preset("experiment").frame

    def ll(x, y):
        lon, lat = frame.to_lonlat(np.array([x]), np.array([y]))
        return {"lat": float(lat[0]), "lon": float(lon[0])}

    req = {"scenario": "experiment", "optimizer": {"population": 8, "iterations": 2, "seed": 3},
           "fleet": {"vehicles": [{"start": ll(10.0, 10.0)}, {"start": ll(60.0, 10.0)}],
                     "deconfliction": {"min_separation_m": 6.0}, "rounds": 0}}
    (tmp_path / "req.json").write_text(json.dumps(req))
    out = tmp_path / "fleet.geojson"
    assert cli.main(["plan", "--request", str(tmp_path / "req.json"), "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["plan"]["vehicles"]) == 2 and doc["plan"]["fleet"]["vehicles"] == 2
    assert "J=" in capsys.readouterr().err


def test_fleet_document_and_vehicle_documents(mixed_plan):
    import dataclasses

    from pde_search.fleet.geojson import fleet_geojson, vehicle_document
    from pde_search.flight.mission import build_mission
    from pde_search.presets import get_preset

    plan = dataclasses.replace(mixed_plan, frame=get_preset("experiment").frame)
    doc = fleet_geojson(plan)
    p = doc["plan"]
    assert p["detection_probability"] == plan.detection_probability and len(p["vehicles"]) == 3
    assert p["cumulative_detection"][-1] == pytest.approx(plan.detection_probability, abs=TOL)
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("search_area") == 1 and kinds.count("path") == 3
    assert kinds.count("look") == sum(len(v.looks) for v in plan.vehicles)
    with pytest.raises(InvalidParameter, match="fleet plan of 3 vehicles"):
        build_mission(doc)
    for v in plan.vehicles:
        vdoc = vehicle_document(doc, v.index)
        assert vdoc["plan"]["name"] == v.name
        assert abs(vdoc["plan"]["detection_probability"] - v.standalone) < TOL
        waypoints = [f for f in vdoc["features"] if f["properties"]["kind"] == "waypoint"]
        assert len(waypoints) == len(v.flight.plan.legs) + 1
        assert len(build_mission(vdoc, autopilot=v.vehicle.autopilot if v.vehicle.autopilot == "px4" else "ardupilot"))
    with pytest.raises(InvalidParameter):
        vehicle_document(doc, 3)
