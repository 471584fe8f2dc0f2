"""docker-compose.yml as a team runs it (no Docker engine here: its structure, read with PyYAML)."""
from __future__ import annotations

import re

import pytest
import yaml

from app.settings import Settings

from .conftest import REPO


class ComposeLoader(yaml.SafeLoader):
    """Compose's own tags (``!reset``) as plain values."""


ComposeLoader.add_constructor("!reset", lambda loader, node: loader.construct_sequence(node)
                              if isinstance(node, yaml.SequenceNode) else None)


def load(name: str) -> dict:
    return yaml.load((REPO / name).read_text(), Loader=ComposeLoader)


@pytest.fixture(scope="module")
def compose() -> dict:
    return load("docker-compose.yml")


def env_names() -> set[str]:
    return {"DATABASE_URL" if n == "database_url" else f"PDE_{n.upper()}" for n in Settings.model_fields}


def test_every_setting_reaches_both_containers(compose):
    for name in ("api", "worker"):
        svc = compose["services"][name]
        assert svc["env_file"] == [{"path": ".env", "required": False}], name
        # nothing hand-picked: only the API's in-container listen address is fixed here
        assert set(svc.get("environment") or {}) <= {"PDE_HOST", "PDE_PORT"}, name
        assert svc["volumes"] == ["pde-data:/data"] and svc["image"] == "pde-search:latest"
    example = (REPO / ".env.example").read_text()
    listed = set(re.findall(r"^# ((?:PDE_|DATABASE_URL)[A-Z0-9_]*)=", example, re.M))
    assert env_names() <= listed, f"settings missing from .env.example: {env_names() - listed}"


def test_api_publishes_http_on_loopback_and_mavlink_udp(compose):
    ports = compose["services"]["api"]["ports"]
    assert "127.0.0.1:${PDE_PORT:-8000}:8000" in ports
    assert any(p.endswith(":14550/udp") for p in ports)


def test_worker_has_a_health_check_of_its_own(compose):
    worker = compose["services"]["worker"]
    assert worker["command"] == ["python", "-m", "worker"]
    assert worker["healthcheck"]["test"] == ["CMD", "python", "-m", "worker", "--check"]
    assert worker["stop_signal"] == "SIGTERM"
    assert "urlopen" in " ".join(compose["services"]["api"]["healthcheck"]["test"])


def test_host_network_override():
    api = load("docker-compose.host-network.yml")["services"]["api"]
    assert api["network_mode"] == "host" and api["ports"] == []
