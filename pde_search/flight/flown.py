"""What a plan will really fly: the flight model's trajectory of its flight plan, and the
looks the camera takes along it.

The mission starts the camera on a timer of dt when the first leg starts (t0, see
:mod:`pde_search.flight.mission`), so photo k is taken at ``t0 + k dt`` (k = 1, 2, ...; as
in the paper, none at the start) for as long as the mission flies, and at most the
sortie's N looks (its time budget N dt). Each photo is a look at the vehicle's predicted
position, facing its predicted heading (the camera looks forward along the vehicle's
yaw), at the plan's altitude; its time after the person was last seen is
``problem.t_start_s + k dt`` (``t_start_s`` is t0 after last seen).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.looks import Looks
from .trajectory import FlightPlan, Trajectory, predict
from .vehicle import ArduCopter, Vehicle

#: climb rate to the mission altitude after take-off (m/s): ArduCopter's WPNAV_SPEED_UP default
#: (250 cm/s) and PX4's MPC_Z_V_AUTO_UP default (3 m/s); no log here covers a take-off, so the
#: climb time is an estimate: altitude / rate + TAKEOFF_SETTLE_S
CLIMB_RATE_MPS = {"ardupilot": 2.5, "px4": 3.0}
TAKEOFF_SETTLE_S = 2.0


def takeoff_to_first_leg_s(vehicle: Vehicle, altitude_m: float) -> float:
    """Seconds from take-off to the start of the first leg (t0): the climb to the mission altitude."""
    return float(altitude_m) / CLIMB_RATE_MPS[vehicle.autopilot] + TAKEOFF_SETTLE_S


def camera_times(duration_s: float, dt_s: float, max_looks: int) -> np.ndarray:
    """Photo times after t0 (s): k dt for k = 1..max_looks while k dt <= duration_s."""
    ratio = duration_s / dt_s + 1e-9
    n = int(max_looks) if not ratio < max_looks else int(np.floor(ratio))
    return np.arange(1, max(n, 0) + 1, dtype=np.float64) * dt_s


@dataclass(frozen=True, eq=False)
class FlownPrediction:
    """A flight plan, its predicted trajectory and the looks taken on it.

    look_times_s: photo times after t0 (s); looks: those photos as :class:`Looks`
    (``t_s`` after last seen); problem, vehicle, vehicle_index: what :func:`predict_flight` was given
    (None when unknown), so that a prediction can be reused for the same arguments (:meth:`predicts`).
    """

    plan: FlightPlan
    trajectory: Trajectory
    look_times_s: np.ndarray
    looks: Looks
    problem: object | None = None
    vehicle: Vehicle | None = None
    vehicle_index: int = 0

    def predicts(self, problem, plan: FlightPlan, vehicle: Vehicle, vehicle_index: int = 0) -> bool:
        """Whether this is ``predict_flight(problem, plan, vehicle, vehicle_index=vehicle_index)`` (the same
        objects: a prediction is a pure function of them)."""
        return (self.problem is problem and self.plan is plan and self.vehicle is vehicle
                and self.vehicle_index == vehicle_index)

    @property
    def duration_s(self) -> float:
        """t0 to the last waypoint reached (s)."""
        return self.trajectory.duration_s


def predict_flight(problem, plan: FlightPlan, vehicle: Vehicle | None = None, *, vehicle_index: int = 0
                   ) -> FlownPrediction:
    """The trajectory of ``plan`` flown by ``vehicle`` (default ArduCopter) and the looks of
    ``problem``'s camera on it (at most ``problem.looks``, every ``problem.dt_s``)."""
    vehicle = vehicle if vehicle is not None else ArduCopter()
    trajectory = predict(plan, vehicle)
    t = camera_times(trajectory.duration_s, problem.dt_s, problem.looks)
    poses = trajectory.sample(t)
    looks = Looks.from_poses(poses.x_m, poses.y_m, poses.psi_rad, problem.t_start_s + t, camera=problem.camera,
                             altitude_m=plan.altitude_m, vehicle=vehicle_index)
    return FlownPrediction(plan, trajectory, t, looks, problem, vehicle, vehicle_index)
