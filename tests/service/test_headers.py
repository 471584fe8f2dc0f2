"""Response headers on a real server (uvicorn, a real worker, a real SQLite file): nosniff on every answer,
no-store on every answer that carries plan or search data (and every other dynamic answer), none on the static
assets, and the pages' Content-Security-Policies: the map page runs no inline script, /docs only the inline
scripts it was served with (by their SHA-256), never 'unsafe-inline'."""
from __future__ import annotations

import base64
import hashlib
import re
import time

from .conftest import EXPERIMENT_SMALL

LAST_SEEN = "2024-05-01T09:59:50Z"


def finished_plan(client) -> str:
    r = client.post("/plans", json=EXPERIMENT_SMALL)
    assert r.status_code == 202, r.text
    check_private(r)
    plan_id = r.json()["id"]
    deadline = time.monotonic() + 120
    while (status := client.get(f"/plans/{plan_id}").json()["status"]) != "succeeded":
        assert status in ("queued", "running") and time.monotonic() < deadline, status
        time.sleep(0.1)
    return plan_id


def check_private(r) -> None:
    assert r.headers.get("x-content-type-options") == "nosniff", (r.url, dict(r.headers))
    assert r.headers.get("cache-control") == "no-store", (r.url, dict(r.headers))


def script_src(csp: str) -> list[str]:
    [directive] = [d.strip() for d in csp.split(";") if d.strip().startswith("script-src ")]
    return directive.split()[1:]


def test_plan_and_search_answers_are_not_stored_nor_sniffed(start_api, start_worker, sqlite_url):
    api = start_api(sqlite_url)
    start_worker(sqlite_url)
    c = api.client
    plan_id = finished_plan(c)
    r = c.post("/searches", json={"scenario": "experiment", "last_seen": LAST_SEEN})
    assert r.status_code == 201, r.text
    check_private(r)
    search_id = r.json()["id"]
    reads = ["/plans", f"/plans/{plan_id}", f"/plans/{plan_id}.geojson", f"/plans/{plan_id}/mission.plan",
             f"/plans/{plan_id}/mission.waypoints", f"/plans/{plan_id}/path.gpx", f"/plans/{plan_id}/path.kml",
             f"/searches/{search_id}", "/healthz", "/scenarios", "/ui/config", "/vehicles", "/openapi.json"]
    for path in reads:
        r = c.get(path)
        assert r.status_code in (200, 503), (path, r.status_code, r.text[:200])
        check_private(r)
    geo = c.get(f"/plans/{plan_id}.geojson")
    assert geo.headers["content-type"].startswith("application/geo+json") and "last_known_position" in geo.text
    # errors too: they name what was asked for
    for path, status in ((f"/plans/{plan_id}/vehicles", 409), ("/plans/nosuchplan.geojson", 404),
                         ("/searches/nosuchsearch", 404)):
        r = c.get(path)
        assert r.status_code == status, (path, r.text)
        check_private(r)
    r = c.post("/plans", json={"scenario": "experiment", "looks": -1})
    assert r.status_code == 422
    check_private(r)
    # static assets may be cached; they are still not sniffed
    for path in ("/static/app.js", "/vendor/leaflet/leaflet.js", "/static-offline-docs/swagger-ui-bundle.js"):
        r = c.get(path)
        assert r.status_code == 200, path
        assert r.headers["x-content-type-options"] == "nosniff" and "no-store" not in r.headers.get(
            "cache-control", ""), (path, dict(r.headers))


def test_pages_run_no_inline_script_they_were_not_served_with(start_api, sqlite_url):
    api = start_api(sqlite_url)
    c = api.client
    page = c.get("/")
    assert "<script>" not in page.text and re.findall(r"<script[^>]*>", page.text)  # scripts, all from files
    csp = page.headers["content-security-policy"]
    assert script_src(csp) == ["'self'"], csp
    assert "unsafe-inline" not in " ".join(script_src(csp)) and "unsafe-eval" not in csp
    check_private(page)
    for path in ("/docs", "/docs/oauth2-redirect", "/redoc"):
        r = c.get(path)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html"), path
        check_private(r)
        inline = re.findall(r"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", r.text, re.S)
        hashes = ["'sha256-" + base64.b64encode(hashlib.sha256(s.encode()).digest()).decode() + "'"
                  for s in inline]
        assert script_src(r.headers["content-security-policy"]) == ["'self'", *hashes], path
        assert bool(inline) == (path != "/redoc"), path  # Swagger UI starts from an inline script; ReDoc does not
