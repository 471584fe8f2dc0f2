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
- ``POST /plans/{id}/fleet/upload`` with ``{"vehicles": ["a", "b", ...]}``: every vehicle's
  mission to the configured vehicle of the same position, one upload each, each recorded;
  200 when all accepted, 502 listing every result otherwise.

The fleet document itself (GET /plans/{id}.geojson) holds every vehicle; the single-plan
mission routes refuse it (422 naming ``plan``), since it has K missions.
"""
from __future__ import annotations

import json

from fastapi import APIRouter, Depends, HTTPException, Path
from fastapi.responses import JSONResponse, Response
from pydantic import Field

from pde_search.fleet.geojson import is_fleet, vehicle_document
from pde_search.flight.mission import FENCE_MARGIN_M
from pde_search.requests.schemas import RequestModel

from ..db import Database
from ..deps import get_database, get_finished_plan_geojson, require_read_token, require_token
from ..errors import RequestInvalid, error
from ..settings import Settings, get_settings
from . import mission
from .mission import MAX_UPLOAD_TIMEOUT_S, Autopilot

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


class FleetUploadRequest(RequestModel):
    vehicles: list[str] = Field(min_length=1, max_length=64,
                                        description="names configured in PDE_VEHICLES, one per fleet vehicle, in "
                                                    "the fleet's order: vehicle i's mission goes to vehicles[i]")
    autopilot: Autopilot | None = Field(None, description="mission flavour for all; default each "
                                                                          "vehicle's planned autopilot")
    rtl: bool = True
    takeoff: bool = True
    fence: bool = False
    fence_margin_m: float = Field(FENCE_MARGIN_M, ge=0, le=10_000)
    timeout_s: float = Field(30.0, ge=1, le=MAX_UPLOAD_TIMEOUT_S,
                                     description="deadline of each vehicle's upload (s)")


@router.post("/plans/{plan_id}/fleet/upload", dependencies=[Depends(require_token)],
             summary="Upload every vehicle's mission, one MAVLink upload per configured vehicle",
             responses={401: {}, 403: {}, 404: {}, 409: {},
                        502: {"description": "at least one vehicle's upload failed (each result is listed)"}})
async def upload_fleet(plan_id: str, body: FleetUploadRequest, doc: dict = Depends(get_finished_plan_geojson),
                       database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    """One upload per vehicle, one after the other, each recorded on the plan like a single upload;
    200 when every vehicle accepted its mission, else 502 with every vehicle's result."""
    if not is_fleet(doc):
        raise HTTPException(409, "this plan has one vehicle: use POST /plans/{id}/upload")
    plans = doc["plan"]["vehicles"]
    if len(body.vehicles) != len(plans):
        raise RequestInvalid([error(("body", "vehicles"), f"the fleet has {len(plans)} vehicles; "
                                                    f"name {len(plans)} configured vehicles, got {len(body.vehicles)}",
                                                    "length", body.vehicles)])
    if len(set(body.vehicles)) != len(body.vehicles):
        raise RequestInvalid([error(("body", "vehicles"), "each configured vehicle can fly one "
                                                    "mission: the names must differ", "duplicate", body.vehicles)])
    try:
        configured = settings.vehicle_map()
    except ValueError as exc:
        raise HTTPException(503, f"vehicle configuration (PDE_VEHICLES) is invalid: {exc}") from None
    unknown = [n for n in body.vehicles if n not in configured]
    if unknown:
        raise HTTPException(404, f"unknown vehicle(s) {unknown}; vehicles: {', '.join(sorted(configured)) or 'none'}")
    results, ok = [], True
    for i, name in enumerate(body.vehicles):
        autopilot = body.autopilot or ("px4" if plans[i]["vehicle"]["autopilot"] == "px4" else "ardupilot")
        one = mission.UploadRequest(vehicle=name, autopilot=autopilot, rtl=body.rtl, takeoff=body.takeoff,
                                    fence=body.fence, fence_margin_m=body.fence_margin_m, timeout_s=body.timeout_s)
        try:
            out = await mission.upload(plan_id, one, _vehicle_doc(doc, i), database, settings)
        except HTTPException as exc:  # e.g. an upload to that vehicle is already running
            out, status = {"detail": exc.detail, "result": "refused"}, exc.status_code
        else:
            if isinstance(out, Response):
                status, out = out.status_code, json.loads(out.body)
            else:
                status = 200
        ok = ok and status == 200
        results.append({"index": i, "name": plans[i].get("name"), "vehicle": name, "autopilot": autopilot,
                        "status": status, **out})
    content = {"plan_id": plan_id, "result": "accepted" if ok else "failed", "uploads": results}
    return content if ok else JSONResponse(status_code=502, content=content)
