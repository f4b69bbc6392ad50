"""MAVLink mission items as plain data (``MISSION_ITEM_INT`` fields).

Numbers follow the MAVLink common dialect: commands (MAV_CMD), frames (MAV_FRAME),
mission types (MAV_MISSION_TYPE), valued from pymavlink's generated ``common`` dialect.
Latitude/longitude are kept in degrees as floats; ``int_xy``/``from_int`` give the ``degE7``
integers of ``MISSION_ITEM_INT``. The message codec and the rest of the MAVLink vocabulary
that the link and the emulator share is :mod:`missions.mavlink`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from missions.limits import MAX_ALTITUDE_M


class Cmd(IntEnum):
    """The MAV_CMD numbers our missions use (pymavlink's common dialect)."""

    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
    NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM
    NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND
    NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    NAV_FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    NAV_FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    NAV_RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT


class Frame(IntEnum):
    """MAV_FRAME numbers of mission items."""

    GLOBAL = mavlink.MAV_FRAME_GLOBAL  # AMSL altitude
    LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
    MISSION = mavlink.MAV_FRAME_MISSION
    GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT
    GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
    GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT


class MissionType(IntEnum):
    """MAV_MISSION_TYPE: the three lists a vehicle stores."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY


#: Frames whose x/y are latitude/longitude.
GLOBAL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_INT,
                           Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_TERRAIN_ALT,
                           Frame.GLOBAL_TERRAIN_ALT_INT})
#: Items of a FENCE list and of a RALLY list.
FENCE_COMMANDS = frozenset({Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                            Cmd.NAV_FENCE_CIRCLE_INCLUSION, Cmd.NAV_FENCE_CIRCLE_EXCLUSION})
RALLY_COMMANDS = frozenset({Cmd.NAV_RALLY_POINT})

#: MISSION_ITEM_INT x/y: degrees * 1e7 (degE7) in global frames, metres * 1e4 in local ones.
DEG_E7 = 1e7
LOCAL_E4 = 1e4

#: Largest finite 32-bit float (MISSION_ITEM_INT params and z are ``float``).
FLOAT32_MAX = 3.4028234663852886e38
#: Below 2^16 m a float32 altitude steps by at most 2^-7 m (7.8 mm); at 2^17 m by 1.6 cm.
FLOAT32_CM_ALTITUDE_M = MAX_ALTITUDE_M
_INT32_MAX = 2**31 - 1


def _xy_scale(frame: int) -> float:
    return DEG_E7 if frame in GLOBAL_FRAMES else LOCAL_E4


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One mission item; ``x``/``y`` are lat/lon degrees in global frames."""

    seq: int
    command: int
    frame: int = Frame.GLOBAL_RELATIVE_ALT_INT
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    mission_type: int = MissionType.MISSION

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    # -- MISSION_ITEM_INT encoding ---------------------------------------------------
    def int_xy(self) -> tuple[int, int]:
        """x, y as sent in MISSION_ITEM_INT (degE7 for global frames, else metres*1e4)."""
        scale = _xy_scale(self.frame)
        return int(round(self.x * scale)), int(round(self.y * scale))

    @classmethod
    def from_int(cls, *, seq: int, command: int, frame: int, current: int, autocontinue: int,
                 param1: float, param2: float, param3: float, param4: float, x: int, y: int,
                 z: float, mission_type: int = 0) -> MissionItem:
        scale = _xy_scale(frame)
        return cls(seq=seq, command=command, frame=frame, current=current,
                   autocontinue=autocontinue, param1=param1, param2=param2, param3=param3,
                   param4=param4, x=x / scale, y=y / scale, z=z, mission_type=mission_type)

    def same_as(self, other: MissionItem, *, deg_tol: float = 1e-7, m_tol: float = 0.01) -> bool:
        """Equal up to MISSION_ITEM_INT precision (1e-7 degrees, 1 cm)."""

        def close(a: float, b: float, tol: float) -> bool:
            if math.isnan(a) or math.isnan(b):
                return math.isnan(a) and math.isnan(b)
            return abs(a - b) <= tol

        return (self.seq == other.seq and self.command == other.command
                and self.frame == other.frame and self.mission_type == other.mission_type
                and self.autocontinue == other.autocontinue
                and all(close(getattr(self, p), getattr(other, p), 1e-4)
                        for p in ("param1", "param2", "param3", "param4"))
                and close(self.x, other.x, deg_tol) and close(self.y, other.y, deg_tol)
                and close(self.z, other.z, m_tol))


def wire_problem(item: MissionItem) -> str | None:
    """Why ``item`` cannot go out as MISSION_ITEM_INT, else None.

    Checks each field against its wire type (command uint16, frame / current /
    autocontinue uint8, params and z float32, x/y int32 after scaling) and, in global
    frames, that x/y are a latitude/longitude. NaN params (and z) are allowed: MAVLink
    uses NaN for "unchanged" / "default".
    """
    if not 0 <= item.command <= 0xFFFF:
        return f"command {item.command} is not a MAV_CMD (0..65535)"
    for name in ("frame", "current", "autocontinue"):
        v = getattr(item, name)
        if not 0 <= v <= 0xFF:
            return f"{name} {v} does not fit the message (0..255)"
    for name in ("param1", "param2", "param3", "param4", "z"):
        v = getattr(item, name)
        if not (math.isnan(v) or abs(v) <= FLOAT32_MAX):
            return f"{name} {v} does not fit a 32-bit float"
    if item.frame in GLOBAL_FRAMES and not math.isnan(item.z) and abs(item.z) >= FLOAT32_CM_ALTITUDE_M:
        return (f"altitude {item.z:.4g} m: MAVLink's float32 carries altitudes to the centimetre "
                f"only below {FLOAT32_CM_ALTITUDE_M:g} m")
    glob = item.frame in GLOBAL_FRAMES
    scale = _xy_scale(item.frame)
    for name, lim in (("x", 90.0), ("y", 180.0)):
        v = getattr(item, name)
        if not math.isfinite(v):
            return f"{name} must be a finite number, got {v}"
        if glob and abs(v) > lim:
            return f"{name} {v} is not a {'latitude' if name == 'x' else 'longitude'}"
        if abs(round(v * scale)) > _INT32_MAX:
            return f"{name} {v} does not fit MISSION_ITEM_INT (|{name}| * {scale:g} > 2^31)"
    return None
