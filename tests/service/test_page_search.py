"""The map page's Search tab in a real browser (Playwright + Chromium against `pde-search serve`, as
tests/service/test_page.py): start a search from the form, plan two sorties, record what the first flew,
see the posterior and the earlier sortie on the map, and a refused flight log."""
from __future__ import annotations

import sys
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the log writers
from .test_page import TOKEN, browser, count, fill, painted_pixels, place_search, server, signed_in_page, vehicle  # noqa: E402,F401
from log_writers import write_gpx  # noqa: E402


def test_a_search_of_two_sorties_in_a_real_browser(browser, server, tmp_path):  # noqa: F811
    page, requests, errors = signed_in_page(browser, server)

    place_search(page)
    fill(page, uav__altitude_m=10, looks=20, optimizer__population=30, optimizer__iterations=5, optimizer__seed=2,
         target__speed_mps=0.3, target__course_deg=90, name="two sorties")
    page.click("[data-tab=search]")
    page.click("#search-start")  # last seen in minutes: a search needs a time
    page.wait_for_selector("#search-message:not([hidden])")
    assert "last seen" in page.inner_text("#search-message")
    page.click("[data-tab=new]")
    page.select_option("#last-seen-unit", "time")
    fill(page, last_seen="2024-05-01T09:59:50Z")
    page.click("[data-tab=search]")
    page.click("#search-start")
    page.wait_for_selector("#search-current:not([hidden])")
    search_id = page.evaluate("window.pdeSearch.id")

    page.fill("#sortie-takeoff", "2024-05-01T09:59:55Z")
    page.click("#sortie-button")
    page.wait_for_selector("#result-status.succeeded", timeout=60000)
    page.wait_for_selector("#sortie-list li[data-number='1'] .badge.succeeded", timeout=30000)
    assert page.is_disabled("#sortie-button")  # sortie 1's flight is not recorded yet
    page.click("#sortie-list li[data-number='1'] .as-planned")
    page.wait_for_function("() => /flown: as_planned/.test(document.querySelector(\"#sortie-list li[data-number='1']\")"
                           ".textContent)")

    page.fill("#sortie-takeoff", "2024-05-01T10:00:40Z")
    page.click("#sortie-button")
    page.wait_for_function("() => window.pde.plan && window.pde.plan.status === 'succeeded' && window.pde.doc && "
                           "window.pde.doc.plan.search && window.pde.doc.plan.search.sortie === 2", timeout=60000)
    page.wait_for_selector("#result-body:not([hidden])")
    api = httpx.Client(base_url=server, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
    view = api.get(f"/searches/{search_id}").json()
    first_looks = view["sorties"][0]["flown"]["looks"]
    assert first_looks > 0
    assert count(page, "path.kind-earlier_footprint") == first_looks and count(page, "path.kind-earlier_track") == 1
    assert count(page, "img.heatmap") == 1 and painted_pixels(page) > 100
    note = page.inner_text("#belief-note")
    s = page.evaluate("window.pde.doc.plan.search")
    assert f"conditional J {s['conditional_detection_probability']:.4f}" in note and "posterior" in note
    assert np.isclose(s["detection_probability_before"], view["standing"]["cumulative_detection_probability"])

    # a log of another time and place: refused, named, nothing stored
    page.wait_for_selector("#sortie-list li[data-number='2'] .badge.succeeded", timeout=30000)
    write_gpx(tmp_path / "other.gpx", np.arange(0, 20, 1.0))
    page.set_input_files("#sortie-list li[data-number='2'] .log-file", str(tmp_path / "other.gpx"))
    page.wait_for_function("() => /does not overlap/.test(document.querySelector('#search-message').textContent)")
    assert api.get(f"/searches/{search_id}").json()["sorties"][1]["flown"] is None
    assert errors == [] and requests.sent == []
