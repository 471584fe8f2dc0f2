"""Mission files and MAVLink upload of a finished plan (issue 4).

- ``GET /plans/{id}/mission.plan`` (QGroundControl), ``/mission.waypoints`` (Mission
  Planner), ``/path.gpx``, ``/path.kml``; query parameters ``autopilot`` (px4 |
  ardupilot), ``rtl``, ``takeoff`` shape the two mission files and ``fence_margin_m``
  the .plan's geofence (see :mod:`pde_search.flight.mission`); speeds, holds and yaw
  are the plan's own. 404 unknown plan, 409 not finished.
- ``POST /plans/{id}/upload`` with ``{"vehicle": "<name>", "autopilot": "px4"}``: the
  vehicle is one of the names the operator configured in ``PDE_VEHICLES``; a request
  can never give an address, port or path (unknown fields are rejected). Needs the API
  token when one is set. The blocking MAVLink transfer runs in a worker thread, so the
  event loop keeps serving. 404 unknown vehicle, 409 an upload to that vehicle is
  already running, 504 the vehicle does not answer within ``timeout_s``, 502 the
  vehicle rejected the mission (the MISSION_ACK's MAV_MISSION_RESULT is named) or the
  connection could not be opened. Every attempt is recorded on the plan (``uploads``
  in GET /plans/{id}).
- ``GET /plans/{id}/mission.kmz`` (DJI WPML, ``drone`` and ``rtl`` query parameters),
  ``/mission.litchi.csv`` (Litchi), ``/sortie.caltopo.json`` (CalTopo / SARTopo: the
  sortie's track, coverage and POD of the search area; POSTed a CalTopo map, the POD of
  each of its segments); ``POST /caltopo/request``: a CalTopo map -> the body of
  ``POST /plans`` (:mod:`pde_search.caltopo`). A map that cannot be read is a 422 naming
  the member (``body.crs``, ``body.features``...).
"""
from __future__ import annotations

import re
import threading
from typing import Literal

from fastapi import APIRouter, Body, Depends, HTTPException, Query
from fastapi.responses import JSONResponse, Response
from pydantic import Field
from starlette.concurrency import run_in_threadpool

from pde_search.errors import InvalidParameter
from pde_search.flight.export import EXTENSIONS, render
from pde_search.flight.mavlink_upload import MissionRejected, VehicleNotResponding, upload_mission
from pde_search.flight.mission import FENCE_MARGIN_M, build_fence, build_mission, mission_spec
from pde_search.flight.wpml import DEFAULT_DRONE, DRONES
from pde_search.requests.schemas import RequestModel

from .. import store
from ..db import Database
from ..deps import get_database, get_finished_plan_geojson, require_read_token, require_token
from ..errors import RequestInvalid, error
from ..settings import Settings, get_settings

router = APIRouter(tags=["mission"])

Autopilot = Literal["px4", "ardupilot"]
MISSION_OPTIONS = ("rtl", "takeoff", "fence_margin_m", "fence")
#: how long the whole upload may take at most (s); the request's timeout_s is capped to it
MAX_UPLOAD_TIMEOUT_S = 120.0

_busy: set[str] = set()
_busy_lock = threading.Lock()


def mission_options(
    autopilot: Autopilot = Query("px4", description="mission flavour: px4 or ardupilot"),
    rtl: bool = Query(True, description="end with return-to-launch"),
    takeoff: bool = Query(True, description="start with a takeoff item (multirotor)"),
    fence_margin_m: float = Query(FENCE_MARGIN_M, ge=0, le=10_000, allow_inf_nan=False,
                                  description="the .plan geofence: the search area grown by this margin (m)"),
) -> dict:
    return {"autopilot": autopilot, "rtl": rtl, "takeoff": takeoff, "fence_margin_m": fence_margin_m}


def _invalid(exc: InvalidParameter, where: str) -> RequestInvalid:
    loc = (where, exc.field) if exc.field in MISSION_OPTIONS + ("autopilot",) else ("plan", exc.field)
    return RequestInvalid([error(loc, exc.reason)])


def _filename(plan_id: str, stem: str, fmt: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9_-]", "_", plan_id)[:64]
    return f"pde-{safe}-{stem}{EXTENSIONS[fmt]}"


def _file(doc: dict, plan_id: str, fmt: str, stem: str, options: dict) -> Response:
    opts = dict(options)
    autopilot = opts.pop("autopilot")
    try:
        content, media_type = render(doc, fmt, autopilot=autopilot, **opts)
    except InvalidParameter as exc:
        raise _invalid(exc, "query") from None
    return Response(content=content, media_type=media_type,
                    headers={"Content-Disposition": f'attachment; filename="{_filename(plan_id, stem, fmt)}"'})


_read = [Depends(require_read_token)]
# (422, a bad query parameter, is FastAPI's own entry with the HTTPValidationError schema)
_FILE_RESPONSES = {404: {"description": "no such plan"}, 409: {"description": "the plan has not succeeded (yet)"}}


@router.get("/plans/{plan_id}/mission.plan", response_class=Response, summary="QGroundControl mission (.plan)",
            dependencies=_read,
            responses={200: {"content": {"application/json": {}}}, **_FILE_RESPONSES})
def get_qgc_plan(plan_id: str, doc: dict = Depends(get_finished_plan_geojson), options=Depends(mission_options)):
    return _file(doc, plan_id, "plan", "mission", options)


@router.get("/plans/{plan_id}/mission.waypoints", response_class=Response,
            summary="Mission Planner mission (.waypoints, QGC WPL 110)", dependencies=_read,
            responses={200: {"content": {"text/plain": {}}}, **_FILE_RESPONSES})
def get_waypoints(plan_id: str, doc: dict = Depends(get_finished_plan_geojson), options=Depends(mission_options)):
    return _file(doc, plan_id, "waypoints", "mission", options)


@router.get("/plans/{plan_id}/path.gpx", response_class=Response, summary="The path as GPX 1.1",
            dependencies=_read,
            responses={200: {"content": {"application/gpx+xml": {}}}, **_FILE_RESPONSES})
def get_gpx(plan_id: str, doc: dict = Depends(get_finished_plan_geojson), options=Depends(mission_options)):
    return _file(doc, plan_id, "gpx", "path", options)


@router.get("/plans/{plan_id}/path.kml", response_class=Response, summary="The path, looks and footprints as KML",
            dependencies=_read,
            responses={200: {"content": {"application/vnd.google-earth.kml+xml": {}}}, **_FILE_RESPONSES})
def get_kml(plan_id: str, doc: dict = Depends(get_finished_plan_geojson), options=Depends(mission_options)):
    return _file(doc, plan_id, "kml", "path", options)


# --------------------------------------------- DJI, Litchi, CalTopo / SARTopo (issue: the drones SAR teams use)
DroneName = Literal[tuple(DRONES)]  # type: ignore[valid-type]
_DRONE_DOC = "DJI model: " + "; ".join(f"{k} = {m.name}" for k, m in DRONES.items())
_CALTOPO_BODY = Body(description="a CalTopo / SARTopo map's GeoJSON export (Export > GeoJSON): segments as polygons "
                                 "(or Assignment lines), the last known point as a marker titled LKP, the launch "
                                 "as a marker titled launch/UAV/LZ/ICP", media_type="application/json")


def _caltopo_map(body):
    from pde_search.caltopo import CalTopoInvalid, read_caltopo

    try:
        return read_caltopo(body)
    except CalTopoInvalid as exc:
        raise RequestInvalid([error(("body",) + exc.loc, exc.reason, "caltopo")]) from None


@router.get("/plans/{plan_id}/mission.kmz", response_class=Response, dependencies=_read,
            summary="DJI Pilot 2 mission (WPML .kmz: wpmz/template.kml + wpmz/waylines.wpml)",
            responses={200: {"content": {"application/vnd.google-earth.kmz": {}}}, **_FILE_RESPONSES})
def get_wpml(plan_id: str, doc: dict = Depends(get_finished_plan_geojson),
             drone: DroneName = Query(DEFAULT_DRONE, description=_DRONE_DOC),
             rtl: bool = Query(True, description="finish with return home (goHome); false: hover (noAction)")):
    return _file(doc, plan_id, "wpml", "mission", {"autopilot": "px4", "drone": drone, "rtl": rtl})


@router.get("/plans/{plan_id}/mission.litchi.csv", response_class=Response, dependencies=_read,
            summary="Litchi mission CSV (import in Litchi Mission Hub)",
            responses={200: {"content": {"text/csv": {}}}, **_FILE_RESPONSES})
def get_litchi(plan_id: str, doc: dict = Depends(get_finished_plan_geojson)):
    return _file(doc, plan_id, "litchi", "mission", {"autopilot": "px4"})


@router.get("/plans/{plan_id}/sortie.caltopo.json", response_class=Response, dependencies=_read,
            summary="The sortie for CalTopo / SARTopo (GeoJSON: track, coverage, POD of the search area)",
            responses={200: {"content": {"application/geo+json": {}}}, **_FILE_RESPONSES})
def get_caltopo(plan_id: str, doc: dict = Depends(get_finished_plan_geojson)):
    return _file(doc, plan_id, "caltopo", "sortie", {"autopilot": "px4"})


@router.post("/plans/{plan_id}/sortie.caltopo.json", response_class=Response,
             dependencies=[Depends(require_token)],
             summary="The sortie for CalTopo / SARTopo, with the POD of each segment of the map in the body",
             responses={200: {"content": {"application/geo+json": {}}}, **_FILE_RESPONSES,
                        422: {"description": "the map cannot be read (the member is named)"}})
def post_caltopo(plan_id: str, body: dict = _CALTOPO_BODY, doc: dict = Depends(get_finished_plan_geojson)):
    return _file(doc, plan_id, "caltopo", "sortie", {"autopilot": "px4", "segments": _caltopo_map(body).segments})


@router.post("/caltopo/request", dependencies=[Depends(require_token)],
             summary="A CalTopo / SARTopo map -> the body of POST /plans (area, last known position, UAV start)",
             responses={422: {"description": "the map cannot be read, or makes no valid request (named)"}})
def caltopo_request(body: dict = _CALTOPO_BODY,
                    start_lat: float | None = Query(None, ge=-90, le=90, description="UAV start (else the map's "
                                                    "launch marker, else the last known position)"),
                    start_lon: float | None = Query(None, ge=-180, le=180)):
    from pde_search.caltopo import plan_request
    from pde_search.requests.validate import RequestErrors, job_from_request

    if (start_lat is None) != (start_lon is None):
        raise RequestInvalid([error(("query", "start_lon" if start_lon is None else "start_lat"),
                                    "give both start_lat and start_lon, or neither", "missing")])
    m = _caltopo_map(body)
    req = plan_request(m, start=None if start_lat is None else (start_lat, start_lon))
    try:
        job_from_request(req)
    except RequestErrors as exc:
        raise RequestInvalid([error(("body",), f"the map makes an invalid plan request: {f}: {msg}", "caltopo")
                              for f, msg in exc.errors]) from None
    return {"request": req, "caltopo": m.report()}


class UploadRequest(RequestModel):
    vehicle: str = Field(min_length=1, max_length=100, description="a vehicle name configured in PDE_VEHICLES")
    autopilot: Autopilot = Field("px4", description="mission flavour: px4 or ardupilot")
    rtl: bool = Field(True, description="end with return-to-launch")
    takeoff: bool = Field(True, description="start with a takeoff item (multirotor)")
    fence: bool = Field(False, description="also upload the search area (grown by fence_margin_m) as an inclusion "
                                           "geofence (MAV_MISSION_TYPE_FENCE), after the mission")
    fence_margin_m: float = Field(FENCE_MARGIN_M, ge=0, le=10_000, description="geofence margin around the area (m)")
    timeout_s: float = Field(30.0, ge=1, le=MAX_UPLOAD_TIMEOUT_S,
                             description="overall deadline of the upload (s), heartbeat wait included")


def _claim(vehicle: str) -> bool:
    with _busy_lock:
        if vehicle in _busy:
            return False
        _busy.add(vehicle)
        return True


def _release(vehicle: str) -> None:
    with _busy_lock:
        _busy.discard(vehicle)


@router.post("/plans/{plan_id}/upload", dependencies=[Depends(require_token)],
             summary="Upload the plan's mission to a configured vehicle over MAVLink",
             responses={401: {}, 403: {}, 404: {"description": "no such plan or vehicle"},
                        409: {"description": "plan not finished, or an upload to this vehicle is running"},
                        502: {"description": "the vehicle rejected the mission (reason named) or the "
                                                      "connection could not be opened"},
                        504: {"description": "the vehicle did not answer before the deadline"}})
async def upload(plan_id: str, body: UploadRequest, doc: dict = Depends(get_finished_plan_geojson),
                 database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    try:
        vehicles = settings.vehicle_map()
    except ValueError as exc:
        raise HTTPException(503, f"vehicle configuration (PDE_VEHICLES) is invalid: {exc}") from None
    connection = vehicles.get(body.vehicle)
    if connection is None:
        known = ", ".join(sorted(vehicles)) or "none configured (PDE_VEHICLES)"
        raise HTTPException(404, f"unknown vehicle {body.vehicle!r}; vehicles: {known}")
    try:
        spec = mission_spec(doc, fence_margin_m=body.fence_margin_m)
        items = build_mission(doc, autopilot=body.autopilot, rtl=body.rtl, takeoff=body.takeoff, spec=spec)
        fence = build_fence(doc, spec=spec) if body.fence else []
    except InvalidParameter as exc:
        raise _invalid(exc, "body") from None

    if not _claim(body.vehicle):
        raise HTTPException(409, f"an upload to vehicle {body.vehicle!r} is already running")
    try:
        report = await run_in_threadpool(upload_mission, items, connection, timeout_s=body.timeout_s,
                                         heartbeat_timeout_s=min(10.0, body.timeout_s))
        fence_report = None
        if fence:
            fence_report = await run_in_threadpool(upload_mission, fence, connection, timeout_s=body.timeout_s,
                                                   heartbeat_timeout_s=min(10.0, body.timeout_s))
    except VehicleNotResponding as exc:
        status, result, detail, extra = 504, "not_responding", _hide(str(exc), connection, body.vehicle), {}
    except MissionRejected as exc:
        status, result, detail, extra = 502, "rejected", f"vehicle rejected the mission: {exc.reason}", \
            {"reason": exc.reason}
    except OSError as exc:  # the connection could not be opened (port in use, no such device)
        status, result, detail, extra = 502, "error", f"could not open the connection to vehicle " \
            f"{body.vehicle!r}: {exc.strerror or exc.__class__.__name__}", {}
    else:
        status, result, detail, extra = 200, "accepted", report.result, {}
    finally:
        _release(body.vehicle)

    await database.run(store.record_upload, plan_id, vehicle=body.vehicle, autopilot=body.autopilot,
                       items=len(items), result=result, detail=detail)
    if status != 200:
        return JSONResponse(status_code=status, content={"detail": detail, "result": result, **extra})
    return {"plan_id": plan_id, "vehicle": body.vehicle, "autopilot": body.autopilot, "result": result,
            "items": len(items), "ack": report.result, "elapsed_s": round(report.elapsed_s, 3),
            "fence_items": len(fence), "fence_ack": fence_report.result if fence_report else None,
            "items_sent": report.items_sent, "resent": report.resent,
            "vehicle_system": report.vehicle_system, "vehicle_component": report.vehicle_component}


def _hide(message: str, connection: str, name: str) -> str:
    """The operator's connection string stays on the server: name the vehicle instead (the core's "no
    heartbeat from a vehicle on udpout:..." reads "no heartbeat from vehicle 'sitl'")."""
    for phrase in (f"from a vehicle on {connection}", f"on {connection}"):
        message = message.replace(phrase, f"from vehicle {name!r}")
    return message.replace(connection, repr(name))
