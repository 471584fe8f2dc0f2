"""The map page at ``/`` and what it reads besides the plans: its settings and the vehicle names.

- ``GET /``: the page (``app/static/index.html``); ``/static/...`` its script and styles;
  ``/vendor/leaflet/...`` Leaflet from the installed ``xstatic-leaflet`` package. Nothing
  is loaded from any other host: the page works on a laptop with no network.
- ``GET /ui/config``: what the page needs before its first API call (no secret: whether a
  token is needed, the tile URL if one is configured, where to centre an empty map).
- ``GET /vehicles``: the names of the vehicles in ``PDE_VEHICLES``, never their connections.

Every HTML page of the app (the map, ``/docs``, ``/redoc``) carries a Content-Security-Policy
that lets the browser load nothing from any other host (the tile server excepted, when one
is configured): ReDoc's bundle, for one, would fetch its logo from a CDN. No page may run an
inline script it was not served with (app.headers adds the policies).
"""
from __future__ import annotations

import logging
import re
from pathlib import Path

from fastapi import APIRouter, Depends, FastAPI, HTTPException
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from xstatic.pkg import leaflet

from pde_search.presets import EXPERIMENT_LKP

from ..deps import require_read_token
from ..settings import Settings, get_settings

log = logging.getLogger(__name__)
STATIC = Path(__file__).resolve().parents[1] / "static"
router = APIRouter(tags=["page"])


def mount_static(app: FastAPI) -> None:
    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    app.mount("/vendor/leaflet", StaticFiles(directory=leaflet.BASE_DIR), name="leaflet")


@router.get("/", include_in_schema=False)
def page():
    return FileResponse(STATIC / "index.html", media_type="text/html")


@router.get("/ui/config", summary="Settings the map page needs (public: no secret in it)")
def ui_config(settings: Settings = Depends(get_settings)):
    return {
        "token_required": bool(settings.token),
        "tile_url": settings.tile_url or None,
        "tile_attribution": settings.tile_attribution or None,
        "default_center": {"lat": EXPERIMENT_LKP[0], "lon": EXPERIMENT_LKP[1]},
        "leaflet_version": leaflet.VERSION,
    }


@router.get("/vehicles", summary="Names of the vehicles configured in PDE_VEHICLES (never their connections)",
            tags=["mission"], dependencies=[Depends(require_read_token)],
            responses={503: {"description": "PDE_VEHICLES is invalid"}})
def vehicles(settings: Settings = Depends(get_settings)):
    try:
        names = sorted(settings.vehicle_map())
    except ValueError as exc:  # the message quotes the entry, connection included: keep it in the log
        log.error("PDE_VEHICLES is invalid: %s", exc)
        raise HTTPException(503, "vehicle configuration (PDE_VEHICLES) is invalid; see the server log") from None
    return {"vehicles": names}


def _policy(script_src: str, tile_url: str) -> str:
    img = ["'self'", "data:", "blob:"]
    m = re.match(r"^(https?://[^/?#]+)", tile_url or "")
    if m:
        img.append(m.group(1).replace("{s}", "*"))
    return (f"default-src 'self'; script-src {script_src}; style-src 'self' 'unsafe-inline'; "
            f"img-src {' '.join(img)}; font-src 'self' data:; connect-src 'self'; worker-src 'self' blob:; "
            "object-src 'none'; frame-ancestors 'self'; base-uri 'self'; form-action 'self'")


def content_security_policy(tile_url: str = "") -> str:
    """The map page's policy: this server only (plus the tile server's origin for images). Scripts come from
    this server's files only: the page has no inline script. Styles may be inline (the legend's swatches and
    Leaflet's markers carry style attributes)."""
    return _policy("'self'", tile_url)


def docs_content_security_policy(script_hashes: list[str], tile_url: str = "") -> str:
    """The policy of /docs, its OAuth2 redirect page and /redoc: the map page's, plus the inline scripts
    of that response by their SHA-256 (Swagger UI starts from one; app.headers computes them)."""
    return _policy(" ".join(["'self'", *script_hashes]), tile_url)
