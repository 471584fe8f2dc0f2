"""A worker's fleet run (issue 12): the stored fleet spec planned by the fleet planner, written as
the fleet GeoJSON (:mod:`pde_search.fleet.geojson`)."""
from __future__ import annotations


def fleet_document(problem, frame, fleet: dict, *, population: int, iterations: int, seed: int, callback, cancel,
                   threads: int) -> dict:
    """Plan the fleet of a plan's ``spec["fleet"]`` and return its GeoJSON document."""
    from pde_search.fleet import plan_fleet, spec_from_dict
    from pde_search.fleet.geojson import fleet_geojson
    from pde_search.optimizers import Progress

    def progress(p: Progress) -> None:  # the plan's progress counts `iterations`: the fleet's passes scaled to it
        callback(Progress(int(p.iteration * iterations // max(p.iterations, 1)), iterations, p.best_fitness,
                          p.evaluations))

    plan = plan_fleet(problem, spec_from_dict(fleet["spec"]), frame=frame, population=population,
                      iterations=iterations, seed=seed, rounds=int(fleet.get("rounds", 1)),
                      joint=bool(fleet.get("joint", False)), callback=progress,
                      cancel=cancel, threads=threads)
    return fleet_geojson(plan)
