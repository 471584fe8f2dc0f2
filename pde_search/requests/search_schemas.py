"""Request and response schemas of /searches (pydantic), built from the plan request's parts
(:mod:`pde_search.requests.schemas`): the same fields, limits and messages."""
from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal, Union

from pydantic import BaseModel, BeforeValidator, Discriminator, Field, Tag

from pde_search.model.problem import MAX_LOOKS

from .schemas import (
    UAV,
    CameraSpec,
    Grid,
    LatLon,
    OptimizerSpec,
    Prior,
    RequestModel,
    ScenarioName,
    SearchArea,
    Target,
    VehicleSpec,
    _scenario_name,
)
from .tags import SEARCH_CUSTOM_TAG as CUSTOM_TAG
from .tags import SEARCH_PRESET_TAG as PRESET_TAG

LAST_SEEN_DOC = ("when the person was last seen, ISO 8601 with a zone (e.g. 2026-12-14T09:20:00+07:00): every look's "
                 "time counts from it, and a flight log's times are related to it")


class CustomSearchRequest(RequestModel):
    """An incident described by coordinates: created once, sorties are planned inside it."""

    name: str | None = Field(None, max_length=200)
    last_seen: str = Field(max_length=64, description=LAST_SEEN_DOC)
    last_known: LatLon = Field(description="last known position of the missing person")
    search_area: SearchArea
    target: Target = Field(default_factory=Target)
    prior: Prior | None = Field(None, description="a prior of POA regions: not for a search of several sorties "
                                "yet (a 422); plan a single sortie with it (POST /plans)")
    camera: CameraSpec = Field(default_factory=CameraSpec)
    grid: Grid = Field(default_factory=Grid)


class PresetSearchRequest(RequestModel):
    """One of the paper's scenarios ("1".."6") or its field experiment as the incident."""

    name: str | None = Field(None, max_length=200)
    scenario: Annotated[ScenarioName, BeforeValidator(_scenario_name)] = Field(description="preset name, see "
                                                                               "GET /scenarios")
    sigma_fraction: float | None = Field(None, gt=0, le=10, description="belief sigma as a fraction of the map side")
    last_seen: str = Field(max_length=64, description=LAST_SEEN_DOC)
    grid: Grid = Field(default_factory=Grid)


def _kind(v) -> str:
    return PRESET_TAG if isinstance(v, dict) and "scenario" in v else CUSTOM_TAG


SearchRequest = Annotated[
    Union[Annotated[PresetSearchRequest, Tag(PRESET_TAG)], Annotated[CustomSearchRequest, Tag(CUSTOM_TAG)]],
    Discriminator(_kind),
]


class SortieRequest(RequestModel):
    """The next sortie of a search: planned against everything its earlier sorties flew."""

    name: str | None = Field(None, max_length=200)
    takeoff: str = Field(max_length=64, description="take-off time, ISO 8601 with a zone; not before last_seen")
    uav: UAV | None = Field(None, description="start, altitude and speeds; required for a search described by "
                                              "coordinates, optional for a preset (default: the preset's)")
    looks: int | None = Field(None, ge=1, le=MAX_LOOKS, description="looks N of this sortie (its time budget "
                              "N dt_s); default 30, or the preset's")
    dt_s: float | None = Field(None, ge=0.05, le=3600, description="time between looks (s); default 1")
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    optimizer: OptimizerSpec = Field(default_factory=OptimizerSpec)


class FlownAsPlanned(RequestModel):
    """The sortie flew its plan: its predicted looks are what was flown."""

    as_planned: Literal[True] = Field(description="true: store the plan's predicted flown looks")


# ------------------------------------------------------------------ responses
class Standing(BaseModel):
    cumulative_detection_probability: float = Field(description="P(the search has found the person), the looks "
                                                    "flown so far")
    p_undetected: float = Field(description="1 - cumulative_detection_probability")
    p_undetected_in_area: float = Field(description="P(undetected and inside the search area at at_s)")
    at_s: float = Field(description="seconds after last seen: the last flown look")
    flown_looks: int


class FlownView(BaseModel):
    id: int
    created_at: datetime
    source: str = Field(description="as_planned, or the flight log's format (tlog, dataflash, ulog, gpx)")
    filename: str | None
    sha256: str = Field(description="SHA-256 of the source: the log file, or the plan's GeoJSON")
    looks: int
    report: dict
    standing: Standing


class SortieView(BaseModel):
    number: int
    name: str | None
    created_at: datetime
    plan_id: str
    status: str = Field(description="its plan's status in the queue")
    takeoff: str
    fixed_looks: int = Field(description="flown looks of the earlier sorties it was planned against")
    request: dict
    result: dict | None = Field(description="plan.search of its GeoJSON once planned: conditional and cumulative "
                                            "detection probability, P(undetected)")
    flown: FlownView | None
    links: dict


class SearchView(BaseModel):
    id: str
    name: str | None
    created_at: datetime
    last_seen: str
    request: dict
    problem: dict
    sorties: list[SortieView]
    standing: Standing
    links: dict


class SearchCreated(BaseModel):
    id: str
    links: dict


class LogIngested(BaseModel):
    flown: FlownView
    report: dict = Field(description="what the log gave: samples, looks, gaps, time span, source of the looks, "
                                     "skipped, message counts, sha256")
