"""A fleet plan on the map page (issue 12), in a real browser against a real ``pde-search serve``:
the page shows the vehicles' shares and smallest separation, downloads one mission file per
vehicle, and uploads the whole fleet (one MAVLink upload per configured vehicle)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import httpx
import pytest
from mavsdk.plugins.mission_raw_server import MissionRawServerResult

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the MAVLink peers
from .conftest import clean_env  # noqa: E402
from .test_fleet_api import fleet_request  # noqa: E402
from .test_page import TOKEN, browser, signed_in_page  # noqa: E402,F401
from .test_serve import serve_healthy  # noqa: E402
from mavsdk_peer import MavsdkAutopilot  # noqa: E402

AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture
def peers():
    vs = [MavsdkAutopilot(), MavsdkAutopilot()]
    yield vs
    for v in vs:
        v.close()


@pytest.fixture
def server(spawn, peers):
    env = clean_env(PDE_API_TOKEN=TOKEN, PDE_VEHICLES=f"one={peers[0].url}; two={peers[1].url}",
                    PDE_HEARTBEAT_S="1", PDE_PLANNER_THREADS="1")
    return serve_healthy(spawn, env, timeout=120)[1]


def test_fleet_plan_on_the_page(browser, server, peers):  # noqa: F811
    r = httpx.post(server + "/plans", json=fleet_request(), headers=AUTH)
    assert r.status_code == 202, r.text
    plan_id = r.json()["id"]
    deadline = time.monotonic() + 120
    while httpx.get(f"{server}/plans/{plan_id}", headers=AUTH).json()["status"] != "succeeded":
        assert time.monotonic() < deadline
        time.sleep(0.2)

    page, requests, errors = signed_in_page(browser, server, accept_downloads=True)
    page.click(".tab[data-tab=plans]")
    page.click(f"#plan-list li[data-id='{plan_id}']")
    page.wait_for_selector("#fleet-note:not([hidden])")
    note = page.inner_text("#fleet-note")
    assert note.startswith("2 vehicles: north") and "south" in note and "smallest separation" in note
    assert page.is_hidden("#vehicle-buttons")  # one vehicle's buttons make no sense for a fleet
    # one .plan per vehicle
    names = []
    page.on("download", lambda d: names.append(d.suggested_filename))
    page.click("[data-download=plan]")
    for _ in range(200):  # Playwright dispatches the download events while the page waits
        if len(names) == 2:
            break
        page.wait_for_timeout(100)
    # the whole fleet, one upload per configured vehicle
    assert page.inner_text("#fleet-upload") == "fleet to one, two"
    page.click("#fleet-upload")
    page.wait_for_function("() => /north → one: accepted; south → two: accepted/.test("
                           "document.querySelector('#upload-result').textContent)", timeout=30000)
    for peer in peers:
        result, items = peer.wait_mission()
        assert result == MissionRawServerResult.SUCCESS and items
    uploads = httpx.get(f"{server}/plans/{plan_id}", headers=AUTH).json()["uploads"]
    assert sorted(u["vehicle"] for u in uploads) == ["one", "two"]
    assert sorted(names) == [f"pde-{plan_id}-v0-mission.plan", f"pde-{plan_id}-v1-mission.plan"]
    assert errors == [] and requests.sent == []
