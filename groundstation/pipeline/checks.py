"""The gate: one function that says whether a mission may be uploaded or flown.

:func:`check_mission` does the expensive part once (collision check of every leg, the
altitude band, controller-in-the-loop flyability, the flight-time estimate) and returns
a :class:`MissionCheck`; :func:`gate` combines it with what the vehicle says (position,
landed state, battery, the mission aboard) into a :class:`Verdict`. The gate itself is a
pure function, so the CLI, the app, the demo and the tests ask exactly the same question
and get exactly the same words. It runs before an upload (``stage="upload"``) and again
before arming and starting (``stage="start"``, where the mission read back from the
vehicle must equal the one checked).

The refusal names the first reason; every reason is kept in :attr:`Verdict.reasons`. An
override is an explicit act of the front-end (``--force``, a confirmation dialog naming
the reason): :func:`gate` is told ``force=True`` and the verdict says it was forced.

Limits (:class:`GateLimits`), each a parameter:

launch_tolerance_m
    5 m: how far the vehicle on the ground may be from the mission's launch point (the
    ground under its first waypoint). Twice the 2.5 m horizontal accuracy (CEP) of a
    consumer GNSS receiver, so a vehicle standing on its launch point always passes and
    one on another field never does.
battery_endurance_s
    1200 s: flight time of a full battery. The built-in emulator's battery lasts 20
    minutes armed (``sitl.emulator.flight``); set it for a real airframe.
battery_reserve_pct
    20 %: what must remain at touchdown, above PX4's low-battery warning (BAT_LOW_THR
    15 %) so the estimate's error does not land the vehicle in its failsafe.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from groundstation.pipeline.errors import PipelineError
from missions.items import MissionItem
from missions.mission import Mission
from planners.scenario import Scenario, VehicleLimits

Stage = Literal["upload", "start"]
UNCHECKED = "unchecked: no scenario"


@dataclass(frozen=True, kw_only=True)
class GateLimits:
    """The gate's named thresholds (see the module docstring for their sources)."""

    launch_tolerance_m: float = 5.0
    battery_endurance_s: float = 1200.0
    battery_reserve_pct: float = 20.0

    def __post_init__(self) -> None:
        for name in ("launch_tolerance_m", "battery_endurance_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        if not 0 <= self.battery_reserve_pct < 100:
            raise ValueError(f"battery_reserve_pct must be in [0, 100), got {self.battery_reserve_pct}")


@dataclass(frozen=True, kw_only=True, eq=False)
class MissionCheck:
    """What :func:`check_mission` found out about a mission, before any vehicle is asked.

    ``collision``, ``band`` and ``flyability`` are ``""`` when the check passed, else the
    reason; all three are ``""`` with ``scenario`` None (then :attr:`notes` says the
    mission is unchecked). ``fingerprint`` identifies the mission items checked: a check
    belongs to that mission and no other.
    """

    mission: Mission
    scenario: Scenario | None
    path: np.ndarray | None = None  # (n, 3) waypoints in the scenario's frame
    collision: str = ""
    band: str = ""
    flyability: str = ""
    report: Any = None  # sitl.verify.VerifyReport
    estimate_s: float = math.nan
    fingerprint: str = ""
    source: str = ""

    @property
    def checked(self) -> bool:
        return self.scenario is not None

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(r for r in (self.collision, self.band, self.flyability) if r)

    @property
    def notes(self) -> tuple[str, ...]:
        return () if self.checked else (UNCHECKED,)


@dataclass(frozen=True, kw_only=True)
class Verdict:
    """The gate's answer: ``ok`` or the reasons, first reason first."""

    stage: Stage
    reasons: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    forced: bool = False
    estimate_s: float = math.nan
    #: reasons no override lifts (starting with no mission aboard: the vehicle would arm,
    #: be refused MISSION_START and stay armed on the ground)
    final: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.reasons

    @property
    def allowed(self) -> bool:
        """Go ahead: nothing refused it, or the operator overrode a refusal that can be."""
        return self.ok or (self.forced and not self.final)

    @property
    def reason(self) -> str:
        return self.reasons[0] if self.reasons else ""

    def refusal(self) -> str:
        """The one line a front-end shows when refusing (the first reason)."""
        what = "upload" if self.stage == "upload" else "start"
        return f"refused to {what}: {self.reason}"


def fingerprint(items: Sequence[MissionItem]) -> str:
    """A short hash of mission items at MISSION_ITEM_INT precision (seq excluded)."""
    h = hashlib.sha1(usedforsecurity=False)
    for it in items:
        h.update(repr((int(it.command), int(it.frame), round(it.param1, 4), round(it.param2, 4),
                       round(it.param3, 4), round(it.param4, 4), round(it.x * 1e7), round(it.y * 1e7),
                       round(it.z, 3))).encode())
    return h.hexdigest()[:16]


# ----------------------------------------------------------------------------- path checks
def _where(p: np.ndarray) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}) m"


def _what_is_hit(scenario: Scenario, point: np.ndarray) -> str:
    """``passes through building 3 ('block C4')``, ``enters no-fly zone 0``, or
    ``hits an obstacle`` (cylinders, terrain, moving obstacles)."""
    if scenario.prisms or scenario.no_fly_zones:
        from planners.prisms import prism_set, solid_at

        i = solid_at(scenario, point)
        ps = prism_set(scenario)
        if i >= 0 and ps is not None:
            verb = "passes through" if i < ps.n_prisms else "enters"
            return f"{verb} {ps.describe(i)}"
    return "hits an obstacle"


def collision_reason(scenario: Scenario, path: np.ndarray, flown: np.ndarray | None = None,
                     *, lands: bool = True) -> str:
    """``""`` or which leg of ``path`` (or of the takeoff/landing in ``flown``) collides."""
    from planners.geometry import first_collision

    hit = first_collision(scenario, path)
    if hit is not None:
        return f"leg {int(hit[0])} {_what_is_hit(scenario, hit[1])} near {_where(hit[1])}"
    if flown is not None and len(flown) >= 2:
        hit = first_collision(scenario, flown)
        if hit is not None:
            leg = int(hit[0])
            what = ("the takeoff climb" if leg == 0 else
                    "the landing descent" if lands and leg == len(flown) - 2 else f"flown leg {leg}")
            return f"{what} {_what_is_hit(scenario, hit[1])} near {_where(hit[1])}"
    return ""


def band_reason(scenario: Scenario, path: np.ndarray) -> str:
    """``""`` or the first waypoint (or leg, above ground) outside the altitude band."""
    from planners.geometry import sample_legs, terrain_clearance

    band = scenario.altitude
    if band is None:
        return ""
    p = np.asarray(path, dtype=float)
    if band.above_ground:
        pts, _ = sample_legs(scenario, p[None])
        h = terrain_clearance(scenario, pts[0])
        bad = np.flatnonzero((h < band.min - 1e-6) | (h > band.max + 1e-6))
        if bad.size == 0:
            return ""
        k = int(bad[0])
        legs = max(len(p) - 1, 1)
        leg = min(k * legs // max(len(h), 1), legs - 1)
        return (f"leg {leg} leaves the altitude band {band.min:g}-{band.max:g} m above ground "
                f"({h[k]:.1f} m above ground near {_where(pts[0, k])})")
    z = p[:, 2]
    bad = np.flatnonzero((z < band.min - 1e-6) | (z > band.max + 1e-6))
    if bad.size == 0:
        return ""
    k = int(bad[0])
    return f"waypoint {k} is outside the altitude band {band.min:g}-{band.max:g} m (z {z[k]:.1f} m)"


def path_reasons(scenario: Scenario, path: np.ndarray) -> tuple[tuple[str, ...], np.ndarray | None]:
    """The gate's reasons about a path that need no simulation (a leg that hits an
    obstacle, the altitude band) and where the first hit is: an operator's edit is
    re-checked with these at once; flyability follows in the upload check."""
    from planners.geometry import first_collision

    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or len(p) < 2:
        return ("fewer than 2 waypoints; nothing to fly",), None
    reasons = tuple(r for r in (collision_reason(scenario, p), band_reason(scenario, p)) if r)
    hit = first_collision(scenario, p)
    return reasons, (None if hit is None else np.asarray(hit[1], dtype=float))


def flyability_reason(report: Any) -> str:
    """``""`` when at least one controller flies the path, else every controller's reason."""
    if report.executable:
        return ""
    why = "; ".join(f"{r.controller.upper()}: {r.violation.message}"
                    for r in report.results if r.violation is not None)
    return f"path is not executable ({why})" if why else "path is not executable"


CONTROLLER_CHOICES = ("all", "pid", "lqr", "elqr")


def controllers_for(choice: str) -> tuple[str, ...]:
    """``all`` (PID, LQR, ELQR) or one controller."""
    c = choice.lower()
    if c not in CONTROLLER_CHOICES:
        raise PipelineError(f"--controller: expected one of pid, lqr, elqr, all, got {choice!r}")
    return ("pid", "lqr", "elqr") if c == "all" else (c,)


def run_verify(scenario: Scenario, path: np.ndarray, *, controllers: tuple[str, ...] = ("pid", "lqr", "elqr"),
               dt: float = 0.02, seed: int | None = 0, calm: bool = False, speed_mps: float | None = None,
               corner_slowdown: bool = True, source: str = "path") -> Any:
    """Controller-in-the-loop flyability (:func:`sitl.verify.verify`) with operator options."""
    from sitl.dynamics import Disturbance
    from sitl.trajectory import TrajectoryParams
    from sitl.verify import verify

    if not (math.isfinite(dt) and 0 < dt <= 0.5):
        raise PipelineError(f"--dt: expected a step in (0, 0.5] s, got {dt}")
    try:
        traj = TrajectoryParams(speed_mps=speed_mps, corner_slowdown=corner_slowdown)
    except ValueError as e:
        raise PipelineError(f"--speed: {e}") from None
    try:
        return verify(scenario, path, controllers=controllers, dt=dt, rng=np.random.default_rng(seed),
                      disturbance=Disturbance.calm() if calm else None, trajectory=traj)
    except ValueError as e:  # e.g. all waypoints identical
        raise PipelineError(f"{source}: {e}") from None


def estimate_flight_s(points: np.ndarray, limits: VehicleLimits, *, speed_mps: float | None = None) -> float:
    """Flight time (s) along a polyline (m, 3) that starts and ends on the ground.

    Each leg takes the longer of its horizontal distance at cruise speed and its climb or
    descent at the vehicle's climb / descent rate (PX4 limits both), so the takeoff climb
    and the landing descent count in full: on map1 the descent from 600 m at 1.5 m/s is
    400 s of a 12-minute flight.
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return 0.0
    d = np.diff(p, axis=0)
    horiz = np.hypot(d[:, 0], d[:, 1]) / (speed_mps or limits.cruise_speed_mps)
    vert = np.where(d[:, 2] > 0, d[:, 2] / limits.climb_rate_mps, -d[:, 2] / limits.descent_rate_mps)
    return float(np.maximum(horiz, vert).sum())


def _mission_polyline(mission: Mission) -> np.ndarray:
    """Home, then every position item, in a local frame around home (no scenario needed)."""
    from missions.convert import geodetic_to_enu, items_to_amsl, position_items
    from planners.scenario import Home

    home = Home(lat=mission.home[0], lon=mission.home[1], alt=mission.home[2])
    nav = position_items(mission)
    try:
        g = items_to_amsl(None, mission, nav)
    except ValueError:  # terrain frames without a scenario: no estimate
        return np.zeros((0, 3))
    if not len(g):
        return np.zeros((0, 3))
    pts = geodetic_to_enu(home, g[:, 0], g[:, 1], g[:, 2])
    # from home on the ground, through the items, down to the ground under the last one
    return np.concatenate([np.zeros((1, 3)), pts, pts[-1:] * np.array([1.0, 1.0, 0.0])])


def check_mission(mission: Mission, *, scenario: Scenario | None, path: np.ndarray | None = None,
                  rng: np.random.Generator, report: Any = None,
                  controllers: tuple[str, ...] | None = None, source: str = "") -> MissionCheck:
    """Check a mission (and the planned path it was made from, if known) on its scenario.

    ``path`` defaults to the mission's own path (:func:`missions.convert.mission_to_path`).
    ``report`` reuses a :class:`sitl.verify.VerifyReport` the operator already ran on this
    very path (a report of another path is ignored, not trusted). Bad input (a path no
    simulation can take) is a :class:`PipelineError`.
    """
    from missions.convert import flown_path, mission_to_path
    from missions.items import Cmd
    from sitl.verify import CONTROLLERS, verify

    fp = fingerprint(mission.items)
    speed = mission.cruise_speed_mps
    if scenario is None:
        poly = _mission_polyline(mission)
        return MissionCheck(mission=mission, scenario=None, fingerprint=fp, source=source,
                            estimate_s=estimate_flight_s(poly, VehicleLimits(), speed_mps=speed))
    try:
        wp = np.asarray(mission_to_path(scenario, mission) if path is None else path, dtype=float)
        flown = flown_path(scenario, mission) if mission.items else wp
    except ValueError as e:
        raise PipelineError(f"{source or 'mission'}: {e}") from None
    if wp.ndim != 2 or len(wp) < 2:
        raise PipelineError(f"{source or 'mission'}: fewer than 2 waypoints; nothing to fly")
    lands = any(it.command == Cmd.NAV_LAND for it in mission.items)
    collision = collision_reason(scenario, wp, flown, lands=lands)
    band = band_reason(scenario, wp)
    ctrls = tuple(controllers or CONTROLLERS)
    if report is not None and not _same_path(getattr(report, "waypoints", None), wp):
        report = None
    if report is None and not collision:
        try:
            report = verify(scenario, wp, controllers=ctrls, rng=rng)
        except ValueError as e:
            raise PipelineError(f"{source or 'path'}: {e}") from None
    fly = flyability_reason(report) if report is not None else ""
    est = estimate_flight_s(flown, scenario.vehicle, speed_mps=speed)
    return MissionCheck(mission=mission, scenario=scenario, path=wp, collision=collision, band=band,
                        flyability=fly, report=report, estimate_s=est, fingerprint=fp, source=source)


def _same_path(a: Any, b: np.ndarray) -> bool:
    if a is None:
        return False
    a = np.asarray(a, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=0.0, atol=1e-9))


# ----------------------------------------------------------------------------- the gate
@dataclass(frozen=True, kw_only=True)
class VehicleFacts:
    """What the gate needs to know of the vehicle (from its telemetry)."""

    lat_deg: float | None = None
    lon_deg: float | None = None
    landed: str = "unknown"  # on_ground | in_air | taking_off | landing | unknown
    armed: bool = False
    battery_pct: float = math.nan
    link_ok: bool = True
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_status(cls, s: Any) -> VehicleFacts:
        """From a :class:`groundstation.link.telemetry.VehicleStatus`."""
        pos = s.position
        batt = s.battery.remaining_pct if s.battery is not None else math.nan
        return cls(lat_deg=None if pos is None else pos.lat_deg, lon_deg=None if pos is None else pos.lon_deg,
                   landed=s.landed, armed=s.armed, battery_pct=batt, link_ok=s.link_ok)


def _distance_text(d: float) -> str:
    return f"{d / 1000:,.1f} km" if d >= 10e3 else f"{d:.1f} m"


def horizontal_distance_m(at: tuple[float, float], home: tuple[float, ...]) -> float:
    """Horizontal distance (m) of ``at`` (lat, lon) from ``home`` (lat, lon, alt) on the
    WGS84 ellipsoid (pymap3d's ENU; a spherical formula is 0.3 % off at 47 deg N)."""
    import pymap3d

    if not all(math.isfinite(v) for v in (*at, home[0], home[1])):
        return math.nan
    e, n, _ = pymap3d.geodetic2enu(at[0], at[1], home[2], home[0], home[1], home[2])
    return float(math.hypot(e, n))


def vehicle_reasons(check: MissionCheck, vehicle: VehicleFacts, limits: GateLimits) -> list[str]:
    """Position valid, on the ground at the launch point, battery enough (in that order)."""
    out: list[str] = []
    if not vehicle.link_ok:
        out.append("no link to the vehicle")
    lat, lon = vehicle.lat_deg, vehicle.lon_deg
    if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
        out.append("the vehicle reports no position")
    elif lat == 0.0 and lon == 0.0 or abs(lat) > 90 or abs(lon) > 180:
        out.append(f"the vehicle's position ({lat:.7f}, {lon:.7f}) is not valid (no GNSS fix?)")
    else:
        if vehicle.landed in ("in_air", "taking_off", "landing"):
            out.append(f"the vehicle is in the air ({vehicle.landed.replace('_', ' ')})")
        d = horizontal_distance_m((lat, lon), check.mission.home)
        if d > limits.launch_tolerance_m:
            out.append(f"the vehicle is {_distance_text(d)} from the mission's launch point "
                       f"(limit {limits.launch_tolerance_m:g} m)")
    if math.isfinite(check.estimate_s):
        need = 100.0 * check.estimate_s / limits.battery_endurance_s + limits.battery_reserve_pct
        if not math.isfinite(vehicle.battery_pct):
            out.append("the vehicle reports no battery level")
        elif vehicle.battery_pct < need:
            out.append(f"battery {vehicle.battery_pct:.0f}% is not enough: the flight takes about "
                       f"{check.estimate_s / 60:.1f} min, which needs {need:.0f}% "
                       f"({limits.battery_reserve_pct:g}% reserve included)")
    return out


def aboard_reason(check: MissionCheck, aboard: Sequence[MissionItem] | None) -> str:
    """``""`` when the vehicle holds exactly the checked mission, else what differs."""
    from groundstation.link.mission import compare_missions

    if aboard is None or len(aboard) == 0:
        return "no mission aboard: upload it first"
    if not check.mission.items:
        return (f"the mission aboard ({len(aboard)} items) was not checked and uploaded from here: "
                "upload it first")
    diff = compare_missions(check.mission.items, aboard)
    return "" if diff is None else f"the mission aboard is not the one checked ({diff})"


def gate(check: MissionCheck, *, stage: Stage = "upload", vehicle: VehicleFacts | None = None,
         aboard: Sequence[MissionItem] | None = None, limits: GateLimits | None = None,
         force: bool = False) -> Verdict:
    """The one gate: may ``check.mission`` be uploaded (``stage="upload"``) or armed and
    started (``stage="start"``) on this vehicle?

    Order of the reasons: the mission itself (legs, band, flyability), then the vehicle
    (position, launch point, battery), then (at start) the mission aboard. ``vehicle``
    None skips the vehicle's checks (an export, or no link yet); at ``start`` it is
    required. ``force`` records an explicit override; the reasons are kept.
    """
    lim = limits or GateLimits()
    reasons = list(check.reasons)
    final: tuple[str, ...] = ()
    if stage == "start" and vehicle is None:
        reasons.append("no vehicle state (not connected)")
    if vehicle is not None:
        reasons += vehicle_reasons(check, vehicle, lim)
    if stage == "start":
        why = aboard_reason(check, aboard)
        if why:
            reasons.append(why)
        if not aboard:
            final = (why,)
    return Verdict(stage=stage, reasons=tuple(reasons), notes=check.notes, forced=force and bool(reasons),
                   estimate_s=check.estimate_s, final=final)
