"""A planned path (local ENU metres) to a MAVLink mission and back.

Frames and altitudes (our convention, stated once here)
------------------------------------------------------
* The scenario's local frame is ENU, x east, y north, with its origin at
  ``scenario.home`` (lat, lon, alt AMSL). Local ``z`` is *altitude above the home's
  datum*: a point at local height z flies at ``home.alt + z`` metres AMSL, and terrain
  heights are altitudes above the same datum. So the planner's flat world lies on the
  curved Earth the way a map does: latitude/longitude come from the ENU tangent plane
  (``pymap3d.enu2geodetic`` of (x, y, 0)), altitude is not bent by the curvature.
  (Using the full ENU conversion instead would put a point 1 km away 8 cm lower,
  1.4 km away 15 cm lower, than the planner meant.)
* The vehicle's **home** (the MAVLink home, row 0 of a ``.waypoints`` file, the
  ``plannedHomePosition`` of a ``.plan``) is the *launch point*: the ground under the
  path's first waypoint, at altitude ``home.alt + terrain_height(x0, y0)``.
* Item altitudes by frame: relative (GLOBAL_RELATIVE_ALT[_INT], default) = altitude
  minus the launch point's altitude, the MAVLink meaning; AMSL (GLOBAL[_INT]) =
  ``home.alt + z``; terrain (GLOBAL_TERRAIN_ALT[_INT]) = ``z - terrain_height(x, y)``,
  height above *our* terrain model (the autopilot uses its own terrain database, so
  this frame is only as good as the match between the two).

Mission layout
--------------
NAV_TAKEOFF at the first waypoint to its altitude (at least ``min_takeoff_alt_m``),
DO_CHANGE_SPEED to the cruise speed, one NAV_WAYPOINT (hold time, acceptance radius,
yaw) per remaining waypoint, then NAV_LAND at the last waypoint or
NAV_RETURN_TO_LAUNCH.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from missions.items import FLOAT32_MAX, Cmd, Frame, MissionItem, wire_problem
from missions.limits import MAX_ALTITUDE_M, MAX_DISTANCE_FROM_HOME_M, MAX_MISSION_ITEMS
from missions.mission import Mission
from planners.scenario import Home, Scenario

FloatArray = NDArray[np.float64]
FrameName = Literal["relative", "amsl", "terrain"]
EndAction = Literal["land", "rtl"]

#: frame name -> (MISSION_ITEM frame, MISSION_ITEM_INT frame)
FRAMES: dict[str, tuple[int, int]] = {
    "relative": (Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT),
    "amsl": (Frame.GLOBAL, Frame.GLOBAL_INT),
    "terrain": (Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT),
}
_FRAME_NAME = {f: name for name, pair in FRAMES.items() for f in pair}

#: Height (m) of the launch and landing points of :func:`flown_path` above the ground.
GROUND_CONTACT_M = 0.01

#: Commands whose x/y/z are a position the vehicle flies to.
NAV_POSITION_COMMANDS = frozenset({Cmd.NAV_WAYPOINT, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND,
                                   Cmd.NAV_LOITER_UNLIM})


@dataclass(frozen=True, kw_only=True)
class MissionOptions:
    """How a path becomes mission items.

    frame
        "relative" (MAVLink's default for missions), "amsl" or "terrain".
    int_frames
        Use the ``*_INT`` frame numbers (6, 5, 11) as the issue asks; False gives
        3, 0, 10 as QGroundControl and Mission Planner write them.
    end
        "land" at the last waypoint or "rtl" (return to launch).
    speed_mps
        DO_CHANGE_SPEED ground speed; None: ``scenario.vehicle.cruise_speed_mps``.
        0 leaves the speed item out.
    acceptance_radius_m
        NAV_WAYPOINT param2; None: ``scenario.vehicle.acceptance_radius_m``.
    hold_s
        NAV_WAYPOINT param1, seconds at each waypoint: 0 (fly through).
    yaw_deg
        NAV_WAYPOINT / NAV_TAKEOFF / NAV_LAND param4; NaN leaves the heading to the
        autopilot (PX4: face the next waypoint).
    min_takeoff_alt_m
        Lowest takeoff altitude above the launch point: 2.5 m, PX4's MIS_TAKEOFF_ALT
        default. A path that starts on the ground still takes off to this height.
    """

    frame: FrameName = "relative"
    int_frames: bool = True
    end: EndAction = "land"
    speed_mps: float | None = None
    acceptance_radius_m: float | None = None
    hold_s: float = 0.0
    yaw_deg: float = math.nan
    min_takeoff_alt_m: float = 2.5

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {sorted(FRAMES)}, got {self.frame!r}")
        if self.end not in ("land", "rtl"):
            raise ValueError(f"end must be 'land' or 'rtl', got {self.end!r}")
        for name in ("speed_mps", "acceptance_radius_m", "hold_s"):
            v = getattr(self, name)
            # mission item params are 32-bit floats on the wire
            if v is not None and not (math.isfinite(v) and 0 <= v <= FLOAT32_MAX):
                raise ValueError(f"{name} must be a finite number >= 0 (and <= 3.4e38), got {v}")
        if not (math.isfinite(self.min_takeoff_alt_m) and self.min_takeoff_alt_m >= 0):
            raise ValueError("min_takeoff_alt_m must be a finite number >= 0")

    @property
    def frame_number(self) -> int:
        return FRAMES[self.frame][1 if self.int_frames else 0]


# -- geodesy ------------------------------------------------------------------------
def enu_to_geodetic(home: Home, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local points (..., 3) to (lat deg, lon deg, alt m AMSL), each of shape (...)."""
    p = np.asarray(points, dtype=float)
    lat, lon, _ = pymap3d.enu2geodetic(p[..., 0], p[..., 1], np.zeros_like(p[..., 0]),
                                       home.lat, home.lon, home.alt)
    return np.asarray(lat, float), np.asarray(lon, float), home.alt + p[..., 2]


def geodetic_to_enu(home: Home, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike) -> FloatArray:
    """Inverse of :func:`enu_to_geodetic`: (lat, lon, alt AMSL) to local points (..., 3)."""
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    alt = np.asarray(alt, dtype=float)
    # The point on the tangent plane above (lat, lon) has ENU up = 0; up is linear in
    # the ellipsoidal height along the normal, so one correction step lands on it
    # (the residual is ~1e-8 m at 1 km).
    _, _, u = pymap3d.geodetic2enu(lat, lon, np.full_like(lat, home.alt),
                                   home.lat, home.lon, home.alt)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, home.alt - np.asarray(u, float),
                                   home.lat, home.lon, home.alt)
    return np.stack(np.broadcast_arrays(np.asarray(e, float), np.asarray(n, float),
                                        alt - home.alt), axis=-1)


def launch_point(scenario: Scenario, path: ArrayLike) -> FloatArray:
    """The vehicle's home in local coordinates: the ground under the first waypoint."""
    p0 = np.asarray(path, dtype=float)[0]
    return np.array([p0[0], p0[1], float(scenario.terrain_height(p0[0], p0[1]))])


# -- path -> mission ----------------------------------------------------------------
def _check_path(path: ArrayLike) -> FloatArray:
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError(f"path must have shape (n >= 2, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("path has non-finite coordinates")
    if len(p) + 3 > MAX_MISSION_ITEMS:  # home, takeoff, speed, n - 1 waypoints, end
        raise ValueError(f"path of {len(p):,} waypoints: its mission would have more than the "
                         f"{MAX_MISSION_ITEMS:,} items a MAVLink mission can count (uint16)")
    horizontal = np.hypot(p[:, 0], p[:, 1])
    far = int(np.argmax(horizontal))
    if horizontal[far] > MAX_DISTANCE_FROM_HOME_M:
        raise ValueError(f"waypoint {far} is {horizontal[far]:.4g} m from home, beyond the "
                         f"{MAX_DISTANCE_FROM_HOME_M:g} m a mission may reach (latitude and longitude "
                         "would wrap around)")
    high = int(np.argmax(np.abs(p[:, 2])))
    if abs(p[high, 2]) >= MAX_ALTITUDE_M:
        raise ValueError(f"waypoint {high}: altitude {p[high, 2]:.4g} m; MAVLink's float32 carries "
                         f"altitudes to the centimetre only below {MAX_ALTITUDE_M:g} m")
    return p


def item_altitudes(scenario: Scenario, points: FloatArray, home_local: FloatArray,
                   frame: FrameName) -> FloatArray:
    """Altitudes (n,) of local points as written in items of ``frame``."""
    if frame == "relative":
        return points[:, 2] - home_local[2]
    if frame == "amsl":
        return scenario.home.alt + points[:, 2]
    return points[:, 2] - scenario.terrain_height(points[:, 0], points[:, 1])


def path_to_mission(scenario: Scenario, path: ArrayLike,
                    options: MissionOptions | None = None) -> Mission:
    """Mission items flying ``path`` (n, 3) in ``scenario``'s local frame.

    Returns a :class:`~missions.mission.Mission` with home at the launch point and
    ``n + 2`` items (takeoff, speed, n - 1 waypoints, end action); no fence or rally
    (see :mod:`missions.fence`).
    """
    opt = options or MissionOptions()
    p = _check_path(path)
    home_local = launch_point(scenario, p)
    lat, lon, _ = enu_to_geodetic(scenario.home, p)
    alt = item_altitudes(scenario, p, home_local, opt.frame)
    if not np.all(np.isfinite(alt)) or not np.isfinite(home_local[2]):
        bad = int(np.argmax(~np.isfinite(alt))) if not np.all(np.isfinite(alt)) else 0
        raise ValueError(f"waypoint {bad}: no terrain height there (outside the DEM?)")
    hlat, hlon, halt = enu_to_geodetic(scenario.home, home_local)
    frame = opt.frame_number
    yaw = float(opt.yaw_deg)
    speed = scenario.vehicle.cruise_speed_mps if opt.speed_mps is None else opt.speed_mps
    radius = (scenario.vehicle.acceptance_radius_m if opt.acceptance_radius_m is None
              else opt.acceptance_radius_m)

    takeoff_rel = max(float(p[0, 2] - home_local[2]), opt.min_takeoff_alt_m)
    takeoff_alt = float(alt[0]) + takeoff_rel - float(p[0, 2] - home_local[2])
    items: list[MissionItem] = [MissionItem(
        seq=0, command=Cmd.NAV_TAKEOFF, frame=frame, param4=yaw,
        x=float(lat[0]), y=float(lon[0]), z=takeoff_alt)]
    if speed > 0:
        # param1 1 = ground speed; param3 -1 = throttle unchanged; param4 0 = absolute.
        items.append(MissionItem(seq=len(items), command=Cmd.DO_CHANGE_SPEED,
                                 frame=Frame.MISSION, param1=1.0, param2=float(speed),
                                 param3=-1.0))
    for i in range(1, len(p)):
        items.append(MissionItem(
            seq=len(items), command=Cmd.NAV_WAYPOINT, frame=frame,
            param1=float(opt.hold_s), param2=float(radius), param3=0.0, param4=yaw,
            x=float(lat[i]), y=float(lon[i]), z=float(alt[i])))
    if opt.end == "land":
        # Land on the ground under the last waypoint (autopilots ignore the altitude).
        goal_ground = np.array([[p[-1, 0], p[-1, 1],
                                 float(scenario.terrain_height(p[-1, 0], p[-1, 1]))]])
        items.append(MissionItem(
            seq=len(items), command=Cmd.NAV_LAND, frame=frame, param4=yaw,
            x=float(lat[-1]), y=float(lon[-1]),
            z=float(item_altitudes(scenario, goal_ground, home_local, opt.frame)[0])))
    else:
        items.append(MissionItem(seq=len(items), command=Cmd.NAV_RETURN_TO_LAUNCH,
                                 frame=Frame.MISSION))
    for it in items:
        problem = wire_problem(it)
        if problem is not None:
            raise ValueError(f"mission item {it.seq} (command {int(it.command)}): {problem}")
    return Mission(home=(float(hlat), float(hlon), float(halt)), items=tuple(items),
                   cruise_speed_mps=float(speed) if speed > 0
                   else scenario.vehicle.cruise_speed_mps,
                   hover_speed_mps=scenario.vehicle.cruise_speed_mps)


# -- mission -> path ----------------------------------------------------------------
def frame_name(frame: int) -> FrameName | None:
    """"relative" / "amsl" / "terrain" for a global frame number, else None."""
    return _FRAME_NAME.get(int(frame))  # type: ignore[return-value]


def items_to_amsl(scenario: Scenario | None, mission: Mission,
                  items: tuple[MissionItem, ...]) -> FloatArray:
    """(lat, lon, alt AMSL) rows (n, 3) of position items; terrain frames need a scenario."""
    names = [frame_name(it.frame) for it in items]
    for it, name in zip(items, names, strict=True):
        if name is None:
            raise ValueError(f"item {it.seq}: frame {it.frame} is not a global frame")
    out = np.array([(it.x, it.y, it.z) for it in items], dtype=float).reshape(-1, 3)
    kind = np.array(names, dtype=object)
    rel = kind == "relative"
    out[rel, 2] += mission.home[2]
    ter = kind == "terrain"
    if ter.any():
        if scenario is None:
            seq = items[int(np.argmax(ter))].seq
            raise ValueError(f"item {seq}: terrain-frame altitude needs a scenario")
        local = geodetic_to_enu(scenario.home, out[ter, 0], out[ter, 1],
                                np.full(int(ter.sum()), scenario.home.alt))
        ground = scenario.terrain_height(local[:, 0], local[:, 1])
        out[ter, 2] += scenario.home.alt + ground
    return out


def position_items(mission: Mission) -> tuple[MissionItem, ...]:
    """Takeoff and waypoint items: the ones a path is made of (landing excluded)."""
    return tuple(it for it in mission.items
                 if it.command in (Cmd.NAV_TAKEOFF, Cmd.NAV_WAYPOINT))


def mission_to_path(scenario: Scenario, mission: Mission) -> FloatArray:
    """The path (n, 3) in ``scenario``'s local frame that ``mission`` flies.

    Takeoff contributes its point (at home's latitude/longitude when the item leaves
    them 0, as many ground stations write it); landing and RTL add nothing.
    """
    nav = list(position_items(mission))
    for k, it in enumerate(nav):
        if it.command == Cmd.NAV_TAKEOFF and it.x == 0 and it.y == 0:
            nav[k] = replace(it, x=mission.home[0], y=mission.home[1])
    if not nav:
        return np.zeros((0, 3))
    g = items_to_amsl(scenario, mission, tuple(nav))
    return geodetic_to_enu(scenario.home, g[:, 0], g[:, 1], g[:, 2])


def flown_path(scenario: Scenario, mission: Mission) -> FloatArray:
    """The polyline (m, 3) the vehicle flies, in ``scenario``'s local frame.

    The launch point on the ground, the vertical climb to the takeoff point, the
    waypoints, and with NAV_LAND the descent to the ground under the last one. (An
    RTL's way home is the autopilot's choice and is not included.) Checking this
    polyline covers what :func:`mission_to_path` leaves out: the takeoff and landing
    legs, and a takeoff raised to ``min_takeoff_alt_m``.
    """
    path = mission_to_path(scenario, mission)
    if len(path) == 0:
        return path
    lat, lon, alt = mission.home
    home = geodetic_to_enu(scenario.home, lat, lon, alt)[None]
    parts = [home, path] if position_items(mission)[0].command == Cmd.NAV_TAKEOFF else [path]
    land = [it for it in mission.items if it.command == Cmd.NAV_LAND]
    if land:
        g = items_to_amsl(scenario, mission, (land[-1],))
        parts.append(geodetic_to_enu(scenario.home, g[:, 0], g[:, 1], g[:, 2]))
    out = np.concatenate(parts, axis=0)
    # The ends on the ground sit 1 cm above it: the geodetic round trip leaves ~1e-9 m
    # and sampling a leg rounds its last point by ~1e-14 m, either of which a strict
    # "below the ground" test calls a collision.
    ends = [0] if len(parts) > 1 and parts[0] is home else []
    if land:
        ends.append(len(out) - 1)
    for k in ends:
        out[k, 2] = float(scenario.terrain_height(out[k, 0], out[k, 1])) + GROUND_CONTACT_M
    return out


__all__ = [
    "FRAMES", "flown_path", "MissionOptions", "enu_to_geodetic", "frame_name", "geodetic_to_enu",
    "item_altitudes", "items_to_amsl", "launch_point", "mission_to_path", "path_to_mission",
    "position_items",
]
