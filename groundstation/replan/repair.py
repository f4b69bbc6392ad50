"""Local repair of the remaining route: one via point beside the conflict, no planner.

The cheapest warm start from the remaining route: keep it, and replace the stretch
around the conflict by ``lead -> via -> rejoin``, where ``via`` stands beside what the
route met (the zone's centre, or the track's predicted position when the vehicle gets
there), moved sideways (either side of the route, and for traffic either side of its
line of motion, or straight away from it) or over and under it by 1 to 2.7 times its reach, and ``rejoin`` is the
first vertex of the remaining route clear of the conflict (or the goal). A candidate
costs a few vectorised tests, no simulation: inside the bounds; its new legs clear of
the static scenario and the known zones (the gate's leg and altitude-band reasons,
:func:`groundstation.pipeline.checks.path_reasons`) and, in obstacle fields, by the
replanner's clearance from every cylinder; no predicted conflict on the whole candidate
(:func:`groundstation.replan.predict.first_conflict`, escaping). The survivors come back
shortest first; :func:`groundstation.replan.replanner.replan` gates them (flyability)
and only then asks the planner (FPAPF or the terrain planner).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from groundstation.replan.knowledge import Knowledge
from groundstation.replan.predict import (
    Conflict,
    ReplanParams,
    first_conflict,
    positions_at,
    timed_samples,
    track_extent,
)
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
#: Via points at these multiples of the conflict object's reach from its centre (the
#: reach holds the margins already: the nearest that passes the checks is the shortest).
REACH_MULTIPLES = (1.0, 1.2, 1.5, 2.0, 2.7)
#: ... and for traffic nearer too: the reach is that of the conflict's time, and a moving
#: target has moved on by the time the vehicle passes the via point; every candidate is
#: checked on its own timing (``first_conflict``), so a nearer one that passes is as safe
#: and shorter. Not for zones: a via point inside the reach makes the legs hug the margin,
#: and the flown track, which cuts corners, strays into it (env3-popup: held at its edge).
TRAFFIC_REACH_MULTIPLES = (0.5, 0.7, 0.85)
#: Against traffic the via points stand all round the target's predicted position: this
#: many azimuths from the route's direction (every 22.5 degrees), each at the route's
#: height and above and below it by half the multiple of the reach's vertical extent.
#: The few directions of a zone's repair (sideways, across the target's motion, away,
#: over, under) made env4's repairs 1.5-3 times as long as the shortest one-via detour
#: that clears the same checks (on a 4 m grid, replayed from flights' records: +30.7 m
#: against +17.1 m, +15.3 against +5.3 m; docs/replanning.md); ~450 via points are
#: screened at once (:func:`_clear_of_traffic`), the survivors checked one by one.
TRAFFIC_AZIMUTHS = 16
TRAFFIC_RISES = (-0.5, 0.0, 0.5)
#: ... and on a lattice about the conflict's point in the route's frame (metres along the
#: route's horizontal direction, across it, up): the shortest clear detour need not stand
#: beside where the target is predicted to be at the conflict's time, it passes where
#: the target will not be when the vehicle gets there (the grid's optima above).
TRAFFIC_LATTICE_M = (np.arange(-30.0, 42.1, 6.0), np.arange(-42.0, 42.1, 6.0), np.arange(-12.0, 12.1, 6.0))
#: The screen's time step (vehicle seconds): 0.25 s, 1.25 m at cruise.
_SCREEN_DT_S = 0.25


def _unit(v: FloatArray) -> FloatArray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else None


def _leg_at(route: FloatArray, point: FloatArray) -> int:
    """Index k of the leg route[k] -> route[k + 1] nearest ``point``."""
    a, b = route[:-1], route[1:]
    d = b - a
    u = np.clip(np.einsum("ij,ij->i", point - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0, 1.0)
    return int(np.argmin(np.linalg.norm(a + u[:, None] * d - point, axis=1)))


def _centre_and_reach(conflict: Conflict, knowledge: Knowledge, now_sim: float, params: ReplanParams
                      ) -> tuple[FloatArray, float, tuple[float, float], FloatArray | None] | None:
    """What the route met: its centre (at the conflict's time), horizontal reach, the
    lowest and highest altitude of its reach, and its velocity (traffic)."""
    p = np.asarray(conflict.point, dtype=float)
    if conflict.what == "zone":
        kz = knowledge.zones.get(conflict.ident)
        if kz is None:
            return None
        z = kz.zone
        reach = z.radius + params.margin_m + params.clearance_m
        if z.kind == "cylinder":
            return np.array([z.center[0], z.center[1], p[2]]), reach, (p[2] - reach, p[2] + reach), None
        return np.asarray(z.center, dtype=float), reach, (z.center[2] - reach, z.center[2] + reach), None
    tr = knowledge.tracks.get(conflict.ident)
    if tr is None:
        return None
    pred, reach_h, z_lo, z_hi = track_extent(tr, np.array([now_sim + conflict.tau_s]), params)
    return (np.asarray(pred[0], dtype=float), float(reach_h[0]), (float(z_lo[0]), float(z_hi[0])),
            np.asarray(tr.vel, dtype=float))


def _vias(centre: FloatArray, reach: float, span: tuple[float, float], route_dir: FloatArray,
          vel: FloatArray | None, point: FloatArray) -> list[FloatArray]:
    """Via points sideways at ``reach`` multiples from ``centre`` (at the route's height),
    and over and under it: above and below the centre by the multiples of its reach up
    to ``span``'s top and down to its bottom."""
    up = np.array([0.0, 0.0, 1.0])
    dirs: list[FloatArray] = []
    side = _unit(np.array([-route_dir[1], route_dir[0], 0.0]))
    if side is not None:
        dirs += [side, -side]
    if vel is not None:
        across = _unit(np.array([-vel[1], vel[0], 0.0]))
        if across is not None:
            dirs += [across, -across]
    dirs += [up, -up]
    away = _unit(np.array([point[0] - centre[0], point[1] - centre[1], 0.0]))
    if vel is not None and away is not None:  # straight away from the track (escaping it)
        dirs.append(away)
    out = []
    for k in (TRAFFIC_REACH_MULTIPLES if vel is not None else ()) + REACH_MULTIPLES:
        for d in dirs:
            if d[2] == 0:
                v = centre + k * reach * d
                v[2] = point[2]  # sideways at the route's height
            else:
                v = np.array([point[0], point[1],
                              centre[2] + k * ((span[1] - centre[2]) if d[2] > 0 else (span[0] - centre[2]))])
            out.append(v)
    return out


def _traffic_vias(centre: FloatArray, reach: float, span: tuple[float, float], route_dir: FloatArray,
                  vel: FloatArray | None, point: FloatArray) -> FloatArray:
    """The via points round a track's predicted position (``TRAFFIC_AZIMUTHS``, and
    across its motion and away from it, at ``TRAFFIC_RISES``), and over and under it."""
    base = math.atan2(route_dir[1], route_dir[0])
    az = base + 2 * math.pi * np.arange(TRAFFIC_AZIMUTHS) / TRAFFIC_AZIMUTHS
    dirs = [np.array([math.cos(a), math.sin(a), 0.0]) for a in az]
    if vel is not None:
        across = _unit(np.array([-vel[1], vel[0], 0.0]))
        if across is not None:
            dirs += [across, -across]
    away = _unit(np.array([point[0] - centre[0], point[1] - centre[1], 0.0]))
    if away is not None:
        dirs.append(away)
    up, down = span[1] - centre[2], centre[2] - span[0]
    k = np.array(TRAFFIC_REACH_MULTIPLES + REACH_MULTIPLES)[:, None, None]  # (k, 1, 1)
    rise = np.array(TRAFFIC_RISES)[None, None, :]  # (1, 1, r)
    d = np.asarray(dirs)  # (d, 3)
    around = np.empty((k.shape[0], len(d), rise.shape[2], 3))
    around[..., :2] = centre[:2] + k[..., None] * reach * d[None, :, None, :2]  # (k, d, 1, 2) over the rises
    around[..., 2] = point[2] + rise * k * np.where(rise > 0, up, down)
    kk = k.reshape(-1)
    over = np.stack([np.full_like(kk, point[0]), np.full_like(kk, point[1]), centre[2] + kk * up], axis=1)
    under = np.stack([np.full_like(kk, point[0]), np.full_like(kk, point[1]), centre[2] - kk * down], axis=1)
    out = [around.reshape(-1, 3), over, under]
    h = _unit(np.array([route_dir[0], route_dir[1], 0.0]))
    if h is not None:
        side = np.array([-h[1], h[0], 0.0])
        a, c, w = (g.reshape(-1) for g in np.meshgrid(*TRAFFIC_LATTICE_M, indexing="ij"))
        out.append(point[None] + a[:, None] * h + c[:, None] * side + w[:, None] * np.array([0.0, 0.0, 1.0]))
    return np.vstack(out)


def _clear_of_traffic(routes: FloatArray, knowledge: Knowledge, now_sim: float, params: ReplanParams,
                      limits: Any) -> NDArray[np.bool_]:
    """Which of ``routes`` (c, m, 3) no known track conflicts with to the horizon, every
    ``_SCREEN_DT_S`` (the rule of :func:`groundstation.replan.predict.first_conflict`,
    escaping, on all candidates at once): a screen, the survivors are checked exactly."""
    from groundstation.replan.predict import ESCAPE_TOLERANCE_M, track_separation

    ok = np.ones(len(routes), dtype=bool)
    if not knowledge.tracks or not len(routes):
        return ok
    t = np.arange(0.0, params.horizon_s + 1e-9, _SCREEN_DT_S)
    pts = positions_at(routes, limits, t)
    for tr in knowledge.tracks.values():
        sep, dist = track_separation(tr, pts, now_sim + t, params)
        bad = sep < 0
        inside = bad[:, :1]
        bad = np.where(inside, bad & (dist < dist[:, :1] - ESCAPE_TOLERANCE_M), bad)
        ok &= ~bad.any(axis=1)
    return ok


def repair_candidates(static: Scenario, knowledge: Knowledge, *, now_sim: float, vehicle_pos: FloatArray,
                      lead: FloatArray, remaining: FloatArray, nxt: int, rejoin: int | None,
                      conflict: Conflict, params: ReplanParams, max_candidates: int = 3) -> list[FloatArray]:
    """Full candidate routes (vehicle, lead, via, rejoin, rest), shortest first."""
    from groundstation.replan.replanner import gate_scenario

    what = _centre_and_reach(conflict, knowledge, now_sim, params)
    if what is None or len(remaining) < 2:
        return []
    centre, reach, span, vel = what
    point = np.asarray(conflict.point, dtype=float)
    k = _leg_at(remaining, point)
    route_dir = _unit(remaining[k + 1] - remaining[k])
    if route_dir is None:
        return []
    sc = gate_scenario(static, knowledge)
    lo, hi = static.bounds.lo, static.bounds.hi
    targets = [(remaining[rejoin], remaining[rejoin + 1:])] if rejoin is not None else []
    targets.append((remaining[-1], np.zeros((0, 3))))
    head = [vehicle_pos[None]] if np.linalg.norm(lead - vehicle_pos) > 0.5 else []
    # the route's vertices between the lead point and the conflict's leg are kept (the
    # warm start: in a dense field the straight line from the lead point to the via
    # point cuts their corners); the shortcut without them is a candidate too
    kept = [remaining[nxt:k + 1]] if k >= nxt else []
    cands: list[tuple[float, FloatArray, FloatArray]] = []
    vias = np.array(_traffic_vias(centre, reach, span, route_dir, vel, point) if vel is not None
                    else _vias(centre, reach, span, route_dir, vel, point))
    vias = vias[np.all((vias >= lo) & (vias <= hi), axis=1)]
    for target, tail in targets:
        for keep in ([kept[0], np.zeros((0, 3))] if kept else [np.zeros((0, 3))]):
            # every via point's route at once: (vias, vertices, 3)
            pre = np.vstack([*head, lead[None], keep])
            post = np.vstack([target[None], tail]) if len(tail) else target[None]
            fulls = np.concatenate([np.broadcast_to(pre, (len(vias),) + pre.shape), vias[:, None],
                                    np.broadcast_to(post, (len(vias),) + post.shape)], axis=1)
            lengths = np.linalg.norm(np.diff(fulls, axis=1), axis=2).sum(axis=1)
            screen = _clear_of_traffic(fulls, knowledge, now_sim, params, static.vehicle)
            last = keep[-1] if len(keep) else lead
            for i in np.flatnonzero(screen):
                # the legs the repair adds: from the last kept point through via to target
                fresh = np.vstack([last[None], vias[i][None], target[None]])
                cands.append((float(lengths[i]), fulls[i], fresh))
    cands.sort(key=lambda c: c[0])
    out: list[FloatArray] = []
    lim = static.vehicle
    floor = clearance_floor(sc, np.vstack([vehicle_pos, lead] + [t for t, _ in targets]), params.clearance_m)
    for _, full, fresh in cands:
        if not legs_clear(sc, full, fresh, floor, params.spacing_m):
            continue
        pts, tau = timed_samples(full, lim, spacing_m=params.spacing_m, horizon_s=math.inf)
        if first_conflict(pts, tau, now_sim, knowledge, params, escaping=True) is not None:
            continue
        out.append(full)
        if len(out) >= max_candidates:
            break
    return out


def clearance_floor(sc: Scenario, ends: FloatArray, clearance_m: float) -> float:
    """The clearance a candidate's new legs keep from the obstacle field's cylinders:
    ``clearance_m``, or less where one of ``ends`` (the vehicle, the lead point, the
    target) is already nearer (a vehicle nearer than that may leave)."""
    from planners.geometry import cylinder_clearance

    if sc.kind == "obstacles" and sc.obstacles:
        return min(clearance_m, float(np.min(cylinder_clearance(sc, ends))))
    return clearance_m


def legs_clear(sc: Scenario, full: FloatArray, fresh: FloatArray, floor: float, spacing_m: float) -> bool:
    """The static checks of a candidate route ``full`` in ``sc`` (the static scenario and
    the known zones): the gate's leg and altitude-band reasons, and in obstacle fields its
    new legs ``fresh`` at least ``floor`` from every cylinder."""
    from groundstation.pipeline.checks import path_reasons
    from planners.geometry import cylinder_clearance

    if path_reasons(sc, full)[0]:
        return False
    if sc.kind == "obstacles" and sc.obstacles:
        return float(np.min(cylinder_clearance(sc, _sample(fresh, spacing_m)))) >= floor
    return True


def _sample(path: FloatArray, spacing_m: float) -> FloatArray:
    a, b = path[:-1], path[1:]
    n = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / spacing_m).astype(int), 1)
    u = np.concatenate([np.arange(m) / m for m in n])
    leg = np.repeat(np.arange(len(a)), n)
    return np.vstack([a[leg] + u[:, None] * (b[leg] - a[leg]), path[-1:]])
