"""Conflicts of the remaining route with what is known (pure functions, no sockets).

The remaining route (the vehicle's position, then the mission's position items from the
current one on) is timed at the vehicle's speeds: each leg takes the longer of its
horizontal length at cruise speed and its climb or descent at the climb / descent rate
(as :func:`groundstation.pipeline.checks.estimate_flight_s`). Samples every
``spacing_m`` along it are tested against

* every known zone, inflated by ``margin_m``: a cylinder below its top plus the margin,
  a radar sphere; along the whole route (a zone stands where it was announced, so its
  conflict is certain however far ahead: acted on when it is learned);
* every track, up to the horizon, predicted to the time the vehicle gets there
  (:meth:`groundstation.replan.knowledge.Track.predict`: constant turn rate and
  velocity, CTRV, by default; ``prediction="cv"`` for straight lines), within
  ``traffic_radius_m + margin_m`` of where the track may be then (:func:`track_separation`):
  a set that grows with ``age``, how far the prediction reaches beyond the track's last
  report, because a moving obstacle that changes its turn (Env 4's ellipses) leaves the
  predicted circle, more the further ahead one looks.

**The traffic margin is a cylinder** (``traffic_margin="cylinder"``, the default): where
the track may be is a vertical cylinder about the prediction, of radius
``margin_accel_mps2 * age**2 / 2`` and spanning the altitudes between the track's present
one and its predicted one (both clipped to its envelope) grown by ``margin_growth_mps *
age``; the vehicle must keep ``traffic_radius_m + margin_m`` from that cylinder. Horizontal
and vertical are apart because their errors are unlike: CTRV's horizontal error comes from
the turn rate's change and grows with the square of the time ahead (Env 4: 95th percentile
0.5, 2.0, 4.6, 8.4, 13.1, 18.3 m at 2, 4, 6, 8, 10, 12 s, 0.13 t^2), the vertical from the
climb's reversals and grows about linearly until it meets the bobbing's envelope (2.4, 6.8,
9.8, 11.3 m at 2-8 s, then at most 12 m). Separate horizontal and vertical thresholds are
how detect-and-avoid logics draw well clear (DAIDALUS's DTHR and ZTHR; Muñoz et al. 2015);
a quadratic horizontal bound is the reachable set of a target with a bounded unknown
acceleration. ``traffic_margin="sphere"`` is the rule before it: a sphere of radius
``traffic_radius_m + margin_m + margin_growth_mps * age`` about the prediction, whose linear
growth is set by the 95th percentile at 12 s and so is 4-7 m wider than the horizontal
error at the 4-8 s where conflicts are resolved (docs/replanning.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from groundstation.replan.knowledge import Knowledge, Track
from planners.scenario import TimedZone, VehicleLimits

FloatArray = NDArray[np.float64]
#: An escaping candidate may come this much closer than where it starts (the flown
#: track's corner cutting and a report's jitter): 1 m.
ESCAPE_TOLERANCE_M = 1.0
#: The shapes of a track's margin (``ReplanParams.traffic_margin``)
TRAFFIC_MARGINS = ("cylinder", "sphere")


@dataclass(frozen=True, kw_only=True)
class ReplanParams:
    """Monitor and replanner settings (CLI: ``--horizon``, ``--margin``).

    horizon_s
        How far ahead (vehicle seconds) conflicts with traffic are looked for and acted
        on (zones: the whole route): 12 s, twice the ~5 s a multicopter at 5 m/s needs to
        brake, replan and turn with a wall-clock second of replanning at speed-up 1, and
        short enough that the margin grown with the extrapolation (8 + 3 + 1.5 x 12 =
        29 m) is not mostly spurious: at 20 s it is 41 m, where Env 4's obstacles turn
        back on their ellipses (docs/replanning.md compares 12 and 20 s).
    act_s
        A conflict with traffic starts a replan only this far ahead (vehicle seconds):
        8 s; candidates are still checked to the horizon. None: the horizon. Env 4's
        flights (docs/replanning.md) with replans for every conflict within 12 s
        replanned 14 times each, nearly all for conflicts 11-12 s ahead at the grown
        margin's far edge (29 m), which the next reports mostly took back; acting
        within 8 s replanned 7 times and flew 17 % longer than the oracle against 20 %;
        within 6 s a flight in four was cornered (no wait or repair left) and hit.
    margin_m
        Clearance added to every known zone and track: 3 m (the emulator's violation
        limit of 1 m plus 2 m of GNSS and tracking error).
    traffic_margin
        ``"cylinder"`` (horizontal and vertical apart, the module's docstring) or
        ``"sphere"`` (the linear growth of before, in every direction).
    margin_accel_mps2
        The horizontal growth of a track's margin with the cylinder:
        ``margin_accel_mps2 * age**2 / 2``, the reach of an unknown acceleration of
        0.3 m/s^2: the 95th percentile of CTRV's horizontal error over Env 4's ellipses
        (0.128 t^2 m from 2 to 12 s ahead, ``tests/groundstation/test_replan_predict.py``)
        rounded up by 17 %. At 4, 6, 8 and 12 s: 2.4, 5.4, 9.6 and 21.6 m against the
        sphere's 6, 9, 12 and 18 m.
    margin_growth_mps
        Growth of a track's margin per second of prediction: 1.5 m/s (the cylinder: its
        vertical growth; the sphere: in every direction). Over Env 4's
        ellipses (the emulator's 5 Hz reports, random phases; measured by
        ``tests/groundstation/test_replan_predict.py``) the CTRV prediction's error has a
        95th percentile of 2.4, 6.8, 10.6, 12.5, 15.4 and 18.5 m at 2, 4, 6, 8, 10 and
        12 s ahead: within 3 m + 1.5 m/s t all the way to the 12 s horizon. The
        straight line's is 2.6, 7.9, 13.7, 20.8, 29.5 and 39.3 m: outside it from 6 s
        on (the conflicts it predicts there are mostly spurious, and the real ones
        appear late). Vertically alone, outside the altitudes between the present one
        and the predicted one, 2.4, 6.8, 9.8, 11.3 m at 2, 4, 6, 8 s and at most 12 m
        (the bobbing's envelope) beyond, from take-off on: within 3 m + 1.5 m/s t.
    prediction
        The tracks' motion model: ``"ctrv"`` (constant turn rate and velocity, the
        turn rate fitted to the last second of reports, the climb clipped to the
        altitudes seen once the target has turned back both ways; Schubert et al. 2008,
        :class:`groundstation.replan.knowledge.Track`) or ``"cv"`` (constant velocity,
        straight lines).
    traffic_radius_m
        Size assumed for an ADS-B target (ADS-B carries none): 8 m, Env 4's largest.
    lead_s
        Shortest lead (vehicle seconds) between the replan's start and the vehicle: 2 s.
        The lead used is the longer of this and the expected latency times the
        vehicle's clock rate (speed-up).
    expected_latency_s
        Wall seconds a replan is expected to take until accepted (first guess; the
        monitor then uses the longest seen): 0.6 s.
    spacing_m
        Sample spacing along the route: 1 m.
    local_repair
        Try a local repair of the remaining route (one via point beside the conflict,
        :mod:`groundstation.replan.repair`; milliseconds) before the planner: True.
    planner
        None: FPAPF for obstacle fields, AHAPSO (the terrain planner) for terrain.
    terrain_iterations
        Terrain planner iterations per replan: 60 of the paper's 300 (replanning has
        about a second).
    fpapf_pop, fpapf_iterations, fpapf_step_m
        FPAPF's inner swarm (20 particles, 4 iterations, against the paper's 40 and 8)
        and step (3 m against 1.5 m): the paper's setting takes 1.8 s on env3's detour
        on this machine, this 0.7 s, for a path 0.1 % longer.
    clearance_m
        Clearance FPAPF's shortcutting keeps from every obstacle: 3 m (FPAPF's default
        2 m let the flown track, which cuts corners by up to the 2 m acceptance radius,
        come within the emulator's 1 m violation limit of env3's cylinders).
    plan_budget_s
        Wall seconds a replan may spend on new candidates (planner and gate) before it
        gives up and the vehicle holds: 1.5 s (the target is a second from report to
        acceptance; a candidate begun within the budget is finished). Against traffic
        no longer than until the conflict comes within ``escape_within_s`` on the
        vehicle's clock (:func:`groundstation.replan.replanner.planner_budget_s`): at
        speed-up 4 a conflict 8 s ahead leaves 1 s, at speed-up 1 one 5 s ahead 1 s.
    hold_before_s
        A replan not accepted this long (vehicle seconds) before its conflict holds
        the vehicle while it goes on: 3 s, braking from cruise (5 m/s at 3 m/s^2: 1.7 s,
        4.2 m) plus a second for the command's round trip.
    replan_interval_s
        Shortest time between two replans (vehicle seconds): 1 s.
    retry_s
        While holding, try again this often (wall seconds): 0.5 s.
    track_timeout_s
        Forget a track not heard for this long (wall seconds): 5 s.
    waits_s
        Against traffic, the waits at the lead point tried before any new route (vehicle
        seconds): 2, 4, 6, 9, 12 s; a target crossing at 3 m/s clears a 22 m wide
        conflict zone in 7 s.
    wait_slack_s
        A wait is taken only if the route is clear with it and with it this much
        longer (vehicle seconds): 2 s, ten reports at 5 Hz. A wait that only just
        clears is undone by the next report that moves the prediction (env4's flights
        replanned 2, 4, 6, 9, 12 s waits a second apart); 0 takes the shortest.
    escape_window_s
        Cornered by traffic (no wait, repair or planned route clears it), the vehicle
        makes the short move that keeps the most separation over this many vehicle
        seconds (:mod:`groundstation.replan.escape`) instead of holding where it is:
        6 s, a 25 m move at cruise plus a second; holding is one of the moves, taken
        when it is as good. 0: hold, as before.
    shorten_s
        While the route is changed round traffic and nothing is to be acted on, look this
        often (vehicle seconds) for a shorter route that is clear now
        (:func:`groundstation.replan.replanner.shorten`): 2 s. 0: never.
    shorten_min_m
        ... and take it only if it is at least this much shorter: 3 m (an upload for less
        is not worth its round trips).
    escape_within_s
        A conflict with traffic this near (vehicle seconds) skips the planner and
        escapes at once: 4 s (the planner's 1.5 s budget is 6 s of flight at speed-up 4;
        Env 4's collisions at a smaller margin growth followed holds 1.3-2.1 s before
        the conflict, while the planner was tried).
    """

    horizon_s: float = 12.0
    act_s: float | None = 8.0
    margin_m: float = 3.0
    traffic_margin: str = "cylinder"
    margin_accel_mps2: float = 0.3
    margin_growth_mps: float = 1.5
    prediction: str = "ctrv"
    traffic_radius_m: float = 8.0
    lead_s: float = 2.0
    expected_latency_s: float = 0.6
    spacing_m: float = 1.0
    local_repair: bool = True
    planner: str | None = None
    terrain_iterations: int = 60
    fpapf_pop: int = 20
    fpapf_iterations: int = 4
    fpapf_step_m: float = 3.0
    clearance_m: float = 3.0
    plan_budget_s: float = 1.5
    hold_before_s: float = 3.0
    replan_interval_s: float = 1.0
    retry_s: float = 0.5
    track_timeout_s: float = 5.0
    waits_s: tuple[float, ...] = (2.0, 4.0, 6.0, 9.0, 12.0)
    wait_slack_s: float = 2.0
    escape_window_s: float = 6.0
    escape_within_s: float = 4.0
    shorten_s: float = 2.0
    shorten_min_m: float = 3.0

    def __post_init__(self) -> None:
        for name in ("horizon_s", "traffic_radius_m", "lead_s", "expected_latency_s", "spacing_m",
                     "plan_budget_s", "hold_before_s", "replan_interval_s", "retry_s", "track_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        if self.act_s is not None and not (math.isfinite(self.act_s) and self.act_s > 0):
            raise ValueError(f"act_s must be a positive number or None, got {self.act_s}")
        if self.traffic_margin not in TRAFFIC_MARGINS:
            raise ValueError(f"traffic_margin must be one of {', '.join(TRAFFIC_MARGINS)}, "
                             f"got {self.traffic_margin!r}")
        for name in ("margin_m", "margin_accel_mps2", "margin_growth_mps", "wait_slack_s", "escape_window_s",
                     "escape_within_s", "shorten_s", "shorten_min_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v}")
        if self.terrain_iterations < 1 or self.fpapf_pop < 2 or self.fpapf_iterations < 1:
            raise ValueError("terrain_iterations and fpapf_iterations must be >= 1, fpapf_pop >= 2")
        if not (math.isfinite(self.fpapf_step_m) and self.fpapf_step_m > 0):
            raise ValueError("fpapf_step_m must be > 0")
        from groundstation.replan.knowledge import PREDICTIONS

        if self.prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {', '.join(PREDICTIONS)}, got {self.prediction!r}")


@dataclass(frozen=True, kw_only=True)
class Conflict:
    """Where and when the route meets something known."""

    what: str  # "traffic" | "zone"
    ident: int  # ICAO address or zone id
    tau_s: float  # vehicle seconds from now
    point: tuple[float, float, float]
    reveal_wall_s: float  # reception of the report this prediction rests on
    reveal_sim_s: float

    def describe(self) -> str:
        kind = f"traffic {self.ident:06X}" if self.what == "traffic" else f"zone {self.ident}"
        x, y, z = self.point
        return f"{kind} in {self.tau_s:.1f} s near ({x:.0f}, {y:.0f}, {z:.0f})"


def leg_times(route: FloatArray, limits: VehicleLimits, speed_mps: float | None = None) -> FloatArray:
    """Seconds per leg of ``route`` (..., m, 3): (..., m - 1)."""
    d = np.diff(np.asarray(route, dtype=float), axis=-2)
    horiz = np.hypot(d[..., 0], d[..., 1]) / (speed_mps or limits.cruise_speed_mps)
    vert = np.where(d[..., 2] > 0, d[..., 2] / limits.climb_rate_mps, -d[..., 2] / limits.descent_rate_mps)
    return np.maximum(horiz, vert)


def positions_at(routes: FloatArray, limits: VehicleLimits, t: FloatArray) -> FloatArray:
    """Positions (c, n, 3) at times ``t`` (n,) from the start of each of ``routes``
    (c, m, 3), flown at the timing of :func:`leg_times`; the last point after a route's end
    (many candidates at once: the repair's screen, the escape's moves)."""
    d = np.diff(routes, axis=1)
    dt = np.maximum(leg_times(routes, limits), 1e-9)  # (c, m - 1)
    ends = np.cumsum(dt, axis=1)
    k = np.minimum((t[None, :, None] >= ends[:, None, :]).sum(axis=2), dt.shape[1] - 1)  # (c, n)
    rows = np.arange(len(routes))[:, None]
    u = np.clip((t[None] - (ends[rows, k] - dt[rows, k])) / dt[rows, k], 0.0, 1.0)
    return routes[rows, k] + u[..., None] * d[rows, k]


def timed_samples(route: FloatArray, limits: VehicleLimits, *, spacing_m: float, horizon_s: float,
                  speed_mps: float | None = None,
                  holds: dict[int, float] | None = None) -> tuple[FloatArray, FloatArray]:
    """Points (n, 3) every ``spacing_m`` along ``route`` and their times (n,) from its
    first point, up to ``horizon_s``; ``holds`` maps a vertex to the seconds the vehicle
    waits there (samples every 0.5 s of the wait)."""
    r = np.asarray(route, dtype=float)
    if len(r) < 2:
        return r[:1].copy(), np.zeros(min(len(r), 1))
    dt = leg_times(r, limits, speed_mps)
    length = np.linalg.norm(np.diff(r, axis=0), axis=1)
    wait = np.zeros(len(r))
    for k, w in (holds or {}).items():
        if 0 <= k < len(r):
            wait[k] = max(float(w), 0.0)
    # leg k starts after the waits at vertices 0..k
    t_start = np.concatenate([[0.0], np.cumsum(dt)]) + np.cumsum(wait)
    n_per = np.maximum(np.ceil(length / spacing_m).astype(int), 1)
    leg = np.repeat(np.arange(len(dt)), n_per)
    u = np.concatenate([np.arange(k) / k for k in n_per])
    pts = r[leg] + u[:, None] * (r[leg + 1] - r[leg])
    tau = t_start[leg] + u * dt[leg]
    pts, tau = np.vstack([pts, r[-1:]]), np.concatenate([tau, t_start[-1:]])
    for k in (int(i) for i in np.flatnonzero(wait > 0)):
        tw = t_start[k] - wait[k] + np.arange(0.0, wait[k] + 1e-9, 0.5)
        pts, tau = np.vstack([pts, np.repeat(r[k:k + 1], len(tw), axis=0)]), np.concatenate([tau, tw])
    # in time order (the waits' samples were appended): the first bad sample of a
    # conflict test is then its earliest, as for a route without waits
    order = np.argsort(tau, kind="stable")
    pts, tau = pts[order], tau[order]
    keep = tau <= horizon_s
    return pts[keep], tau[keep]


def zone_depth(zone: TimedZone, points: FloatArray, margin_m: float) -> FloatArray:
    """Signed distance (m) of ``points`` (..., 3) outside ``zone`` grown by ``margin_m``
    (< 0 inside): a cylinder's side or top, a radar's sphere."""
    if zone.kind == "cylinder":
        dh = np.hypot(points[..., 0] - zone.center[0], points[..., 1] - zone.center[1])
        return np.maximum(dh - (zone.radius + margin_m), points[..., 2] - (zone.height + margin_m))
    return np.linalg.norm(points - np.asarray(zone.center), axis=-1) - (zone.radius + margin_m)


def _cylinder(track: Track, at: FloatArray, params: ReplanParams
              ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The cylinder margin's parts at vehicle times ``at``: the predicted position, the
    horizontal growth, the span of altitudes between the present (clipped to the track's
    envelope) and the predicted one, and the vertical growth."""
    pred = track.predict(at)
    age = np.maximum(at - track.sim_s, 0.0)
    z0 = min(max(float(track.pos[2]), track.z_bounds[0]), track.z_bounds[1])
    return (pred, 0.5 * params.margin_accel_mps2 * age ** 2, np.minimum(z0, pred[..., 2]),
            np.maximum(z0, pred[..., 2]), params.margin_growth_mps * age)


def _sphere_radius(track: Track, at: FloatArray, params: ReplanParams) -> FloatArray:
    return (params.traffic_radius_m + params.margin_m
            + params.margin_growth_mps * np.maximum(at - track.sim_s, 0.0))


def track_extent(track: Track, at: FloatArray, params: ReplanParams
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Where the vehicle may not be because of ``track`` at vehicle times ``at`` (n,):
    the predicted position (n, 3), the horizontal reach (n,) about it, and the lowest
    and highest altitudes (n,) of the reach (what a repair's via point goes round)."""
    at = np.asarray(at, dtype=float)
    if params.traffic_margin == "sphere":
        pred, r = track.predict(at), _sphere_radius(track, at, params)
        return pred, r, pred[..., 2] - r, pred[..., 2] + r
    size = params.traffic_radius_m + params.margin_m
    pred, grow_h, lo, hi, grow_v = _cylinder(track, at, params)
    return pred, size + grow_h, lo - grow_v - size, hi + grow_v + size


def track_separation(track: Track, points: FloatArray, at: FloatArray, params: ReplanParams
                     ) -> tuple[FloatArray, FloatArray]:
    """Separation (m) of ``points`` (..., n, 3) at vehicle times ``at`` (n,) beyond
    ``track``'s margin (< 0: a conflict), and their distance from the prediction itself
    (the escaping rule's measure of going deeper).

    The sphere: the distance from the predicted position minus assumed size + margin +
    growth with the prediction's age. The cylinder: the distance from the set the track
    may be in (radius ``margin_accel_mps2 * age**2 / 2`` about the predicted position,
    the altitudes between its present and its predicted one grown by
    ``margin_growth_mps * age``) minus assumed size + margin."""
    at = np.asarray(at, dtype=float)
    if params.traffic_margin == "sphere":
        d = np.linalg.norm(points - track.predict(at), axis=-1)
        return d - _sphere_radius(track, at, params), d
    pred, grow_h, lo, hi, grow_v = _cylinder(track, at, params)
    dh = np.hypot(points[..., 0] - pred[..., 0], points[..., 1] - pred[..., 1])
    z = points[..., 2]
    dv = np.maximum(np.maximum(lo - z, z - hi), 0.0)
    eh, ev = np.maximum(dh - grow_h, 0.0), np.maximum(dv - grow_v, 0.0)
    return np.hypot(eh, ev) - (params.traffic_radius_m + params.margin_m), np.hypot(dh, dv)


def first_conflict(points: FloatArray, tau: FloatArray, now_sim: float, knowledge: Knowledge,
                   params: ReplanParams, *, escaping: bool = False,
                   escaping_zones: bool = False) -> Conflict | None:
    """The earliest sample of the timed route that meets a known zone or track.

    ``escaping`` (a candidate route, not the route flown): where the route's first
    sample is already inside something's margin (a track came closer than predicted, a
    zone appeared around the vehicle), only samples deeper in it than that first one
    conflict; a route that leaves, or at least gets no closer, is not refused for where
    the vehicle already is (``ESCAPE_TOLERANCE_M``). ``escaping_zones``: the same for
    zones only (the route flown: :func:`conflict_to_act_on`).
    """
    best: Conflict | None = None
    if len(points) == 0:
        return None
    m = params.margin_m
    first = int(np.argmin(tau))
    for kz in knowledge.zones.values():
        z = kz.zone
        depth = zone_depth(z, points, m)
        bad = depth < 0
        if (escaping or escaping_zones) and bad[first]:
            bad &= depth < depth[first] - ESCAPE_TOLERANCE_M
        if bad.any():
            k = int(np.argmax(bad))
            if best is None or tau[k] < best.tau_s:
                best = Conflict(what="zone", ident=kz.ident, tau_s=float(tau[k]),
                                point=_tuple(points[k]), reveal_wall_s=kz.wall_s, reveal_sim_s=kz.sim_s)
    near = tau <= params.horizon_s  # an extrapolation is trusted that far ahead
    if knowledge.tracks and not near.all():
        points, tau = points[near], tau[near]
        first = int(np.argmin(tau)) if len(tau) else 0
    for tr in knowledge.tracks.values() if len(tau) else ():
        sep, dist = track_separation(tr, points, now_sim + tau, params)
        bad = sep < 0
        if escaping and bad[first]:
            bad &= dist < dist[first] - ESCAPE_TOLERANCE_M
        if bad.any():
            k = int(np.argmax(bad))
            if best is None or tau[k] < best.tau_s:
                best = Conflict(what="traffic", ident=tr.icao, tau_s=float(tau[k]),
                                point=_tuple(points[k]), reveal_wall_s=tr.wall_s, reveal_sim_s=tr.sim_s)
    return best


def conflict_to_act_on(points: FloatArray, tau: FloatArray, now_sim: float, knowledge: Knowledge,
                       params: ReplanParams) -> Conflict | None:
    """The conflict the monitor replans for: with a known zone anywhere on the timed
    route, with traffic only within ``params.act_s`` (:func:`first_conflict` with the
    horizon cut to it; candidates are checked to the full horizon).

    A vehicle already inside a zone's margin (a repaired route skirts the margin and the
    flown position, extrapolated from telemetry, strays half a metre in) has a conflict
    only if the route ahead goes deeper in than where it is (``escaping_zones``): the
    route that leaves, or runs along the margin, is what it should fly. Counting the
    vehicle's own position as the conflict held it at the margin's edge and replanned
    from there (env3-popup at the emulator's line following, 50d21da: 3 holds in 5
    flights). Traffic keeps the strict rule (a target's assumed size may be short).
    """
    if params.act_s is not None and params.act_s < params.horizon_s:
        params = replace(params, horizon_s=params.act_s)
    return first_conflict(points, tau, now_sim, knowledge, params, escaping_zones=True)


def point_at_time(route: FloatArray, limits: VehicleLimits, t_s: float,
                  speed_mps: float | None = None) -> tuple[FloatArray, int]:
    """Where the vehicle is ``t_s`` after the route's first point, and the index of the
    route vertex it flies towards then (len(route) when at the end)."""
    r = np.asarray(route, dtype=float)
    if len(r) < 2 or t_s <= 0:
        return r[0].copy(), 1
    dt = leg_times(r, limits, speed_mps)
    ends = np.cumsum(dt)
    k = int(np.searchsorted(ends, t_s))
    if k >= len(dt):
        return r[-1].copy(), len(r)
    t0 = ends[k] - dt[k]
    u = (t_s - t0) / dt[k] if dt[k] > 0 else 1.0
    return r[k] + u * (r[k + 1] - r[k]), k + 1


def _tuple(p: FloatArray) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))
