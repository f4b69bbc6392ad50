"""A whole mission as mission files carry it: home, mission items, geofence, rally points.

``Mission.items`` never contains the home position: it is the list a PX4 vehicle
stores (seq 0 is the first real item, normally NAV_TAKEOFF). ArduPilot keeps home at
seq 0 of its mission, and so do ``.waypoints`` files (row 0, as Mission Planner writes
it); :meth:`Mission.with_home_item` gives that list.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from missions.items import GLOBAL_FRAMES, Cmd, Frame, MissionItem, MissionType
from missions.limits import MAX_DISTANCE_FROM_HOME_M, MAX_MISSION_ITEMS

#: Mean Earth radius (IUGG, m): great-circle distances for the reach check, where the
#: sphere's 0.5 % error against the ellipsoid does not matter at a 100 km limit.
EARTH_RADIUS_M = 6_371_008.8


class MissionFileError(ValueError):
    """A malformed mission file; the message names the line/column or JSON field."""


#: MAV_AUTOPILOT values a ``.plan`` may name (``firmwareType``).
AUTOPILOT_PX4 = 12
AUTOPILOT_ARDUPILOT = 3
#: MAV_TYPE of a quadrotor (``vehicleType``).
VEHICLE_QUADROTOR = 2


@dataclass(frozen=True, kw_only=True)
class Mission:
    """Home plus the three MAVLink item lists (mission, fence, rally).

    Parameters
    ----------
    home
        (lat deg, lon deg, alt m AMSL) of the vehicle's home: where it takes off and
        where relative altitudes are measured from.
    items
        MISSION items, ``seq`` 0..n-1, home not included.
    fence, rally
        FENCE and RALLY items, each numbered from 0.
    cruise_speed_mps, hover_speed_mps
        Written to a ``.plan`` (``cruiseSpeed`` / ``hoverSpeed``); QGroundControl uses
        them for time estimates. Defaults: PX4's MPC_XY_CRUISE, 5 m/s.
    firmware_type, vehicle_type
        MAV_AUTOPILOT and MAV_TYPE of a ``.plan``: PX4 (12), quadrotor (2).
    """

    home: tuple[float, float, float]
    items: tuple[MissionItem, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    cruise_speed_mps: float = 5.0
    hover_speed_mps: float = 5.0
    firmware_type: int = AUTOPILOT_PX4
    vehicle_type: int = VEHICLE_QUADROTOR
    notes: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "home", tuple(float(v) for v in self.home))
        if len(self.home) != 3:
            raise ValueError("home must be (lat, lon, alt)")
        for name, kind in (("items", MissionType.MISSION), ("fence", MissionType.FENCE),
                           ("rally", MissionType.RALLY)):
            seq = tuple(getattr(self, name))
            object.__setattr__(self, name, seq)
            # MISSION_COUNT.count is a uint16; ArduPilot counts home (seq 0) among the items
            wire = len(seq) + (name == "items")
            if wire > MAX_MISSION_ITEMS:
                raise MissionFileError(
                    f"{len(seq):,} {'mission items and home' if name == 'items' else name + ' items'}"
                    f", more than the {MAX_MISSION_ITEMS:,} a MAVLink mission can count (uint16)")
            for i, it in enumerate(seq):
                if it.seq != i:
                    raise ValueError(f"{name}[{i}] has seq {it.seq}, expected {i}")
                if it.mission_type != kind:
                    raise ValueError(f"{name}[{i}] has mission_type {it.mission_type}, "
                                     f"expected {int(kind)}")

    def home_item(self) -> MissionItem:
        """Home as Mission Planner writes it: seq 0, current 1, frame GLOBAL (AMSL)."""
        lat, lon, alt = self.home
        return MissionItem(seq=0, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL, current=1,
                           x=lat, y=lon, z=alt)

    def with_home_item(self) -> tuple[MissionItem, ...]:
        """Home at seq 0 followed by the items (ArduPilot's numbering)."""
        return (self.home_item(),) + tuple(it.with_seq(it.seq + 1) for it in self.items)

    def same_as(self, other: Mission, *, deg_tol: float = 1e-7, m_tol: float = 0.01) -> bool:
        """Equal up to MISSION_ITEM_INT precision (1e-7 degrees, 1 cm) in every list."""
        if (abs(self.home[0] - other.home[0]) > deg_tol
                or abs(self.home[1] - other.home[1]) > deg_tol
                or abs(self.home[2] - other.home[2]) > m_tol):
            return False
        for a, b in ((self.items, other.items), (self.fence, other.fence),
                     (self.rally, other.rally)):
            if len(a) != len(b) or not all(x.same_as(y, deg_tol=deg_tol, m_tol=m_tol)
                                           for x, y in zip(a, b, strict=True)):
                return False
        return True


def renumber(items: list[MissionItem] | tuple[MissionItem, ...]) -> tuple[MissionItem, ...]:
    """The same items with ``seq`` 0..n-1."""
    return tuple(it.with_seq(i) for i, it in enumerate(items))


def check_reach(mission: Mission, *, lines: Sequence[int] | None = None) -> Mission:
    """``mission`` if every positioned item (global frame, lat/lon not 0/0) of its mission,
    fence and rally lists lies within ``MAX_DISTANCE_FROM_HOME_M`` (great circle) of home;
    else :class:`MissionFileError` naming the farthest. The mission file readers call it: a
    position that far is a mistake (a swapped lat/lon, a missing decimal point) no
    multicopter mission is planned for (``missions/limits.py``). ``lines``: the file line
    of each mission item (a ``.waypoints`` file), named first in the error as a row's own
    fault is."""
    import numpy as np
    from pymap3d.haversine import anglesep

    lat0, lon0, _ = mission.home
    for name in ("items", "fence", "rally"):
        pts = [(i, it.x, it.y) for i, it in enumerate(getattr(mission, name))
               if it.frame in GLOBAL_FRAMES and (it.x, it.y) != (0.0, 0.0)]
        if not pts:
            continue
        idx, lat, lon = (np.array(v, dtype=float) for v in zip(*pts, strict=True))
        d = np.radians(anglesep(lon0, lat0, lon, lat, deg=True)) * EARTH_RADIUS_M
        far = int(np.argmax(d))
        if d[far] > MAX_DISTANCE_FROM_HOME_M:
            what = "mission item" if name == "items" else f"{name} item"
            at = f"line {lines[int(idx[far])]}: " if lines is not None and name == "items" else ""
            raise MissionFileError(f"{at}{what} {int(idx[far])} ({lat[far]:.7f}, {lon[far]:.7f}) is "
                                   f"{d[far] / 1000:,.1f} km from home, beyond the "
                                   f"{MAX_DISTANCE_FROM_HOME_M / 1000:g} km a mission may reach")
    return mission
