"""Command service: COMMAND_LONG with COMMAND_ACK, retries, and the usual actions.

Each action is a coroutine that returns when the vehicle ACKs ACCEPTED and raises a
typed :class:`~groundstation.link.errors.CommandError` otherwise (denied, unsupported,
temporarily rejected, failed, or no ACK after every retry). Retransmissions bump
``confirmation`` as the MAVLink command protocol asks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.connection import Connection
from groundstation.link.errors import (
    CommandError,
    CommandTimeoutError,
    LinkLostError,
    command_error,
)
from missions.mavlink import FORCE_DISARM, is_ardupilot, set_mode_params


@dataclass(frozen=True, kw_only=True)
class CommandTimeouts:
    """COMMAND_LONG timing.

    Parameters
    ----------
    ack_s
        Wait for COMMAND_ACK before resending: 1.0 s (MAVLink command protocol suggests
        a timeout of about a second; MAVSDK uses 0.5-1 s).
    retries
        Resends before :class:`CommandTimeoutError`: 5 (as the mission protocol).
    in_progress_s
        How long an IN_PROGRESS answer keeps us waiting for the final ACK: 30 s.
    """

    ack_s: float = 1.0
    retries: int = 5
    in_progress_s: float = 30.0


class CommandClient:
    """Command/action microservice of one vehicle (like MAVSDK's ``action``)."""

    def __init__(self, conn: Connection, *, timeouts: CommandTimeouts | None = None) -> None:
        self.conn = conn
        self.timeouts = timeouts or CommandTimeouts()

    async def long(self, command: int, *params: float) -> int:
        """Send COMMAND_LONG(``command``, param1..7) until ACKed; the MAV_RESULT on success.

        Raises
        ------
        CommandError
            A typed subclass for the ACK's MAV_RESULT, or :class:`CommandTimeoutError`.
        """
        conn = self.conn
        if conn.target_system is None:
            raise CommandError(command, None, ": no vehicle")
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        if len(p) != 7:
            raise ValueError("COMMAND_LONG takes at most 7 parameters")
        to = self.timeouts
        with conn.subscribe(("COMMAND_ACK",)) as sub:
            for confirmation in range(to.retries + 1):
                conn.send(mavlink.MAVLink_command_long_message(
                    conn.target_system, conn.target_component, command, confirmation, *p))
                deadline = time.monotonic() + to.ack_s
                while (left := deadline - time.monotonic()) > 0:
                    ack = await sub.get(left)
                    if ack is None or ack.command != command:
                        continue
                    if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + to.in_progress_s
                        continue
                    if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                        return int(ack.result)
                    raise command_error(command, int(ack.result))
        if not conn.link_ok:
            raise LinkLostError(f"{CommandTimeoutError(command)} (link to the vehicle lost)")
        raise CommandTimeoutError(command, None,
                                  f" after {to.retries + 1} attempts{conn.timeout_hint()}")

    # -- actions ----------------------------------------------------------------------
    async def arm(self) -> None:
        await self.long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    async def disarm(self, *, force: bool = False) -> None:
        await self.long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_DISARM if force else 0)

    async def takeoff(self, alt_m: float, *, home_amsl_m: float | None = None) -> None:
        """Take off to ``alt_m`` above home (NAV_TAKEOFF; lat/lon NaN = here).

        ArduPilot reads param7 relative to home; PX4 reads it AMSL, so for PX4 (and
        generic) vehicles ``home_amsl_m`` is added when given (NaN otherwise: its default).
        """
        nan = float("nan")
        v = self.conn.vehicle
        if v is not None and is_ardupilot(v.autopilot):
            p7 = alt_m
        else:
            p7 = home_amsl_m + alt_m if home_amsl_m is not None else nan
        await self.long(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, p7)

    async def set_mode(self, mode: str) -> None:
        """DO_SET_MODE in the vehicle's convention (``hold``, ``mission``, ``rtl``, ``land``...)."""
        v = self.conn.vehicle
        autopilot = v.autopilot if v is not None else mavlink.MAV_AUTOPILOT_GENERIC
        await self.long(mavlink.MAV_CMD_DO_SET_MODE, *set_mode_params(autopilot, mode))

    async def start_mission(self, first: int = 0, last: int = 0) -> None:
        """MISSION_START from item ``first`` to ``last`` (the operator's indices; shifted
        past ArduPilot's home slot); falls back to DO_SET_MODE mission where unsupported."""
        off = self.conn.mission_seq_offset
        try:
            await self.long(mavlink.MAV_CMD_MISSION_START, first + off, last + off if last > 0 else 0)
        except CommandError as e:
            if e.code != mavlink.MAV_RESULT_UNSUPPORTED:
                raise
            await self.set_mode("mission")

    async def return_to_launch(self) -> None:
        await self.long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    async def land(self) -> None:
        nan = float("nan")
        await self.long(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, nan, nan, nan, nan)

    async def hold(self) -> None:
        """Loiter where the vehicle is."""
        await self.set_mode("hold")
