"""Greedy line-of-sight shortcutting that never lowers clearance below a floor.

A step-by-step planner leaves hundreds of waypoints a couple of metres apart; a
mission wants a few. From each kept waypoint we jump to the farthest later waypoint
whose straight leg keeps at least ``floor_m`` from every obstacle. With moving
obstacles a shortcut makes the vehicle arrive earlier everywhere after it, so the
candidate is accepted only if the whole remaining path (legs re-timed at cruise speed)
keeps the floor too.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from planners.obstacle_planners._field import (
    ObstacleField,
    path_clearance,
    path_times,
    segments_hit_cylinders,
)

FloatArray = NDArray[np.float64]
#: Most (leg, cylinder) pairs a fan test takes at once (a few float64 arrays of this many:
#: tens of MB); beyond it the per-leg candidates of ``ObstacleField.legs_clear``.
FAN_MAX_PAIRS = 1_000_000


#: ``fan(a, b, floor_m)``: whether the legs a (3,) -> b (m, 3) keep ``floor_m`` (static fields).
FanTest = Callable[[FloatArray, FloatArray, float], NDArray[np.bool_]]


def shortcut(field: ObstacleField, path: FloatArray, floor_m: float,
             spacing: float = 0.5, horizon_m: float = math.inf, fan_test: FanTest | None = None) -> FloatArray:
    """Shortcut ``path`` (n, 3); legs of the result keep clearance >= ``floor_m``.

    Candidates are the later waypoints within ``horizon_m`` of arc length (the next one
    always): without a horizon, a path of n waypoints costs n^2 leg tests.
    Static obstacles: all candidate legs from one waypoint are tested in one batch.
    Moving obstacles: candidates are tried from the farthest down, each with the
    re-timed remainder of the path. ``fan_test``: the static fan test to use instead
    (FPAPF's compiled one, the same answers).
    """
    path = np.asarray(path, dtype=float)
    n = len(path)
    if n <= 2:
        return path
    keep = [0]
    i = 0
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if not field.moving:
        fan = field.index is not None and not (field.scenario.prisms or field.scenario.no_fly_zones)
        while i < n - 1:
            last = max(i + 1, int(np.searchsorted(arc, arc[i] + horizon_m, side="right")) - 1)
            later = np.arange(i + 1, last + 1)
            if fan_test is not None:
                ok = fan_test(path[i], path[later], floor_m)
            else:
                ok = (_fan_clear(field, path[i], path[later], floor_m) if fan
                      else field.legs_clear(path[i], path[later], floor_m=floor_m))
            # the next raw leg is always accepted, so the walk cannot get stuck
            j = int(later[np.nonzero(ok)[0][-1]]) if ok.any() else i + 1
            keep.append(j)
            i = j
        return path[keep]
    # Invariant: the re-timed remainder from the current waypoint keeps the floor (true
    # for the raw path once the floor is capped at its clearance), so j = i + 1 is always
    # acceptable and the walk cannot get stuck.
    floor_m = min(floor_m, 0.999 * path_clearance(field, path, spacing))
    t_i = 0.0
    while i < n - 1:
        j = i + 1
        last = max(i + 1, int(np.searchsorted(arc, arc[i] + horizon_m, side="right")) - 1)
        for cand in range(last, i + 1, -1):
            t_c = t_i + float(np.linalg.norm(path[cand] - path[i])) / field.speed_mps
            if not field.legs_clear(path[i], path[cand], t_i, t_c,
                                    floor_m):
                continue  # the new leg alone fails: skip the costlier tail check
            tail = path[cand:]
            t_tail = t_c + path_times(tail, field.speed_mps)
            if len(tail) < 2 or field.legs_clear(tail[:-1], tail[1:], t_tail[:-1], t_tail[1:],
                                                 floor_m).all():
                j = cand
                break
        t_i += float(np.linalg.norm(path[j] - path[i])) / field.speed_mps
        keep.append(j)
        i = j
    return path[keep]


def _fan_clear(field: ObstacleField, a: FloatArray, b: FloatArray, floor_m: float) -> NDArray[np.bool_]:
    """``field.legs_clear(a, b, floor_m=floor_m)`` for a fan of legs from one point a (3,) to
    b (m, 3) in a large static cylinder field: the candidate cylinders from one ball
    query around a (radius: the longest leg plus the largest radius and the floor, a
    superset of every cylinder a leg can come within ``floor_m`` of) instead of one per
    16 m of every leg; the exact grown-cylinder test on those (the same answer)."""
    index = field.index
    assert index is not None
    reach = float(np.sqrt(((b[:, :2] - a[:2]) ** 2).sum(axis=1)).max()) + index.r_max + floor_m + 1e-6
    cyl = np.asarray(index.tree.query_ball_point(a[:2], reach, return_sorted=True), dtype=np.intp)
    if cyl.size == 0:
        return np.ones(len(b), dtype=bool)
    if cyl.size * len(b) > FAN_MAX_PAIRS:  # a dense field: the per-leg candidates are fewer
        return field.legs_clear(a, b, floor_m=floor_m)
    return ~segments_hit_cylinders(a, b, index.centers[cyl], index.radii[cyl] + floor_m,
                                   index.heights[cyl] + floor_m)
