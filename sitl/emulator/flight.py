"""The emulated vehicle: state, modes and mission execution over a flight model.

Everything here runs on simulated time (``step(dt)``) and does no I/O. The flight model
sits behind :class:`~sitl.emulator.models.FlightModel`: by default the verification issue's
controller and motion model (:class:`~sitl.emulator.models.ControlledModel`), or the
kinematic stand-in.

Frames follow :mod:`missions.convert`: positions are local ENU metres whose origin and
altitude datum is ``config.home`` (z is altitude above ``home.alt``); the ground is the
scenario's terrain (flat z = 0 without one); the vehicle starts at the *launch point*, the
ground under ``config.launch_xy``, which is the MAVLink home. Relative-altitude items are
above the launch point, AMSL items above sea level, terrain items above the ground.

Guidance: in MISSION mode a waypoint is flown along the straight 3D leg from the previous
waypoint (:func:`~sitl.emulator.models.leg_velocity`, line following as ArduPilot's
``AC_WPNav`` and PX4's ``FlightTaskAuto`` do), at the speed the fleet plan's time
parameterisation gives the leg; takeoff, landing, RTL and HOLD fly straight at their
target (:func:`~sitl.emulator.models.approach_velocity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.convert import enu_to_geodetic, geodetic_to_enu
from missions.items import Cmd, Frame, MissionItem, MissionType
from planners.scenario import Home
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.geofence import FenceShape, breach, fence_shapes
from sitl.emulator.mission import MissionServer
from sitl.emulator.models import (  # noqa: F401  (re-exported: the models are part of flight)
    ControlledModel,
    FlightModel,
    KinematicModel,
    LineFollowing,
    approach_velocity,
    corner_speed,
    leg_cap,
    leg_velocity,
)
from sitl.emulator.modes import FlightMode

FloatArray = NDArray[np.float64]

GRAVITY = 9.80665
_VERTICAL_ACCEPT_M = 1.0  # altitude acceptance of a waypoint (PX4 NAV_MC_ALT_RAD = 0.8 m)
_GROUND_M = 0.05  # below this height with no climb the vehicle is on the ground
_NAV_COMMANDS = frozenset({16, 17, 19, 20, 21, 22, 82})
_LEG_COMMANDS = frozenset({16, 17, 19, 82})  # flown along the leg from the previous waypoint
_BATTERY_FLIGHT_S = 1200.0  # a full battery lasts 20 minutes armed


@dataclass
class VehicleEvent:
    """Something the link should announce: a STATUSTEXT, MISSION_ITEM_REACHED or MISSION_CURRENT."""

    kind: str  # "text" | "reached" | "current"
    seq: int = 0
    severity: int = mav.MAV_SEVERITY_INFO
    text: str = ""


class Vehicle:
    """Armed state, flight mode and mission executor of one emulated multicopter."""

    def __init__(self, config: EmulatorConfig, missions: MissionServer, *,
                 model: FlightModel | None = None, terrain_height=None,
                 guidance: LineFollowing | None = None) -> None:
        self.config = config
        self.limits = config.vehicle
        self.datum: Home = config.home
        self.missions = missions
        self.model = model if model is not None else ControlledModel(self.limits)
        self.guidance = guidance or LineFollowing()
        self._terrain_height = terrain_height  # (x, y) -> ground altitude above the datum
        x0, y0 = config.launch_xy
        #: the launch point (MAVLink home), local ENU
        self.launch = np.array([x0, y0, self.ground(x0, y0)], dtype=float)
        self.t = 0.0
        self.pos = self.launch.copy()
        self.vel = np.zeros(3)
        self.accel = np.zeros(3)
        self.heading_rad = 0.0  # clockwise from north
        self.armed = False
        self.mode = FlightMode.HOLD
        self.landing = False
        self.battery = config.battery
        self.speed_mps = self.limits.cruise_speed_mps
        self.events: list[VehicleEvent] = []
        self._armed_on_ground_s = 0.0
        self._contact_s = 0.0  # in terrain contact while flying for this long (the crash check)
        #: the crash check disarmed the vehicle (terrain contact in flight); cleared on arming
        self.crashed = False
        self._hold = self.launch.copy()  # where HOLD (and LAND) keeps the vehicle
        self._takeoff_target = self.launch.copy()
        self._rtl_phase = "climb"
        self._generation = missions.generation
        self._anchor: FloatArray | None = None  # start position of the current item
        self._anchor_seq = -1
        self._hold_until: float | None = None
        self._mission_state = mav.MISSION_STATE_NOT_STARTED
        self._climb_out: bool | None = None  # implicit takeoff before the first waypoint
        self._rtl_alt = config.rtl_alt_m
        self._fence_items: tuple[MissionItem, ...] = ()
        self._fence: list[FenceShape] = []
        self.fence_breach: FenceShape | None = None
        # line following (_mission_guidance, step): the leg's start when the previous
        # waypoint was reached in sequence, the leg flown this step (origin, target, end
        # speed), the leg of a waypoint reached but not yet passed, the speeds
        self._leg_origin: FloatArray | None = None
        self._leg: tuple[FloatArray, FloatArray, float] | None = None
        self._finish: tuple[FloatArray, FloatArray, float] | None = None
        self._leg_key: tuple[int, int, bool] | None = None
        self._end_key: tuple[int, int] | None = None
        self._leg_end_mps = 0.0
        self._along_mps = 0.0
        self._carry_mps = 0.0  # along-track speed at the vertex just passed

    # -- queries ---------------------------------------------------------------------
    def ground(self, x: float, y: float) -> float:
        """Ground altitude above the datum under local (x, y)."""
        if self._terrain_height is None:
            return 0.0
        return float(np.asarray(self._terrain_height(x, y)))

    @property
    def height_m(self) -> float:
        """Height above the ground below the vehicle."""
        return float(self.pos[2]) - self.ground(self.pos[0], self.pos[1])

    @property
    def launch_alt_amsl(self) -> float:
        return self.datum.alt + float(self.launch[2])

    @property
    def on_ground(self) -> bool:
        return self.height_m <= _GROUND_M and self.vel[2] <= 0.05

    @property
    def terrain_contact(self) -> bool:
        """Touching the ground while flying: armed, not landing, on the ground farther than
        the acceptance radius from the launch point (the world counts it a collision)."""
        if not self.armed or self.landing or self.height_m > _GROUND_M:
            return False
        return float(np.hypot(*(self.pos[:2] - self.launch[:2]))) > self.limits.acceptance_radius_m

    @property
    def landed_state(self) -> int:
        if self.on_ground and not (self.armed and self._wants_climb()):
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.landing:
            return mav.MAV_LANDED_STATE_LANDING
        if self.mode is FlightMode.TAKEOFF or (self.height_m < 1.0 and self.vel[2] > 0.1):
            return mav.MAV_LANDED_STATE_TAKEOFF
        return mav.MAV_LANDED_STATE_IN_AIR

    @property
    def mission_state(self) -> int:
        if not self.missions.items():
            return mav.MISSION_STATE_NO_MISSION
        return self._mission_state

    def geodetic(self) -> tuple[float, float, float]:
        """Latitude, longitude (degrees) and altitude AMSL (m) of the vehicle."""
        lat, lon, alt = enu_to_geodetic(self.datum, self.pos)
        return float(lat), float(lon), float(alt)

    def item_position(self, item: MissionItem) -> FloatArray:
        """Local ENU target of a global-frame item; lat = lon = 0 means "here"."""
        if self._anchor is None:
            self._anchor = self.pos.copy()
        if item.x == 0.0 and item.y == 0.0:
            e, n = float(self._anchor[0]), float(self._anchor[1])
        else:
            e, n, _ = (float(c) for c in geodetic_to_enu(self.datum, item.x, item.y, self.datum.alt))
        z = float(item.z)
        if item.frame in (Frame.GLOBAL, Frame.GLOBAL_INT):
            z -= self.datum.alt
        elif item.frame in (Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT):
            z += self.ground(e, n)
        else:  # relative to the launch point (home)
            z += float(self.launch[2])
        return np.array([e, n, z])

    # -- commands (return MAV_RESULT) ------------------------------------------------
    def arm(self) -> int:
        self._sync_mission()
        if not self.armed:
            if not self.on_ground:
                return mav.MAV_RESULT_DENIED
            low = self.config.arm_min_battery
            if self.battery < low:  # the pre-arm check of PX4 and ArduPilot
                # STATUSTEXT carries 50 characters: this is at most 44
                self._say(f"Arming denied: battery {100 * self.battery:.0f}% < {100 * low:.0f}% minimum",
                          mav.MAV_SEVERITY_CRITICAL)
                return mav.MAV_RESULT_DENIED
            self.armed = True
            self._armed_on_ground_s = 0.0
            self._contact_s = 0.0
            self.crashed = False
            self._hold = self.pos.copy()
            self.model.reset()
            self._say("armed")
            if self.mode is FlightMode.MISSION:
                self._mission_state = mav.MISSION_STATE_ACTIVE
        return mav.MAV_RESULT_ACCEPTED

    def disarm(self, *, force: bool = False) -> int:
        if self.armed and not self.on_ground and not force:
            self._say("disarm refused: in air", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        self._disarm("disarmed")
        return mav.MAV_RESULT_ACCEPTED

    def takeoff(self, alt_m: float | None = None) -> int:
        """Climb to ``alt_m`` above the launch point (default ``takeoff_alt_m``) and hold."""
        if not self.armed:
            return mav.MAV_RESULT_DENIED
        alt = self.config.takeoff_alt_m if alt_m is None or not math.isfinite(alt_m) else alt_m
        if alt <= 0:
            return mav.MAV_RESULT_DENIED
        self._takeoff_target = np.array([self.pos[0], self.pos[1], self.launch[2] + alt])
        self._set_mode(FlightMode.TAKEOFF)
        return mav.MAV_RESULT_ACCEPTED

    def set_mode(self, mode: FlightMode) -> int:
        self._sync_mission()
        if mode is FlightMode.MISSION and not self.missions.items():
            self._say("no mission uploaded", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if mode is FlightMode.TAKEOFF:
            return self.takeoff(None) if self.armed else self._set_mode_result(mode)
        return self._set_mode_result(mode)

    def start_mission(self, first: int = 0) -> int:
        self._sync_mission()
        if not self.missions.items():
            self._say("no mission uploaded", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        if first > 0 and not self.missions.set_current(first):
            return mav.MAV_RESULT_DENIED
        self._break_leg()
        self._set_mode(FlightMode.MISSION)
        return mav.MAV_RESULT_ACCEPTED

    def set_speed(self, speed_mps: float) -> int:
        if not (math.isfinite(speed_mps) and speed_mps > 0):
            return mav.MAV_RESULT_DENIED
        self.speed_mps = min(speed_mps, self.limits.max_speed_mps)
        return mav.MAV_RESULT_ACCEPTED

    def set_current(self, seq: int) -> int:
        self._sync_mission()
        if not self.missions.set_current(seq):
            return mav.MAV_RESULT_DENIED
        self._new_item()
        self._break_leg()  # a jump: the leg starts where the vehicle is
        return mav.MAV_RESULT_ACCEPTED

    def failsafe(self, reason: str) -> None:
        """Return to launch because of ``reason`` (when flying and not already going home)."""
        if self.armed and not self.on_ground and self.mode not in (FlightMode.RTL, FlightMode.LAND):
            self._say(f"failsafe: {reason}, returning to launch", mav.MAV_SEVERITY_CRITICAL)
            self._set_mode(FlightMode.RTL)

    # -- simulation ------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds."""
        self.t += dt
        self._sync_mission()
        if not self.armed:
            self.vel[:] = 0.0
            self.accel[:] = 0.0
            self.pos[2] = self.ground(self.pos[0], self.pos[1])
            return
        self.battery = max(0.0, self.battery - dt / _BATTERY_FLIGHT_S)
        self._leg = None
        target = self._guidance()
        if self._leg is not None:
            v_cmd = self._follow_leg(dt)
        else:
            v_cmd = approach_velocity(self.pos, target, speed_mps=self.speed_mps,
                                      climb_mps=self.limits.climb_rate_mps,
                                      descent_mps=self.limits.descent_rate_mps,
                                      accel_mps2=self.limits.max_accel_mps2)
        old_vel = self.vel.copy()
        self.pos, self.vel = self.model.step(self.pos, self.vel, v_cmd, dt)
        self.accel = (self.vel - old_vel) / dt
        g = self.ground(self.pos[0], self.pos[1])
        if self.pos[2] < g:
            self.pos[2] = g
            self.vel[2] = max(self.vel[2], 0.0)
        speed_h = float(np.hypot(self.vel[0], self.vel[1]))
        if speed_h > 0.5:
            self.heading_rad = math.atan2(self.vel[0], self.vel[1]) % (2 * math.pi)
        self._after_step(dt)
        self._check_fence()
        self._check_crash(dt)

    def _check_crash(self, dt: float) -> None:
        """ArduCopter's crash check, on terrain contact: in contact for ``crash_disarm_s``
        without a break, the vehicle says so and disarms (it does not slide on along the
        ground, armed, until a timeout)."""
        if not self.terrain_contact:
            self._contact_s = 0.0
            return
        self._contact_s += dt
        if self._contact_s >= self.config.crash_disarm_s:
            self.crashed = True
            self._disarm("Crash: Disarming", mav.MAV_SEVERITY_EMERGENCY)

    def _follow_leg(self, dt: float) -> FloatArray:
        """The line-following command of the current leg (:func:`leg_velocity`)."""
        assert self._leg is not None
        origin, target, end = self._leg
        seg = target - origin
        length = float(np.linalg.norm(seg))
        u = seg / length if length > 1e-6 else np.zeros(3)
        key = (self._generation, self.missions.current, self._finish is not None)
        if key != self._leg_key:  # a new leg: on from the corner's speed, or the speed along it
            self._leg_key = key
            self._along_mps = max(0.0, float(np.dot(self.vel, u)), min(self._along_mps, self._carry_mps))
            self._carry_mps = 0.0
        cap = leg_cap(u, self.limits, self.speed_mps) if length > 1e-6 else self.speed_mps
        v_cmd, self._along_mps = leg_velocity(self.pos, origin, target, cap_mps=cap, end_mps=min(end, cap),
                                              along_mps=self._along_mps, dt=dt, limits=self.limits,
                                              guidance=self.guidance)
        return v_cmd

    def _end_speed(self, items: tuple[MissionItem, ...], seq: int, origin: FloatArray,
                   target: FloatArray) -> float:
        """Speed at which the waypoint ``seq`` is passed: the corner rule of
        :func:`corner_speed` toward the next position item (a waypoint or the landing's
        touchdown point); 0 when the vehicle stops there (a hold, or nothing to fly on to)."""
        item = items[seq]
        if item.command in (16, 19) and item.param1 > 0:
            return 0.0
        nxt = next((it for it in items[seq + 1:] if it.command in _NAV_COMMANDS), None)
        if nxt is None or nxt.command not in _LEG_COMMANDS | {Cmd.NAV_LAND}:
            return 0.0
        after = self.item_position(nxt)
        if nxt.command == Cmd.NAV_LAND:
            after[2] = self.ground(after[0], after[1])
        d_in, d_out = target - origin, after - target
        l_in, l_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
        if l_in < 1e-6 or l_out < 1e-6:
            return 0.0
        u_in, u_out = d_in / l_in, d_out / l_out
        cap = min(leg_cap(u_in, self.limits, self.speed_mps), leg_cap(u_out, self.limits, self.speed_mps))
        return corner_speed(u_in, u_out, cap, self.limits, self.guidance)

    def _check_fence(self) -> None:
        items = self.missions.items(MissionType.FENCE)
        if items is not self._fence_items:
            self._fence_items, self._fence = items, fence_shapes(items, self.datum)
        if self.config.fence_action == "none" or not self._fence:
            return
        was = self.fence_breach
        self.fence_breach = breach(self._fence, self.pos[:2]) if self.armed else None
        if self.fence_breach is not None and was is None:
            self._say(f"geofence breached: {self.fence_breach.describe()}",
                      mav.MAV_SEVERITY_CRITICAL)
            if self.config.fence_action == "rtl":
                self.failsafe("geofence breached")

    def _after_step(self, dt: float) -> None:
        if self.on_ground and self.landing:
            self.landing = False
            self.pos[2] = self.ground(self.pos[0], self.pos[1])
            self.vel[:] = 0.0
            if self.mode is FlightMode.MISSION:
                self.events.append(VehicleEvent("reached", seq=self.missions.current))
                self._mission_state = mav.MISSION_STATE_COMPLETE
                self._say("mission complete")
            self._disarm("landed, disarmed")
            return
        if self.on_ground and not self._wants_climb():
            self._armed_on_ground_s += dt
            if self._armed_on_ground_s >= self.config.disarm_preflight_s:
                self._disarm("disarmed: no takeoff")
        else:
            self._armed_on_ground_s = 0.0

    def _wants_climb(self) -> bool:
        return (self.mode in (FlightMode.TAKEOFF, FlightMode.MISSION)
                and self._mission_state != mav.MISSION_STATE_COMPLETE
                and (self.mode is FlightMode.TAKEOFF or bool(self.missions.items())))

    def _guidance(self) -> FloatArray:
        """Where the current mode wants the vehicle to be."""
        mode = self.mode
        if mode is FlightMode.TAKEOFF:
            if abs(self.pos[2] - self._takeoff_target[2]) < 0.5:
                self._say("takeoff complete")
                self._set_mode(FlightMode.HOLD)
            return self._takeoff_target
        if mode is FlightMode.MISSION:
            return self._mission_guidance()
        if mode is FlightMode.RTL:
            return self._rtl_guidance()
        if mode is FlightMode.LAND:
            self.landing = True
            return self._below_ground(self._hold[0], self._hold[1])
        return self._hold

    def _rtl_guidance(self) -> FloatArray:
        home = self.launch
        far = float(np.hypot(*(self.pos[:2] - home[:2]))) > self.limits.acceptance_radius_m
        rtl_z = float(home[2]) + self.config.rtl_alt_m
        if self._rtl_phase == "climb":
            if not far or self.pos[2] >= rtl_z - _VERTICAL_ACCEPT_M:
                self._rtl_phase = "return"
                self._rtl_alt = max(rtl_z, float(self.pos[2]))
            else:  # straight up from where RTL began
                return np.array([self._hold[0], self._hold[1], rtl_z])
        if self._rtl_phase == "return":
            if not far:
                self._rtl_phase = "land"
            else:
                return np.array([home[0], home[1], self._rtl_alt])
        self.landing = True
        return self._below_ground(home[0], home[1])

    def _below_ground(self, x: float, y: float) -> FloatArray:
        """A landing target 1 m under the ground: descend until touchdown."""
        return np.array([x, y, self.ground(x, y) - 1.0])

    def _mission_guidance(self) -> FloatArray:
        items = self.missions.items(MissionType.MISSION)
        self._mission_state = mav.MISSION_STATE_ACTIVE
        while self.missions.current < len(items):
            item = items[self.missions.current]
            if item.command in _NAV_COMMANDS:
                break
            if item.command == Cmd.DO_CHANGE_SPEED and item.param2 > 0:
                self.set_speed(item.param2)
            self._advance(reached=False)
        else:
            self._mission_state = mav.MISSION_STATE_COMPLETE
            self._say("mission complete")
            self._set_mode(FlightMode.HOLD)
            return self._hold
        seq = self.missions.current
        if seq != self._anchor_seq:
            self._new_item()
            self._anchor_seq = seq
        cmd = item.command
        target = self.item_position(item)
        if self._climb_out is None:
            # PX4 takes off on its own before the first waypoint (MIS_TAKEOFF_ALT)
            self._climb_out = self.on_ground and cmd != Cmd.NAV_TAKEOFF
        if self._climb_out:
            climb_z = float(self.launch[2]) + self.config.takeoff_alt_m
            if self.pos[2] < climb_z - 0.5:
                anchor = self._anchor if self._anchor is not None else self.pos
                return np.array([anchor[0], anchor[1], climb_z])
            self._climb_out = False
            self._leg_origin = self.pos.copy()  # the first leg starts where the climb ended
        if self._finish is not None and cmd in _LEG_COMMANDS | {Cmd.NAV_LAND}:
            if self._finishing():
                self._leg = self._finish
                return self._finish[1]
            self._carry_mps, self._finish = min(self._along_mps, self._finish[2]), None
        if cmd == Cmd.NAV_RETURN_TO_LAUNCH:
            self._advance(reached=True)
            self._mission_state = mav.MISSION_STATE_COMPLETE
            self._set_mode(FlightMode.RTL)
            return self._rtl_guidance()
        d_h = float(np.hypot(*(target[:2] - self.pos[:2])))
        d_v = abs(float(target[2] - self.pos[2]))
        if cmd == Cmd.NAV_LAND:
            if d_h > self.limits.acceptance_radius_m and not self.landing:
                return np.array([target[0], target[1], self.pos[2]])
            self.landing = True
            return self._below_ground(target[0], target[1])
        if cmd == Cmd.NAV_TAKEOFF:
            reached = d_v < 0.5
        else:
            radius = item.param2 if cmd in (16, 82) and item.param2 > 0 else self.limits.acceptance_radius_m
            reached = d_h < radius and d_v < _VERTICAL_ACCEPT_M
        if cmd in _LEG_COMMANDS:
            origin = self._leg_origin if self._leg_origin is not None else self._anchor
            assert origin is not None
            if self._end_key != (self._generation, seq):
                self._end_key = (self._generation, seq)
                self._leg_end_mps = 0.0 if cmd == Cmd.NAV_LOITER_UNLIM else self._end_speed(items, seq, origin, target)
            self._leg = (origin, target, self._leg_end_mps)
            reached = reached or self._passed(origin, target, 2 * radius)
        if cmd == Cmd.NAV_LOITER_UNLIM:
            return target
        if reached:
            hold_s = item.param1 if cmd in (16, 19) else 0.0
            if self._hold_until is None:
                self._hold_until = self.t + max(0.0, hold_s)
            if self.t >= self._hold_until:
                leg = self._leg
                self._advance(reached=True, at=target)
                if leg is not None and hold_s <= 0:
                    self._finish = leg  # fly on to the vertex (_finishing)
        return target

    def _passed(self, origin: FloatArray, target: FloatArray, within_m: float) -> bool:
        """Whether the vehicle is past the end of the leg ``origin`` -> ``target`` along it,
        less than ``within_m`` from the target: reached, as ArduPilot's ``AC_WPNav`` calls
        a waypoint reached when its track target arrives (a turn taken fast can swing
        wider than the acceptance radius; turning back to it cost seconds)."""
        seg = target - origin
        length = float(np.linalg.norm(seg))
        if length < 1e-6 or float(np.linalg.norm(target - self.pos)) >= within_m:
            return False
        return float(np.dot(self.pos - origin, seg / length)) >= length

    def _finishing(self) -> bool:
        """Whether the waypoint reached at its acceptance radius is still ahead along its leg.

        The vehicle flies on toward the vertex and turns where the fleet plan's time
        parameterisation rounds the corner (its smoothing of width ``T`` rounds a corner
        taken at ``v`` over about ``v T / 2`` either side), as ArduPilot's ``AC_WPNav``
        does (its track target reaches the destination before the next leg begins; the
        vehicle passes within the S-curve's corner rounding), instead of cutting the
        corner from the acceptance radius on (which ran ahead of the plan by up to a
        second a corner). MISSION_ITEM_REACHED is still sent at the acceptance radius
        (PX4's ``NAV_ACC_RAD`` semantics). Not beyond 20 m: a vehicle pushed far off
        the leg turns at once."""
        assert self._finish is not None
        origin, target, end = self._finish
        seg = target - origin
        length = float(np.linalg.norm(seg))
        if length < 1e-6 or float(np.linalg.norm(target - self.pos)) > 20.0:
            return False
        turn = max(0.05, end * self.guidance.smoothing_s / 2)  # the reference's corner rounding
        return float(np.dot(self.pos - origin, seg / length)) < length - turn

    # -- helpers ---------------------------------------------------------------------
    def _sync_mission(self) -> None:
        """A new or cleared mission: start over from item 0 at cruise speed, paused."""
        if self.missions.generation == self._generation:
            return
        self._generation = self.missions.generation
        self._new_item()
        self._break_leg()
        self.speed_mps = self.limits.cruise_speed_mps
        self._mission_state = mav.MISSION_STATE_NOT_STARTED
        if self.mode is FlightMode.MISSION:
            self._set_mode(FlightMode.HOLD)

    def _advance(self, *, reached: bool, at: FloatArray | None = None) -> None:
        """On to the next item; ``at``: the position of the item reached, where the next leg starts."""
        seq = self.missions.current
        if at is not None:
            self._leg_origin = at.copy()
        if reached:
            self.events.append(VehicleEvent("reached", seq=seq))
        self.missions.current = seq + 1
        self._new_item()
        if self.missions.current < len(self.missions.items()):
            self.events.append(VehicleEvent("current", seq=self.missions.current))

    def _new_item(self) -> None:
        self._anchor = self.pos.copy()
        self._anchor_seq = self.missions.current
        self._hold_until = None
        self._leg_key = self._end_key = None

    def _break_leg(self) -> None:
        """The mission's sequence is broken (a jump, a restart, a new mission): the next
        leg starts where the vehicle is, from its speed along it."""
        self._leg_origin = self._finish = None
        self._carry_mps = 0.0

    def _set_mode_result(self, mode: FlightMode) -> int:
        self._set_mode(mode)
        return mav.MAV_RESULT_ACCEPTED

    def _set_mode(self, mode: FlightMode) -> None:
        if mode is self.mode:
            return
        self.mode = mode
        self.landing = False
        self._hold = self.pos.copy()
        self._rtl_phase = "climb"
        self._climb_out = None
        self._break_leg()  # a mission (re)started: its first leg starts here
        if mode is FlightMode.MISSION:
            self._new_item()
            if self._mission_state == mav.MISSION_STATE_COMPLETE:
                self.missions.current = self.missions.first_item
            self._mission_state = (mav.MISSION_STATE_ACTIVE if self.armed
                                   else mav.MISSION_STATE_NOT_STARTED)
        elif self._mission_state == mav.MISSION_STATE_ACTIVE:
            self._mission_state = mav.MISSION_STATE_PAUSED
        self._say(f"mode {mode.value}")

    def _disarm(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        if not self.armed:
            return
        self.armed = False
        self.landing = False
        self._say(text, severity)
        if self.mode is not FlightMode.MISSION:
            self._set_mode(FlightMode.HOLD)

    def _say(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        self.events.append(VehicleEvent("text", severity=severity, text=text))
