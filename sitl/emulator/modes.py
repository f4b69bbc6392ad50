"""Flight modes of the emulated vehicle and how it reads mode requests.

The numbers (PX4's ``main_mode << 16 | sub_mode << 24``, ArduCopter's mode numbers) are the
shared tables of :mod:`missions.mavlink`, the same the ground-station link uses; each
:class:`FlightMode` is named by its operator's word there. ``generic`` uses the PX4
encoding: MAVSDK decodes every non-ArduPilot autopilot that way.
"""

from __future__ import annotations

from enum import Enum

from pymavlink.dialects.v20 import ardupilotmega as mav

from missions import mavlink as vocab


class FlightMode(Enum):
    """What the vehicle is doing, independent of any autopilot's numbering."""

    MANUAL = "manual"  # position hold on the ground; PX4 POSCTL / ArduCopter STABILIZE
    HOLD = "hold"  # loiter at the current point; PX4 AUTO.LOITER / ArduCopter LOITER
    TAKEOFF = "takeoff"  # PX4 AUTO.TAKEOFF / ArduCopter GUIDED (takeoff)
    MISSION = "mission"  # fly the uploaded mission; PX4 AUTO.MISSION / ArduCopter AUTO
    RTL = "rtl"  # return to launch and land
    LAND = "land"  # land where we are


AUTOPILOTS = {
    "px4": mav.MAV_AUTOPILOT_PX4,
    "ardupilot": mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
    "generic": mav.MAV_AUTOPILOT_GENERIC,
}

#: PX4 main modes that all act as MANUAL here (MANUAL, ALTCTL, POSCTL, STABILIZED).
_PX4_MANUAL_LIKE = (vocab.PX4_MAIN_MANUAL, vocab.PX4_MAIN_ALTCTL, vocab.PX4_MAIN_POSCTL,
                    vocab.PX4_MAIN_STABILIZED)


def check_autopilot(autopilot: str) -> int:
    """MAV_AUTOPILOT number for ``px4`` | ``ardupilot`` | ``generic`` (ValueError otherwise)."""
    try:
        return AUTOPILOTS[autopilot]
    except KeyError:
        raise ValueError(f"autopilot must be one of {', '.join(AUTOPILOTS)}, not {autopilot!r}") from None


def encode_custom_mode(autopilot: str, mode: FlightMode) -> int:
    """HEARTBEAT ``custom_mode`` of ``mode`` in ``autopilot``'s convention."""
    return vocab.custom_mode(AUTOPILOTS[autopilot], mode.value)


def decode_set_mode(autopilot: str, param2: float, param3: float) -> FlightMode | None:
    """Mode asked for by MAV_CMD_DO_SET_MODE (param2 custom main mode, param3 sub mode).

    None when the numbers name no mode this vehicle has. PX4's AUTO without a sub mode
    (or READY) means loiter, as PX4 does.
    """
    main, sub = int(param2), int(param3)
    if autopilot == "ardupilot":
        return _flight_mode(vocab.flight_mode(AUTOPILOTS[autopilot], main))
    if main == vocab.PX4_MAIN_AUTO and sub in (0, vocab.PX4_AUTO_READY):
        return FlightMode.HOLD
    if main in _PX4_MANUAL_LIKE:
        return FlightMode.MANUAL
    return _flight_mode(vocab.flight_mode(AUTOPILOTS[autopilot], vocab.px4_custom_mode(main, sub)))


def decode_custom_mode(autopilot: str, custom_mode: int) -> FlightMode | None:
    """Inverse of :func:`encode_custom_mode` (for clients and tests)."""
    if autopilot == "ardupilot":
        return _flight_mode(vocab.flight_mode(AUTOPILOTS[autopilot], custom_mode))
    return decode_set_mode(autopilot, *vocab.px4_main_sub(custom_mode))


def _flight_mode(name: str | None) -> FlightMode | None:
    return None if name is None else FlightMode(name)


def base_mode_flags(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT ``base_mode``: custom mode enabled, SAFETY_ARMED when armed, plus the
    STABILIZE/GUIDED/AUTO flags PX4 sets for the mode."""
    flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode is not FlightMode.MANUAL:
        flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_AUTO_ENABLED
    else:
        flags |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if armed:
        flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    return flags
