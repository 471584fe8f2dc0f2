"""The map page at ``/`` and the API docs in a real browser: Playwright driving Debian's Chromium
against a real ``pde-search serve`` (API + worker) on 127.0.0.1, with a MAVSDK vehicle to upload to.

Every request the browser makes is recorded: the tests fail if the page asks any host but
the server (no CDN, no tiles, nothing from the internet). Without Chromium (``apt-get
install chromium``) or the ``playwright`` package they are skipped with a message, except
with ``CI=true``, where they must run.

The README's screenshot (docs/page.png) is made by ``docs/screenshot.py``.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import sys
import zipfile
from dataclasses import replace
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest
from mavsdk.plugins.mission_raw_server import MissionRawServerResult

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the MAVLink peers
from pde_search.flight.export import FILE_FRAME  # noqa: E402
from pde_search.flight.mission import build_mission  # noqa: E402

from .conftest import clean_env  # noqa: E402
from .test_serve import serve_healthy  # noqa: E402
from mavsdk_peer import MavsdkAutopilot, assert_same_items, mavsdk_ground_station  # noqa: E402

CHROMIUM = os.environ.get("PDE_TEST_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
TOKEN = "field-team-token"
VIEWPORT = {"width": 1366, "height": 768}


def _require_browser():
    missing = []
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("the playwright package (pip install '.[test]')")
    if not (os.path.exists(CHROMIUM) or shutil.which("chromium")):
        missing.append(f"Chromium at {CHROMIUM} (apt-get install -y chromium)")
    if missing:
        msg = "browser tests need " + " and ".join(missing)
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg + " (required with CI=true)")
        pytest.skip(msg)


@pytest.fixture
def browser():
    _require_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM if os.path.exists(CHROMIUM) else shutil.which("chromium"),
                              args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def vehicle():
    v = MavsdkAutopilot()
    yield v
    v.close()


@pytest.fixture
def server(spawn, tmp_path, vehicle):
    """``pde-search serve`` with a token and one vehicle; returns its base URL."""
    env = clean_env(PDE_API_TOKEN=TOKEN, PDE_VEHICLES=f"sitl={vehicle.url}", PDE_PROGRESS_INTERVAL_S="0.2",
                    PDE_HEARTBEAT_S="1", PDE_PLANNER_THREADS="1")
    return serve_healthy(spawn, env)[1]


class Requests:
    """Every URL a page requests that is not the server's own (its data: and blob: URLs stay in the page).

    ``sent``: those that left the browser. ``blocked``: those the server's Content-Security-Policy
    stopped inside the browser (ReDoc's bundle asks a CDN for its logo), which never reach the network.
    """

    def __init__(self, page, origin: str):
        self.origin, self.foreign, self.blocked = origin, [], []
        page.on("request", self._on_request)
        page.on("requestfailed", self._on_failed)

    def _is_foreign(self, u: str) -> bool:
        if u.startswith("data:") or u.startswith(f"blob:{self.origin}/"):
            return False
        parts = urlsplit(u)
        return f"{parts.scheme}://{parts.netloc}" != self.origin

    def _on_request(self, request):
        if self._is_foreign(request.url):
            self.foreign.append(request.url)

    def _on_failed(self, request):
        if self._is_foreign(request.url) and request.failure == "csp":
            self.blocked.append(request.url)

    @property
    def sent(self) -> list[str]:
        return [u for u in self.foreign if u not in self.blocked]


def count(page, selector: str) -> int:
    return page.evaluate("s => document.querySelectorAll(s).length", selector)


def painted_pixels(page) -> int:
    """Non-transparent pixels of the heat map image, read back from the page."""
    return page.evaluate("""() => {
        const img = document.querySelector('img.heatmap');
        const c = document.createElement('canvas'); c.width = img.naturalWidth; c.height = img.naturalHeight;
        const ctx = c.getContext('2d'); ctx.drawImage(img, 0, 0);
        const d = ctx.getImageData(0, 0, c.width, c.height).data;
        let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
        return n;
    }""")


def place_search(page):
    """Last known position and UAV start by clicking, the search area by dragging, on the map."""
    box = page.locator("#map").bounding_box()
    cx, cy = box["x"] + box["width"] * 0.45, box["y"] + box["height"] * 0.5
    assert page.locator("[data-mode=lkp]").get_attribute("class").split().count("active") == 1
    page.mouse.click(cx, cy)  # last known position (the page starts in that mode)
    page.mouse.click(cx - 120, cy + 110)  # then the UAV start
    page.click("[data-mode=area]")
    page.mouse.move(cx - 200, cy - 180)
    page.mouse.down()
    page.mouse.move(cx, cy, steps=4)
    page.mouse.move(cx + 200, cy + 180, steps=4)
    page.mouse.up()
    for path in ("last_known.lat", "uav.start.lon", "search_area.center.lat", "search_area.width_m"):
        assert page.input_value(f"[data-path='{path}']") != "", path
    assert count(page, "path.form-area") == 1 and count(page, "path.form-lkp") == 1


def signed_in_page(browser, server: str, **context):
    """A new page on the server's map page, the token typed once into the dialog it asks with; returns
    (page, the requests it sends elsewhere, the page's script errors)."""
    page = browser.new_context(viewport=VIEWPORT, **context).new_page()
    requests = Requests(page, server)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(server + "/")
    page.wait_for_selector("#token-dialog[open]")  # the server has a token: the page asks for it once
    page.fill("#token-input", TOKEN)
    page.click("#token-save")
    page.wait_for_function("() => window.pde && window.pde.ready")
    return page, requests, errors


def fill(page, **fields):
    for path, value in fields.items():
        page.fill(f"[data-path='{path.replace('__', '.')}']", str(value))


def test_plan_on_the_map_in_a_real_browser(browser, server, vehicle, tmp_path):
    page, requests, errors = signed_in_page(browser, server, accept_downloads=True)
    assert page.evaluate("localStorage.getItem('pde-search-token')") == TOKEN
    assert page.input_value("[data-path='optimizer.algorithm']") == "flyable_pde"

    place_search(page)
    # a 422 beside its field
    fill(page, uav__altitude_m=-5, name="browser test")
    page.click("#plan-button")
    err = page.wait_for_selector(".field-error[data-for='uav.altitude_m']")
    assert "greater than or equal to 0.5" in err.inner_text()  # the API's own message for uav.altitude_m
    assert page.evaluate("""() => {
        const e = document.querySelector(".field-error[data-for='uav.altitude_m']");
        return e.previousElementSibling.contains(document.querySelector("[data-path='uav.altitude_m']"));
    }""")
    assert "invalid" in page.get_attribute("[data-path='uav.altitude_m']", "class")

    # a long plan: progress while it runs, then cancel it
    fill(page, uav__altitude_m=12, looks=20, optimizer__population=40, optimizer__iterations=10000,
         optimizer__seed=5, target__speed_mps=0.8, target__course_deg=135, last_seen=1)
    page.click("#plan-button")
    page.wait_for_function("() => /iteration [1-9]\\d* \\/ 10000 · best J 0\\.\\d{4}/.test("
                           "document.querySelector('#progress-text').textContent)", timeout=60000)
    assert count(page, ".field-error[data-for]") == 0
    page.click("#cancel-button")
    page.wait_for_selector("#result-status.cancelled", timeout=30000)

    # the plan to fly
    fill(page, optimizer__iterations=20)
    page.click("#plan-button")
    page.wait_for_selector("#result-status.succeeded", timeout=60000)
    page.wait_for_selector("#result-body:not([hidden])")
    plan_id = page.evaluate("window.pde.planId")
    api = httpx.Client(base_url=server, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
    doc = api.get(f"/plans/{plan_id}.geojson").json()
    drawn = lambda kind: sum(f["properties"]["kind"] == kind for f in doc["features"])  # noqa: E731
    looks = doc["plan"]["mission"]["looks"]
    assert 0 < looks <= 20
    assert count(page, "path.kind-path") == count(page, "path.kind-flown_track") == 1
    assert count(page, "path.kind-footprint") == count(page, "path.kind-look") == looks
    assert count(page, "path.kind-waypoint") == drawn("waypoint") == doc["plan"]["mission"]["legs"] + 1
    assert count(page, "path.kind-search_area") == 1 and count(page, "path.kind-belief_region") == 2
    assert count(page, "img.heatmap") == 1 and painted_pixels(page) > 100
    assert count(page, "#chart polyline.curve") == 1
    assert len(page.get_attribute("#chart polyline.curve", "points").split()) == looks + 1
    j = float(page.inner_text("#j-value"))
    assert re.search(r"Sortie \d+ (s|min) from take-off to landing: climb \d+ s, search ",  # issue 21
                     page.inner_text("#belief-note")), page.inner_text("#belief-note")
    plan = api.get(f"/plans/{plan_id}").json()
    assert plan["name"] == "browser test" and round(plan["result"]["detection_probability"], 4) == j
    # one minute from last seen to take-off, then the climb to 12 m before the first leg
    assert plan["problem"]["t_start_s"] == 60.0 + 12 / 2.5 + 2.0 and plan["request"]["uav"]["altitude_m"] == 12

    # downloads: the GeoJSON is the API's, the .plan opens in MAVSDK's QGroundControl importer
    with page.expect_download() as d:
        page.click("[data-download=geojson]")
    doc = json.loads(Path(d.value.path()).read_text())
    assert doc == api.get(f"/plans/{plan_id}.geojson").json()
    with page.expect_download() as d:
        page.click("[data-download=plan]")
    assert d.value.suggested_filename == f"pde-{plan_id}-mission.plan"
    text = Path(d.value.path()).read_text()
    with mavsdk_ground_station(f"udpout://127.0.0.1:{vehicle.port}") as (_gs, _system, mission_raw):
        imported = mission_raw.import_qgroundcontrol_mission_from_string(text)
    want = build_mission(doc, autopilot="px4")
    assert_same_items(imported.mission_items, [replace(it, frame=FILE_FRAME.get(it.frame, it.frame)) for it in want])
    # the DJI mission for the model picked, the Litchi CSV, the CalTopo sortie
    page.select_option("#dji-drone", "m3t")
    with page.expect_download() as d:
        page.click("[data-download=wpml]")
    assert d.value.suggested_filename == f"pde-{plan_id}-mission.kmz"
    with zipfile.ZipFile(d.value.path()) as z:
        assert "<wpml:droneEnumValue>77</wpml:droneEnumValue>" in z.read("wpmz/waylines.wpml").decode()
    for kind, name in (("litchi", "mission.litchi.csv"), ("caltopo", "sortie.caltopo.json")):
        with page.expect_download() as d:
            page.click(f"[data-download={kind}]")
        assert d.value.suggested_filename == f"pde-{plan_id}-{name}"
    assert Path(d.value.path()).read_text() == api.get(f"/plans/{plan_id}/sortie.caltopo.json").text

    # upload to the configured vehicle, result shown
    page.click("#vehicle-buttons button[data-vehicle=sitl]")
    page.wait_for_selector("#upload-result.ok", timeout=40000)
    assert re.search(rf"sitl: mission accepted \({len(want)} items", page.inner_text("#upload-result"))
    result, got = vehicle.wait_mission()
    assert result == MissionRawServerResult.SUCCESS
    assert_same_items(got, want)

    # the earlier plans, newest first; reopen the cancelled one, then the finished one
    page.click(".tab[data-tab=plans]")
    names = page.eval_on_selector_all("#plan-list li", "els => els.map(e => e.dataset.id)")
    listed = api.get("/plans").json()["items"]
    assert names == [p["id"] for p in listed] and len(names) == 2 and names[0] == plan_id
    page.click(f"#plan-list li[data-id='{names[1]}']")
    page.wait_for_selector("#result-status.cancelled")
    assert count(page, "path.kind-footprint") == 0
    page.click(f"#plan-list li[data-id='{plan_id}']")
    page.wait_for_selector("#result-body:not([hidden])")
    assert count(page, "path.kind-footprint") == looks and count(page, "img.heatmap") == 1
    assert page.input_value("[data-path='uav.altitude_m']") == "12"  # the form shows the plan's request

    # a reload keeps the token: nothing to type again
    page.reload()
    page.wait_for_function("() => window.pde && window.pde.ready")
    assert page.locator("#token-dialog[open]").count() == 0

    assert errors == []
    assert requests.foreign == [], f"the page requested other hosts: {requests.foreign}"
    page.context.close()


def test_a_plan_for_the_wind_from_the_page(browser, server):
    """The wind fields (issue 22): the arrow turns to where the wind blows, the request carries the wind,
    and the result says what wind the plan was made for and the legs' ground speeds (the GeoJSON's)."""
    page, requests, errors = signed_in_page(browser, server)
    assert page.locator("#wind-arrow").is_hidden()  # calm by default
    place_search(page)
    fill(page, uav__altitude_m=12, wind__speed_mps=3, wind__from_deg=90, looks=12, optimizer__population=12,
         optimizer__iterations=3, optimizer__seed=2)
    assert page.locator("#wind-arrow").is_visible()
    assert page.evaluate("getComputedStyle(document.querySelector('#wind-arrow')).transform") != "none"
    assert page.get_attribute("#wind-arrow", "data-from-deg") == "90"
    page.click("#plan-button")
    page.wait_for_selector("#result-status.succeeded", timeout=120000)
    page.wait_for_selector("#wind-note:not([hidden])")
    plan_id = page.evaluate("window.pde.planId")
    api = httpx.Client(base_url=server, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
    assert api.get(f"/plans/{plan_id}").json()["request"]["wind"] == {"speed_mps": 3, "from_deg": 90, "gust_mps": 0}
    wind = api.get(f"/plans/{plan_id}.geojson").json()["plan"]["wind"]
    speeds = [leg["ground_speed_mps"] for leg in wind["legs"] if leg["ground_speed_mps"] is not None]
    note = page.inner_text("#wind-note")
    assert note.startswith("Planned for a wind of 3 m/s from 90°"), note
    assert f"{min(speeds):.1f}-{max(speeds):.1f} m/s over the ground" in note, (note, speeds)
    # back to calm: the arrow goes, and a calm plan says nothing of wind
    fill(page, wind__speed_mps="")
    assert page.locator("#wind-arrow").is_hidden()
    assert errors == [] and requests.foreign == []
    page.context.close()


def test_a_take_off_outside_the_area_with_a_battery_in_a_real_browser(browser, server):
    """Issue 21: the team at a road 300 m south of the area, a 10-minute battery; the note says the sortie."""
    page, requests, errors = signed_in_page(browser, server)
    place_search(page)
    lat = float(page.input_value("[data-path='search_area.center.lat']"))
    height = float(page.input_value("[data-path='search_area.height_m']"))
    fill(page, uav__start__lat=round(lat - (height / 2 + 300) / 111_320, 7), uav__altitude_m=20,
         uav__endurance_s=600, optimizer__population=12, optimizer__iterations=2, optimizer__seed=3)
    page.click("#plan-button")
    page.wait_for_selector("#result-status.succeeded", timeout=60000)
    page.wait_for_selector("#result-body:not([hidden])")
    note = page.inner_text("#belief-note")
    m = re.search(r"Sortie \d+ min from take-off to landing: climb \d+ s, transit \d+ s \((\d+) m\), search ", note)
    assert m and 295 <= int(m.group(1)) <= 330, note  # 300 m south, to within 1 m of the area's edge
    assert re.search(r"battery 10 min, \d+ min left on landing \(reserve 2 min\)", note), note
    assert errors == [] and requests.foreign == []
    page.context.close()


def test_api_docs_load_offline(browser, server):
    page = browser.new_page()
    requests = Requests(page, server)
    page.goto(server + "/docs")
    page.wait_for_selector(".swagger-ui .info .title", timeout=30000)
    assert "pde-search planning service" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock-summary-path[data-path='/plans']")
    assert requests.foreign == [], f"/docs requested other hosts: {requests.foreign}"
    page.goto(server + "/redoc")
    page.wait_for_selector("h2:has-text('Queue a plan')", timeout=30000)
    assert page.locator("h1", has_text="pde-search planning service").count() == 1
    assert requests.sent == [], f"/redoc requested other hosts: {requests.sent}"
    assert set(requests.blocked) <= {"https://cdn.redoc.ly/redoc/logo-mini.svg"}  # stopped by the CSP
    page.close()
