"""pde_search.warmup: the install's compile step (``pde-search warm-up``) and what a first run says."""
from __future__ import annotations

import io
import os
import subprocess
import sys

import numba as nb

from pde_search import warmup

CLI = [sys.executable, "-m", "pde_search.cli"]


def test_the_tasks_compile_every_kernel_a_plan_uses():
    """Every non-inlined @njit kernel of the planners' modules is in the cache after a warm-up (in this process,
    as a worker runs it: from a warm cache, seconds). A new kernel no task reaches fails here: add a task to
    pde_search.warmup.TASKS that plans with it (or, if no plan calls it, list it in NOT_PLANNED)."""
    seen = []
    report = warmup.warm_up(jobs=1, threads=1, progress=seen.append)
    assert report.missing == [], f"kernels no warm-up task compiles: {report.missing}"
    assert report.done == report.total > 40
    assert seen[-1].finished and seen[-1].done == report.total
    assert all(t.after == () or {a for a in t.after} <= {u.name for u in warmup.TASKS} for t in warmup.TASKS)


def test_warm_up_command_on_a_warm_cache_says_so_in_seconds():
    r = subprocess.run([*CLI, "warm-up", "--jobs", "2"], capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert r.returncode == 0, r.stderr
    last = r.stderr.strip().splitlines()
    assert any(line.startswith("pde-search: planner compiled") for line in last), r.stderr


def test_progress_line_counts_kernels_once_compiling():
    out = io.StringIO()
    line = warmup.ProgressLine(out, every_s=0.0)
    line(warmup.Progress(5, 40, 0, "ArduCopter flight model", 0.5))  # only loading so far: nothing to say
    assert out.getvalue() == ""
    line(warmup.Progress(12, 40, 3, "ArduCopter flight model", 9.6))
    line(warmup.Progress(40, 40, 31, "", 55.0, finished=True))
    assert out.getvalue().splitlines() == ["compiling the planner, first install only: 12/40 kernels (10 s)",
                                           "compiling the planner, first install only: 40/40 kernels (55 s)"]


def test_a_first_run_says_it_compiles_then_how_long_it_took():
    """CompileNotice (the CLI's plan): silent while kernels load from the cache, one line when numba starts
    compiling one of the package's kernels, one when planning starts. A fresh, uncached dispatcher of one of
    the package's kernels stands in for a fresh install."""
    from pde_search import angles

    fresh = nb.njit(angles.wrap_angle.py_func)  # same module and name, no cache: it compiles at its first call
    out = io.StringIO()
    with warmup.CompileNotice(out) as notice:
        angles.wrap_angle(1.0)  # in the cache (or compiled already): nothing said... unless it compiles now
        before = out.getvalue()
        fresh(4.0)
        notice.planning()
        fresh(5.0)  # compiled: nothing more
    lines = out.getvalue()[len(before):].splitlines()
    assert lines[0].startswith("pde-search: compiling the planner for this machine (first run only")
    assert "then planning" in lines[0] and "pde-search warm-up" in lines[0]
    assert lines[1].startswith("pde-search: compiled ") and lines[1].endswith(" s") and len(lines) == 2


def test_a_plan_from_a_warm_cache_says_nothing_about_compiling(tmp_path):
    warmup.warm_up(jobs=1)
    r = subprocess.run([*CLI, "plan", "--scenario", "1", "--population", "8", "--iterations", "1", "--seed", "1",
                        "--out", str(tmp_path / "p.geojson"), "--quiet"], capture_output=True, text=True,
                       timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert r.returncode == 0, r.stderr
    assert "compil" not in r.stderr, r.stderr
