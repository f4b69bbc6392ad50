"""What the ground station knows of the world: only what it received (issue 21).

:class:`Knowledge` folds MAVLink messages, one at a time, into tracks and zones; it is
fed by the link (``Connection.handler``) and never sees a scenario's future. Socket-free
and clock-free: every call passes the wall time (``time.monotonic()``) of reception.

* ``ADSB_VEHICLE`` -> :class:`Track` (ENU position, velocity from heading and speeds).
* ``STATUSTEXT`` zone lines -> :class:`KnownZone` (the feed of
  :mod:`sitl.emulator.world`: ``zone <id> on cyl|radar <lat> <lon> <alt> <r>``,
  ``zone <id> off``).
* ``GLOBAL_POSITION_INT`` / ``SYSTEM_TIME`` -> the vehicle's clock (``time_boot_ms``).

Times of the world are the *vehicle's* simulated or real seconds, estimated from its boot
clock (:meth:`Knowledge.sim_now`): an emulator at speed-up K moves everything K times
faster than the wall clock, and the boot clock runs with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from missions.convert import geodetic_to_enu
from planners.scenario import Home, TimedZone

FloatArray = NDArray[np.float64]


#: Prediction models of a track (:attr:`Knowledge.prediction`, ``ReplanParams.prediction``)
PREDICTIONS = ("ctrv", "cv")
#: Reports a course's turn rate is fitted over (vehicle seconds): 1 s, five ADS-B reports
#: at 5 Hz; longer windows smear an ellipse's changing curvature (the turn rate of Env 4's
#: obstacles changes 3-fold around their ellipses).
TURN_WINDOW_S = 1.0
#: Reports kept per track (vehicle seconds): 60 s, a few of Env 4's 10-15 s vertical periods.
HISTORY_S = 60.0
#: Fastest turn rate believed (rad/s): a standard-rate turn is 0.05 rad/s, a multicopter's
#: tightest at 3 m/s about 1 rad/s; a fit beyond that is noise.
MAX_TURN_RATE_RPS = 1.0


@dataclass(frozen=True, kw_only=True)
class Track:
    """One ADS-B target: where it was, how it moved, when that was (vehicle clock).

    ``model`` ``"ctrv"`` (the default) predicts with the constant turn rate and velocity
    model (CTRV): horizontal speed and turn rate ``turn_rate_rps`` (fitted to the last
    reports' courses by :class:`Knowledge`) held constant, so the target moves on a circle
    of radius ``|v| / omega``; ``"cv"`` on a straight line (constant velocity). Vertically
    both extrapolate the climb rate linearly, clipped to ``z_bounds``: the altitudes the
    track was seen in, once it has been seen turning back both from a climb and from a
    descent (an oscillating target stays in its envelope; a climbing one is not clipped).

    References
    ----------
    R. Schubert, E. Richter, G. Wanielik, "Comparison and evaluation of advanced motion
    models for vehicle tracking", Proc. 11th Int. Conf. on Information Fusion, 2008 (CTRV,
    eq. for the constant-turn state transition); X. R. Li, V. P. Jilkov, "Survey of
    maneuvering target tracking. Part I: dynamic models", IEEE Trans. AES 39(4), 2003
    (coordinated turn, section V).
    """

    icao: int
    callsign: str
    pos: FloatArray  # (3,) local ENU m
    vel: FloatArray  # (3,) m/s
    sim_s: float  # vehicle clock at reception
    wall_s: float
    turn_rate_rps: float = 0.0  # course rate, counter-clockwise positive (ENU)
    z_bounds: tuple[float, float] = (-math.inf, math.inf)
    model: str = "ctrv"

    def predict(self, sim_s: float | FloatArray) -> FloatArray:
        """Position at vehicle time(s) ``sim_s``: shape ``shape(sim_s) + (3,)``."""
        dt = np.asarray(sim_s, dtype=float) - self.sim_s
        w = self.turn_rate_rps if self.model == "ctrv" else 0.0
        vx, vy, vz = (float(v) for v in self.vel)
        if abs(w) < 1e-4:  # the circle's limit: a straight line
            dx, dy = vx * dt, vy * dt
        else:
            # CTRV (Schubert et al. 2008): course phi(t) = phi0 + w t at constant speed,
            # x = x0 + v / w (sin(phi0 + w t) - sin phi0), y = y0 + v / w (cos phi0 - cos(phi0 + w t));
            # with (vx, vy) = v (cos phi0, sin phi0) this is the rotation of the velocity
            s, c = np.sin(w * dt), np.cos(w * dt)
            dx = (vx * s - vy * (1.0 - c)) / w
            dy = (vy * s + vx * (1.0 - c)) / w
        z = np.clip(self.pos[2] + vz * dt, self.z_bounds[0], self.z_bounds[1])
        return np.stack([self.pos[0] + dx, self.pos[1] + dy, z], axis=-1)


@dataclass(frozen=True, kw_only=True)
class KnownZone:
    ident: int
    zone: TimedZone
    sim_s: float  # vehicle clock when first heard
    wall_s: float


@dataclass(frozen=True)
class Learned:
    """The first reception of something (a new track, a zone on or off)."""

    wall_s: float
    sim_s: float
    what: str  # "traffic" | "zone on" | "zone off"
    ident: int


def parse_zone(text: str, home: Home) -> tuple[int, TimedZone | None] | None:
    """A zone line as (id, zone) or (id, None) for ``off``; None if it is no zone line."""
    parts = text.split()
    if len(parts) < 3 or parts[0] != "zone":
        return None
    try:
        ident = int(parts[1])
        if parts[2] == "off" and len(parts) == 3:
            return ident, None
        if parts[2] != "on" or len(parts) != 8 or parts[3] not in ("cyl", "radar"):
            return None
        lat, lon, alt, r = (float(p) for p in parts[4:8])
    except ValueError:
        return None
    if not all(math.isfinite(v) for v in (lat, lon, alt, r)) or r <= 0:
        return None
    e, n, u = (float(c) for c in np.asarray(geodetic_to_enu(home, lat, lon, alt)).reshape(3))
    try:
        if parts[3] == "cyl":
            return ident, TimedZone(kind="cylinder", center=(e, n, 0.0), radius=r, height=alt - home.alt)
        return ident, TimedZone(kind="radar", center=(e, n, u), radius=r)
    except ValueError:  # a cylinder whose top is below the datum
        return None


@dataclass
class Knowledge:
    """Tracks, zones and the vehicle's clock, from received messages only.

    ``prediction``: the tracks' motion model (:data:`PREDICTIONS`; :class:`Track`).
    """

    home: Home
    prediction: str = "ctrv"
    tracks: dict[int, Track] = field(default_factory=dict)
    zones: dict[int, KnownZone] = field(default_factory=dict)
    learned: list[Learned] = field(default_factory=list)
    #: bumped whenever a zone appears or goes, or a track is new (replan triggers)
    version: int = 0
    _boot_s: float = math.nan
    _boot_wall: float = math.nan
    _rate: float = 1.0
    #: per track, the reports of the last HISTORY_S: rows (sim_s, course rad, z m, climb m/s)
    _history: dict[int, list[tuple[float, float, float, float]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {', '.join(PREDICTIONS)}, got {self.prediction!r}")

    # -- the vehicle's clock ----------------------------------------------------------
    def clock(self, boot_ms: int, wall_s: float) -> None:
        b = boot_ms / 1000.0
        if math.isfinite(self._boot_s) and wall_s - self._boot_wall > 0.05 and b >= self._boot_s:
            rate = (b - self._boot_s) / (wall_s - self._boot_wall)
            self._rate = 0.7 * self._rate + 0.3 * rate if self._rate else rate
        if not math.isfinite(self._boot_s) or b >= self._boot_s:
            self._boot_s, self._boot_wall = b, wall_s

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second (the emulator's speed-up; 1 for a real vehicle)."""
        return max(self._rate, 1e-3)

    def sim_now(self, wall_s: float) -> float:
        """The vehicle's clock now (its last boot time plus the wall time since, scaled)."""
        if not math.isfinite(self._boot_s):
            return 0.0
        return self._boot_s + (wall_s - self._boot_wall) * self.rate

    # -- messages ---------------------------------------------------------------------
    def update(self, msg: Any, wall_s: float) -> str | None:
        """Fold one message; returns ``traffic``, ``zone on``/``zone off`` when new."""
        t = msg.get_type()
        if t in ("GLOBAL_POSITION_INT", "SYSTEM_TIME"):
            self.clock(int(msg.time_boot_ms), wall_s)
            return None
        if t == "ADSB_VEHICLE":
            return self._adsb(msg, wall_s)
        if t == "STATUSTEXT":
            text = msg.text.decode("utf-8", "replace") if isinstance(msg.text, bytes) else str(msg.text)
            got = parse_zone(text.rstrip("\x00"), self.home)
            if got is None:
                return None
            return self._zone(got[0], got[1], wall_s)
        return None

    def _adsb(self, m: Any, wall_s: float) -> str | None:
        lat, lon, alt = m.lat / 1e7, m.lon / 1e7, m.altitude / 1000.0
        pos = np.asarray(geodetic_to_enu(self.home, lat, lon, alt), dtype=float).reshape(3)
        hdg = math.radians(m.heading / 100.0)
        v_h = m.hor_velocity / 100.0
        vel = np.array([v_h * math.sin(hdg), v_h * math.cos(hdg), m.ver_velocity / 100.0])
        sim = self.sim_now(wall_s)
        cs = m.callsign.decode("ascii", "replace") if isinstance(m.callsign, bytes) else str(m.callsign)
        new = m.ICAO_address not in self.tracks
        turn, zb = self._fit(int(m.ICAO_address), sim, pos, vel)
        self.tracks[m.ICAO_address] = Track(icao=int(m.ICAO_address), callsign=cs.rstrip("\x00"),
                                            pos=pos, vel=vel, sim_s=sim, wall_s=wall_s, turn_rate_rps=turn,
                                            z_bounds=zb, model=self.prediction)
        if new:
            self.learned.append(Learned(wall_s, sim, "traffic", int(m.ICAO_address)))
            self.version += 1
            return "traffic"
        return None

    def _fit(self, icao: int, sim: float, pos: FloatArray, vel: FloatArray) -> tuple[float, tuple[float, float]]:
        """The track's turn rate (least-squares slope of its unwrapped course over the last
        TURN_WINDOW_S, at least its last three reports) and its vertical envelope."""
        h = self._history.setdefault(icao, [])
        if h and sim < h[-1][0]:  # the clock went back (a new boot): start over
            h.clear()
        h.append((sim, math.atan2(float(vel[1]), float(vel[0])), float(pos[2]), float(vel[2])))
        while h and h[0][0] < sim - HISTORY_S:
            h.pop(0)
        a = np.asarray(h, dtype=float)
        turn = 0.0
        recent = a[a[:, 0] >= sim - TURN_WINDOW_S - 1e-9]
        if len(recent) < 3:
            recent = a[-3:]
        if len(recent) >= 2 and float(np.hypot(vel[0], vel[1])) > 0.5 and np.ptp(recent[:, 0]) > 1e-6:
            t = recent[:, 0] - recent[-1, 0]
            phi = np.unwrap(recent[:, 1])
            turn = float(np.clip(np.polyfit(t, phi, 1)[0], -MAX_TURN_RATE_RPS, MAX_TURN_RATE_RPS))
        # the vertical envelope, once the track turned back from a climb and from a descent
        sgn = np.sign(np.where(np.abs(a[:, 3]) < 0.05, 0.0, a[:, 3]))
        sgn = sgn[sgn != 0]
        turns = sgn[1:] - sgn[:-1]
        if (turns < 0).any() and (turns > 0).any():
            return turn, (float(a[:, 2].min()), float(a[:, 2].max()))
        return turn, (-math.inf, math.inf)

    def _zone(self, ident: int, zone: TimedZone | None, wall_s: float) -> str | None:
        sim = self.sim_now(wall_s)
        if zone is None:
            if self.zones.pop(ident, None) is None:
                return None
            self.learned.append(Learned(wall_s, sim, "zone off", ident))
            self.version += 1
            return "zone off"
        if ident in self.zones:
            return None
        self.zones[ident] = KnownZone(ident=ident, zone=zone, sim_s=sim, wall_s=wall_s)
        self.learned.append(Learned(wall_s, sim, "zone on", ident))
        self.version += 1
        return "zone on"

    def forget_stale(self, wall_s: float, max_age_s: float) -> None:
        """Drop tracks not heard for ``max_age_s`` wall seconds (out of receiver range)."""
        for k in [k for k, tr in self.tracks.items() if wall_s - tr.wall_s > max_age_s]:
            del self.tracks[k]
            self._history.pop(k, None)  # a target heard again later starts a new fit
            self._history.pop(k, None)
