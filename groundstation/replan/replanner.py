"""A new route around what became known, as a gated mission (no sockets).

:func:`replan` starts from the vehicle's predicted position a lead time ahead on its
current route and plans to the mission's goal with the scenario's planner (FPAPF for
obstacle fields, AHAPSO for terrain: ``planners.plan``), on the scenario's static part
plus what is known: zones inflated by the margin, and each track as a row of cylinders
along its extrapolated line (the times it may be there within the horizon, radius
growing with the extrapolation). The planners take no initial path, so the warm start is
the remaining route itself: first it plans only the detour from the lead point to the
first vertex of the remaining route beyond the conflict and keeps the rest of the route;
only if that fails does it plan to the goal.

A candidate is accepted when the timed route has no predicted conflict within the
horizon (:func:`groundstation.replan.predict.first_conflict`) and the pipeline's gate
(:func:`groundstation.pipeline.checks.gate`, mission reasons: legs, band, flyability)
passes it on the static scenario plus the known zones. Anything else is a failure with
its reason; the monitor then holds the vehicle.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from groundstation.pipeline.checks import MissionCheck, check_mission, gate
from groundstation.replan.knowledge import Knowledge, Track
from groundstation.replan.predict import (
    Conflict,
    ReplanParams,
    first_conflict,
    point_at_time,
    timed_samples,
    track_extent,
)
from missions.items import Cmd
from missions.mission import Mission
from planners.scenario import Cylinder, MovingObstacle, Radar, Scenario

FloatArray = NDArray[np.float64]
_TRACK_STEP_S = 2.0  # one cylinder per 2 s of a track's extrapolated line
_LINE_PERIOD_S = 1e5  # a track's line as a circle this slow (track_as_moving)
#: The gate's flyability check in flight runs ELQR only: the gate passes a path one
#: controller flies, ELQR is the fastest of the three (0.15 s on env3 against LQR's 0.7 s)
#: and the one that flies the sharp first turn of a replan from rest (PID exceeds its 2 m
#: tracking error there); the pre-flight gate still runs all three.
GATE_CONTROLLERS = ("elqr",)


@dataclass(frozen=True, kw_only=True, eq=False)
class Route:
    """A mission's position items as a local polyline (landing excluded)."""

    mission: Mission
    seqs: tuple[int, ...]  # mission seq of each point
    points: FloatArray  # (k, 3)
    lands: bool
    holds: tuple[float, ...] = ()  # seconds the vehicle waits at each point (NAV_WAYPOINT param1)

    def remaining_holds(self, current_seq: int) -> dict[int, float]:
        """The waits at the vertices of :meth:`remaining` (its index 0 is the vehicle)."""
        j = next((k for k, s in enumerate(self.seqs) if s >= current_seq), len(self.seqs))
        return {i + 1: h for i, h in enumerate(self.holds[j:]) if h > 0}

    def remaining(self, current_seq: int, pos: FloatArray) -> FloatArray:
        """The vehicle's position, then the points from the current item on."""
        j = next((k for k, s in enumerate(self.seqs) if s >= current_seq), len(self.seqs))
        tail = self.points[j:] if j < len(self.points) else self.points[-1:]
        return np.vstack([np.asarray(pos, dtype=float)[None], tail])


def route_of(scenario: Scenario, mission: Mission) -> Route:
    """The route of ``mission`` in ``scenario``'s frame."""
    from missions.convert import geodetic_to_enu, items_to_amsl

    nav = [it for it in mission.items if it.command in (Cmd.NAV_TAKEOFF, Cmd.NAV_WAYPOINT)]
    nav = [replace(it, x=mission.home[0], y=mission.home[1])
           if it.command == Cmd.NAV_TAKEOFF and it.x == 0 and it.y == 0 else it for it in nav]
    g = items_to_amsl(scenario, mission, tuple(nav)) if nav else np.zeros((0, 3))
    pts = (np.asarray(geodetic_to_enu(scenario.home, g[:, 0], g[:, 1], g[:, 2]), dtype=float).reshape(-1, 3)
           if len(g) else np.zeros((0, 3)))
    return Route(mission=mission, seqs=tuple(int(it.seq) for it in nav), points=pts,
                 lands=any(it.command == Cmd.NAV_LAND for it in mission.items),
                 holds=tuple(float(it.param1) if it.command == Cmd.NAV_WAYPOINT else 0.0 for it in nav))


def static_part(scenario: Scenario) -> Scenario:
    """What the ground station may know before take-off: no moving obstacles, no timed zones."""
    return scenario.with_zones((), moving=False)


def gate_scenario(static: Scenario, knowledge: Knowledge) -> Scenario:
    """The static scenario plus the known zones (the gate's world)."""
    return static.with_zones(tuple(kz.zone for kz in knowledge.zones.values()), moving=False)


def track_as_moving(track: Track, t0_sim: float, radius_m: float) -> MovingObstacle:
    """A track's predicted motion from vehicle time ``t0_sim`` on as one of the planners'
    moving spheres (``MovingObstacle``, planner time 0 = ``t0_sim``).

    A turning track (CTRV, :meth:`Track.predict`) is the circle it is predicted on: radius
    ``|v| / |omega|``, period ``2 pi / |omega|`` (a clockwise turn as a negative second
    semi-axis). A straight one is a circle so slow (period ``_LINE_PERIOD_S``) that it
    leaves its tangent by ``|v| w t^2 / 2``, 4 cm after 20 s at 3 m/s. The climb rate is a
    vertical sine as slow (the planners' vertical motion; the candidate's conflict check
    uses the track's own prediction, clipped to its envelope)."""
    p0 = track.predict(t0_sim)
    vx, vy, vz = (float(v) for v in track.vel)
    turn = track.turn_rate_rps if track.model == "ctrv" else 0.0
    vh = math.hypot(vx, vy)
    if abs(turn) >= 2 * math.pi / _LINE_PERIOD_S * 10 and vh > 1e-9:
        # the velocity at t0 (rotated by the turn since the report)
        a = turn * (t0_sim - track.sim_s)
        ux, uy = vx * math.cos(a) - vy * math.sin(a), vx * math.sin(a) + vy * math.cos(a)
        w, big_r = abs(turn), vh / abs(turn)
        sgn = 1.0 if turn > 0 else -1.0
        # x = cx + R cos(w t + th), y = cy + sgn R sin(w t + th): velocity R w (-sin th, sgn cos th) = u
        th = math.atan2(-ux, sgn * uy)
        period = 2 * math.pi / w
        return MovingObstacle(center=(float(p0[0]) - big_r * math.cos(th), float(p0[1]) - sgn * big_r * math.sin(th),
                                      float(p0[2])),
                              semi_axes=(big_r, sgn * big_r), period_s=period, radius=float(radius_m), phase=th,
                              vertical_amplitude=abs(vz) / (2 * math.pi / _LINE_PERIOD_S),
                              vertical_period_s=_LINE_PERIOD_S, phase_z=0.0 if vz >= 0 else math.pi)
    w = 2 * math.pi / _LINE_PERIOD_S
    # x = cx + R cos(w t + th), y = cy + R sin(w t + th): velocity R w (-sin th, cos th) = v
    th = math.atan2(-vx, vy) if vh > 1e-9 else 0.0
    big_r = vh / w
    return MovingObstacle(center=(float(p0[0]) - big_r * math.cos(th), float(p0[1]) - big_r * math.sin(th),
                                  float(p0[2])),
                          semi_axes=(big_r, big_r), period_s=_LINE_PERIOD_S, radius=float(radius_m), phase=th,
                          vertical_amplitude=abs(vz) / w, vertical_period_s=_LINE_PERIOD_S,
                          phase_z=0.0 if vz >= 0 else math.pi)


def planning_scenario(static: Scenario, knowledge: Knowledge, *, now_sim: float, start: FloatArray,
                      goal: FloatArray, params: ReplanParams, tracks_as: str = "swept") -> Scenario:
    """The static scenario plus inflated zones and the tracks, for the planner.

    ``tracks_as="swept"``: each track is a row of cylinders along its extrapolated line
    (where it may be at any time within the horizon; conservative, static).
    ``"moving"``: each track is a moving sphere on its line (:func:`track_as_moving`),
    which the obstacle planners see where it is when the vehicle gets there; its radius
    is the margin the prediction grows to by the time the vehicle, flying straight at
    cruise speed, could be there.
    """
    m = params.margin_m
    cyl: list[Cylinder] = []
    rad: list[Radar] = []
    ends = np.array([start, goal], dtype=float)
    for kz in knowledge.zones.values():
        z = kz.zone
        # the margin, unless the start or goal is within it (a vehicle that held or was
        # pushed inside the margin must be able to leave)
        if z.kind == "cylinder":
            inside = (np.hypot(ends[:, 0] - z.center[0], ends[:, 1] - z.center[1]) <= z.radius + m) & (
                ends[:, 2] <= z.height + m)
            mm = 0.0 if inside.any() else m
            cyl.append(Cylinder(center=(z.center[0], z.center[1]), radius=z.radius + mm, height=z.height + mm))
        else:
            inside = np.linalg.norm(ends - np.asarray(z.center), axis=1) <= z.radius + m
            rad.append(Radar(center=z.center, radius=z.radius + (0.0 if inside.any() else m)))
    moving: list[MovingObstacle] = []
    for tr in knowledge.tracks.values() if tracks_as == "moving" else ():
        p0 = tr.predict(now_sim)
        d0 = float(np.linalg.norm(p0 - start))
        meet = min(params.horizon_s, d0 / static.vehicle.cruise_speed_mps)
        r = float(track_extent(tr, np.array([now_sim + meet]), params)[1][0])  # horizontal reach
        if d0 - 1.0 < r:  # never start inside it: what is left of the margin, if any
            r = d0 - 1.0
        if r > params.traffic_radius_m * 0.5:
            moving.append(track_as_moving(tr, now_sim, r))
    for tr in knowledge.tracks.values() if tracks_as == "swept" else ():
        taus = np.arange(0.0, params.horizon_s + 1e-9, _TRACK_STEP_S)
        cs, rs, _, tops = track_extent(tr, now_sim + taus, params)
        for c, r, top in zip(cs, (float(x) for x in rs), (float(x) for x in tops), strict=True):
            near = (np.hypot(ends[:, 0] - c[0], ends[:, 1] - c[1]) <= r) & (ends[:, 2] <= top)
            if top > 0 and not near.any():  # never wall in the start or the goal
                cyl.append(Cylinder(center=(float(c[0]), float(c[1])), radius=float(r), height=top))
    return replace(static, obstacles=static.obstacles + tuple(cyl), radars=static.radars + tuple(rad),
                   moving_obstacles=tuple(moving), start=_t3(start), goal=_t3(goal))


@dataclass(frozen=True, kw_only=True, eq=False)
class ReplanOutcome:
    """A replan's answer: the new route and its gated mission, or why there is none."""

    ok: bool
    reason: str
    path: FloatArray | None = None  # the route flown from now: vehicle, lead point, ...
    check: MissionCheck | None = None
    first_seq: int = 0  # the item to set current after the upload
    how: str = ""  # "detour" (warm start, rejoining the route) | "goal"
    plan_s: float = 0.0  # wall seconds in the planner
    gate_s: float = 0.0  # wall seconds in check_mission + gate
    #: an escape from traffic (groundstation.replan.escape): started at ``first_seq``
    #: even where its first leg is not clear (it is the least bad move there is)
    escape: bool = False


def planner_budget_s(conflict: Conflict | None, params: ReplanParams, rate: float) -> float:
    """Wall seconds the planner may run for ``conflict`` on a vehicle whose clock runs
    ``rate`` times the wall clock (the emulator's speed-up; 1 for a real vehicle).

    ``plan_budget_s``, and for traffic no longer than until the conflict comes within
    ``escape_within_s`` on the vehicle's clock: the point from which the escape is taken
    at once, which is also what the planner falls back to. A fixed wall budget is four
    times as much flight at speed-up 4 (a 1.75 s replan there was 7 s of flight on the
    old route and a collision, docs/replanning.md), and on a loaded ground station the
    planner's wall time, not the vehicle, decided how late the escape came. At least
    0.05 s (one planner try is finished once begun). Zones keep the fixed budget: the
    monitor brakes before a zone (``hold_before_s``) whatever the replan does."""
    budget = params.plan_budget_s
    if conflict is not None and conflict.what == "traffic":
        left = (conflict.tau_s - params.escape_within_s) / max(rate, 1e-3)
        budget = min(budget, max(left, 0.05))
    return budget


def _length(path: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def shorten(static: Scenario, knowledge: Knowledge, *, now_sim: float, vehicle_pos: FloatArray,
            remaining: FloatArray, params: ReplanParams, lead_s: float, lands: bool,
            rng: np.random.Generator) -> ReplanOutcome:
    """A shorter route than ``remaining`` from its lead point, if one is clear now.

    A detour round traffic is drawn for the prediction's reach when it was decided, 4-8 s
    before the vehicle gets there; the reach shrinks as the vehicle comes nearer and the
    reports go on. From the lead point, each later vertex of the remaining route is tried
    as the next one (skipping the vertices between), straight or, if traffic is in the
    way, by the repair's one via point (:func:`groundstation.replan.repair.repair_candidates`);
    the shortest that has no predicted conflict and passes the gate is taken if it is at
    least ``params.shorten_min_m`` shorter. The same checks as any repair: it is as safe.
    """
    from groundstation.replan.repair import clearance_floor, legs_clear, repair_candidates

    lim = static.vehicle
    lead, nxt = point_at_time(remaining, lim, lead_s)
    head = [vehicle_pos[None]] if np.linalg.norm(lead - vehicle_pos) > 0.5 else []
    now_len = _length(np.vstack(head + [lead[None], remaining[nxt:]]))
    sc = gate_scenario(static, knowledge)
    t0 = time.perf_counter()
    best: tuple[float, FloatArray] | None = None
    for j in range(nxt + 1, len(remaining)):
        direct = np.vstack(head + [lead[None], remaining[j:]])
        straight = _length(direct)  # no route through vertex j is shorter
        if straight > now_len - params.shorten_min_m or (best is not None and straight >= best[0]):
            continue
        pts, tau = timed_samples(direct, lim, spacing_m=params.spacing_m, horizon_s=math.inf)
        c = first_conflict(pts, tau, now_sim, knowledge, params, escaping=True)
        cands: list[FloatArray] = []
        if c is None:
            floor = clearance_floor(sc, np.vstack([vehicle_pos, lead, remaining[j]]), params.clearance_m)
            if legs_clear(sc, direct, np.vstack([lead, remaining[j]]), floor, params.spacing_m):
                cands = [direct]
        elif c.what == "traffic":
            # the shortcut as a remaining route (vehicle, lead, then vertex j on), repaired
            via_lead = np.vstack([vehicle_pos[None], lead[None], remaining[j:]])
            rejoin = _rejoin(via_lead, 2, c, knowledge, now_sim, params, static)
            cands = repair_candidates(static, knowledge, now_sim=now_sim, vehicle_pos=vehicle_pos, lead=lead,
                                      remaining=via_lead, nxt=2, rejoin=rejoin, conflict=c, params=params,
                                      max_candidates=1)
        for cand in cands:
            n = _length(cand)
            if n <= now_len - params.shorten_min_m and (best is None or n < best[0]):
                best = (n, cand)
    t_plan = time.perf_counter() - t0
    if best is None:
        return ReplanOutcome(ok=False, reason="no shorter route", plan_s=t_plan)
    t0 = time.perf_counter()
    chk, why = _gate(static, knowledge, best[1], lands, rng)
    t_gate = time.perf_counter() - t0
    if chk is None:
        return ReplanOutcome(ok=False, reason=f"shorter route: {why}", plan_s=t_plan, gate_s=t_gate)
    first = next(i for i, it in enumerate(chk.mission.items) if it.command == Cmd.NAV_WAYPOINT)
    return ReplanOutcome(ok=True, reason="", path=best[1], check=chk, first_seq=first,
                         how=f"shorter by {now_len - best[0]:.0f} m", plan_s=t_plan, gate_s=t_gate)


def replan(static: Scenario, knowledge: Knowledge, *, now_sim: float, vehicle_pos: FloatArray,
           remaining: FloatArray, conflict: Conflict | None, params: ReplanParams, lead_s: float,
           lands: bool, rng: np.random.Generator, shortening: bool = False) -> ReplanOutcome:
    """Plan from the vehicle's position ``lead_s`` ahead on ``remaining`` to its end
    (``shortening``: :func:`shorten`, a shorter route if one is clear)."""
    if shortening:
        return shorten(static, knowledge, now_sim=now_sim, vehicle_pos=vehicle_pos, remaining=remaining,
                       params=params, lead_s=lead_s, lands=lands, rng=rng)
    lim = static.vehicle
    goal = np.asarray(remaining[-1], dtype=float)
    lead_t = min(lead_s, 0.5 * conflict.tau_s) if conflict is not None else lead_s
    lead, nxt = point_at_time(remaining, lim, lead_t)
    t_lead = float(lead_t)
    tries: list[tuple[str, FloatArray, FloatArray]] = []
    rejoin = None
    if conflict is not None:
        rejoin = _rejoin(remaining, nxt, conflict, knowledge, now_sim, params, static)
        if rejoin is not None:
            k = rejoin
            tries.append(("detour", remaining[k], remaining[k + 1:]))
    tries.append(("goal", goal, np.zeros((0, 3))))
    reasons = []
    t_plan = t_gate = 0.0
    if conflict is not None and conflict.what == "traffic" and np.linalg.norm(lead - vehicle_pos) > 0.5:
        # Let it pass: the remaining route unchanged, with a wait at the lead point (the
        # answer to crossing traffic that costs no length)
        full = np.vstack([vehicle_pos[None], lead[None], remaining[nxt:]])
        def clear(wait_s: float) -> bool:
            pts, tau = timed_samples(full, lim, spacing_m=params.spacing_m, horizon_s=math.inf,
                                     holds={1: wait_s})
            return first_conflict(pts, tau, now_sim, knowledge, params, escaping=True) is None

        # the window must stay open wait_slack_s longer (a wait that only just clears is
        # replaced a report later, when the prediction has moved); failing that, the
        # shortest wait that clears at all (better than a repair or a hold)
        slack = [w for w in params.waits_s if clear(w) and clear(w + params.wait_slack_s)]
        ok = slack if slack or params.wait_slack_s <= 0 else [w for w in params.waits_s if clear(w)]
        for wait_s in ok[:1]:
            t0 = time.perf_counter()
            chk, why = _gate(static, knowledge, full, lands, rng, hold_at={1: wait_s})
            t_gate += time.perf_counter() - t0
            if chk is not None:
                first = next(i for i, it in enumerate(chk.mission.items) if it.command == Cmd.NAV_WAYPOINT)
                return ReplanOutcome(ok=True, reason="", path=full, check=chk, first_seq=first,
                                     how=f"wait {wait_s:g} s", plan_s=0.0, gate_s=t_gate)
            reasons.append(f"wait: {why}")
        if not ok:
            reasons.append("wait: no wait up to "
                           f"{max(params.waits_s):g} s lets the traffic pass")
    if conflict is not None and params.local_repair:
        # one via point beside the conflict (groundstation.replan.repair): no planner
        from groundstation.replan.repair import repair_candidates

        t0 = time.perf_counter()
        cands = repair_candidates(static, knowledge, now_sim=now_sim, vehicle_pos=vehicle_pos, lead=lead,
                                  remaining=remaining, nxt=nxt, rejoin=rejoin, conflict=conflict, params=params)
        t_plan += time.perf_counter() - t0
        for full in cands[:2]:
            t0 = time.perf_counter()
            chk, why = _gate(static, knowledge, full, lands, rng)
            t_gate += time.perf_counter() - t0
            if chk is not None:
                first = next(i for i, it in enumerate(chk.mission.items) if it.command == Cmd.NAV_WAYPOINT)
                return ReplanOutcome(ok=True, reason="", path=full, check=chk, first_seq=first, how="repair",
                                     plan_s=t_plan, gate_s=t_gate)
            reasons.append(f"repair: {why}")
        if not cands:
            reasons.append("repair: no via point clears it")
    escapes = None
    if conflict is not None and conflict.what == "traffic" and params.escape_window_s > 0:
        # cornered by traffic: the move that keeps farthest from it (groundstation.replan.escape),
        # at once when the conflict is near, else after the planner
        from groundstation.replan.escape import escape_candidates

        t0 = time.perf_counter()
        escapes = escape_candidates(static, knowledge, now_sim=now_sim, vehicle_pos=vehicle_pos, goal=goal,
                                    params=params, window_s=params.escape_window_s)
        t_plan += time.perf_counter() - t0
        if conflict.tau_s <= params.escape_within_s:
            return _escape(static, knowledge, escapes, lands, rng, reasons, t_plan, t_gate)
    # Tracks as moving spheres first (the planner sees them where they will be: short
    # detours), then as swept rows of cylinders (conservative; another draw of the planner)
    models = ("moving", "swept") if knowledge.tracks else ("swept",)
    started = time.perf_counter()
    for model in models:
        for how, target, tail in tries:
            if np.linalg.norm(target - lead) < 1e-6:
                continue
            if time.perf_counter() - started > params.plan_budget_s:
                reasons.append(f"no route within the {params.plan_budget_s:g} s budget")
                break
            label = f"{how} ({model} traffic)" if knowledge.tracks else how
            t0 = time.perf_counter()
            path, why = _plan(static, knowledge, now_sim + t_lead, lead, target, params, rng, tracks_as=model)
            t_plan += time.perf_counter() - t0
            if path is None:
                reasons.append(f"{label}: {why}")
                continue
            head = [vehicle_pos[None]] if np.linalg.norm(lead - vehicle_pos) > 0.5 else []
            full = np.vstack(head + [path, tail]) if len(tail) else np.vstack(head + [path])
            pts, tau = timed_samples(full, lim, spacing_m=params.spacing_m, horizon_s=math.inf)
            c = first_conflict(pts, tau, now_sim, knowledge, params, escaping=True)
            if c is not None:
                reasons.append(f"{label}: the new route meets {c.describe()}")
                continue
            t0 = time.perf_counter()
            chk, why = _gate(static, knowledge, full, lands, rng)
            t_gate += time.perf_counter() - t0
            if chk is None:
                reasons.append(f"{label}: {why}")
                continue
            # items: takeoff (full[0]), speed, waypoints full[1:]...: fly on from full[1]
            first = next(i for i, it in enumerate(chk.mission.items) if it.command == Cmd.NAV_WAYPOINT)
            return ReplanOutcome(ok=True, reason="", path=full, check=chk, first_seq=first, how=label,
                                 plan_s=t_plan, gate_s=t_gate)
        else:
            continue
        break
    if escapes is not None:
        return _escape(static, knowledge, escapes, lands, rng, reasons, t_plan, t_gate)
    return ReplanOutcome(ok=False, reason="; ".join(reasons) or "nothing to plan", plan_s=t_plan,
                         gate_s=t_gate)


def _escape(static: Scenario, knowledge: Knowledge, escapes: list, lands: bool, rng: np.random.Generator,
            reasons: list[str], t_plan: float, t_gate: float) -> ReplanOutcome:
    """The best escape that passes the gate; a hold when holding is as good."""
    for e in escapes:
        if e.path is None:
            reasons.append(f"escape: holding keeps the most separation ({e.score_m:+.1f} m beyond the margin)")
            break
        t0 = time.perf_counter()
        chk, why = _gate(static, knowledge, e.path, lands, rng)
        t_gate += time.perf_counter() - t0
        if chk is not None:
            first = next(i for i, it in enumerate(chk.mission.items) if it.command == Cmd.NAV_WAYPOINT)
            return ReplanOutcome(ok=True, reason="", path=e.path, check=chk, first_seq=first,
                                 how=f"escape ({e.score_m:+.1f} m)", plan_s=t_plan, gate_s=t_gate, escape=True)
        reasons.append(f"escape: {why}")
    return ReplanOutcome(ok=False, reason="; ".join(reasons) or "nothing to plan", plan_s=t_plan,
                         gate_s=t_gate)


def _rejoin(remaining: FloatArray, nxt: int, conflict: Conflict, knowledge: Knowledge, now_sim: float,
            params: ReplanParams, static: Scenario) -> int | None:
    """Index of the first vertex after the conflict the route may rejoin (not the last one)."""
    from groundstation.replan.predict import leg_times

    t = np.concatenate([[0.0], np.cumsum(leg_times(remaining, static.vehicle))])
    for k in range(max(nxt, 1), len(remaining) - 1):
        if t[k] <= conflict.tau_s:
            continue
        if first_conflict(remaining[k:k + 1], t[k:k + 1], now_sim, knowledge, params) is None:
            return k
    return None


def _plan(static: Scenario, knowledge: Knowledge, at_sim: float, start: FloatArray, goal: FloatArray,
          params: ReplanParams, rng: np.random.Generator, *,
          tracks_as: str = "swept") -> tuple[FloatArray | None, str]:
    from planners.obstacle_planners.fpapf import FPAPFParams
    from planners.plan import plan
    from planners.terrain_planner import TerrainPlannerParams

    lo, hi = static.bounds.lo, static.bounds.hi  # the geodetic round trip may leave 1e-9 m out
    start, goal = np.clip(start, lo, hi), np.clip(goal, lo, hi)
    sc = planning_scenario(static, knowledge, now_sim=at_sim, start=start, goal=goal, params=params,
                           tracks_as=tracks_as)
    if not (bool(sc.bounds.contains(start)) and bool(sc.bounds.contains(goal))):
        return None, "the lead point or the goal is outside the scenario's bounds"
    name = params.planner or ("fpapf" if sc.kind == "obstacles" else "ahapso")
    p: object = None
    if sc.kind == "terrain" and name == "ahapso":
        p = TerrainPlannerParams(max_iter=params.terrain_iterations)
    elif name == "fpapf":
        p = FPAPFParams(pop_size=params.fpapf_pop, pso_iter=params.fpapf_iterations,
                        max_step_m=params.fpapf_step_m, reach_m=max(8.0, 2 * params.fpapf_step_m),
                        shortcut_clearance_m=params.clearance_m)
    try:
        r = plan(sc, name, params=p, rng=rng)
    except ValueError as e:
        return None, str(e)
    if r.status != "exact" or not r.metrics.get("success", True):
        return None, f"{name} found no path ({r.reason or r.status})"
    return np.asarray(r.path, dtype=float), ""


def _gate(static: Scenario, knowledge: Knowledge, path: FloatArray, lands: bool,
          rng: np.random.Generator, hold_at: dict[int, float] | None = None) -> tuple[MissionCheck | None, str]:
    from groundstation.pipeline.build import BuildOptions, build_mission, mission_options
    from groundstation.pipeline.errors import PipelineError

    sc = gate_scenario(static, knowledge)
    opts = BuildOptions(mission=mission_options(frame="amsl", end="land" if lands else "rtl"), fence=False)
    try:
        built = build_mission(sc, path, opts, source="replan")
        if hold_at:  # NAV_WAYPOINT param1: hold time at waypoint k (path point k)
            wp = [i for i, it in enumerate(built.mission.items) if it.command == Cmd.NAV_WAYPOINT]
            items = list(built.mission.items)
            for k, w in hold_at.items():
                items[wp[k - 1]] = replace(items[wp[k - 1]], param1=float(w))
            built = replace(built, mission=replace(built.mission, items=tuple(items)))
        chk = check_mission(built.mission, scenario=sc, path=built.path, rng=rng, controllers=GATE_CONTROLLERS,
                            source="replan")
    except PipelineError as e:
        return None, str(e)
    v = gate(chk, stage="upload")
    if not v.allowed:
        return None, v.refusal()
    return chk, ""


def _t3(p: FloatArray) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def route_length(path: FloatArray) -> float:
    p = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


__all__ = ["ReplanOutcome", "Route", "gate_scenario", "planning_scenario", "replan", "route_length",
           "route_of", "static_part"]
