"""The planning problem as data: a frozen :class:`Scenario` every planner receives.

Everything is in a local ENU frame in metres (x east, y north, z up) anchored at a
geodetic ``home``. Planners never read files: ``missions.scenarios`` turns TOML into
this dataclass. Vectorized geometric queries on a scenario live in
``planners.geometry``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners.terrain import GridTerrain, Peak, PeakTerrain, RasterTerrain, Terrain

FloatArray = NDArray[np.float64]

#: Paper weights (length, collision, altitude, smoothness, radar), "Cost Function".
PAPER_WEIGHTS = (0.1, 0.3, 0.3, 0.2, 0.1)


@dataclass(frozen=True, kw_only=True)
class Bounds:
    x: tuple[float, float]
    y: tuple[float, float]
    z: tuple[float, float]

    @property
    def lo(self) -> FloatArray:
        return np.array([self.x[0], self.y[0], self.z[0]])

    @property
    def hi(self) -> FloatArray:
        return np.array([self.x[1], self.y[1], self.z[1]])

    def contains(self, p: ArrayLike) -> NDArray[np.bool_]:
        p = np.asarray(p, dtype=float)
        return np.all((p >= self.lo) & (p <= self.hi), axis=-1)


@dataclass(frozen=True, kw_only=True)
class Home:
    """Geodetic anchor of the local frame (WGS84 degrees, metres AMSL)."""

    lat: float
    lon: float
    alt: float


@dataclass(frozen=True, kw_only=True)
class Cylinder:
    """Vertical solid cylinder from the ground (z = 0) to ``height`` (paper's O_i)."""

    center: tuple[float, float]
    radius: float
    height: float


@dataclass(frozen=True, kw_only=True)
class Radar:
    """Radar threat: detection sphere of ``radius`` around ``center``."""

    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True, kw_only=True)
class MovingObstacle:
    """A sphere moving on an ellipse with a sinusoidal vertical motion (Env 4).

    Position at time t (seconds since the vehicle leaves the start)::

        x = cx + a cos(w t + phase)
        y = cy + b sin(w t + phase)
        z = cz + az sin(wz t + phase_z)

    with ``w = 2 pi / period_s`` and ``wz = 2 pi / vertical_period_s``. The paper gives
    only "elliptical horizontal paths with sinusoidal vertical variation"; this is the
    simplest motion of that description.
    """

    center: tuple[float, float, float]
    semi_axes: tuple[float, float]
    period_s: float
    radius: float
    phase: float = 0.0
    vertical_amplitude: float = 0.0
    vertical_period_s: float = 20.0
    phase_z: float = 0.0


@dataclass(frozen=True, kw_only=True)
class TimedZone:
    """A threat the world has only between ``appear_s`` and ``disappear_s`` (issue 21).

    ``kind`` ``"cylinder"`` is a no-fly cylinder from the ground to ``height`` around
    ``center[:2]`` (``center[2]`` unused); ``"radar"`` a detection sphere of ``radius``
    around ``center``. Times are seconds since the vehicle first arms (the emulator's
    flight clock). Planners never read these: the ground station learns of a zone only
    when the emulator announces it (``sitl.emulator.world``); :meth:`Scenario.with_zones`
    makes the static scenario an oracle or a replanner sees.
    """

    kind: str  # "cylinder" | "radar"
    center: tuple[float, float, float]
    radius: float
    height: float = 0.0
    appear_s: float = 0.0
    disappear_s: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in ("cylinder", "radar"):
            raise ValueError(f"kind must be 'cylinder' or 'radar', got {self.kind!r}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError("radius must be > 0")
        if self.kind == "cylinder" and not (math.isfinite(self.height) and self.height > 0):
            raise ValueError("a cylinder's height must be > 0")
        if not (math.isfinite(self.appear_s) and self.appear_s >= 0):
            raise ValueError("appear_s must be >= 0")
        if not self.disappear_s > self.appear_s:
            raise ValueError("disappear_s must be after appear_s")

    def active(self, t: float) -> bool:
        return self.appear_s <= t < self.disappear_s

    def as_cylinder(self) -> Cylinder:
        return Cylinder(center=(self.center[0], self.center[1]), radius=self.radius, height=self.height)

    def as_radar(self) -> Radar:
        return Radar(center=self.center, radius=self.radius)


Ring = tuple[tuple[float, float], ...]


def _ring_area_perimeter(ring: Ring) -> tuple[float, float]:
    xy = np.asarray(ring, dtype=float).reshape(-1, 2)
    nxt = np.roll(xy, -1, axis=0)
    area = 0.5 * abs(float(np.sum(xy[:, 0] * nxt[:, 1] - nxt[:, 0] * xy[:, 1])))
    return area, float(np.linalg.norm(nxt - xy, axis=1).sum())


@dataclass(frozen=True, kw_only=True)
class Prism:
    """Vertical solid prism over a polygon: ``{(x, y) in footprint, zmin <= z <= zmax}``.

    A building footprint with a height (``zmin = 0``) or a height range (an overhang, a
    bridge deck). ``vertices`` is the exterior ring (not closed: the first vertex is not
    repeated), ``holes`` the interior rings (a courtyard). Geometry lives in
    ``planners.prisms``.
    """

    vertices: Ring
    zmax: float
    zmin: float = 0.0
    holes: tuple[Ring, ...] = ()
    name: str = ""

    @property
    def feature_m(self) -> float:
        """Size that sampling must resolve: ``2 area / perimeter`` (the inradius of a
        regular polygon, half the width of a long narrow one)."""
        area, perim = _ring_area_perimeter(self.vertices)
        for h in self.holes:
            area -= _ring_area_perimeter(h)[0]
        return 2.0 * area / perim if perim > 0 else 0.0


@dataclass(frozen=True, kw_only=True)
class NoFlyZone:
    """A no-fly zone: a 2-D polygon with an altitude band ``zmin <= z <= zmax``.

    Unbounded by default (from below the ground to any height). Geometrically it is a
    prism and every query treats it as one (``planners.prisms``); it differs in what it
    means (airspace, not a solid) and so in how messages name it.
    """

    vertices: Ring
    zmin: float = -math.inf
    zmax: float = math.inf
    holes: tuple[Ring, ...] = ()
    name: str = ""

    @property
    def feature_m(self) -> float:
        area, perim = _ring_area_perimeter(self.vertices)
        return 2.0 * area / perim if perim > 0 else 0.0


@dataclass(frozen=True, kw_only=True)
class AltitudeBand:
    """Altitude band [min, max] of the paper's f3.

    Absolute z in the local frame by default; with ``above_ground`` the band is height
    above the terrain under each point (the SPSO benchmark keeps 100-200 m above ground).
    """

    min: float
    max: float
    above_ground: bool = False


@dataclass(frozen=True, kw_only=True)
class CostParams:
    """Parameters of the paper's five-term cost (``planners.cost``).

    The paper ("Cost Function") gives only the weights; every other number is ours:

    weights
        (b1..b5) for length, collision, altitude, smoothness, radar: the paper's
        (0.1, 0.3, 0.3, 0.2, 0.1).
    c_punk
        Collision penalty numerator, metres: f2 = sum c_punk / clearance. 100 m makes a
        waypoint 10 m above ground cost 10 (comparable to 100 m of length at b1 = 0.1)
        and one 100 m above ground cost 1.
    h_punk
        Altitude penalty scale: 1 gives 0.25 per waypoint at the band's edge and 100 per
        waypoint outside the band (the paper's 100 * h_punk).
    lambda_turn, lambda_climb
        Smoothness penalty per squared radian beyond the limit: 100.
    theta_max_deg, phi_max_deg
        Allowed turn angle and climb-angle change per waypoint: 45 and 30 degrees,
        a gentle multicopter mission (PX4 flies through corners of this size without
        stopping at cruise speed).
    omega_radar, radar_buffer_m
        f5 = omega / (d - r) inside the buffer Δs. omega = 100 m, buffer 50 m: a path
        10 m outside the detection sphere costs 10 per waypoint.
    dense
        Evaluate f2 and f5 on densely sampled legs as well as on waypoints (True), or on
        waypoints only as in the paper (False).
    """

    weights: tuple[float, float, float, float, float] = PAPER_WEIGHTS
    c_punk: float = 100.0
    h_punk: float = 1.0
    lambda_turn: float = 100.0
    lambda_climb: float = 100.0
    theta_max_deg: float = 45.0
    phi_max_deg: float = 30.0
    omega_radar: float = 100.0
    radar_buffer_m: float = 50.0
    dense: bool = True

    def __post_init__(self) -> None:
        if len(self.weights) != 5 or any(not math.isfinite(w) or w < 0 for w in self.weights):
            raise ValueError("weights must be five non-negative numbers")
        for name in ("c_punk", "h_punk", "lambda_turn", "lambda_climb", "omega_radar"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")
        if not self.radar_buffer_m > 0:
            raise ValueError("radar_buffer_m must be > 0")


@dataclass(frozen=True, kw_only=True)
class VehicleLimits:
    """Flight envelope of the vehicle; defaults are PX4 multicopter parameter defaults.

    cruise_speed_mps   MPC_XY_CRUISE = 5 m/s
    max_speed_mps      MPC_XY_VEL_MAX = 12 m/s
    max_accel_mps2     MPC_ACC_HOR = 3 m/s^2
    max_jerk_mps3      MPC_JERK_AUTO = 4 m/s^3
    climb_rate_mps     MPC_Z_VEL_MAX_UP = 3 m/s
    descent_rate_mps   MPC_Z_VEL_MAX_DN = 1.5 m/s
    turn_rate_dps      MPC_YAWRAUTO_MAX = 45 deg/s
    max_tilt_deg       MPC_TILTMAX_AIR = 45 deg
    acceptance_radius_m  NAV_ACC_RAD-like waypoint acceptance, 2 m
    mass_kg            a 1.5 kg quadrotor
    """

    cruise_speed_mps: float = 5.0
    max_speed_mps: float = 12.0
    max_accel_mps2: float = 3.0
    max_jerk_mps3: float = 4.0
    climb_rate_mps: float = 3.0
    descent_rate_mps: float = 1.5
    turn_rate_dps: float = 45.0
    max_tilt_deg: float = 45.0
    acceptance_radius_m: float = 2.0
    mass_kg: float = 1.5

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a positive finite number")
        if self.cruise_speed_mps > self.max_speed_mps:
            raise ValueError("cruise_speed_mps must not exceed max_speed_mps")


@dataclass(frozen=True, kw_only=True, eq=False)
class Scenario:
    """One planning problem (local ENU metres)."""

    name: str
    kind: str  # "terrain" | "obstacles"
    bounds: Bounds
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    home: Home
    description: str = ""
    terrain: Terrain | None = None
    obstacles: tuple[Cylinder, ...] = ()
    radars: tuple[Radar, ...] = ()
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    timed_zones: tuple[TimedZone, ...] = ()  # the world's future: planners ignore them
    prisms: tuple[Prism, ...] = ()
    no_fly_zones: tuple[NoFlyZone, ...] = ()
    altitude: AltitudeBand | None = None
    cost: CostParams = field(default_factory=CostParams)
    vehicle: VehicleLimits = field(default_factory=VehicleLimits)
    source: str | None = None  # file it came from, for messages only
    #: the document's ``[fleet]`` table as checked (issue 23; ``missions.fleetfile`` reads
    #: it): carried so that the scenario written back keeps it; planners ignore it
    fleet: Mapping[str, Any] | None = None

    # -- cached array views for vectorized geometry ---------------------------------
    @cached_property
    def start_array(self) -> FloatArray:
        return np.array(self.start, dtype=float)

    @cached_property
    def goal_array(self) -> FloatArray:
        return np.array(self.goal, dtype=float)

    @cached_property
    def cylinder_arrays(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(centers (n, 2), radii (n,), heights (n,))."""
        if not self.obstacles:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
        c = np.array([o.center for o in self.obstacles], dtype=float)
        r = np.array([o.radius for o in self.obstacles], dtype=float)
        h = np.array([o.height for o in self.obstacles], dtype=float)
        return c, r, h

    @cached_property
    def radar_arrays(self) -> tuple[FloatArray, FloatArray]:
        """(centers (m, 3), radii (m,))."""
        if not self.radars:
            return np.zeros((0, 3)), np.zeros(0)
        return (np.array([r.center for r in self.radars], dtype=float),
                np.array([r.radius for r in self.radars], dtype=float))

    def moving_positions(self, t: ArrayLike) -> FloatArray:
        """Centres of the moving obstacles at times ``t``: shape ``t.shape + (k, 3)``."""
        t = np.asarray(t, dtype=float)[..., None]
        if not self.moving_obstacles:
            return np.zeros(t.shape[:-1] + (0, 3))
        mo = self.moving_obstacles
        c = np.array([m.center for m in mo], dtype=float)
        ab = np.array([m.semi_axes for m in mo], dtype=float)
        w = 2 * np.pi / np.array([m.period_s for m in mo])
        wz = 2 * np.pi / np.array([m.vertical_period_s for m in mo])
        ph = np.array([m.phase for m in mo])
        phz = np.array([m.phase_z for m in mo])
        az = np.array([m.vertical_amplitude for m in mo])
        x = c[:, 0] + ab[:, 0] * np.cos(w * t + ph)
        y = c[:, 1] + ab[:, 1] * np.sin(w * t + ph)
        z = c[:, 2] + az * np.sin(wz * t + phz)
        return np.stack([x, y, z], axis=-1)

    @cached_property
    def moving_radii(self) -> FloatArray:
        return np.array([m.radius for m in self.moving_obstacles], dtype=float)

    def with_zones(self, zones: tuple[TimedZone, ...] | None = None, *,
                   moving: bool = True) -> Scenario:
        """This scenario with ``zones`` (default: every timed zone) as static cylinders
        and radars, no timed zones left, and (``moving=False``) no moving obstacles."""
        zs = self.timed_zones if zones is None else zones
        return replace(
            self, obstacles=self.obstacles + tuple(z.as_cylinder() for z in zs if z.kind == "cylinder"),
            radars=self.radars + tuple(z.as_radar() for z in zs if z.kind == "radar"),
            timed_zones=(), moving_obstacles=self.moving_obstacles if moving else ())

    def terrain_height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Ground height at (x, y); flat ground z = 0 when there is no terrain."""
        if self.terrain is None:
            return np.zeros(np.broadcast_shapes(np.shape(x), np.shape(y)))
        return self.terrain.height(x, y)

    @cached_property
    def min_feature(self) -> float:
        """Smallest horizontal feature size (m): the densest sampling must resolve it."""
        sizes = [np.inf]
        if self.terrain is not None:
            sizes.append(self.terrain.min_feature)
        sizes += [o.radius for o in self.obstacles]
        sizes += [r.radius for r in self.radars]
        sizes += [m.radius for m in self.moving_obstacles]
        sizes += [z.feature_m for z in self.prisms if z.feature_m > 0]
        sizes += [z.feature_m for z in self.no_fly_zones if z.feature_m > 0]
        return float(min(sizes))


__all__ = [
    "AltitudeBand", "Bounds", "CostParams", "Cylinder", "GridTerrain", "Home",
    "MovingObstacle", "NoFlyZone", "PAPER_WEIGHTS", "Peak", "PeakTerrain", "Prism", "Radar", "RasterTerrain", "Scenario",
    "TimedZone", "VehicleLimits",
]
