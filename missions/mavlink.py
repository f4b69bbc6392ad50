"""The MAVLink vocabulary shared by the ground-station link and the vehicle emulator.

One place for what both ends of the wire must agree on:

* the mission-item codec: :class:`~missions.items.MissionItem` <-> MISSION_ITEM_INT (and the
  float MISSION_ITEM that older peers use), with the degE7 scale of latitude/longitude;
* the flight-mode tables: PX4 custom modes (``main_mode << 16 | sub_mode << 24``,
  px4_custom_mode.h) and ArduCopter mode numbers (the dialect's COPTER_MODE), each named by
  the operator's words (``hold``, ``mission``, ``rtl``...);
* the constants neither pymavlink dialect names (the force-disarm magic number, PX4's
  modes) and readable names of MAVLink enum values (MAV_RESULT, MAV_MISSION_RESULT, ...).

Numbers come from pymavlink's generated dialects (``common``, and ``ardupilotmega`` for
ArduCopter's modes). Pure: no I/O, messages are built as objects that any pymavlink
``MAVLink`` codec packs.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from missions.items import (
    DEG_E7,
    FENCE_COMMANDS,
    GLOBAL_FRAMES,
    LOCAL_E4,
    RALLY_COMMANDS,
    Cmd,
    Frame,
    MissionItem,
    MissionType,
)

__all__ = [
    "ARDUCOPTER_MODES", "DEG_E7", "FENCE_COMMANDS", "FLIGHT_MODES", "FORCE_DISARM",
    "GLOBAL_FRAMES", "LANDED_STATES", "LOCAL_E4", "MODE_NAMES", "PX4_MODES", "RALLY_COMMANDS",
    "Cmd", "Frame", "MissionType", "custom_mode", "deg_to_e7", "describe", "e7_to_deg",
    "enum_name", "flight_mode", "is_ardupilot", "item_to_float_message", "item_to_message",
    "message_to_item", "mode_name", "px4_custom_mode", "px4_main_sub", "set_mode_params",
]

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that disarms even in the air (MAVLink common.xml,
#: "21196: force arming/disarming"); no dialect names it.
FORCE_DISARM = 21196

#: EXTENDED_SYS_STATE ``landed_state`` in words.
LANDED_STATES = {
    mavlink.MAV_LANDED_STATE_UNDEFINED: "unknown",
    mavlink.MAV_LANDED_STATE_ON_GROUND: "on_ground",
    mavlink.MAV_LANDED_STATE_IN_AIR: "in_air",
    mavlink.MAV_LANDED_STATE_TAKEOFF: "taking_off",
    mavlink.MAV_LANDED_STATE_LANDING: "landing",
}


def is_crash_text(severity: int, text: str) -> bool:
    """A vehicle's word that it crashed: a STATUSTEXT of severity CRITICAL or worse that
    starts with "Crash" (ArduCopter's crash check sends "Crash: Disarming" at EMERGENCY,
    and our emulator the same on terrain contact)."""
    return severity <= mavlink.MAV_SEVERITY_CRITICAL and text.strip().lower().startswith("crash")


# -- scales ----------------------------------------------------------------------------
def deg_to_e7(deg: float) -> int:
    """Degrees as the degE7 integer of MISSION_ITEM_INT, GLOBAL_POSITION_INT, HOME_POSITION."""
    return int(round(deg * DEG_E7))


def e7_to_deg(value: int) -> float:
    """A degE7 integer as degrees."""
    return value / DEG_E7


# -- enum names ------------------------------------------------------------------------
def enum_name(enum: str, value: int) -> str | None:
    """The dialect's name of ``value`` in ``enum`` (``MAV_RESULT``, ``MAV_CMD``...), or None."""
    entry = apm.enums.get(enum, {}).get(value)
    if entry is None or entry.name.endswith("ENUM_END"):
        return None
    return entry.name


def describe(enum: str, value: int) -> str:
    """``MAV_MISSION_NO_SPACE (4): Mission items exceed storage space`` (name, number and
    the dialect's description), or ``unknown MAV_MISSION_RESULT 99``."""
    name = enum_name(enum, value)
    if name is None:
        return f"unknown {enum} {value}"
    text = apm.enums[enum][value].description.strip().rstrip(".")
    return f"{name} ({value}): {text}" if text else f"{name} ({value})"


# -- mission-item codec ----------------------------------------------------------------
def item_to_message(item: MissionItem, *, target: tuple[int, int], seq: int | None = None,
                    mission_type: int | None = None) -> Any:
    """MISSION_ITEM_INT for ``item`` addressed to ``target`` (sysid, compid); ``seq`` and
    ``mission_type`` default to the item's own."""
    x, y = item.int_xy()
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], item.seq if seq is None else seq, int(item.frame),
        int(item.command), int(item.current), int(item.autocontinue), item.param1,
        item.param2, item.param3, item.param4, x, y, item.z,
        int(item.mission_type if mission_type is None else mission_type))


def item_to_float_message(item: MissionItem, *, target: tuple[int, int]) -> Any:
    """The deprecated float MISSION_ITEM for ``item`` (the answer to a MISSION_REQUEST)."""
    return mavlink.MAVLink_mission_item_message(
        target[0], target[1], item.seq, int(item.frame), int(item.command), int(item.current),
        int(item.autocontinue), item.param1, item.param2, item.param3, item.param4, item.x,
        item.y, item.z, int(item.mission_type))


def message_to_item(msg: Any) -> MissionItem:
    """A :class:`MissionItem` from MISSION_ITEM_INT (or the float MISSION_ITEM)."""
    fields = dict(seq=msg.seq, command=msg.command, frame=msg.frame, current=msg.current,
                  autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                  param3=msg.param3, param4=msg.param4, z=msg.z,
                  mission_type=getattr(msg, "mission_type", MissionType.MISSION))
    if msg.get_type() == "MISSION_ITEM_INT":
        return MissionItem.from_int(x=msg.x, y=msg.y, **fields)
    return MissionItem(x=float(msg.x), y=float(msg.y), **fields)


# -- flight modes ----------------------------------------------------------------------
# PX4 main modes and AUTO sub modes (PX4-Autopilot src/modules/commander/px4_custom_mode.h).
# The generated dialects do not have them; pymavlink.mavutil does (PX4_CUSTOM_MAIN_MODE_*),
# but importing mavutil selects a process-wide dialect, so they are spelled out here
# (tests check them against mavutil's).
PX4_MAIN_MANUAL, PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL, PX4_MAIN_AUTO = 1, 2, 3, 4
PX4_MAIN_ACRO, PX4_MAIN_OFFBOARD, PX4_MAIN_STABILIZED = 5, 6, 7
PX4_AUTO_READY, PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER = 1, 2, 3
PX4_AUTO_MISSION, PX4_AUTO_RTL, PX4_AUTO_LAND = 4, 5, 6

#: What the vehicle is doing, in the operator's words, independent of any autopilot.
FLIGHT_MODES = ("manual", "hold", "takeoff", "mission", "rtl", "land")

#: Operator's mode name (aliases included) -> PX4 (main mode, sub mode).
PX4_MODES: dict[str, tuple[int, int]] = {
    "manual": (PX4_MAIN_POSCTL, 0), "posctl": (PX4_MAIN_POSCTL, 0),
    "takeoff": (PX4_MAIN_AUTO, PX4_AUTO_TAKEOFF),
    "hold": (PX4_MAIN_AUTO, PX4_AUTO_LOITER), "loiter": (PX4_MAIN_AUTO, PX4_AUTO_LOITER),
    "mission": (PX4_MAIN_AUTO, PX4_AUTO_MISSION), "auto": (PX4_MAIN_AUTO, PX4_AUTO_MISSION),
    "rtl": (PX4_MAIN_AUTO, PX4_AUTO_RTL), "land": (PX4_MAIN_AUTO, PX4_AUTO_LAND),
}
#: Operator's mode name (aliases included) -> ArduCopter mode number. ArduCopter takes off
#: in GUIDED; its "manual" is STABILIZE.
ARDUCOPTER_MODES: dict[str, int] = {
    "manual": apm.COPTER_MODE_STABILIZE, "stabilize": apm.COPTER_MODE_STABILIZE,
    "takeoff": apm.COPTER_MODE_GUIDED, "guided": apm.COPTER_MODE_GUIDED,
    "hold": apm.COPTER_MODE_LOITER, "loiter": apm.COPTER_MODE_LOITER,
    "mission": apm.COPTER_MODE_AUTO, "auto": apm.COPTER_MODE_AUTO,
    "rtl": apm.COPTER_MODE_RTL, "land": apm.COPTER_MODE_LAND,
}
MODE_NAMES = tuple(sorted(set(PX4_MODES) | set(ARDUCOPTER_MODES)))

_PX4_FLIGHT_MODE = {PX4_MODES[m]: m for m in FLIGHT_MODES}
_ARDUCOPTER_FLIGHT_MODE = {ARDUCOPTER_MODES[m]: m for m in FLIGHT_MODES}
_PX4_DISPLAY = {
    (PX4_MAIN_MANUAL, 0): "MANUAL", (PX4_MAIN_ALTCTL, 0): "ALTCTL", (PX4_MAIN_POSCTL, 0): "POSCTL",
    (PX4_MAIN_AUTO, PX4_AUTO_READY): "READY", (PX4_MAIN_AUTO, PX4_AUTO_TAKEOFF): "TAKEOFF",
    (PX4_MAIN_AUTO, PX4_AUTO_LOITER): "HOLD", (PX4_MAIN_AUTO, PX4_AUTO_MISSION): "MISSION",
    (PX4_MAIN_AUTO, PX4_AUTO_RTL): "RTL", (PX4_MAIN_AUTO, PX4_AUTO_LAND): "LAND",
    (PX4_MAIN_ACRO, 0): "ACRO", (PX4_MAIN_OFFBOARD, 0): "OFFBOARD",
    (PX4_MAIN_STABILIZED, 0): "STABILIZED",
}


def is_ardupilot(autopilot: int) -> bool:
    """True for MAV_AUTOPILOT_ARDUPILOTMEGA; every other autopilot uses PX4's layout (as
    MAVSDK decodes them)."""
    return autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def px4_custom_mode(main: int, sub: int) -> int:
    """HEARTBEAT ``custom_mode`` of a PX4 (main, sub) mode."""
    return (main << 16) | (sub << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """PX4 (main, sub) mode of a HEARTBEAT ``custom_mode``."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def custom_mode(autopilot: int, mode: str) -> int:
    """HEARTBEAT ``custom_mode`` of the operator's ``mode`` (KeyError for an unknown name)."""
    if is_ardupilot(autopilot):
        return ARDUCOPTER_MODES[mode]
    return px4_custom_mode(*PX4_MODES[mode])


def flight_mode(autopilot: int, custom_mode: int) -> str | None:
    """The :data:`FLIGHT_MODES` name of a HEARTBEAT ``custom_mode``, None for other modes."""
    if is_ardupilot(autopilot):
        return _ARDUCOPTER_FLIGHT_MODE.get(custom_mode)
    return _PX4_FLIGHT_MODE.get(px4_main_sub(custom_mode))


def mode_name(autopilot: int, custom_mode: int) -> str:
    """Readable flight mode of HEARTBEAT ``custom_mode`` (``MISSION``, ``RTL``, ``LOITER``)."""
    if is_ardupilot(autopilot):
        name = enum_name("COPTER_MODE", custom_mode)
        return name.removeprefix("COPTER_MODE_") if name else f"MODE{custom_mode}"
    main, sub = px4_main_sub(custom_mode)
    return _PX4_DISPLAY.get((main, sub)) or _PX4_DISPLAY.get((main, 0)) or f"MODE{main}.{sub}"


def set_mode_params(autopilot: int, mode: str) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE param1..3 for the operator's ``mode`` (ValueError if unknown)."""
    key = mode.lower()
    flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if is_ardupilot(autopilot):
        if key not in ARDUCOPTER_MODES:
            raise ValueError(f"unknown mode {mode!r} for ArduPilot "
                             f"(one of {', '.join(sorted(ARDUCOPTER_MODES))})")
        return flag, float(ARDUCOPTER_MODES[key]), 0.0
    if key not in PX4_MODES:
        raise ValueError(f"unknown mode {mode!r} (one of {', '.join(sorted(PX4_MODES))})")
    main, sub = PX4_MODES[key]
    return flag, float(main), float(sub)
