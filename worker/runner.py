"""One worker process: claim a plan, run the planner core on it, store the GeoJSON.

While a plan runs, a heartbeat thread renews its lease every ``lease_s / 3`` and
records the worker's heartbeat; the planner's progress callback writes progress at
most every ``progress_interval_s``; its cancel check reads the plan's cancel flag at
most every ``cancel_poll_s`` (so a cancel is noticed at the end of the iteration in
progress). When the worker is asked to stop (SIGTERM/SIGINT), it stops claiming and
hands its running plan back to the queue at the end of the current iteration.
"""
from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import time

from app import queue
from app.db import make_engine, make_sessionmaker
from app.models import utcnow
from app.settings import Settings

log = logging.getLogger("worker")


class _Run:
    """State of the plan being run, shared by the planner callbacks and the heartbeat thread."""

    def __init__(self, job: queue.ClaimedJob):
        self.job = job
        self.owned = True
        self.cancel_requested = False
        self.reason: str | None = None  # why the run was stopped: stop, cancel, lost
        self.iteration = -1
        self.best = None
        self.last_write = -1e18
        self.last_poll = time.monotonic()
        self.last_renew = time.monotonic()


def warm_up_planner(threads: int, progress=None):
    """Load every kernel a worker's plans use from numba's on-disk cache, or compile them into it (a fresh
    install that skipped ``pde-search warm-up``: a minute or two): :func:`pde_search.warmup.warm_up`, in
    this process. Returns its report."""
    from pde_search.warmup import warm_up

    return warm_up(jobs=1, threads=threads, progress=progress)


class Worker:
    def __init__(self, settings: Settings, *, parent_pid: int | None = None, worker_id: str | None = None):
        self.settings = settings
        self.engine = make_engine(settings.database_url, busy_timeout_s=settings.sqlite_busy_timeout_s)
        self.Session = make_sessionmaker(self.engine)
        self.id = worker_id or queue.new_worker_id()
        self.parent_pid = parent_pid
        self.threads = int(settings.planner_threads)
        self.started_at = utcnow()
        self.stop_event = threading.Event()
        self._hb_stop = threading.Event()
        self.current: _Run | None = None
        self.ready = False
        self.runs = 0

    # ------------------------------------------------------------- control
    def request_stop(self, *_args) -> None:
        self.stop_event.set()

    def _parent_gone(self) -> bool:
        return self.parent_pid is not None and os.getppid() != self.parent_pid

    # ------------------------------------------------------------ heartbeat
    def _beat(self) -> None:
        cur = self.current
        if self.stop_event.is_set():
            state = "stopping"
        elif not self.ready:
            state = "starting"  # loading / compiling the planner
        else:
            state = "busy" if cur else "idle"
        queue.heartbeat(self.Session, self.id, threads=self.threads, state=state,
                        plan_id=cur.job.id if cur else None, started_at=self.started_at)

    def _heartbeat_loop(self) -> None:
        s = self.settings
        period = min(s.heartbeat_s, s.lease_s / 3.0)
        last_beat = time.monotonic()
        while not self._hb_stop.wait(period):
            if self._parent_gone():
                log.warning("worker %s: parent process %s is gone; stopping", self.id, self.parent_pid)
                self.stop_event.set()
            try:
                now = time.monotonic()
                cur = self.current
                if cur is not None and cur.owned and now - cur.last_renew >= s.lease_s / 3.0:
                    cur.last_renew = now
                    if not queue.renew(self.Session, cur.job, self.id, s.lease_s):
                        log.warning("worker %s: lost the lease of plan %s", self.id, cur.job.id)
                        cur.owned = False
                if now - last_beat >= s.heartbeat_s:
                    last_beat = now
                    self._beat()
            except Exception:  # database briefly unavailable: keep trying
                log.exception("worker %s: heartbeat failed", self.id)

    # ---------------------------------------------------------------- loop
    def warm_up(self) -> None:
        """Load (or, in a fresh checkout, compile) the planner's numba code before claiming any plan,
        so that no lease is held while compiling."""
        t0 = time.perf_counter()
        last = [0.0]

        def progress(p) -> None:  # a line every 10 s while it compiles (not when it only loads)
            if p.compiled and not p.finished and time.monotonic() - last[0] >= 10.0:
                last[0] = time.monotonic()
                log.info("worker %s: compiling the planner (a fresh install; `pde-search warm-up` does it ahead): "
                         "%d/%d kernels, %.0f s", self.id, p.done, p.total, p.elapsed_s)

        report = warm_up_planner(self.threads, progress)
        log.info("worker %s: planner ready in %.2f s (%d kernels: %d compiled, %d loaded from the cache)", self.id,
                 time.perf_counter() - t0, report.done, report.compiled, report.done - report.compiled)

    def run(self) -> int:
        s = self.settings
        log.info("worker %s: %d planner thread(s), database %s", self.id, self.threads,
                 self.engine.url.render_as_string(hide_password=True))
        self._beat()
        hb = threading.Thread(target=self._heartbeat_loop, name="heartbeat", daemon=True)
        hb.start()
        last_reap = 0.0
        try:
            self.warm_up()
            self.ready = True
            self._beat()
            while not self.stop_event.is_set():
                if self._parent_gone():
                    break
                try:
                    if time.monotonic() - last_reap >= min(1.0, s.lease_s / 4.0):
                        last_reap = time.monotonic()
                        queue.reap_expired(self.Session)
                        queue.prune_workers(self.Session, max(3600.0, 10 * s.worker_timeout_s))
                    job = queue.claim(self.Session, self.id, s.lease_s)
                except Exception:
                    log.exception("worker %s: cannot reach the queue", self.id)
                    self.stop_event.wait(max(s.poll_s, 1.0))
                    continue
                if job is None:
                    self.stop_event.wait(s.poll_s)
                    continue
                try:
                    self.run_job(job)
                except Exception:  # e.g. the database went away while storing the outcome:
                    # the lease expires and the plan is run again; this worker carries on
                    log.exception("worker %s: could not record the outcome of plan %s", self.id, job.id)
                    self.stop_event.wait(max(s.poll_s, 1.0))
        finally:
            self._hb_stop.set()
            hb.join(timeout=5)
            try:
                queue.unregister(self.Session, self.id)
            except Exception:
                log.exception("worker %s: cannot unregister", self.id)
            self.engine.dispose()
            log.info("worker %s: stopped after %d run(s)", self.id, self.runs)
        return 0

    # ----------------------------------------------------------------- job
    def run_job(self, job: queue.ClaimedJob) -> str | None:
        from pde_search.errors import InvalidParameter
        from pde_search.flight.vehicle import vehicle_from_spec
        from pde_search.geo import LocalFrame
        from pde_search.geojson import plan_geojson, plan_summary
        from pde_search.model.looks import Looks
        from pde_search.model.problem import Problem
        from pde_search.optimizers import Cancelled
        from pde_search.planner import make_plan
        from pde_search.sortie_geojson import add_search, search_summary

        s = self.settings
        run = _Run(job)
        self.runs += 1
        log.info("worker %s: plan %s attempt %d (%s, population %d, %d iterations, seed %d)", self.id, job.id,
                 job.attempt, job.algorithm, job.population, job.iterations, job.seed)

        def callback(p) -> None:
            run.iteration, run.best = p.iteration, p.best_fitness
            now = time.monotonic()
            if now - run.last_write < s.progress_interval_s:
                return
            run.last_write = run.last_poll = run.last_renew = now
            try:
                run.owned, run.cancel_requested = queue.write_progress(
                    self.Session, job, self.id, p.iteration, float(p.best_fitness), s.lease_s)
            except Exception:
                log.exception("worker %s: cannot write progress of plan %s", self.id, job.id)

        def cancel() -> bool:
            if not (self.stop_event.is_set() or run.cancel_requested or not run.owned):
                now = time.monotonic()
                if now - run.last_poll >= s.cancel_poll_s:
                    run.last_poll = now
                    try:
                        owned, flag = queue.poll(self.Session, job, self.id)
                        run.owned, run.cancel_requested = run.owned and owned, flag
                    except Exception:
                        log.exception("worker %s: cannot poll plan %s", self.id, job.id)
            if not run.owned:
                run.reason = "lost"
            elif run.cancel_requested:
                run.reason = "cancel"
            elif self.stop_event.is_set():
                run.reason = "stop"
            return run.reason is not None

        self.current = run
        try:
            self._beat()
        except Exception:
            log.exception("worker %s: heartbeat failed", self.id)
        t0 = time.perf_counter()
        try:
            try:
                problem = Problem.from_dict(job.problem)
                frame = LocalFrame.from_dict(job.frame)
                vehicle = vehicle_from_spec(**((job.spec or {}).get("vehicle") or {}))
                if (job.spec or {}).get("fleet"):  # several vehicles (issue 12)
                    from worker.fleet import fleet_document

                    doc = fleet_document(problem, frame, job.spec["fleet"], population=job.population,
                                         iterations=job.iterations, seed=job.seed, callback=callback, cancel=cancel,
                                         threads=self.threads)
                else:
                    search = (job.spec or {}).get("search")  # a sortie of a search: its earlier sorties' flown looks
                    fixed = Looks.from_dict(job.spec["fixed"]) if search else None
                    plan = make_plan(problem, frame, algorithm=job.algorithm, population=job.population,
                                     iterations=job.iterations, seed=job.seed, vehicle=vehicle, fixed=fixed,
                                     callback=callback, cancel=cancel, threads=self.threads,
                                     **((job.spec or {}).get("optimizer_options") or {}))
                    doc = plan_geojson(plan, sortie=(job.spec or {}).get("sortie"))
                    if search:
                        add_search(doc, plan, sortie=search["sortie"], earlier=search["earlier"])
                text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
            except Cancelled:
                return self._stopped(run)
            except (InvalidParameter, ValueError, TypeError, KeyError) as exc:  # deterministic: same input, same error
                log.exception("worker %s: plan %s cannot be planned", self.id, job.id)
                return queue.fail(self.Session, job, self.id, f"{type(exc).__name__}: {exc}", retry=False)
            except Exception as exc:
                log.exception("worker %s: plan %s attempt %d failed", self.id, job.id, job.attempt)
                return queue.fail(self.Session, job, self.id, f"{type(exc).__name__}: {exc}", retry=True)
            summary = plan_summary(doc)
            if search_summary(doc) is not None:
                summary["search"] = search_summary(doc)
            if queue.succeed(self.Session, job, self.id, text, summary):
                log.info("worker %s: plan %s succeeded, J=%.6f in flight in %.2f s", self.id, job.id,
                         summary["detection_probability"],
                         time.perf_counter() - t0)
                return "succeeded"
            log.warning("worker %s: plan %s finished after its lease was lost; result discarded", self.id, job.id)
            return None
        finally:
            self.current = None

    def _stopped(self, run: _Run) -> str | None:
        job = run.job
        if run.reason == "cancel":
            detail = f"cancelled while running, after iteration {max(run.iteration, 0)} of {job.iterations}"
            log.info("worker %s: plan %s %s", self.id, job.id, detail)
            return "cancelled" if queue.cancelled(self.Session, job, self.id, detail) else None
        if run.reason == "stop":
            status = queue.hand_back(self.Session, job, self.id)
            log.info("worker %s: stopping; plan %s handed back -> %s", self.id, job.id, status)
            return status
        log.warning("worker %s: plan %s stopped: lease lost to another worker", self.id, job.id)
        return None


# ------------------------------------------------------------ process entry points
def settings_with(overrides: dict) -> Settings:
    """Settings from the environment with command-line overrides."""
    return Settings(**overrides)


def setup_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s[%(process)d]: %(message)s")


def run_one(overrides: dict, parent_pid: int | None, level: str) -> int:
    """The worker loop in this process, stopped gracefully by SIGTERM or SIGINT."""
    setup_logging(level)
    settings = settings_with(overrides)
    if settings.worker_nice and hasattr(os, "nice"):
        os.nice(settings.worker_nice)  # planning yields the CPU to the API on a shared machine
    w = Worker(settings, parent_pid=parent_pid)
    signal.signal(signal.SIGTERM, w.request_stop)
    signal.signal(signal.SIGINT, w.request_stop)
    return w.run()


def child_main(overrides: dict, parent_pid: int, level: str) -> None:
    """Entry point of a supervised worker process (multiprocessing, spawn)."""
    sys.exit(run_one(overrides, parent_pid, level))
