"""The page's own endpoints and headers, without a browser: /, /ui/config, /vehicles, static files, the CSP."""
from __future__ import annotations

import re

from app.main import create_app

from .conftest import TestClient, settings_for


def app_client(sqlite_url, **settings):
    return TestClient(create_app(settings_for(sqlite_url, **settings)))


def test_page_and_its_assets_are_served_from_the_package(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    assets = re.findall(r'(?:src|href)="([^"]+)"', html)
    assert "vendor/leaflet/leaflet.js" in assets and "static/app.js" in assets
    for a in assets:
        assert not re.match(r"^(https?:)?//", a), f"the page links another host: {a}"
        if a.startswith(("static/", "vendor/")):
            assert client.get("/" + a).status_code == 200, a
    csp = r.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "img-src 'self' data: blob:;" in csp and "connect-src 'self'" in csp
    for page in ("/docs", "/redoc"):
        r = client.get(page)
        assert r.status_code == 200 and "content-security-policy" in r.headers
        urls = re.findall(r'(?:src|href|url)[=:]\s*["\']([^"\']+)["\']', r.text)
        assert urls and not [u for u in urls if re.match(r"^(https?:)?//", u)], urls
    assert "content-security-policy" not in client.get("/healthz").headers  # JSON answers are left alone


def test_config_says_whether_a_token_is_needed_and_never_gives_it(sqlite_url):
    with app_client(sqlite_url) as c:
        cfg = c.get("/ui/config").json()
        assert cfg["token_required"] is False and cfg["tile_url"] is None
        assert set(cfg["default_center"]) == {"lat", "lon"}
    with app_client(sqlite_url, api_token="t0ken", tile_url="http://{s}.tiles.team.lan:8080/{z}/{x}/{y}.png",
                    tile_attribution="team tiles") as c:
        r = c.get("/ui/config")
        assert r.status_code == 200 and "t0ken" not in r.text
        cfg = r.json()
        assert cfg["token_required"] is True and cfg["tile_url"].startswith("http://{s}.tiles.team.lan")
        assert "img-src 'self' data: blob: http://*.tiles.team.lan:8080;" in c.get("/").headers[
            "content-security-policy"]


def test_vehicles_lists_names_only(sqlite_url):
    with app_client(sqlite_url, vehicles="solo=udpout:192.0.2.10:14550; sitl=udpin:127.0.0.1:14551") as c:
        r = c.get("/vehicles")
        assert r.json() == {"vehicles": ["sitl", "solo"]}
        assert "14550" not in r.text and "udp" not in r.text
    with app_client(sqlite_url) as c:
        assert c.get("/vehicles").json() == {"vehicles": []}
    with app_client(sqlite_url, vehicles="solo udpout:192.0.2.10:14550") as c:
        r = c.get("/vehicles")
        assert r.status_code == 503 and "192.0.2.10" not in r.text
