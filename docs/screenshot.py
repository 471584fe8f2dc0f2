"""Make docs/page.png: the map page at 1366 x 768 with a finished plan, in headless Chromium.

    .venv/bin/python docs/screenshot.py [OUT.png]

Starts its own ``pde-search serve`` on a free port in a temporary folder, plans a search by
clicking and dragging on the map as a person would, and saves the screenshot.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

REPO = Path(__file__).resolve().parents[1]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def main(out: str) -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if not k.startswith("PDE_") and k != "DATABASE_URL"}
    env.update(PDE_PORT=str(port), PDE_VEHICLES="drone-1=udpout:127.0.0.1:9")
    with tempfile.TemporaryDirectory() as tmp:
        serve = subprocess.Popen([str(Path(sys.executable).with_name("pde-search")), "serve"], cwd=tmp, env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            url = f"http://127.0.0.1:{port}/"
            for _ in range(300):
                try:
                    if httpx.get(url + "healthz").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                time.sleep(0.2)
            shoot(url, out)
        finally:
            serve.send_signal(signal.SIGTERM)
            serve.wait(60)
    print(f"wrote {out}")
    return 0


def shoot(url: str, out: str) -> None:
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_page(viewport={"width": 1366, "height": 768})
        page.goto(url)
        page.wait_for_function("() => window.pde && window.pde.ready")
        box = page.locator("#map").bounding_box()
        cx, cy = box["x"] + box["width"] * 0.45, box["y"] + box["height"] * 0.5
        page.mouse.click(cx, cy)  # last known position
        page.mouse.click(cx - 120, cy + 110)  # UAV start
        page.click("[data-mode=area]")
        page.mouse.move(cx - 200, cy - 180)
        page.mouse.down()
        page.mouse.move(cx + 200, cy + 180, steps=8)
        page.mouse.up()
        for path, value in (("target.speed_mps", "0.8"), ("target.course_deg", "135"), ("last_seen", "1"),
                            ("uav.altitude_m", "20"), ("looks", "60"), ("optimizer.seed", "7"),
                            ("name", "hiker near the stream")):
            page.fill(f"[data-path='{path}']", value)
        page.click("#plan-button")
        page.wait_for_selector("#result-body:not([hidden])", timeout=300000)
        page.evaluate("() => document.querySelector('aside .panel').scrollTo(0, 0)")
        page.mouse.move(box["x"] + box["width"] - 5, box["y"] + box["height"] - 5)  # no tooltip in the picture
        time.sleep(0.5)
        page.screenshot(path=out)
        browser.close()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else str(REPO / "docs" / "page.png")))
