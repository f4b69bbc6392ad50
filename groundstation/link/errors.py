"""Typed errors of the MAVLink link: every failure a coroutine can raise.

``LinkError`` is the root; the CLI turns any of them into one ``error: ...`` line.
Mission errors carry the MAV_MISSION_RESULT code the vehicle answered with, command
errors the MAV_RESULT code, so callers can branch on type or on ``code``.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from missions.mavlink import describe, enum_name


class LinkError(Exception):
    """Anything that went wrong on the MAVLink link."""


class ConnectionUrlError(LinkError, ValueError):
    """A connection URL that cannot be parsed or opened."""


class NoVehicleError(LinkError):
    """No vehicle heartbeat arrived in time."""


class LinkLostError(LinkError):
    """The vehicle went silent (no message for the link timeout)."""


class SigningError(LinkError):
    """MAVLink 2 signing problem: bad key, or key mismatch with the vehicle."""


# -- mission protocol -----------------------------------------------------------------
class MissionError(LinkError):
    """A mission upload, download or clear did not complete."""


class MissionTimeoutError(MissionError):
    """The vehicle stopped answering during a mission transfer (after all retries)."""


class MissionVerifyError(MissionError):
    """The mission read back from the vehicle differs from the one uploaded."""


class MissionTakenOverError(MissionVerifyError):
    """The vehicle holds another station's list, not ours: a second ground station's upload
    took over (our transfer saw traffic of another one, or the list shares no item with ours)."""


class MissionAckError(MissionError):
    """The vehicle answered with a MISSION_ACK error code (MAV_MISSION_RESULT).

    Subclasses exist for every code; :func:`mission_ack_error` picks the right one.
    """

    code: int = mavlink.MAV_MISSION_ERROR

    def __init__(self, context: str, code: int | None = None) -> None:
        if code is not None:
            self.code = code
        self.context = context
        super().__init__(f"{context}: {describe_mission_result(self.code)}")


def describe_mission_result(code: int) -> str:
    """``MAV_MISSION_NO_SPACE (4): Mission items exceed storage space``."""
    return describe("MAV_MISSION_RESULT", code)


class MissionGenericError(MissionAckError):
    code = mavlink.MAV_MISSION_ERROR


class MissionUnsupportedFrameError(MissionAckError):
    code = mavlink.MAV_MISSION_UNSUPPORTED_FRAME


class MissionUnsupportedError(MissionAckError):
    code = mavlink.MAV_MISSION_UNSUPPORTED


class MissionNoSpaceError(MissionAckError):
    code = mavlink.MAV_MISSION_NO_SPACE


class MissionInvalidError(MissionAckError):
    """MAV_MISSION_INVALID and INVALID_PARAM1..7: a parameter the vehicle refuses."""

    code = mavlink.MAV_MISSION_INVALID


class MissionInvalidSequenceError(MissionAckError):
    code = mavlink.MAV_MISSION_INVALID_SEQUENCE


class MissionDeniedError(MissionAckError):
    code = mavlink.MAV_MISSION_DENIED


class MissionCancelledError(MissionAckError):
    code = mavlink.MAV_MISSION_OPERATION_CANCELLED


_MISSION_ACK_CLASSES: dict[int, type[MissionAckError]] = {
    mavlink.MAV_MISSION_ERROR: MissionGenericError,
    mavlink.MAV_MISSION_UNSUPPORTED_FRAME: MissionUnsupportedFrameError,
    mavlink.MAV_MISSION_UNSUPPORTED: MissionUnsupportedError,
    mavlink.MAV_MISSION_NO_SPACE: MissionNoSpaceError,
    mavlink.MAV_MISSION_INVALID: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM1: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM2: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM3: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM4: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM5_X: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM6_Y: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_PARAM7: MissionInvalidError,
    mavlink.MAV_MISSION_INVALID_SEQUENCE: MissionInvalidSequenceError,
    mavlink.MAV_MISSION_DENIED: MissionDeniedError,
    mavlink.MAV_MISSION_OPERATION_CANCELLED: MissionCancelledError,
}


def mission_ack_error(code: int, context: str) -> MissionAckError:
    """The typed error for a MISSION_ACK ``type`` other than ACCEPTED."""
    cls = _MISSION_ACK_CLASSES.get(code, MissionGenericError)
    return cls(context, code)


# -- command protocol -----------------------------------------------------------------
class CommandError(LinkError):
    """A COMMAND_LONG was not accepted (``code`` is the MAV_RESULT, or None on timeout)."""

    code: int | None = None

    def __init__(self, command: int, code: int | None = None, detail: str = "") -> None:
        if code is not None:
            self.code = code
        self.command = command
        name = command_name(command)
        if self.code is None:
            msg = f"{name}: no COMMAND_ACK from the vehicle{detail}"
        else:
            msg = f"{name} refused: {describe('MAV_RESULT', self.code)}{detail}"
        super().__init__(msg)


def command_name(command: int) -> str:
    return enum_name("MAV_CMD", command) or f"MAV_CMD {command}"


class CommandTimeoutError(CommandError):
    code = None


class CommandTemporarilyRejectedError(CommandError):
    code = mavlink.MAV_RESULT_TEMPORARILY_REJECTED


class CommandDeniedError(CommandError):
    code = mavlink.MAV_RESULT_DENIED


class CommandUnsupportedError(CommandError):
    code = mavlink.MAV_RESULT_UNSUPPORTED


class CommandFailedError(CommandError):
    code = mavlink.MAV_RESULT_FAILED


_COMMAND_CLASSES: dict[int, type[CommandError]] = {
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: CommandTemporarilyRejectedError,
    mavlink.MAV_RESULT_DENIED: CommandDeniedError,
    mavlink.MAV_RESULT_UNSUPPORTED: CommandUnsupportedError,
    mavlink.MAV_RESULT_FAILED: CommandFailedError,
}


def command_error(command: int, code: int) -> CommandError:
    """The typed error for a COMMAND_ACK ``result`` other than ACCEPTED/IN_PROGRESS."""
    return _COMMAND_CLASSES.get(code, CommandError)(command, code)
