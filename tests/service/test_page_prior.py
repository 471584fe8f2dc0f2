"""The map page shows a plan with a prior of POA regions (issue 23, part 2): its polygons with their POA and
posterior POA, and the prior's mass grid as the heat map, without a script error. Real browser, real
server (the fixtures of test_page.py; skipped like them without Chromium or playwright)."""
from __future__ import annotations

import time

import httpx

from .test_page import TOKEN, browser, count, painted_pixels, server, signed_in_page, vehicle  # noqa: F401
from .test_prior_api import with_prior


def test_a_prior_of_regions_on_the_map(browser, server):  # noqa: F811
    api = httpx.Client(base_url=server, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30)
    r = api.post("/plans", json=with_prior())
    assert r.status_code == 202, r.text
    pid = r.json()["id"]
    deadline = time.monotonic() + 120
    while api.get(f"/plans/{pid}").json()["status"] not in ("succeeded", "failed"):
        assert time.monotonic() < deadline, "the plan did not finish"
        time.sleep(0.2)
    assert api.get(f"/plans/{pid}").json()["status"] == "succeeded"
    page, requests, errors = signed_in_page(browser, server)
    page.wait_for_selector(f"#plan-list li[data-id='{pid}']", state="attached")
    page.evaluate("id => document.querySelector(`#plan-list li[data-id='${id}']`).click()", pid)  # the list's row
    page.wait_for_selector("#result-status.succeeded", timeout=60000)
    page.wait_for_function("() => document.querySelectorAll('path.kind-prior_region').length === 3")
    assert count(page, "img.heatmap") == 1 and painted_pixels(page) > 100
    labels = page.evaluate("() => Array.from(document.querySelectorAll('.kind-label')).map(e => e.textContent)")
    assert any(t.startswith("A 40 % → ") for t in labels), labels
    assert "prior regions" in page.inner_text("#legend")
    assert errors == [] and requests.foreign == []
    page.context.close()
