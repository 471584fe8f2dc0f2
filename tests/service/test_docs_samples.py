"""The sample outputs in docs/service.md are what the server answers."""
from __future__ import annotations

import json
import re

from .conftest import REPO
from .test_serve import curl_session
from .test_validation import mutated

SERVICE_DOC = (REPO / "docs" / "service.md").read_text()


def json_blocks() -> list[dict]:
    return [json.loads(b) for b in re.findall(r"```json\n(.*?)```", SERVICE_DOC, re.S)]


def test_the_sessions_error_lines_are_the_servers(client):
    # step 8 of the README's curl session, and the two lines docs/service.md says it prints
    step8 = curl_session().split("# 8.")[1].split("# 9.")[0]
    bodies = re.findall(r"-d '(\{.*?\})'", step8)
    assert len(bodies) == 2
    printed = [line for line in SERVICE_DOC.splitlines() if line.startswith('{"detail":[')]
    assert len(printed) == 2
    for body, line in zip(bodies, printed):
        r = client.post("/plans", content=body, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and r.text == line


def test_the_error_examples_are_the_servers(client):
    examples = {e["detail"][0]["type"]: e for e in json_blocks() if "detail" in e}
    r = client.post("/plans", json=mutated(("camera.tilt_deg", 65)))
    assert r.json() == examples["invalid_parameter"]
    r = client.post("/plans", json=mutated(("uav.start.lat", 21.0607321), ("uav.start.lon", 105.7764591)))
    assert r.json() == examples["outside_area"]
