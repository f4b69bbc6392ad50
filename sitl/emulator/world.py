"""The world around the emulated vehicle: moving obstacles, pop-up zones, collisions.

The emulator owns the truth (issue 21). :class:`World` runs on the emulator's simulated
time: it moves the scenario's moving obstacles, switches its timed zones
(:class:`planners.scenario.TimedZone`) on and off at their times, and after every
simulation step measures the vehicle's clearance to everything solid, counting
collisions and clearance violations. What a ground station may learn it publishes on
the link, as a vehicle with a traffic receiver and a threat feed would:

Moving obstacles: ``ADSB_VEHICLE``
    One message per obstacle at ``traffic_hz`` (wall clock), filled as an ADS-B
    receiver (PX4's ``ADSB_VEHICLE`` forwarding, a uAvionix pingRX) fills it: ICAO
    address ``0xA00001 + i``, callsign ``OBST<i+1>``, WGS84 position (degE7), geometric
    altitude AMSL (mm, ``ADSB_ALTITUDE_TYPE_GEOMETRIC``), heading (cdeg, clockwise from
    north, of the horizontal velocity), horizontal and vertical speed (cm/s, up
    positive), emitter type UAV, ``tslc`` 0, the VALID_COORDS / ALTITUDE / HEADING /
    VELOCITY / CALLSIGN flags. ADS-B carries no size; a ground station assumes one.

Pop-up zones: ``STATUSTEXT`` lines (severity NOTICE), our documented feed
    MAVLink has no message for a no-fly volume, and the mission protocol's fence has
    no height or sphere; a STATUSTEXT reaches every ground station (QGC shows it to
    the operator) and fits one zone in its 50 characters::

        zone <id> on cyl <lat> <lon> <top_amsl_m> <radius_m>
        zone <id> on radar <lat> <lon> <centre_amsl_m> <radius_m>
        zone <id> off

    ``id`` is the zone's index in the scenario's ``timed_zones`` plus one; latitude and
    longitude have 6 decimals (0.11 m), altitudes and radii 1 decimal, the radius
    rounded up so the announced zone contains the true one. A zone's line is sent the
    moment it appears and repeated every ``zone_repeat_s`` (wall clock) while active (a
    ground station that connects late or loses a datagram still learns it); ``off`` is
    sent three times.

Collisions and violations
    The vehicle is a point; its *clearance* is its distance to the nearest solid (a
    static or pop-up cylinder, a moving sphere). A *collision* is a clearance <= 0, a
    *violation* a clearance below ``clearance_m`` or a position inside a radar's
    detection sphere. Each counts once per entry (not per step), while armed and off
    the ground, and each is announced by a CRITICAL STATUSTEXT. Touching the terrain
    while flying is a collision too (``terrain_contact``: armed, not landing, away from
    the launch point; the vehicle tells, :attr:`sitl.emulator.flight.Vehicle.terrain_contact`):
    the flight model stops a vehicle at the ground, where a real one would have crashed.
    ``EmulatorStatus`` exposes the counts (tests and the benchmark read them there).

Clock: the world's time is simulated seconds since the vehicle first armed (the
``MovingObstacle`` convention: time since the vehicle leaves the start); before that
everything stands at time 0. In a fleet emulator (``sitl.emulator.fleet``) every vehicle's
world runs on the fleet's one clock instead, started when the first vehicle arms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.convert import enu_to_geodetic
from missions.mavlink import deg_to_e7
from planners.scenario import Home, Scenario, TimedZone

FloatArray = NDArray[np.float64]
_ENC = mav.MAVLink(None)
_ADSB_FLAGS = (mav.ADSB_FLAGS_VALID_COORDS | mav.ADSB_FLAGS_VALID_ALTITUDE | mav.ADSB_FLAGS_VALID_HEADING
               | mav.ADSB_FLAGS_VALID_VELOCITY | mav.ADSB_FLAGS_VALID_CALLSIGN)
ICAO_BASE = 0xA00001
_OFF_REPEATS = 3
_AIRBORNE_M = 0.5  # below this height above the launch point nothing is counted


@dataclass(frozen=True, kw_only=True)
class WorldParams:
    """How the world is published and judged.

    clearance_m     a clearance below this is a violation: 1 m, a 0.5 m quadrotor's
                    half-span plus 0.5 m of position error
    traffic_hz      ADSB_VEHICLE rate per obstacle, wall clock: 5 Hz (receivers forward
                    each aircraft at 1-5 Hz; the top of that range, as our emulator runs
                    faster than real time)
    zone_repeat_s   a zone's announcement is repeated this often, wall clock: 2 s
    """

    clearance_m: float = 1.0
    traffic_hz: float = 5.0
    zone_repeat_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("clearance_m", "traffic_hz", "zone_repeat_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number")


@dataclass(frozen=True)
class Published:
    """One publication of the world: ``what`` is ``traffic``, ``zone on`` or ``zone off``."""

    wall_s: float  # time.monotonic() when handed to the link
    world_s: float
    what: str
    ident: int  # ICAO address or zone id


@dataclass
class Incident:
    """A collision or violation the world saw."""

    kind: str  # "collision" | "violation"
    world_s: float
    position: tuple[float, float, float]
    what: str


def zone_text(ident: int, zone: TimedZone, datum: Home) -> str:
    """The STATUSTEXT announcing an active zone (at most 50 characters)."""
    lat, lon, _ = (float(c) for c in enu_to_geodetic(datum, np.array(zone.center, dtype=float)))
    r = math.ceil(zone.radius * 10 - 1e-9) / 10
    if zone.kind == "cylinder":
        text = f"zone {ident} on cyl {lat:.6f} {lon:.6f} {datum.alt + zone.height:.1f} {r:.1f}"
    else:
        text = f"zone {ident} on radar {lat:.6f} {lon:.6f} {datum.alt + zone.center[2]:.1f} {r:.1f}"
    if len(text) > 50:
        raise ValueError(f"zone {ident}: its announcement is longer than a STATUSTEXT: {text!r}")
    return text


@dataclass
class _ZoneFeed:
    active: bool = False
    next_wall: float = -math.inf
    offs_left: int = 0


class World:
    """Truth of one scenario around one vehicle (see the module docstring)."""

    def __init__(self, scenario: Scenario, datum: Home, params: WorldParams | None = None) -> None:
        self.scenario = scenario
        self.datum = datum
        self.params = params or WorldParams()
        self.t = 0.0
        self.started = False
        self.collisions = 0
        self.violations = 0
        self.min_clearance_m = math.inf
        self.odometer_m = 0.0
        self.incidents: list[Incident] = []
        self.log: list[Published] = []
        self._in_collision = False
        self._in_violation = False
        self._on_terrain = False
        self._last_pos: FloatArray | None = None
        self._last_move: FloatArray | None = None
        self._change_index = -1
        self._texts: list[tuple[int, str]] = []
        self._feeds = [_ZoneFeed() for _ in scenario.timed_zones]
        self._next_traffic = -math.inf
        zs = scenario.timed_zones
        self._appear = np.array([z.appear_s for z in zs], dtype=float)
        self._disappear = np.array([z.disappear_s for z in zs], dtype=float)
        self._active_key = b"?"
        self._solids()
        mo = scenario.moving_obstacles
        self._mc = np.array([m.center for m in mo], dtype=float).reshape(-1, 3)
        self._mab = np.array([m.semi_axes for m in mo], dtype=float).reshape(-1, 2)
        self._mw = np.array([2 * math.pi / m.period_s for m in mo], dtype=float)
        self._mwz = np.array([2 * math.pi / m.vertical_period_s for m in mo], dtype=float)
        self._mph = np.array([m.phase for m in mo], dtype=float)
        self._mphz = np.array([m.phase_z for m in mo], dtype=float)
        self._maz = np.array([m.vertical_amplitude for m in mo], dtype=float)
        self._mr = np.array([m.radius for m in mo], dtype=float)
        # fastest an obstacle centre moves (bounds its approach between two judgements)
        self._v_obst = float(np.max(np.hypot(np.hypot(self._mab[:, 0], self._mab[:, 1]) * self._mw,
                                             self._maz * self._mwz))) if len(mo) else 0.0
        self._budget = -1.0  # metres the vehicle may still move before it must be judged again
        changes = np.concatenate([self._appear, self._disappear[np.isfinite(self._disappear)]])
        self._changes = np.sort(changes)

    def _solids(self) -> None:
        """The cylinder and radar arrays of the static obstacles plus the active zones
        (rebuilt only when the set of active zones changes)."""
        active = (self._appear <= self.t) & (self.t < self._disappear)
        key = active.tobytes()
        if key == self._active_key:
            return
        self._active_key = key
        c, r, h = self.scenario.cylinder_arrays
        rc, rr = self.scenario.radar_arrays
        on = [z for z, a in zip(self.scenario.timed_zones, active, strict=True) if a]
        cz = [z for z in on if z.kind == "cylinder"]
        rz = [z for z in on if z.kind == "radar"]
        self._cyl = (np.vstack([c, np.array([z.center[:2] for z in cz], dtype=float).reshape(-1, 2)]),
                     np.concatenate([r, [z.radius for z in cz]]), np.concatenate([h, [z.height for z in cz]]))
        self._radars = (np.vstack([rc, np.array([z.center for z in rz], dtype=float).reshape(-1, 3)]),
                        np.concatenate([rr, [z.radius for z in rz]]))

    # -- truth -----------------------------------------------------------------------
    def active_zones(self) -> list[tuple[int, TimedZone]]:
        """(id, zone) of every zone active now (ids from 1)."""
        return [(i + 1, z) for i, z in enumerate(self.scenario.timed_zones) if z.active(self.t)]

    def moving_state(self, t: float | None = None) -> tuple[FloatArray, FloatArray]:
        """Centres (k, 3) and velocities (k, 3) of the moving obstacles at world time ``t``
        (the motion of :class:`planners.scenario.MovingObstacle` and its derivative)."""
        t = self.t if t is None else t
        a, b = self._mab[:, 0], self._mab[:, 1]
        th, thz = self._mw * t + self._mph, self._mwz * t + self._mphz
        pos = self._mc + np.stack([a * np.cos(th), b * np.sin(th), self._maz * np.sin(thz)], axis=-1)
        vel = np.stack([-a * self._mw * np.sin(th), b * self._mw * np.cos(th),
                        self._maz * self._mwz * np.cos(thz)], axis=-1)
        return pos, vel

    def clearances(self, pos: FloatArray) -> tuple[float, float]:
        """(clearance to the nearest solid, signed distance to the nearest radar sphere)."""
        self._solids()
        solid = math.inf
        c, r, h = self._cyl
        x, y, z = float(pos[0]), float(pos[1]), float(pos[2])
        if len(r):
            dh = np.hypot(c[:, 0] - x, c[:, 1] - y) - r
            dz = z - h
            d = np.where(dz <= 0, dh, np.hypot(np.maximum(dh, 0.0), dz))
            solid = float(d.min())
        if len(self._mr):
            t = self.t
            th, thz = self._mw * t + self._mph, self._mwz * t + self._mphz
            mx = self._mc[:, 0] + self._mab[:, 0] * np.cos(th) - x
            my = self._mc[:, 1] + self._mab[:, 1] * np.sin(th) - y
            mz = self._mc[:, 2] + self._maz * np.sin(thz) - z
            solid = min(solid, float((np.sqrt(mx * mx + my * my + mz * mz) - self._mr).min()))
        if self.scenario.prisms or self.scenario.no_fly_zones:  # buildings and no-fly zones
            from planners.prisms import prism_clearance

            solid = min(solid, float(prism_clearance(self.scenario, np.array([x, y, z]))))
        rc, rr = self._radars
        if not len(rr):
            return solid, math.inf
        d = np.sqrt((rc[:, 0] - x) ** 2 + (rc[:, 1] - y) ** 2 + (rc[:, 2] - z) ** 2) - rr
        return solid, float(d.min())

    def step(self, dt: float, pos: FloatArray, *, armed: bool, height_m: float,
             terrain_contact: bool = False) -> None:
        """Advance the world by ``dt`` (after the vehicle's step) and judge ``pos``;
        ``terrain_contact``: the vehicle touches the ground while flying (a collision)."""
        if armed and not self.started:
            self.started = True
        if self.started:
            self.t += dt
        if self._last_pos is not None and armed:
            self.odometer_m += float(np.linalg.norm(pos - self._last_pos))
        self._last_pos = np.array(pos, dtype=float)
        touching = armed and terrain_contact
        if touching and not self._on_terrain:
            where = (float(pos[0]), float(pos[1]), float(pos[2]))
            self.collisions += 1
            self.min_clearance_m = min(self.min_clearance_m, 0.0)
            self.incidents.append(Incident("collision", self.t, where, "terrain"))
            self._texts.append((mav.MAV_SEVERITY_CRITICAL,
                                f"terrain collision at E{where[0]:.0f} N{where[1]:.0f} U{where[2]:.0f}"))
        self._on_terrain = touching
        if not (armed and height_m > _AIRBORNE_M):
            self._in_collision = self._in_violation = False
            return
        # Skip the judgement while nothing can have come within the clearance: the
        # distance to everything shrinks by at most the vehicle's and the fastest
        # obstacle's motion per step; a zone switching on or off ends the skip.
        step = (float(np.linalg.norm(pos - self._last_move)) if self._last_move is not None else 0.0)
        self._last_move = np.array(pos, dtype=float)
        self._budget -= step + self._v_obst * dt
        k = int(np.searchsorted(self._changes, self.t, side="right"))
        if k != self._change_index:
            self._change_index, self._budget = k, -1.0
        if self._budget > 0 and not (self._in_collision or self._in_violation):
            return
        solid, radar = self.clearances(pos)
        self._budget = min(solid - self.params.clearance_m, radar) - 1e-6
        self.min_clearance_m = min(self.min_clearance_m, solid)
        hit = solid <= 0.0
        close = not hit and (solid < self.params.clearance_m or radar < 0.0)
        where = (float(pos[0]), float(pos[1]), float(pos[2]))
        if hit and not self._in_collision:
            self.collisions += 1
            self.incidents.append(Incident("collision", self.t, where, "solid"))
            self._texts.append((mav.MAV_SEVERITY_CRITICAL,
                                f"collision at E{where[0]:.0f} N{where[1]:.0f} U{where[2]:.0f}"))
        if close and not self._in_violation:
            self.violations += 1
            what = "radar" if radar < 0 else f"clearance {solid:.1f} m"
            self.incidents.append(Incident("violation", self.t, where, what))
            self._texts.append((mav.MAV_SEVERITY_CRITICAL, f"clearance violation: {what}"))
        self._in_collision, self._in_violation = hit, close

    # -- publication -----------------------------------------------------------------
    def due(self, now: float) -> list[mav.MAVLink_message]:
        """Messages to broadcast now (``now``: time.monotonic())."""
        out: list[mav.MAVLink_message] = []
        for severity, text in self._texts:
            out.append(_ENC.statustext_encode(severity, text.encode()[:50]))
        self._texts.clear()
        for i, (zone, feed) in enumerate(zip(self.scenario.timed_zones, self._feeds, strict=True)):
            on = zone.active(self.t)
            if on and (not feed.active or now >= feed.next_wall):
                out.append(_ENC.statustext_encode(mav.MAV_SEVERITY_NOTICE,
                                                  zone_text(i + 1, zone, self.datum).encode()))
                if not feed.active:
                    self.log.append(Published(now, self.t, "zone on", i + 1))
                feed.active, feed.next_wall, feed.offs_left = True, now + self.params.zone_repeat_s, _OFF_REPEATS
            elif not on and feed.active:
                feed.active = False
                self.log.append(Published(now, self.t, "zone off", i + 1))
            if not feed.active and feed.offs_left > 0 and now >= feed.next_wall:
                out.append(_ENC.statustext_encode(mav.MAV_SEVERITY_NOTICE, f"zone {i + 1} off".encode()))
                feed.offs_left -= 1
                feed.next_wall = now + self.params.zone_repeat_s / 4
        if self.scenario.moving_obstacles and now >= self._next_traffic:
            self._next_traffic = max(self._next_traffic + 1.0 / self.params.traffic_hz, now)
            out += self.traffic(now)
        return out

    def traffic(self, now: float) -> list[mav.MAVLink_message]:
        """ADSB_VEHICLE of every moving obstacle now."""
        pos, vel = self.moving_state()
        lat, lon, alt = enu_to_geodetic(self.datum, pos)
        lat, lon, alt = np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)
        out = []
        for i in range(len(pos)):
            ve, vn, vu = (float(v) for v in vel[i])
            heading = int(round(math.degrees(math.atan2(ve, vn)) * 100)) % 36000
            icao = ICAO_BASE + i
            out.append(_ENC.adsb_vehicle_encode(
                icao, deg_to_e7(float(lat[i])), deg_to_e7(float(lon[i])), mav.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                int(round(float(alt[i]) * 1000)), heading, int(round(math.hypot(ve, vn) * 100)),
                int(round(vu * 100)), f"OBST{i + 1}".encode(), mav.ADSB_EMITTER_TYPE_UAV, 0, _ADSB_FLAGS, 0))
            self.log.append(Published(now, self.t, "traffic", icao))
        return out


@dataclass(frozen=True)
class WorldCounts:
    """What the world saw, for :class:`~sitl.emulator.emulator.EmulatorStatus`."""

    collisions: int = 0
    violations: int = 0
    world_s: float = 0.0
    min_clearance_m: float = math.inf
    odometer_m: float = 0.0
    incidents: tuple[Incident, ...] = field(default=())


def counts(world: World | None) -> WorldCounts:
    if world is None:
        return WorldCounts()
    return WorldCounts(collisions=world.collisions, violations=world.violations, world_s=world.t,
                       min_clearance_m=world.min_clearance_m, odometer_m=world.odometer_m,
                       incidents=tuple(world.incidents))
