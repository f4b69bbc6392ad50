"""Path metrics (length, safety distances, success) and the paper's AHP composite score.

``path_metrics(scenario, path)`` measures one path on the dense samples of
``geometry.sample_legs``:

length
    L, the summed leg lengths (m).
min_clearance, avg_clearance
    D_min and D_avg: the minimum and the arc-length average of the safety distance
    ``geometry.obstacle_clearance`` (cylinders, prisms, no-fly zones) over the samples
    (waypoints included). The ground
    counts only on terrain scenarios (on the flat ground of Env 1-4 the paper's safety
    distance is to the obstacles). With moving obstacles the clearance is time-aware:
    each sample is taken at the time the vehicle reaches it at cruise speed
    (``geometry.leg_times``). ``inf`` when there is nothing to be clear of.
min_static_clearance
    (moving scenarios only) the same minimum ignoring the moving obstacles.
min_radar_clearance
    (radar scenarios only) signed distance to the nearest radar sphere (< 0 inside).
collision_free, collision_leg
    Whether every leg is clear (``geometry.first_collision``: exact cylinders and flat
    ground, certified terrain/moving checks) and the first colliding leg (or None).
reaches_goal
    The last waypoint within ``vehicle.acceptance_radius_m`` of the goal.
success
    ``collision_free and reaches_goal``.
in_bounds
    Every sample inside the scenario bounds (reported, not part of ``success``).
duration_s
    Flight time at cruise speed.

The composite score (paper, "Multi-Index Evaluation System Based on AHP")::

    score = w1 (1 - L / L_max) + w2 D_avg / D_avg,max + w3 D_min / D_min,max

the maxima taken over the successful paths being compared.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from planners import geometry
from planners.ahp import ahp_weights
from planners.scenario import Scenario


def _arc_weights(samples: np.ndarray) -> np.ndarray:
    """Trapezoid weights of samples along a polyline (sum = its length)."""
    seg = np.linalg.norm(np.diff(samples, axis=0), axis=-1)
    w = np.zeros(samples.shape[0])
    w[:-1] += seg / 2
    w[1:] += seg / 2
    return w


def _weighted_mean(values: np.ndarray, w: np.ndarray) -> float:
    if not np.isfinite(values).all():
        return float(values.min()) if np.isneginf(values).any() else math.inf
    total = w.sum()
    if total <= 0:
        return float(values.mean())
    return float((values * w).sum() / total)


def path_metrics(scenario: Scenario, path: ArrayLike, *,
                 cylinders: np.ndarray | None = None) -> dict[str, Any]:
    """Metrics of one path (n, 3) as a JSON-friendly dict (see the module docstring).

    ``cylinders``: the cylinder clearance of the path's samples
    (``geometry.cylinder_clearance`` of ``geometry.sample_legs(scenario, path)``) when the
    caller has it (the verification shares it with the cost: in large fields it is most
    of the verification's time).
    """
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise ValueError(f"path must have shape (n >= 2, 3), got {p.shape}")
    samples, _ = geometry.sample_legs(scenario, p)
    if cylinders is not None and cylinders.shape != samples.shape[:-1]:
        raise ValueError(f"cylinders: expected the clearance of {samples.shape[0]} samples, "
                         f"got shape {cylinders.shape}")
    times = geometry.sample_times(scenario, p) if scenario.moving_obstacles else None
    clear = geometry.obstacle_clearance(scenario, samples, times, cylinders=cylinders)
    w = _arc_weights(samples)
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=-1).sum())
    hit = geometry.first_collision(scenario, p)
    collision_free = hit is None
    reaches = bool(np.linalg.norm(p[-1] - scenario.goal_array) <= scenario.vehicle.acceptance_radius_m)
    out: dict[str, Any] = {
        "length": length,
        "min_clearance": float(clear.min()),
        "avg_clearance": _weighted_mean(clear, w),
        "collision_free": collision_free,
        "reaches_goal": reaches,
        "success": collision_free and reaches,
        "collision_leg": None if hit is None else hit[0],
        "in_bounds": bool(scenario.bounds.contains(samples).all()),
        "n_waypoints": int(p.shape[0]),
        "duration_s": length / scenario.vehicle.cruise_speed_mps,
    }
    if scenario.moving_obstacles:
        out["time_aware"] = True
        out["min_static_clearance"] = float(geometry.obstacle_clearance(scenario, samples,
                                                                         cylinders=cylinders).min())
    if scenario.radars:
        out["min_radar_clearance"] = float(geometry.radar_clearance(scenario, samples).min())
    return out


def _ratio(values: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """values / max over ``ok`` entries; inf maxima give 1 for inf entries, 0 otherwise."""
    top = values[ok].max() if ok.any() else 0.0
    if math.isinf(top) and top > 0:
        return np.where(np.isposinf(values), 1.0, 0.0)
    if not top > 0:
        return np.zeros_like(values)
    return values / top


def ahp_score(metrics_list: Sequence[Mapping[str, Any]],
              weights: Sequence[float] | None = None) -> list[float]:
    """The paper's composite score of each compared path (higher is better).

    ``metrics_list`` holds dicts with ``length``, ``avg_clearance`` and ``min_clearance``
    (e.g. from :func:`path_metrics`, or a paper table row). ``weights`` (w1, w2, w3)
    default to the AHP weights of the paper's matrix. Paths whose metrics say
    ``success: False`` are not compared: the maxima come from the successful paths and
    they score ``-inf`` (ranked last). An empty list gives an empty list.
    """
    if weights is None:
        weights = tuple(float(x) for x in ahp_weights().weights)
    if len(weights) != 3:
        raise ValueError("ahp_score needs three weights (length, D_avg, D_min)")
    if not metrics_list:
        return []
    L = np.array([float(m["length"]) for m in metrics_list])
    davg = np.array([float(m["avg_clearance"]) for m in metrics_list])
    dmin = np.array([float(m["min_clearance"]) for m in metrics_list])
    ok = np.array([bool(m.get("success", True)) for m in metrics_list])
    ok &= np.isfinite(L) & ~np.isnan(davg) & ~np.isnan(dmin)
    w1, w2, w3 = (float(x) for x in weights)
    lmax = L[ok].max() if ok.any() else 0.0
    length_term = 1.0 - L / lmax if lmax > 0 else np.zeros_like(L)
    score = w1 * length_term + w2 * _ratio(davg, ok) + w3 * _ratio(dmin, ok)
    return [float(s) if good else -math.inf for s, good in zip(score, ok, strict=True)]


__all__ = ["ahp_score", "path_metrics"]
