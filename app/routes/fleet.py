"""A fleet plan's vehicles (issue 12): each vehicle's document, mission files and upload.

- ``GET /plans/{id}/vehicles``: the fleet's vehicles (name, standalone and marginal J,
  looks, links); 409 for a plan of one vehicle.
- ``GET /plans/{id}/vehicles/{i}.geojson``: vehicle i's own plan GeoJSON (the shared
  features, its path, waypoints, flown track, looks; :func:`pde_search.fleet.geojson.vehicle_document`).
- ``GET /plans/{id}/vehicles/{i}/mission.plan`` | ``mission.waypoints`` | ``path.gpx`` |
  ``path.kml``: its files, with the query parameters of the single-plan files
  (app.routes.mission).
- ``POST /plans/{id}/vehicles/{i}/upload``: its mission to one vehicle of ``PDE_VEHICLES``,
  exactly as ``POST /plans/{id}/upload`` (same body, same answers, recorded on the plan).

The fleet document itself (GET /plans/{id}.geojson) holds every vehicle; the single-plan
mission routes refuse it (422 naming ``plan``), since it has K missions.
"""
from __future__ import annotations

import json

from fastapi import APIRouter, Depends, HTTPException, Path
from fastapi.responses import Response

from pde_search.fleet.geojson import is_fleet, vehicle_document

from ..db import Database
from ..deps import get_database, get_finished_plan_geojson, require_read_token, require_token
from ..settings import Settings, get_settings
from . import mission

router = APIRouter(tags=["fleet"])
_read = [Depends(require_read_token)]
_RESPONSES = {404: {"description": "no such plan"}, 409: {"description": "not finished, or not a fleet plan"}}
Index = Path(ge=0, le=63, description="vehicle index, 0..K-1")


def _vehicle_doc(doc: dict, index: int) -> dict:
    if not is_fleet(doc):
        raise HTTPException(409, "this plan has one vehicle: use its own routes (/plans/{id}.geojson, /mission.plan)")
    n = len(doc["plan"]["vehicles"])
    if index >= n:
        raise HTTPException(404, f"the fleet has {n} vehicles (0..{n - 1}); no vehicle {index}")
    return vehicle_document(doc, index)


@router.get("/plans/{plan_id}/vehicles", summary="The vehicles of a fleet plan", dependencies=_read,
            responses=_RESPONSES)
def list_vehicles(plan_id: str, doc: dict = Depends(get_finished_plan_geojson)):
    if not is_fleet(doc):
        raise HTTPException(409, "this plan has one vehicle")
    shares = doc["plan"]["fleet"]["shares"]
    base = f"/plans/{plan_id}/vehicles"
    return {"detection_probability": doc["plan"]["detection_probability"],
            "vehicles": [{**s, "links": {"geojson": f"{base}/{s['vehicle']}.geojson",
                                         "mission_plan": f"{base}/{s['vehicle']}/mission.plan",
                                         "mission_waypoints": f"{base}/{s['vehicle']}/mission.waypoints",
                                         "gpx": f"{base}/{s['vehicle']}/path.gpx",
                                         "kml": f"{base}/{s['vehicle']}/path.kml",
                                         "upload": f"{base}/{s['vehicle']}/upload"}} for s in shares]}


@router.get("/plans/{plan_id}/vehicles/{index}.geojson", response_class=Response, dependencies=_read,
            summary="One vehicle's plan GeoJSON", responses={200: {"content": {"application/geo+json": {}}},
                                                             **_RESPONSES})
def get_vehicle_geojson(plan_id: str, index: int = Index, doc: dict = Depends(get_finished_plan_geojson)):
    return Response(json.dumps(_vehicle_doc(doc, index), separators=(",", ":")), media_type="application/geo+json")


def _file_route(fmt: str, stem: str, filename: str, summary: str):
    @router.get(f"/plans/{{plan_id}}/vehicles/{{index}}/{filename}", response_class=Response, dependencies=_read,
                summary=summary, responses=_RESPONSES, name=f"vehicle_{fmt}")
    def get_file(plan_id: str, index: int = Index, doc: dict = Depends(get_finished_plan_geojson),
                 options=Depends(mission.mission_options)):
        return mission._file(_vehicle_doc(doc, index), f"{plan_id}-v{index}", fmt, stem, options)
    return get_file


_file_route("plan", "mission", "mission.plan", "One vehicle's QGroundControl mission")
_file_route("waypoints", "mission", "mission.waypoints", "One vehicle's Mission Planner mission")
_file_route("gpx", "path", "path.gpx", "One vehicle's path as GPX")
_file_route("kml", "path", "path.kml", "One vehicle's path as KML")


@router.post("/plans/{plan_id}/vehicles/{index}/upload", dependencies=[Depends(require_token)],
             summary="Upload one vehicle's mission to a configured vehicle over MAVLink",
             responses={401: {}, 403: {}, 404: {}, 409: {}, 502: {}, 504: {}})
async def upload_vehicle(plan_id: str, body: mission.UploadRequest, index: int = Index,
                         doc: dict = Depends(get_finished_plan_geojson), database: Database = Depends(get_database),
                         settings: Settings = Depends(get_settings)):
    return await mission.upload(plan_id, body, _vehicle_doc(doc, index), database, settings)
