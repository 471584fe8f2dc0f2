"""The job-kind registry (pde_search.jobs, issue 19): the three kinds, their warm-up tasks, and a
module the worker, the CLI and the warm-up can import without the web stack or numba."""
from __future__ import annotations

import subprocess
import sys

import pytest

from pde_search import jobs, warmup


def test_the_kinds_are_registered_once_each():
    assert list(jobs.KINDS) == ["plan", "sortie", "fleet"] == [jobs.PLAN, jobs.SORTIE, jobs.FLEET]
    assert all(k.name == name and k.doc for name, k in jobs.KINDS.items())
    with pytest.raises(ValueError, match="already registered"):
        jobs.register("plan", warm_up=())(lambda job, ctx: {})
    with pytest.raises(KeyError) as exc:
        jobs.get("teleport")
    assert isinstance(exc.value, jobs.UnknownKind) and str(exc.value) == \
        "no job kind 'teleport'; registered: fleet, plan, sortie"


def test_every_warm_up_task_serves_a_kind_and_the_kinds_name_only_tasks():
    names = {t.name for t in warmup.TASKS}
    assert jobs.warm_up_tasks() == names  # a task no kind needs would never run
    assert [t.name for t in warmup._order(parallel=False)] == [t.name for t in warmup.TASKS if not t.parallel_only]
    assert [t.name for t in warmup._order(parallel=False, kinds=("plan",))] == \
        ["ardupilot", "px4", "routes", "flyable", "mixture", "paper", "regions"]
    fleet = warmup._order(parallel=True, kinds=("fleet",))
    assert [t.name for t in fleet] == ["ardupilot", "px4", "routes", "fleet_sep", "fleet_joint", "fleet"]
    assert next(t for t in fleet if t.name == "fleet").after == ("fleet_sep", "fleet_joint")  # no "flyable"


def test_the_registry_imports_no_web_stack_and_no_numba():
    code = ("import sys, pde_search.jobs\n"
            "bad = [m for m in ('fastapi', 'sqlalchemy', 'pydantic', 'numba', 'app') if m in sys.modules]\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_job_of_a_stored_row_is_the_core_objects():
    from pde_search.presets import get_preset

    preset = get_preset("experiment")
    problem = preset.problem(cell_m=4.0)
    job = jobs.Job.from_stored("plan", problem.to_dict(), preset.frame.to_dict(), None, algorithm="pde",
                               population=4, iterations=0, seed=3)
    assert job.problem == problem and job.spec == {} and job.vehicle().autopilot == "ardupilot"
    assert jobs.Job.from_stored("plan", problem.to_dict(), preset.frame.to_dict(),
                                {"vehicle": {"autopilot": "px4", "params": {}}}, algorithm="pde", population=4,
                                iterations=0, seed=3).vehicle().autopilot == "px4"


def test_a_fleet_job_reports_progress_in_the_jobs_iterations():
    """The fleet planner counts its passes (vehicles x rounds, each iterations + 1); the fleet kind scales them
    to the job's ``iterations``, which is what the queue stores as a plan's progress."""
    from pde_search.fleet import Deconfliction, FleetSpec, FleetVehicle, spec_to_dict
    from pde_search.presets import get_preset

    preset = get_preset("experiment")
    fleet = FleetSpec((FleetVehicle((10.0, 10.0)), FleetVehicle((70.0, 10.0))), Deconfliction(min_separation_m=5.0))
    job = jobs.Job(jobs.FLEET, preset.problem(cell_m=4.0), preset.frame, "flyable_pde", 4, 3, 0,
                   {"fleet": {"spec": spec_to_dict(fleet), "rounds": 1}})
    seen = []
    doc, summary = jobs.run(job, jobs.Context(callback=seen.append, threads=1))
    assert seen and all(p.iterations == 3 and 0 <= p.iteration <= 3 for p in seen) and seen[-1].iteration == 3
    assert [p.iteration for p in seen] == sorted(p.iteration for p in seen)
    assert doc["plan"]["fleet"]["vehicles"] and summary["detection_probability"] == doc["plan"]["detection_probability"]
