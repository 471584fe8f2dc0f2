"""Camera footprint (paper eqs. 2-5) and NVESD detection probability (eqs. 6-10).

All angles given to the public functions are in degrees; lengths in metres;
areas in square metres. See SPEC.md sections 2 and 3.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from ..errors import InvalidParameter

if TYPE_CHECKING:  # numpy only where an array is made: `pde-search scenarios` starts without it
    import numpy as np


@dataclass(frozen=True)
class Camera:
    """A gimbal-mounted camera and the observer's NVESD parameters.

    hfov_deg / vfov_deg: horizontal (alpha) and vertical (beta) view angles, degrees.
    tilt_deg: gimbal tilt phi from nadir, degrees.
    ttp: target task performance; v50: critical cycles for P = 0.5;
    target_area_m2: area of the target seen from above, S_t (m^2).
    """

    hfov_deg: float = 80.0
    vfov_deg: float = 60.0
    tilt_deg: float = 30.0
    ttp: float = 47.327
    v50: float = 2.7
    target_area_m2: float = 0.25

    def validate(self, prefix: str = "camera.") -> None:
        for name in ("hfov_deg", "vfov_deg"):
            v = getattr(self, name)
            if not math.isfinite(v) or not (0.0 < v < 180.0):
                raise InvalidParameter(prefix + name, f"must be in (0, 180) degrees, got {v}")
        if not math.isfinite(self.tilt_deg) or not (0.0 <= self.tilt_deg < 90.0):
            raise InvalidParameter(prefix + "tilt_deg", f"must be in [0, 90) degrees, got {self.tilt_deg}")
        if self.tilt_deg + self.vfov_deg / 2.0 >= 90.0:
            raise InvalidParameter(
                prefix + "tilt_deg",
                f"tilt_deg + vfov_deg/2 must be < 90 degrees (far edge would be at or above the horizon), "
                f"got {self.tilt_deg} + {self.vfov_deg}/2 = {self.tilt_deg + self.vfov_deg / 2.0}",
            )
        for name in ("ttp", "v50", "target_area_m2"):
            v = getattr(self, name)
            if not math.isfinite(v) or v <= 0.0:
                raise InvalidParameter(prefix + name, f"must be a positive number, got {v}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FootprintShape:
    """Footprint trapezoid of a camera at altitude h, independent of position/heading.

    d1, d2: ground distance from the UAV's nadir to the near and far edges (m).
    w1, w2: lengths of the near and far edges (m). delta1, delta2: angles (rad) of
    the corners seen from the nadir, relative to the heading. r1, r2: distance (m)
    from the nadir to the near and far corners. area_m2: S_fp.
    """

    d1: float
    d2: float
    w1: float
    w2: float
    delta1: float
    delta2: float
    r1: float
    r2: float
    area_m2: float


def footprint_shape(camera: Camera, altitude_m: float) -> FootprintShape:
    """Eqs. 2-4 of the paper for altitude h (m).

    Raises :class:`InvalidParameter` when the inputs, although each in range, give no
    footprint: a view angle so narrow (or an altitude so low) that in floating point the
    footprint has no width, no depth or no area.
    """
    if not math.isfinite(altitude_m) or altitude_m <= 0.0:
        raise InvalidParameter("altitude_m", f"must be a positive number of metres, got {altitude_m}")
    camera.validate()
    h = altitude_m
    a = math.radians(camera.hfov_deg)
    b = math.radians(camera.vfov_deg)
    phi = math.radians(camera.tilt_deg)
    if not math.tan(a / 2) > 0.0:
        raise InvalidParameter("camera.hfov_deg", f"{camera.hfov_deg} degrees is too narrow to compute a footprint "
                                                  "(its tangent is 0 in floating point)")
    if not math.tan(phi + b / 2) - math.tan(phi - b / 2) > 0.0:
        raise InvalidParameter("camera.vfov_deg", f"{camera.vfov_deg} degrees is too narrow to compute a footprint "
                                                  "(the near and far edges coincide in floating point)")
    d1 = h * math.tan(phi - b / 2)
    d2 = h * math.tan(phi + b / 2)
    w1 = 2 * h * math.tan(a / 2) / math.cos(phi - b / 2)
    w2 = 2 * h * math.tan(a / 2) / math.cos(phi + b / 2)
    delta1 = math.atan2(w1, 2 * d1)
    delta2 = math.atan2(w2, 2 * d2)
    area = (w1 + w2) * (d2 - d1) / 2
    sines = (math.sin(delta1), math.sin(delta2))
    if not (math.isfinite(area) and math.isfinite(w2) and math.isfinite(d2)):
        raise InvalidParameter("altitude_m", f"{altitude_m:g} m is too high for this camera: the footprint "
                                             "overflows floating point")
    if not (w1 > 0 and d2 > d1 and area > 0 and min(sines) > 0):
        raise InvalidParameter("altitude_m", f"{altitude_m} m is too low for this camera: the footprint "
                                             f"({w1:.3g} m near edge, {d2 - d1:.3g} m deep, {area:.3g} m^2) has no "
                                             "extent in floating point")
    r1 = w1 / (2 * sines[0])
    r2 = w2 / (2 * sines[1])
    return FootprintShape(d1, d2, w1, w2, delta1, delta2, r1, r2, area)


def footprint_corners(r1: float, delta1: float, r2: float, delta2: float, x: float, y: float,
                      psi: float) -> tuple[tuple[float, float], ...]:
    """Vertices A, B, C, D (eq. 5), counter-clockwise, of the footprint (r1, delta1, r2, delta2) of a
    camera at nadir (x, y) facing psi (rad CCW from east).

    Eq. 5 puts corner (r, +-delta) at ``x + r cos(psi +- delta)``; computed here as the nadir plus
    the body-frame corner (r cos delta, +-r sin delta) turned by psi, which needs the sine and
    cosine of psi only. Every evaluator uses exactly this arithmetic (the fast kernels in
    :func:`pde_search.model.runs.footprint_vertices`), so they all see the same polygon.
    """
    c = math.cos(psi)
    s = math.sin(psi)
    f1 = r1 * math.cos(delta1)
    l1 = r1 * math.sin(delta1)
    f2 = r2 * math.cos(delta2)
    l2 = r2 * math.sin(delta2)
    return ((x + (f1 * c + l1 * s), y + (f1 * s - l1 * c)),
            (x + (f2 * c + l2 * s), y + (f2 * s - l2 * c)),
            (x + (f2 * c - l2 * s), y + (f2 * s + l2 * c)),
            (x + (f1 * c - l1 * s), y + (f1 * s + l1 * c)))


def footprint_polygon(shape: FootprintShape, x: float, y: float, psi: float) -> "np.ndarray":
    """Vertices A, B, C, D (eq. 5) as a (4, 2) array, counter-clockwise, not closed.

    (x, y): UAV position (m); psi: heading, radians counter-clockwise from east.
    """
    import numpy as np

    return np.array(footprint_corners(shape.r1, shape.delta1, shape.r2, shape.delta2, x, y, psi))


def detection_probability(camera: Camera, altitude_m: float) -> float:
    """NVESD probability P_D that an observer detects a target inside the footprint.

    P = r^g / (1 + r^g) with r = V / V50 and g = 1.51 + 0.24 r; where r^g would overflow
    (beyond 1e304) P is 1.0, which 1 / (1 + r^-g) rounds to there. Raises
    :class:`InvalidParameter` when V or V / V50 is beyond the floating-point range.
    """
    shape = footprint_shape(camera, altitude_m)
    a = math.radians(camera.hfov_deg)
    b = math.radians(camera.vfov_deg)
    phi = math.radians(camera.tilt_deg)
    g = (math.tan(phi + b / 2) - math.tan(phi - b / 2)) * (
        1 / math.cos(phi + b / 2) - 1 / math.cos(phi - b / 2)
    )
    v = camera.ttp * math.sqrt(camera.target_area_m2 * math.cos(phi) ** 2 * math.tan(a / 2) * g / shape.area_m2)
    if not math.isfinite(v):
        raise InvalidParameter("camera.ttp", f"cycles on target V = ttp x ... = {v} (ttp {camera.ttp:g}) is beyond "
                                             "the floating-point range")
    ratio = v / camera.v50
    if not math.isfinite(ratio):
        raise InvalidParameter("camera.v50", f"V / v50 = {v:.4g} / {camera.v50:g} is beyond the floating-point "
                                             "range: v50 is too small for this ttp")
    gamma = 1.51 + 0.24 * ratio
    if ratio > 1.0 and gamma * math.log(ratio) > 700.0:  # r^g > 1e304: P = 1 / (1 + r^-g) is 1.0 exactly
        return 1.0
    return ratio**gamma / (1 + ratio**gamma)
