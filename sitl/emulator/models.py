"""Flight models behind the emulator: a commanded velocity in, the next state out.

:class:`ControlledModel` (the default) is the verification issue's closed loop, controller
+ point-mass motion model; :class:`KinematicModel` a bounded-acceleration stand-in (and the
reference generator of the former). Two guidance laws turn a target into a velocity
command: :func:`approach_velocity` ("be at this point": takeoff, landing, RTL, HOLD) and
:func:`leg_velocity` (follow the straight 3D leg between two mission waypoints, with
:class:`LineFollowing`'s parameters and :func:`corner_speed` at the leg's end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from planners.scenario import VehicleLimits
from sitl.controllers import make_controller
from sitl.dynamics import ActuatorLimits
from sitl.dynamics import step as dynamics_step
from sitl.trajectory import TrajectoryParams, _corner_speeds

FloatArray = NDArray[np.float64]


class FlightModel(Protocol):
    """One simulation step: follow a commanded velocity within the vehicle's limits."""

    def reset(self) -> None: ...

    def step(self, pos: FloatArray, vel: FloatArray, v_cmd: FloatArray, dt: float
             ) -> tuple[FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class KinematicModel:
    """Point mass whose velocity follows the command with bounded acceleration.

    Horizontal acceleration is limited to ``max_accel_mps2`` (PX4 MPC_ACC_HOR) and vertical to
    the same; positions integrate with the trapezoidal rule.
    """

    limits: VehicleLimits = field(default_factory=VehicleLimits)

    def reset(self) -> None:
        pass

    def step(self, pos: FloatArray, vel: FloatArray, v_cmd: FloatArray, dt: float
             ) -> tuple[FloatArray, FloatArray]:
        dv = v_cmd - vel
        a_max = self.limits.max_accel_mps2 * dt
        h = float(np.hypot(dv[0], dv[1]))
        if h > a_max:
            dv[:2] *= a_max / h
        dv[2] = min(max(dv[2], -a_max), a_max)
        new_vel = vel + dv
        return pos + 0.5 * (vel + new_vel) * dt, new_vel


class ControlledModel:
    """The verification issue's closed loop: controller + point-mass motion model.

    The commanded velocity drives a reference point (a :class:`KinematicModel`, so the
    reference respects the acceleration limit); the controller from
    :func:`sitl.controllers.make_controller` (LQR by default) tracks that reference, and
    :func:`sitl.dynamics.step` moves the vehicle with saturated actuators, no disturbance
    and nominal mass. The reference is re-anchored on the vehicle when it drifts more than
    ``resync_m`` away (after a touchdown or a teleport in a test).

    The controller is built here for sample time ``dt`` (python-control's ``dlqr``; its
    first import takes seconds, which must not stall a running emulator's event loop).
    """

    def __init__(self, limits: VehicleLimits | None = None, *, controller: str = "lqr",
                 dt: float = 0.02, resync_m: float = 5.0) -> None:
        self.limits = limits or VehicleLimits()
        self.controller_name = controller
        self.actuators = ActuatorLimits.from_vehicle(self.limits)
        self.resync_m = resync_m
        self._reference = KinematicModel(self.limits)
        self._controller: Any = make_controller(controller, self.limits, dt, limits=self.actuators)
        self._dt = dt
        self.t = 0.0
        self.ref_pos: FloatArray | None = None
        self.ref_vel = np.zeros(3)

    def reset(self) -> None:
        self.ref_pos = None
        self._controller.reset()

    def step(self, pos: FloatArray, vel: FloatArray, v_cmd: FloatArray, dt: float
             ) -> tuple[FloatArray, FloatArray]:
        if dt != self._dt:
            self._controller = make_controller(self.controller_name, self.limits, dt,
                                               limits=self.actuators)
            self._dt = dt
        if self.ref_pos is None or float(np.linalg.norm(self.ref_pos - pos)) > self.resync_m:
            self.ref_pos, self.ref_vel = pos.copy(), vel.copy()
            self._controller.reset()
        self.ref_pos, self.ref_vel = self._reference.step(self.ref_pos, self.ref_vel,
                                                          v_cmd.copy(), dt)
        ahead = self.ref_pos + self.ref_vel * self._controller.lookahead_s
        u = self._controller(self.t, pos, vel, self.ref_pos, self.ref_vel, ahead)
        self.t += dt
        state, _ = dynamics_step(np.concatenate([pos, vel]), u, np.zeros(3), 1.0, dt,
                                 self.actuators)
        return state[:3].copy(), state[3:].copy()


def approach_velocity(pos: FloatArray, target: FloatArray, *, speed_mps: float,
                      climb_mps: float, descent_mps: float, accel_mps2: float) -> FloatArray:
    """Velocity toward ``target``: cruise, then brake so as to stop on it (v = sqrt(a d))."""
    d = target - pos
    v = np.zeros(3)
    dist_h = float(np.hypot(d[0], d[1]))
    if dist_h > 1e-6:
        v[:2] = d[:2] / dist_h * min(speed_mps, math.sqrt(accel_mps2 * dist_h), 2.0 * dist_h)
    rate = climb_mps if d[2] > 0 else descent_mps
    v[2] = math.copysign(min(rate, math.sqrt(accel_mps2 * abs(d[2])), 2.0 * abs(d[2])), d[2])
    return v


@dataclass(frozen=True, kw_only=True)
class LineFollowing:
    """How a mission leg is followed (:func:`leg_velocity`).

    accel_share
        Fraction of ``max_accel_mps2`` used to speed up and brake along the leg: 0.7,
        :class:`sitl.trajectory.TrajectoryParams`'s ``accel_share``, so the emulator moves
        along a leg as the fleet plan's time parameterisation says it will (PX4's
        trajectory generator likewise ramps with ``MPC_ACC_HOR``, below the vehicle's
        tilt limit).
    smoothing_s
        The parameterisation's jerk-smoothing box ``T`` (1.5 s, its default): it sets the
        speed at which a corner is taken (:func:`corner_speed`).
    cross_track_gain
        1/s: a cross-track error of ``e`` metres is corrected at ``gain * e`` m/s toward the
        leg (a time constant of 1 s: slower than the position controller, so the two do
        not fight), at most ``cross_track_max_mps`` = 2 m/s.
    """

    accel_share: float = TrajectoryParams().accel_share
    smoothing_s: float = 1.5
    cross_track_gain: float = 1.0
    cross_track_max_mps: float = 2.0

    def __post_init__(self) -> None:
        if not 0 < self.accel_share <= 1:
            raise ValueError("accel_share must be in (0, 1]")
        for name in ("smoothing_s", "cross_track_gain", "cross_track_max_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number")


def leg_cap(u: FloatArray, limits: VehicleLimits, speed_mps: float) -> float:
    """Largest speed along the unit direction ``u`` (3,) within the limits: horizontal
    speed <= ``speed_mps``, climb and descent within their rates, total <= max speed.

    ArduPilot's ``kinematic_limit()`` (``AP_Math/control.cpp``, used by ``AC_WPNav`` for
    every leg) and :func:`sitl.trajectory.leg_speed_caps` (the fleet plan's timing): a
    steep leg is flown slower along its length, never "horizontal first, then climb".
    """
    h = math.hypot(float(u[0]), float(u[1]))
    cap = min(limits.max_speed_mps, speed_mps / h if h > 1e-12 else math.inf)
    if u[2] > 1e-12:
        cap = min(cap, limits.climb_rate_mps / float(u[2]))
    elif u[2] < -1e-12:
        cap = min(cap, limits.descent_rate_mps / -float(u[2]))
    return cap


def corner_speed(u_in: FloatArray, u_out: FloatArray, cap: float, limits: VehicleLimits,
                 guidance: LineFollowing) -> float:
    """Speed at the waypoint between legs ``u_in`` and ``u_out`` (unit (3,)), at most ``cap``.

    The corner rule of the time parameterisation (:func:`sitl.trajectory._corner_speeds`,
    called for the one corner): the velocity jump ``v |u_out - u_in|``
    smoothed over ``smoothing_s`` must stay within the acceleration and jerk limits.
    """
    a = guidance.accel_share * limits.max_accel_mps2
    return float(_corner_speeds(np.stack([u_in, u_out]), np.array([cap, cap]), a, guidance.smoothing_s,
                                limits, True)[1])


def leg_velocity(pos: FloatArray, origin: FloatArray, target: FloatArray, *, cap_mps: float, end_mps: float,
                 along_mps: float, dt: float, limits: VehicleLimits, guidance: LineFollowing
                 ) -> tuple[FloatArray, float]:
    """Velocity command following the straight 3D leg ``origin`` -> ``target``, and the
    speed along the leg it commands.

    Line following as ArduPilot's ``AC_WPNav`` (the target advances along the straight
    origin-destination track, ``advance_wp_target_along_track``) and PX4's
    ``FlightTaskAuto`` (the setpoint follows the line between the previous and current
    waypoints) do it: the command is the leg's direction at the along-track speed, plus a
    bounded cross-track correction toward the nearest point of the leg (the carrot on
    the leg). The along-track speed is

    * at most ``cap_mps`` (:func:`leg_cap`: climb and descent rates hold; the part of the
      rates the cross-track correction uses is taken off),
    * what still brakes to ``end_mps`` at ``target`` with ``accel_share * max_accel``
      (``sqrt(end^2 + 2 a d)``), and
    * ``along_mps`` (the last command) plus at most ``a dt``: the same ramp as the
      fleet plan's time parameterisation.
    """
    seg = target - origin
    length = float(np.linalg.norm(seg))
    a = guidance.accel_share * limits.max_accel_mps2
    if length < 1e-6:
        return approach_velocity(pos, target, speed_mps=cap_mps, climb_mps=limits.climb_rate_mps,
                                 descent_mps=limits.descent_rate_mps, accel_mps2=a), 0.0
    u = seg / length
    s_raw = float(np.dot(pos - origin, u))
    s = min(max(s_raw, 0.0), length)
    cross = guidance.cross_track_gain * (origin + s * u - pos)
    n = float(np.linalg.norm(cross))
    if n > guidance.cross_track_max_mps:
        cross *= guidance.cross_track_max_mps / n
    v = min(cap_mps, math.sqrt(end_mps**2 + 2 * a * (length - s)), along_mps + a * dt)
    if u[2] > 1e-12:
        v = min(v, (limits.climb_rate_mps - float(cross[2])) / float(u[2]))
    elif u[2] < -1e-12:
        v = min(v, (limits.descent_rate_mps + float(cross[2])) / -float(u[2]))
    v = max(v, 0.0) if s_raw < length else 0.0  # past the end: back onto the waypoint only
    cmd = v * u + cross
    cmd[2] = min(max(float(cmd[2]), -limits.descent_rate_mps), limits.climb_rate_mps)
    return cmd, v
