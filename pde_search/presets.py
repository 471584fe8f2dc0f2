"""The paper's six benchmark scenarios and its field experiment (SPEC section 7).

Each preset carries a geographic anchor so its plans export with real coordinates:
the six scenarios put the map's south-west corner at lat 21.0500, lon 105.7700; the
experiment puts its last known position (50, 70) at lat 21.0528321, lon 105.7764591.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import InvalidParameter
from .model.camera import Camera
from .model.problem import Problem

if TYPE_CHECKING:  # pyproj is imported only when a frame is needed (not by `pde-search scenarios`)
    from .geo import LocalFrame

SCENARIO_SW_CORNER = (21.0500, 105.7700)  # (lat, lon) of local (0, 0) for scenarios 1-6
EXPERIMENT_LKP = (21.0528321, 105.7764591)  # (lat, lon) of the last known position (50, 70)


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    side_m: float
    looks: int
    start_xy: tuple[float, float]
    mu0_xy: tuple[float, float]
    target_heading_rad: float
    target_speed_mps: float
    altitude_m: float
    uav_speed_mps: float
    default_sigma_fraction: float
    anchor: tuple[float, float]
    anchor_xy: tuple[float, float]

    def problem(self, sigma_fraction: float | None = None, cell_m: float = 1.0) -> Problem:
        f = self.default_sigma_fraction if sigma_fraction is None else float(sigma_fraction)
        if not (math.isfinite(f) and f > 0):
            raise InvalidParameter("sigma_fraction", f"must be a positive fraction of the map side, got {f}")
        v = self.target_speed_mps
        return Problem(
            width_m=self.side_m,
            height_m=self.side_m,
            start_xy=self.start_xy,
            mu0_xy=self.mu0_xy,
            sigma_m=f * self.side_m,
            target_velocity_xy_mps=(v * math.cos(self.target_heading_rad), v * math.sin(self.target_heading_rad)),
            looks=self.looks,
            altitude_m=self.altitude_m,
            rho_max_m=self.uav_speed_mps * 1.0,
            rho_min_m=0.0,
            dt_s=1.0,
            cell_m=cell_m,
            camera=Camera(),
        )

    @property
    def frame(self) -> "LocalFrame":
        from .geo import LocalFrame

        return LocalFrame(self.anchor[0], self.anchor[1], self.anchor_xy)

    def summary(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "width_m": self.side_m,
            "height_m": self.side_m,
            "looks": self.looks,
            "start_xy": list(self.start_xy),
            "mu0_xy": list(self.mu0_xy),
            "target_heading_deg_compass": (90.0 - math.degrees(self.target_heading_rad)) % 360.0,
            "target_speed_mps": self.target_speed_mps,
            "altitude_m": self.altitude_m,
            "uav_speed_mps": self.uav_speed_mps,
            "default_sigma_fraction": self.default_sigma_fraction,
        }


def _scenario(n, side, looks, start, mu0, heading, h):
    return Preset(
        name=str(n),
        description=f"Paper scenario {n}: {side:g} m x {side:g} m, {looks} looks, altitude {h:g} m",
        side_m=side, looks=looks, start_xy=start, mu0_xy=mu0, target_heading_rad=heading,
        target_speed_mps=5.0, altitude_m=h, uav_speed_mps=15.0, default_sigma_fraction=0.5,
        anchor=SCENARIO_SW_CORNER, anchor_xy=(0.0, 0.0),
    )


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        _scenario(1, 600, 30, (400, 400), (180, 250), -math.pi / 2, 10),
        _scenario(2, 600, 30, (470, 70), (260, 230), math.pi, 10),
        _scenario(3, 800, 60, (100, 760), (400, 450), -2.7 * math.pi / 4, 10),
        _scenario(4, 800, 60, (700, 400), (350, 450), 3 * math.pi / 4, 10),
        _scenario(5, 1500, 100, (750, 1350), (750, 550), math.pi, 15),
        _scenario(6, 2000, 200, (400, 400), (950, 650), math.pi / 4, 15),
        Preset(
            name="experiment",
            description="Paper field experiment (3DR Solo, Hero 4): 80 m x 80 m, pedestrian walking south "
            "at 1.5 m/s, 30 looks at 6.5 m",
            side_m=80, looks=30, start_xy=(10, 10), mu0_xy=(50, 70), target_heading_rad=-math.pi / 2,
            target_speed_mps=1.5, altitude_m=6.5, uav_speed_mps=5.0, default_sigma_fraction=0.25,
            anchor=EXPERIMENT_LKP, anchor_xy=(50.0, 70.0),
        ),
    )
}


def get_preset(name: str) -> Preset:
    try:
        return PRESETS[str(name)]
    except KeyError:
        raise InvalidParameter("scenario", f"unknown scenario {name!r}; choose one of {list(PRESETS)}") from None
