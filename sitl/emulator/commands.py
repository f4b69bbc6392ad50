"""COMMAND_LONG / COMMAND_INT handling: each command answered by one COMMAND_ACK.

Pure like the mission server: ``CommandHandler.handle(msg, src=...)`` returns the ACK and any
message the command asked for (REQUEST_MESSAGE, GET_HOME_POSITION), in that order.
"""

from __future__ import annotations

import math
from collections.abc import Hashable

from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.mavlink import FORCE_DISARM
from sitl.emulator.flight import Vehicle
from sitl.emulator.mission import Outgoing
from sitl.emulator.modes import FlightMode, decode_set_mode
from sitl.emulator.telemetry import TelemetryBuilder, TelemetryScheduler

_ENC = mav.MAVLink(None)


class CommandHandler:
    """Executes commands addressed to this vehicle against the vehicle, telemetry and missions."""

    def __init__(self, *, sysid: int, compid: int, autopilot: str, vehicle: Vehicle,
                 telemetry: TelemetryBuilder, scheduler: TelemetryScheduler) -> None:
        self.sysid, self.compid, self.autopilot = sysid, compid, autopilot
        self.vehicle = vehicle
        self.telemetry = telemetry
        self.scheduler = scheduler

    def addressed_to_us(self, msg: mav.MAVLink_message) -> bool:
        return (msg.target_system in (0, self.sysid)
                and msg.target_component in (0, self.compid))

    def handle(self, msg: mav.MAVLink_message, *, src: tuple[int, int],
               link: Hashable | None = None) -> list[Outgoing]:
        """ACK (and requested messages) for a COMMAND_LONG or COMMAND_INT."""
        kind = msg.get_type()
        if kind not in ("COMMAND_LONG", "COMMAND_INT") or not self.addressed_to_us(msg):
            return []
        if kind == "COMMAND_LONG":
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        else:  # COMMAND_INT carries x/y as integers (degE7 in global frames)
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        result, extra = self.execute(msg.command, p)
        ack = _ENC.command_ack_encode(msg.command, result, 0, 0, src[0], src[1])
        return [Outgoing(ack, link)] + [Outgoing(m, link) for m in extra]

    def execute(self, command: int, p: tuple[float, ...]) -> tuple[int, list]:
        """MAV_RESULT of ``command`` with params ``p`` (7 values) and messages to send after."""
        v = self.vehicle
        C = mav
        if command == C.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                return v.arm(), []
            return v.disarm(force=int(p[1]) == FORCE_DISARM), []
        if command == C.MAV_CMD_NAV_TAKEOFF:
            return v.takeoff(self._takeoff_alt(p[6])), []
        if command == C.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return C.MAV_RESULT_UNSUPPORTED, []
            mode = decode_set_mode(self.autopilot, p[1], p[2])
            if mode is None:
                return C.MAV_RESULT_DENIED, []
            return v.set_mode(mode), []
        if command == C.MAV_CMD_MISSION_START:
            return v.start_mission(int(p[0]) if p[0] > 0 else 0), []
        if command == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._airborne_mode(FlightMode.RTL), []
        if command == C.MAV_CMD_NAV_LAND:
            return self._airborne_mode(FlightMode.LAND), []
        if command == C.MAV_CMD_NAV_LOITER_UNLIM:
            return v.set_mode(FlightMode.HOLD), []
        if command == C.MAV_CMD_DO_CHANGE_SPEED:
            return v.set_speed(p[1]), []
        if command == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            return v.set_current(int(p[0])), []
        if command == C.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(int(p[0]))
        if command == C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return C.MAV_RESULT_ACCEPTED, [self.telemetry.autopilot_version()]
        if command == C.MAV_CMD_GET_HOME_POSITION:
            return C.MAV_RESULT_ACCEPTED, [self.telemetry.home_position()]
        if command == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = int(p[0])
            if not self.telemetry.can_build(msg_id):
                return C.MAV_RESULT_UNSUPPORTED, []
            self.scheduler.set_interval(msg_id, p[1])
            return C.MAV_RESULT_ACCEPTED, []
        return C.MAV_RESULT_UNSUPPORTED, []

    def _request_message(self, msg_id: int) -> tuple[int, list]:
        if not self.telemetry.can_build(msg_id):
            return mav.MAV_RESULT_UNSUPPORTED, []
        return mav.MAV_RESULT_ACCEPTED, [self.telemetry.build(msg_id)]

    def _airborne_mode(self, mode: FlightMode) -> int:
        if not self.vehicle.armed:
            return mav.MAV_RESULT_DENIED
        return self.vehicle.set_mode(mode)

    def _takeoff_alt(self, param7: float) -> float | None:
        """Takeoff altitude above home: PX4 (and MAVSDK with it) sends AMSL, ArduPilot relative."""
        if not math.isfinite(param7):
            return None
        if self.autopilot == "ardupilot":
            return param7 if param7 > 0 else None
        rel = param7 - self.vehicle.launch_alt_amsl
        return rel if rel > 0 else None
