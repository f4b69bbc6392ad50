"""Telemetry: which messages the vehicle streams, how often, and how each is built.

Rates are wall-clock (what a client on the link sees); MAV_CMD_SET_MESSAGE_INTERVAL changes
them for the whole vehicle (PX4 keeps one set per link; one set is enough on loopback).
Builders read the :class:`~sitl.emulator.flight.Vehicle` and never change it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.convert import enu_to_geodetic
from missions.mavlink import deg_to_e7
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.flight import GRAVITY, Vehicle
from sitl.emulator.modes import AUTOPILOTS, FlightMode, base_mode_flags, encode_custom_mode

_ENC = mav.MAVLink(None)

#: Default stream rates in Hz (close to PX4's on a UDP GCS link).
DEFAULT_RATES_HZ: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
}

_SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_BATTERY)
_CELLS = 4
_CELL_FULL_V, _CELL_EMPTY_V = 4.2, 3.5
#: MAV_PROTOCOL_CAPABILITY flags reported in AUTOPILOT_VERSION.
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)


class TelemetryScheduler:
    """Message intervals and the next due time of each stream (wall-clock seconds)."""

    def __init__(self, rates_hz: dict[int, float] | None = None) -> None:
        self._default = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self.interval_s: dict[int, float] = {k: 1.0 / v for k, v in self._default.items() if v > 0}
        self._next: dict[int, float] = {}

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 stops, 0 restores the default."""
        if interval_us < 0:
            self.interval_s.pop(msg_id, None)
        elif interval_us == 0:
            rate = self._default.get(msg_id, 0.0)
            if rate > 0:
                self.interval_s[msg_id] = 1.0 / rate
            else:
                self.interval_s.pop(msg_id, None)
        else:
            self.interval_s[msg_id] = max(interval_us * 1e-6, 0.005)
        self._next.pop(msg_id, None)

    def due(self, now: float) -> list[int]:
        """Streams whose time has come; each is scheduled again one interval later."""
        out = []
        for msg_id, interval in self.interval_s.items():
            t = self._next.get(msg_id)
            if t is None or now >= t:
                out.append(msg_id)
                # keep the phase, but never fall behind by more than one interval
                self._next[msg_id] = max((t or now) + interval, now)
        return out


class TelemetryBuilder:
    """Builds every message the vehicle can send from its current state."""

    def __init__(self, config: EmulatorConfig, vehicle: Vehicle, *,
                 wall_clock: Callable[[], float] = time.time) -> None:
        self.config = config
        self.vehicle = vehicle
        self._wall = wall_clock
        self._builders: dict[int, Callable[[], mav.MAVLink_message]] = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            mav.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            mav.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            mav.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            mav.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            mav.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            mav.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
        }

    def can_build(self, msg_id: int) -> bool:
        return msg_id in self._builders

    def build(self, msg_id: int) -> mav.MAVLink_message:
        return self._builders[msg_id]()

    # -- helpers ---------------------------------------------------------------------
    @property
    def _boot_ms(self) -> int:
        return int(self.vehicle.t * 1000) & 0xFFFFFFFF

    def _battery_fraction(self) -> float:
        return self.vehicle.battery

    def _voltage_mv(self) -> int:
        cell = _CELL_EMPTY_V + (_CELL_FULL_V - _CELL_EMPTY_V) * self.vehicle.battery
        return int(cell * _CELLS * 1000)

    def _current_ca(self) -> int:
        return 1500 if self.vehicle.armed else 50  # 15 A hovering, 0.5 A idle (cA)

    # -- messages --------------------------------------------------------------------
    def heartbeat(self) -> mav.MAVLink_message:
        v = self.vehicle
        status = mav.MAV_STATE_ACTIVE if v.armed else mav.MAV_STATE_STANDBY
        return _ENC.heartbeat_encode(
            mav.MAV_TYPE_QUADROTOR, AUTOPILOTS[self.config.autopilot],
            base_mode_flags(v.mode, v.armed), encode_custom_mode(self.config.autopilot, v.mode),
            status)

    def sys_status(self) -> mav.MAVLink_message:
        return _ENC.sys_status_encode(_SENSORS, _SENSORS, _SENSORS, 100, self._voltage_mv(),
                                      self._current_ca(), int(round(100 * self._battery_fraction())),
                                      0, 0, 0, 0, 0, 0)

    def global_position_int(self) -> mav.MAVLink_message:
        v = self.vehicle
        lat, lon, alt = v.geodetic()
        hdg = int(round(math.degrees(v.heading_rad) * 100)) % 36000
        # NED velocity in cm/s from ENU; relative altitude above the launch point (home)
        return _ENC.global_position_int_encode(
            self._boot_ms, deg_to_e7(lat), deg_to_e7(lon), int(round(alt * 1000)),
            int(round((v.pos[2] - v.launch[2]) * 1000)), int(round(v.vel[1] * 100)), int(round(v.vel[0] * 100)),
            int(round(-v.vel[2] * 100)), hdg)

    def local_position_ned(self) -> mav.MAVLink_message:
        v = self.vehicle
        e, n, u = v.pos - v.launch  # PX4's local origin is where it started
        return _ENC.local_position_ned_encode(self._boot_ms, n, e, -u, v.vel[1], v.vel[0],
                                              -v.vel[2])

    def attitude(self) -> mav.MAVLink_message:
        v = self.vehicle
        # tilt that produces the horizontal acceleration, in the body frame of the heading
        a_n, a_e = float(v.accel[1]), float(v.accel[0])
        c, s = math.cos(v.heading_rad), math.sin(v.heading_rad)
        fwd, right = a_n * c + a_e * s, -a_n * s + a_e * c
        pitch = -math.atan2(fwd, GRAVITY) if v.armed else 0.0
        roll = math.atan2(right, GRAVITY) if v.armed else 0.0
        yaw = v.heading_rad if v.heading_rad <= math.pi else v.heading_rad - 2 * math.pi
        return _ENC.attitude_encode(self._boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)

    def extended_sys_state(self) -> mav.MAVLink_message:
        return _ENC.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED,
                                              self.vehicle.landed_state)

    def home_position(self) -> mav.MAVLink_message:
        v = self.vehicle
        lat, lon, alt = (float(c) for c in enu_to_geodetic(v.datum, v.launch))
        return _ENC.home_position_encode(deg_to_e7(lat), deg_to_e7(lon),
                                         int(round(alt * 1000)), 0.0, 0.0, 0.0,
                                         [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                         int(self._wall() * 1e6))

    def battery_status(self) -> mav.MAVLink_message:
        cell_mv = self._voltage_mv() // _CELLS
        voltages = [cell_mv] * _CELLS + [65535] * 6
        used = 1.0 - self._battery_fraction()
        return _ENC.battery_status_encode(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, voltages,
            self._current_ca(), int(used * 5000), int(used * 5000 * 14.8 * 3.6 / 100),
            int(round(100 * self._battery_fraction())))

    def gps_raw_int(self) -> mav.MAVLink_message:
        v = self.vehicle
        lat, lon, alt = v.geodetic()
        speed = float(np.hypot(v.vel[0], v.vel[1]))
        cog = int(round(math.degrees(v.heading_rad) * 100)) % 36000
        return _ENC.gps_raw_int_encode(int(v.t * 1e6), mav.GPS_FIX_TYPE_3D_FIX,
                                       deg_to_e7(lat), deg_to_e7(lon),
                                       int(round(alt * 1000)), 80, 120, int(round(speed * 100)),
                                       cog, 14)

    def vfr_hud(self) -> mav.MAVLink_message:
        v = self.vehicle
        speed = float(np.hypot(v.vel[0], v.vel[1]))
        _, _, alt = v.geodetic()
        heading = int(round(math.degrees(v.heading_rad))) % 360
        throttle = 50 if v.armed else 0
        return _ENC.vfr_hud_encode(speed, speed, heading, throttle, alt, float(v.vel[2]))

    def mission_current(self) -> mav.MAVLink_message:
        v = self.vehicle
        return v.missions.mission_current_msg(state=v.mission_state,
                                              in_mission_mode=v.mode is FlightMode.MISSION)

    def system_time(self) -> mav.MAVLink_message:
        return _ENC.system_time_encode(int(self._wall() * 1e6), self._boot_ms)

    def autopilot_version(self) -> mav.MAVLink_message:
        # flight_sw_version 1.15.0 release (major << 24 | minor << 16 | patch << 8 | type 255)
        sw = (1 << 24) | (15 << 16) | (0 << 8) | 255
        uid = 0x5541_5650_4C41_4E00 | self.config.sysid  # "UAVPLAN" + sysid
        return _ENC.autopilot_version_encode(CAPABILITIES, sw, 0, 0, 0, [0] * 8, [0] * 8,
                                             [0] * 8, 0, 0, uid)

    def statustext(self, severity: int, text: str) -> mav.MAVLink_message:
        return _ENC.statustext_encode(severity, text.encode()[:50])
