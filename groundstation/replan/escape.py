"""The way out when traffic corners the vehicle: the move that keeps it farthest from it.

When no wait, repair or planned route clears a track's predicted path, the replanner
used to hold the vehicle. A vehicle stopped on a moving target's way is where the target
is going: in Env 4's flights at a smaller margin growth every collision came after such
a hold (the target's turn brought it back over the held vehicle; ``docs/replanning.md``).
A pilot or an airborne collision-avoidance logic does the opposite: it manoeuvres to
the greatest separation it can reach, clear or not (the principle of ACAS X's and
DAIDALUS' "best available" resolution when every manoeuvre is in conflict: Muñoz et
al., *DAIDALUS: Detect and Avoid Alerting Logic for Unmanned Systems*, DASC 2015, the
"recovery" bands).

:func:`escape_candidates` scores a fan of short straight moves from where the vehicle
is (16 headings level, eight climbing and eight descending at 30 degrees; 8, 15 and
25 m long, about 2-5 s at cruise), each followed by the straight leg to the route's
end, and holding where it is. A candidate's score is its worst predicted separation
over the next ``window_s`` seconds, less the grown margin (the same reach the conflict
test uses: assumed size + margin + growth with the prediction's age), over every known
track: >= 0 is clear for that long. Candidates that leave the bounds, hit the static
scenario, break the altitude band or enter a known zone's margin are dropped. Pure
vectorised numpy: the candidates' samples are one array (no loop per candidate), about
2 ms for three tracks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from groundstation.replan.knowledge import Knowledge
from groundstation.replan.predict import ReplanParams, positions_at, track_separation, zone_depth
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
#: Lengths (m) of the escape moves: 8, 15 and 25 m (1.6, 3 and 5 s at 5 m/s).
ESCAPE_LENGTHS_M = (8.0, 15.0, 25.0)
#: Level headings, and climbing / descending ones at this elevation.
_HEADINGS = 16
_ELEVATION_DEG = 30.0
#: Samples along a candidate (its move and the start of the leg after it) every this long.
_DT_S = 0.25


@dataclass(frozen=True, kw_only=True, eq=False)
class Escape:
    """A candidate: the route ``path`` (vehicle, escape point, route's end) or a hold
    (``path`` None), and its worst separation beyond the margin over the window (m)."""

    path: FloatArray | None
    score_m: float


def _moves(lengths: tuple[float, ...]) -> FloatArray:
    az = np.arange(_HEADINGS) * (2 * math.pi / _HEADINGS)
    el = math.radians(_ELEVATION_DEG)
    dirs = [np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)]
    for s in (1.0, -1.0):
        a = az[::2]
        dirs.append(np.stack([np.cos(a) * math.cos(el), np.sin(a) * math.cos(el),
                              np.full_like(a, s * math.sin(el))], axis=1))
    d = np.vstack(dirs)
    return (np.asarray(lengths, dtype=float)[:, None, None] * d[None]).reshape(-1, 3)


def separation_score(points: FloatArray, t: FloatArray, now_sim: float, knowledge: Knowledge,
                     params: ReplanParams) -> FloatArray:
    """Worst separation beyond the grown margin (m) of each timed candidate: ``points``
    (c, n, 3) at vehicle times ``now_sim + t`` (n,); +inf without tracks."""
    worst = np.full(points.shape[0], np.inf)
    at = now_sim + t
    for tr in knowledge.tracks.values():
        sep, _ = track_separation(tr, points, at, params)  # (c, n)
        worst = np.minimum(worst, sep.min(axis=1))
    return worst


def escape_candidates(static: Scenario, knowledge: Knowledge, *, now_sim: float, vehicle_pos: FloatArray,
                      goal: FloatArray, params: ReplanParams, window_s: float = 6.0,
                      lengths: tuple[float, ...] = ESCAPE_LENGTHS_M) -> list[Escape]:
    """The escapes and the hold, best (greatest worst separation) first; within 0.5 m
    of the best, the shorter route first."""
    from groundstation.pipeline.checks import path_reasons
    from groundstation.replan.replanner import gate_scenario

    lim = static.vehicle
    pos = np.asarray(vehicle_pos, dtype=float)
    goal = np.asarray(goal, dtype=float)
    t = np.arange(0.0, window_s + 1e-9, _DT_S)
    ends = pos[None] + _moves(lengths)
    lo, hi = static.bounds.lo, static.bounds.hi
    inside = np.all((ends >= lo) & (ends <= hi), axis=1)
    ends = ends[inside]
    # each move's route: vehicle -> end -> goal, at the vehicle's speeds
    routes = np.stack([np.repeat(pos[None], len(ends), axis=0), ends, np.repeat(goal[None], len(ends), axis=0)],
                      axis=1)
    pts = positions_at(routes, lim, t)
    score = separation_score(np.concatenate([pts, np.repeat(pos[None, None], len(t), axis=1)]), t, now_sim,
                             knowledge, params)
    hold_score = float(score[-1])
    score = score[:-1]
    # known zones: the move may not go deeper into a zone's margin than the vehicle is
    for kz in knowledge.zones.values():
        d0 = float(zone_depth(kz.zone, pos, params.margin_m))
        score = np.where(zone_depth(kz.zone, pts, params.margin_m).min(axis=1) < min(d0, 0.0) - 0.5, -np.inf, score)
    length = np.linalg.norm(ends - pos, axis=1) + np.linalg.norm(goal[None] - ends, axis=1)
    order = np.lexsort((length, -np.round(score / 0.5)))
    sc = gate_scenario(static, knowledge)
    out: list[Escape] = []
    hold_placed = False
    for i in order:
        s = float(score[i])
        if not math.isfinite(s):
            continue
        if not hold_placed and hold_score >= s:
            out.append(Escape(path=None, score_m=hold_score))
            hold_placed = True
        path = np.vstack([pos, ends[i], goal])
        if path_reasons(sc, path)[0]:
            continue
        out.append(Escape(path=path, score_m=s))
        if len(out) >= 4:
            break
    if not hold_placed:
        out.append(Escape(path=None, score_m=hold_score))
        out.sort(key=lambda e: -e.score_m)
    return out
