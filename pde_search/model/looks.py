"""Looks: each with its own pose, time, footprint and detection probability (SPEC section 4,
"Looks in general").

A look is one photo (or video frame) that an observer searches:
``(x_i, y_i, psi_i, h_i, camera_i, t_i)``, i.e. where the camera's nadir was (m, local
frame), where it faced (rad, counter-clockwise from east), at which altitude and with
which camera (hence its own footprint F_i and P_D,i), and when: ``t_i`` seconds after
the belief's reference time, the moment the person was last seen at mu0. The belief at
``t_i`` is the initial belief translated by ``v t_i``.

Every source of looks produces a :class:`Looks`: the paper's idealised path (look k at
waypoint k facing psi_k at ``t_start + k dt``, :func:`path_looks`), the looks a flight
model predicts along a flown trajectory, the looks read from a flight log, several
vehicles' looks, and earlier sorties' looks. Every evaluator takes them as they are:
J depends only on the set of looks; the cumulative curve orders them by time.

Arrays are plain numpy (float64 / int64), contiguous, one entry per look, so numba
kernels take them directly.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InvalidParameter
from .camera import Camera, FootprintShape, detection_probability, footprint_corners, footprint_shape

#: columns of :attr:`Looks.geom`: the footprint shape in the nadir-centred polar form of eq. 5
GEOM_COLUMNS = ("r1_m", "delta1_rad", "r2_m", "delta2_rad")


@lru_cache(maxsize=256)
def sensor(camera: Camera, altitude_m: float) -> tuple[FootprintShape, float]:
    """(footprint shape, P_D) of ``camera`` at ``altitude_m`` (m); cached, both are pure."""
    return footprint_shape(camera, altitude_m), detection_probability(camera, altitude_m)


def _array(name: str, values, n: int | None, dtype=np.float64) -> np.ndarray:
    a = np.ascontiguousarray(values, dtype=dtype)
    if a.ndim != 1 or (n is not None and a.shape[0] != n):
        raise ValueError(f"looks.{name} must be a 1-D array of length {n}, got shape {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class Looks:
    """n looks. All arrays have length n (``geom`` is (n, 4)).

    x_m, y_m: the camera's nadir (m, local frame, x east, y north).
    psi_rad: camera heading (rad, counter-clockwise from east).
    t_s: time of the look (s) after the belief's reference time (last seen at mu0).
    altitude_m: height above ground (m).
    geom: footprint per look, columns ``GEOM_COLUMNS`` (r1, delta1, r2, delta2).
    p_d: detection probability of a target inside the footprint, per look.
    vehicle: index of the vehicle that took the look (0 for a single vehicle).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    t_s: np.ndarray
    altitude_m: np.ndarray
    geom: np.ndarray
    p_d: np.ndarray
    vehicle: np.ndarray

    def __post_init__(self):
        n = len(np.atleast_1d(self.x_m))
        for name in ("x_m", "y_m", "psi_rad", "t_s", "altitude_m", "p_d"):
            object.__setattr__(self, name, _array(name, getattr(self, name), n))
        object.__setattr__(self, "vehicle", _array("vehicle", self.vehicle, n, np.int64))
        g = np.ascontiguousarray(self.geom, dtype=np.float64).reshape(-1, 4) if n else np.zeros((0, 4))
        if g.shape != (n, 4):
            raise ValueError(f"looks.geom must have shape ({n}, 4), got {g.shape}")
        object.__setattr__(self, "geom", g)
        for name in ("x_m", "y_m", "psi_rad", "t_s", "altitude_m", "p_d"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise InvalidParameter(f"looks.{name}", "must be finite numbers")
        if np.any((self.p_d < 0) | (self.p_d > 1)):
            raise InvalidParameter("looks.p_d", "must lie in [0, 1]")

    # ------------------------------------------------------------ building
    @classmethod
    def empty(cls) -> "Looks":
        z = np.zeros(0)
        return cls(z, z, z, z, z, np.zeros((0, 4)), z, np.zeros(0, np.int64))

    @classmethod
    def from_poses(cls, x_m, y_m, psi_rad, t_s, *, camera: Camera, altitude_m, vehicle: int = 0) -> "Looks":
        """Looks of one camera; ``altitude_m`` a scalar or one value per look (m)."""
        x = np.atleast_1d(np.asarray(x_m, dtype=np.float64))
        n = x.shape[0]
        alt = np.broadcast_to(np.asarray(altitude_m, dtype=np.float64), (n,)).copy()
        geom = np.empty((n, 4))
        p_d = np.empty(n)
        for h in np.unique(alt):
            shape, pd = sensor(camera, float(h))
            sel = alt == h
            geom[sel] = (shape.r1, shape.delta1, shape.r2, shape.delta2)
            p_d[sel] = pd
        return cls(x, y_m, psi_rad, t_s, alt, geom, p_d, np.full(n, int(vehicle), np.int64))

    @staticmethod
    def concat(parts) -> "Looks":
        """All looks of ``parts`` (in the given order)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return Looks.empty()
        return Looks(*(np.concatenate([getattr(p, f) for p in parts]) for f in Looks.FIELDS))

    FIELDS = ("x_m", "y_m", "psi_rad", "t_s", "altitude_m", "geom", "p_d", "vehicle")

    def take(self, index) -> "Looks":
        """The looks at ``index`` (an index array, slice or boolean mask), in that order."""
        return Looks(*(getattr(self, f)[index] for f in self.FIELDS))

    def by_time(self) -> "Looks":
        """The same looks ordered by time (stable: ties keep their order)."""
        order = np.argsort(self.t_s, kind="stable")
        return self if np.all(order == np.arange(len(self))) else self.take(order)

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    # ------------------------------------------------------------ geometry
    def polygon(self, i: int) -> np.ndarray:
        """Footprint of look ``i``: vertices A, B, C, D (eq. 5), (4, 2), counter-clockwise
        (:func:`pde_search.model.camera.footprint_corners`, the arithmetic every evaluator shares)."""
        r1, d1, r2, d2 = (float(v) for v in self.geom[i])
        return np.array(footprint_corners(r1, d1, r2, d2, float(self.x_m[i]), float(self.y_m[i]),
                                          float(self.psi_rad[i])))

    # ------------------------------------------------------------ (de)serialise
    def to_dict(self) -> dict:
        """JSON-ready columns (what a plan or a flown sortie stores)."""
        d = {f: getattr(self, f).tolist() for f in self.FIELDS}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Looks":
        return cls(*(d[f] for f in cls.FIELDS))


def path_looks(problem, xs, ys, psis, *, vehicle: int = 0) -> Looks:
    """The paper's looks of a decoded path (waypoints 0..N): look k at waypoint k facing psi_k,
    at ``problem.t_start_s + k dt`` (SPEC sections 1 and 5), all with the problem's camera and
    altitude."""
    n = len(xs) - 1
    k = np.arange(1, n + 1, dtype=np.float64)
    return Looks.from_poses(np.asarray(xs, float)[1:], np.asarray(ys, float)[1:], np.asarray(psis, float)[1:],
                            problem.t_start_s + k * problem.dt_s, camera=problem.camera,
                            altitude_m=problem.altitude_m, vehicle=vehicle)
