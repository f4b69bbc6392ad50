"""Path planning over terrain with any optimizer of ``planners.optimize`` (AHAPSO first).

A path is ``start, w_1 .. w_n, goal``; the decision vector of one particle encodes the
``n`` intermediate waypoints (or the ``n + 1`` legs between them). The swarm objective decodes the whole population
``(pop, dim)`` into paths ``(pop, n + 2, 3)`` in one vectorized step and hands them to
the five-term cost (``planners.cost.cost``) in one call, so one optimizer iteration costs
one cost evaluation of the population, not ``pop`` of them.

Encodings (``TerrainPlannerParams.encoding``)
----------------------------------------------
``"spherical-closed"`` (default)
    Relative (spherical) legs as in Phung & Ha's SPSO, closed on the goal: the particle
    holds ``(r, psi, phi)`` of all ``n + 1`` legs, length ``r`` in ``[0, 2 L / (n + 1)]``
    (``L`` the start-goal distance), elevation ``psi`` in ``[-pi/4, pi/4]``, azimuth
    ``phi`` within ``pi/4`` of the start-goal bearing, and the height is carried above
    the ground. The raw walk's miss of the goal is spread evenly over the legs and the
    height above ground is reflected at a small floor (:func:`_closed_walk`).
    Why: a leg-relative encoding makes every particle an ordered path toward the goal
    whose turn and climb angles are bounded by construction (what the smoothness term
    f4 asks for), and the closure keeps every leg short, so the few samples per leg the
    optimizer's cost uses (``samples_per_leg``) resolve every leg. Measured on
    map1/map2 (pop 50, 300 iterations, 3 seeds each): 80% of random particles are
    collision-free against 10% for plain SPSO and 0% for Cartesian waypoints; GWO finds
    valid paths in every run where with plain SPSO it found none, DBO's median cost
    drops from 192 to 159 on map1; AHAPSO and PSO are the same within 1%.
``"spherical"``
    Phung & Ha's SPSO as published (Appl. Soft Comput. 107, 2021, ``SphericalToCart``):
    ``n`` legs from the start, ``r`` in ``[0, 2 L / n]``, the last leg into the goal is
    whatever remains; the height above ground accumulates ``r sin psi``. Its weakness
    here: an optimizer can bunch the waypoints near the start and fly one long last leg
    that a coarse sampling misses terrain on (the final check then reports ``failed``).
``"cartesian"``
    ``(x, y, z)`` of every waypoint inside the scenario bounds and altitude band, the
    plain encoding of the paper's MATLAB-style setups. Kept for comparison: random
    waypoints are unordered, so paths zig-zag and converge slowly (mean cost 263 on
    map1 against 157 for the spherical forms).
``"cartesian-agl"``
    ``(x, y, h)`` with ``h`` the height above terrain (``z = terrain(x, y) + h``, clipped
    to the band): Cartesian, but no waypoint can be under the ground.

Decoded waypoints are clipped to the bounds and the altitude band, so every path the
cost sees is inside the box; collisions on legs (terrain between waypoints, radar
spheres) are the cost's business (f2, f5 are infinite there) and, for the returned
path, the segment check's.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from planners.cost import cost, cost_dict
from planners.geometry import (
    first_collision,
    legs_near_spheres,
    path_collision_free,
    sample_legs,
    terrain_clearance,
)
from planners.metrics import path_metrics
from planners.optimize import method_names, minimize
from planners.plan import register_planner
from planners.result import PlanResult
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
Encoding = Literal["spherical", "spherical-closed", "cartesian", "cartesian-agl"]
ENCODINGS: tuple[str, ...] = ("spherical", "spherical-closed", "cartesian", "cartesian-agl")

#: Optimizer methods that become planners of the same name: every method of
#: ``planners.optimize`` (the library adapters included), AHAPSO first.
METHODS: tuple[str, ...] = ("ahapso", *(m for m in method_names() if m != "ahapso"))

#: Floor of the spherical encoding's height above ground, as a fraction of the altitude range.
AGL_FLOOR_FRACTION = 0.01

#: SPSO's angle range around the start-goal direction (pi/4, Phung & Ha 2021).
ANGLE_RANGE = math.pi / 4


@dataclass(frozen=True, kw_only=True)
class TerrainPlannerParams:
    """Parameters of the terrain planners (every optimizer method shares them).

    pop_size
        Swarm size: 50, the paper's "3D Path Planning Experiments" setting.
    max_iter
        Iterations: 300, the paper's setting.
    n_waypoints
        Intermediate waypoints between start and goal: 10, as in Phung & Ha's SPSO
        experiments (the paper does not say). Dimension is ``3 * n_genes(...)``.
    encoding
        ``"spherical-closed"`` (default), ``"spherical"``, ``"cartesian"`` or
        ``"cartesian-agl"``; see the module docstring for what each means and why
        ``spherical-closed`` is the default.
    method_params
        The optimizer's own parameter dataclass (``planners.optimize``), or ``None`` for
        the paper's defaults (Table "Algorithm Parameters").
    samples_per_leg
        Samples per leg of the cost the *optimizer* sees (``planners.cost.cost`` with
        ``spacing = bounds diagonal / samples_per_leg``: the geometry module's uniform
        sampling rule with a chosen count): 6 (ours). On map1/map2 (smallest feature
        63 m) six samples keep the geometry module's spacing of ``min_feature / 2`` on
        legs up to 189 m, which covers the ~134 m legs of a near-straight 10-waypoint
        path. The cost's own default samples every leg as if it were as long as the
        bounds' diagonal (55 samples per leg on map1), which makes a swarm evaluation
        several times dearer and the paper's setting take 3-6x longer on map1 (1-2 s vs
        0.33 s, ``make bench``; that row is memory-bound and swings with the machine's
        load), for final paths within 1%. Fewer samples are faster but let optimizers skim crests between
        samples: at 4, GWO's paths on map1 failed the final segment check in 15 of 30
        runs (0 of 12 at 6 and 8). ``None`` uses the cost's default. Whatever the
        optimizer saw, the returned path is judged by the full cost and the exact
        segment check (see :func:`plan_terrain`).
    max_nfev
        Optional cap on objective evaluations (counted per particle), ``None``: no cap.
    vectorized
        ``True``: the objective takes the whole population at once. ``False``: one
        particle at a time (the per-agent way; used only to measure what
        vectorization buys, ``bench/bench_terrain.py``). Both give the same path.
    """

    pop_size: int = 50
    max_iter: int = 300
    n_waypoints: int = 10
    encoding: Encoding = "spherical-closed"
    method_params: Any = None
    samples_per_leg: int | None = 6
    max_nfev: int | None = None
    vectorized: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.pop_size, int) and self.pop_size >= 4):  # minimize's floor
            raise ValueError(f"pop_size must be an integer >= 4, got {self.pop_size!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ValueError(f"max_iter must be an integer >= 1, got {self.max_iter!r}")
        if not (isinstance(self.n_waypoints, int) and self.n_waypoints >= 1):
            raise ValueError(f"n_waypoints must be an integer >= 1, got {self.n_waypoints!r}")
        if self.encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {', '.join(ENCODINGS)}, got {self.encoding!r}")
        if self.samples_per_leg is not None and not (isinstance(self.samples_per_leg, int)
                                                     and self.samples_per_leg >= 1):
            raise ValueError(f"samples_per_leg must be a positive integer or None, got {self.samples_per_leg!r}")
        if self.max_nfev is not None and not (isinstance(self.max_nfev, int) and self.max_nfev >= 1):
            raise ValueError(f"max_nfev must be a positive integer or None, got {self.max_nfev!r}")


# ----------------------------------------------------------------------------- encoding
def _z_limits(scenario: Scenario) -> tuple[float, float]:
    """Altitude limits of waypoints: the bounds, narrowed by an absolute altitude band."""
    lo, hi = scenario.bounds.z
    band = scenario.altitude
    if band is not None and not getattr(band, "above_ground", False):
        lo, hi = max(lo, band.min), min(hi, band.max)
    return float(lo), float(hi)


def _agl_limits(scenario: Scenario) -> tuple[float, float]:
    """Range of height above ground an AGL encoding draws from."""
    band = scenario.altitude
    if band is not None and getattr(band, "above_ground", False):
        return float(band.min), float(band.max)
    zlo, zhi = _z_limits(scenario)
    return 0.0, zhi - zlo


def _clip_z(scenario: Scenario, z: FloatArray, ground: FloatArray | None) -> FloatArray:
    """Clip altitudes to the bounds and the band (absolute, or above ``ground``)."""
    zlo, zhi = _z_limits(scenario)
    band = scenario.altitude
    if band is not None and getattr(band, "above_ground", False):
        if ground is None:
            raise ValueError("ground heights needed for an above-ground band")
        z = np.minimum(np.maximum(z, ground + band.min), ground + band.max)
    return np.minimum(np.maximum(z, zlo), zhi)


def _endpoint_agl(scenario: Scenario) -> tuple[float, float]:
    """Heights of start and goal above the ground (cached on the scenario, as geometry does)."""
    cache = scenario.__dict__
    if "_endpoint_agl" not in cache:
        s, g = scenario.start_array, scenario.goal_array
        cache["_endpoint_agl"] = (float(s[2] - scenario.terrain_height(s[0], s[1])),
                                  float(g[2] - scenario.terrain_height(g[0], g[1])))
    return cache["_endpoint_agl"]  # type: ignore[no-any-return]


def n_genes(n_waypoints: int, encoding: Encoding) -> int:
    """Triples in the decision vector: one per waypoint, or one per leg (``spherical-closed``)."""
    return n_waypoints + 1 if encoding == "spherical-closed" else n_waypoints


def decision_bounds(scenario: Scenario, n_waypoints: int, encoding: Encoding) -> FloatArray:
    """Box of the decision vector, shape ``(3 * n_genes, 2)`` (rows: lower, upper).

    Layout is triple-major: ``x[3 i : 3 i + 3]`` is waypoint ``i + 1`` (Cartesian) or
    leg ``i + 1`` (spherical), see :func:`n_genes`.
    """
    zlo, zhi = _z_limits(scenario)
    b = scenario.bounds
    if encoding == "cartesian":
        per = [b.x, b.y, (zlo, zhi)]
    elif encoding == "cartesian-agl":
        per = [b.x, b.y, _agl_limits(scenario)]
    elif encoding in ("spherical", "spherical-closed"):
        s, g = scenario.start_array, scenario.goal_array
        r_max = 2.0 * float(np.linalg.norm(g - s)) / n_genes(n_waypoints, encoding)
        phi0 = math.atan2(g[1] - s[1], g[0] - s[0])
        per = [(0.0, r_max), (-ANGLE_RANGE, ANGLE_RANGE), (phi0 - ANGLE_RANGE, phi0 + ANGLE_RANGE)]
    else:
        raise ValueError(f"unknown encoding {encoding!r}")
    return np.tile(np.array(per, dtype=float), (n_genes(n_waypoints, encoding), 1))


def _closed_walk(scenario: Scenario, v: FloatArray) -> FloatArray:
    """The ``spherical-closed`` walk: (x, y, height above ground) of the n waypoints,
    ``(pop, n, 3)``.

    ``v`` (pop, n + 1, 3) holds (r, psi, phi) of every leg, the last one into the goal.
    The raw walk ``q_i = start + sum_{j<=i} leg_j`` misses the goal by ``e = goal -
    q_{n+1}``; waypoint ``i`` is moved by ``i/(n+1) e`` (the miss is spread evenly over
    the legs), so the path always ends at the goal and no leg can grow into one long
    under-sampled jump to the goal (the weakness of the open walk, where all waypoints
    can bunch near the start). The same closure applies to the height above ground,
    which is then reflected at a floor (``h_i = S_i - min(0, min_{j<=i} (S_j - floor))``):
    a leg that would dive into the ground levels off and the rest keeps its shape.
    """
    closure, offset, floor = _walk_constants(scenario, v.shape[1])
    # all three coordinates at once, (pop, n + 1, 3): a handful of calls on small arrays
    # (the per-particle evaluation mode calls this once per particle)
    ang = np.ascontiguousarray(v[..., 1:3])
    c, sn = np.cos(ang), np.sin(ang)  # (psi, phi)
    step = np.empty(v.shape)
    np.multiply(c[..., 1], c[..., 0], out=step[..., 0])
    np.multiply(sn[..., 1], c[..., 0], out=step[..., 1])
    step[..., 2] = sn[..., 0]
    step *= v[..., 0:1]
    # prefix sums and the closure in one product: w_i = sum_j C_ij step_j + offset_i
    w = np.matmul(closure, step)
    w += offset
    h = w[..., 2]
    h -= np.minimum(np.minimum.accumulate(h - floor, axis=1), 0.0)
    return w


def _walk_constants(scenario: Scenario, m: int) -> tuple[FloatArray, FloatArray, float]:
    """Closure matrix, offsets ``(m - 1, 3)`` (start plus each waypoint's share of the
    start-to-goal vector, heights above ground) and AGL floor of :func:`_closed_walk`
    for ``m`` legs; cached on the scenario (as :func:`_endpoint_agl` is)."""
    cache = scenario.__dict__.setdefault("_walk_constants", {})
    if m not in cache:
        start_agl, goal_agl = _endpoint_agl(scenario)
        s, g = scenario.start_array, scenario.goal_array
        frac = (np.arange(1, m) / m)[:, None]
        offset = np.array([s[0], s[1], start_agl]) + frac * np.array([g[0] - s[0], g[1] - s[1], goal_agl - start_agl])
        offset.setflags(write=False)
        zlo, zhi = _z_limits(scenario)
        cache[m] = (_closure_matrix(m), offset, AGL_FLOOR_FRACTION * (zhi - zlo))
    return cache[m]  # type: ignore[no-any-return]


@functools.lru_cache(maxsize=32)
def _closure_matrix(m: int) -> FloatArray:
    """``C`` (m - 1, m) of :func:`_closed_walk`: ``C_ij = [j <= i] - (i + 1) / m`` (the
    prefix sum of the legs minus the waypoint's share of the walk's total)."""
    i = np.arange(m - 1)[:, None]
    c = (np.arange(m)[None, :] <= i).astype(float) - (i + 1) / m
    c.setflags(write=False)
    return c


def decode(scenario: Scenario, x: FloatArray, encoding: Encoding) -> FloatArray:
    """Decision vectors ``(pop, 3 n)`` (or one ``(3 n,)``) to paths ``(pop, n + 2, 3)``.

    Paths start at ``scenario.start`` and end at ``scenario.goal``; intermediate
    waypoints are clipped to the bounds and the altitude band.
    """
    x = np.asarray(x, dtype=float)
    single = x.ndim == 1
    X = np.atleast_2d(x)
    pop = X.shape[0]
    v = X.reshape(pop, -1, 3)
    (x0, x1), (y0, y1) = scenario.bounds.x, scenario.bounds.y
    # np.minimum/np.maximum rather than np.clip: same result, a fraction of the call
    # overhead, which matters when a particle is decoded alone
    if encoding in ("cartesian", "cartesian-agl"):
        wx = np.minimum(np.maximum(v[..., 0], x0), x1)
        wy = np.minimum(np.maximum(v[..., 1], y0), y1)
        ground = scenario.terrain_height(wx, wy)
        z = v[..., 2] if encoding == "cartesian" else ground + v[..., 2]
    elif encoding == "spherical":
        r, psi, phi = v[..., 0], v[..., 1], v[..., 2]
        s = scenario.start_array
        # SPSO's SphericalToCart: x_i = x_{i-1} + r cos(psi) cos(phi), ...; the height
        # above ground accumulates r sin(psi) from the start's height above ground.
        horiz = r * np.cos(psi)
        wx = np.minimum(np.maximum(s[0] + np.cumsum(horiz * np.cos(phi), axis=1), x0), x1)
        wy = np.minimum(np.maximum(s[1] + np.cumsum(horiz * np.sin(phi), axis=1), y0), y1)
        ground = scenario.terrain_height(wx, wy)
        z = ground + _endpoint_agl(scenario)[0] + np.cumsum(r * np.sin(psi), axis=1)
    elif encoding == "spherical-closed":
        w = _closed_walk(scenario, v)  # (pop, n, 3): x, y, height above ground
        wx = np.minimum(np.maximum(w[..., 0], x0), x1)
        wy = np.minimum(np.maximum(w[..., 1], y0), y1)
        ground = scenario.terrain_height(wx, wy)
        z = ground + w[..., 2]
    else:
        raise ValueError(f"unknown encoding {encoding!r}")
    paths = np.empty((pop, wx.shape[1] + 2, 3))
    paths[:, 0] = scenario.start_array
    paths[:, -1] = scenario.goal_array
    paths[:, 1:-1, 0] = wx
    paths[:, 1:-1, 1] = wy
    paths[:, 1:-1, 2] = _clip_z(scenario, z, ground)
    return paths[0] if single else paths


def leg_spacing(scenario: Scenario, samples_per_leg: int | None) -> float | None:
    """The ``spacing`` argument of ``planners.cost.cost`` giving ``samples_per_leg``."""
    if samples_per_leg is None:
        return None
    return float(np.linalg.norm(scenario.bounds.hi - scenario.bounds.lo)) / samples_per_leg


def swarm_objective(scenario: Scenario, encoding: Encoding,
                    samples_per_leg: int | None = None) -> Callable[[FloatArray], Any]:
    """``f(X (pop, dim)) -> total cost (pop,)``: decode the swarm, cost all paths at once.

    Given one particle ``(dim,)`` it returns a float (the per-agent evaluation mode).
    """
    spacing = leg_spacing(scenario, samples_per_leg)

    def f(X: FloatArray) -> Any:
        X = np.asarray(X, dtype=float)
        total = cost(scenario, decode(scenario, np.atleast_2d(X), encoding), spacing=spacing).total
        return float(total[0]) if X.ndim == 1 else np.asarray(total)

    return f


# ----------------------------------------------------------------------------- verdict
def band_ok(scenario: Scenario, paths: FloatArray) -> NDArray[np.bool_]:
    """Whether each path (..., n, 3) stays inside the altitude band: bool (...).

    For an absolute band the waypoints decide (legs are straight, so they stay between
    their ends); for an above-ground band every sample of ``geometry.sample_legs`` is
    checked, since the ground moves under a leg.
    """
    band = scenario.altitude
    p = np.asarray(paths, dtype=float)
    if band is None:
        return np.ones(p.shape[:-2], dtype=bool)
    if getattr(band, "above_ground", False):
        pts, _ = sample_legs(scenario, p)
        h = terrain_clearance(scenario, pts)
        return np.all((h >= band.min) & (h <= band.max), axis=-1)
    z = p[..., 2]
    return np.all((z >= band.min) & (z <= band.max), axis=-1)


def feasible(scenario: Scenario, paths: FloatArray) -> NDArray[np.bool_]:
    """Finite, inside the bounds and the band, collision-free on every leg and outside
    every radar detection sphere: bool (...)."""
    p = np.asarray(paths, dtype=float)
    finite = np.all(np.isfinite(p), axis=(-2, -1))
    p = np.where(finite[..., None, None], p, scenario.start_array)  # keep the checks NaN-free
    ok = finite & np.all(scenario.bounds.contains(p), axis=-1) & band_ok(scenario, p)
    if scenario.radars:  # exact: no leg may touch a detection sphere, whatever the radar weight
        centers, radii = scenario.radar_arrays
        ok &= ~np.any(legs_near_spheres(p, centers, radii), axis=-1)
    return ok & np.asarray(path_collision_free(scenario, p), dtype=bool)


def path_verdict(scenario: Scenario, path: FloatArray) -> tuple[bool, str]:
    """``(ok, reason)`` for one path (n, 3): collision-free on every leg, inside the band,
    outside every radar detection sphere (its cost is finite)."""
    path = np.asarray(path, dtype=float)
    if not np.all(np.isfinite(path)):
        return False, "non-finite waypoint"
    if not np.all(scenario.bounds.contains(path)):
        return False, "waypoint outside the scenario bounds"
    if not bool(band_ok(scenario, path)):
        return False, "leaves the altitude band"
    hit = first_collision(scenario, path)
    if hit is not None:
        return False, f"collision on leg {hit[0]} (segment check)"
    terms = cost(scenario, path)
    if not np.isfinite(float(terms.f5)):
        return False, "enters a radar detection sphere"
    if not np.isfinite(float(terms.total)):
        return False, "infinite cost"
    return True, ""


#: Rounds of :func:`band_repair` (each at most doubles a leg's waypoints): 6.
BAND_REPAIR_ROUNDS = 6
#: Candidates :func:`plan_terrain` repairs when none keeps an above-ground band: 4.
BAND_REPAIR_CANDIDATES = 4


def band_repair(scenario: Scenario, path: FloatArray, rounds: int = BAND_REPAIR_ROUNDS) -> FloatArray:
    """``path`` (n, 3) with waypoints added where a leg leaves an above-ground band.

    The waypoints are clipped into the band (``decode``), but the ground moves under a
    long leg: over a rise the leg dips below the band's floor, over a valley it climbs
    above its ceiling. Each round, every leg whose samples (``geometry.sample_legs``)
    leave the band gets one waypoint at its worst sample, moved vertically to the
    middle half of the band there, so the path follows the ground where it must and
    stays straight elsewhere. Stops when the band holds or after ``rounds``; the caller
    checks the result (collisions, radars) as any other path. Without an above-ground
    band the path is returned as is.
    """
    band = scenario.altitude
    p = np.asarray(path, dtype=float)
    if band is None or not getattr(band, "above_ground", False) or p.shape[0] < 2:
        return p
    zlo, zhi = _z_limits(scenario)
    inner = (band.min + 0.25 * (band.max - band.min), band.max - 0.25 * (band.max - band.min))
    for _ in range(rounds):
        pts, leg = sample_legs(scenario, p)
        h = terrain_clearance(scenario, pts)
        out = np.maximum(band.min - h, 0.0) + np.maximum(h - band.max, 0.0)
        if not (out > 0).any():
            break
        order = np.lexsort((-out, leg))  # per leg, its worst sample first
        first = order[np.r_[True, leg[order][1:] != leg[order][:-1]]]
        worst = first[out[first] > 0]
        new = pts[worst].copy()
        ground = new[:, 2] - h[worst]
        new[:, 2] = np.minimum(np.maximum(ground + np.clip(h[worst], *inner), zlo), zhi)
        p = np.insert(p, leg[worst] + 1, new, axis=0)
    return p


def select_path(scenario: Scenario, candidates: FloatArray) -> tuple[int, bool]:
    """Index of the path to return among ``candidates`` (k, n, 3), and whether it is valid.

    The best by the full cost (the scenario's own sampling) among those that pass the
    exact checks; if none passes, candidate 0 (the optimizer's best), invalid. The
    best finite candidate is checked first: it usually passes, and the segment checks
    of the rest are skipped.
    """
    full = np.asarray(cost(scenario, candidates).total)
    order = np.flatnonzero(np.isfinite(full))
    order = order[np.argsort(full[order], kind="stable")]
    if order.size == 0:
        return 0, False
    if feasible(scenario, candidates[order[0]]):
        return int(order[0]), True
    rest = order[1:][feasible(scenario, candidates[order[1:]])] if order.size > 1 else order[:0]
    return (int(rest[0]), True) if rest.size else (0, False)


def plan_terrain(scenario: Scenario, *, method: str, params: TerrainPlannerParams | None = None,
                 rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
    """Plan with optimizer ``method``; the body of every registered terrain planner.

    The optimizer minimizes :func:`swarm_objective`. Its best point and its final
    population are then decoded and judged by the full cost and the exact checks
    (:func:`feasible`); the returned path is the best valid one by the full cost,
    ``exact``, or else the optimizer's best, ``failed`` with the reason. When no
    candidate keeps an above-ground band between its waypoints, the best few are
    repaired (:func:`band_repair`: waypoints that follow the ground where a leg leaves
    the band; ``extra["band_waypoints"]`` counts them) and the first that passes every
    check is returned (9/10 -> 10/10 on ``bench scale --terrain 5000``'s 100-300 m AGL
    route). ``history``
    is the optimizer's best-so-far objective per iteration.
    """
    p = params if params is not None else TerrainPlannerParams()
    if not isinstance(p, TerrainPlannerParams):
        raise TypeError(f"params must be TerrainPlannerParams, got {type(p).__name__}")
    t0 = time.perf_counter()
    bounds = decision_bounds(scenario, p.n_waypoints, p.encoding)
    fun = swarm_objective(scenario, p.encoding, p.samples_per_leg)
    res = minimize(fun, bounds, method=method, pop_size=p.pop_size, max_iter=p.max_iter, rng=rng,
                   params=p.method_params, callback=callback, vectorized=p.vectorized,
                   max_nfev=p.max_nfev)
    order = np.argsort(np.asarray(res.population_fun), kind="stable")
    cands = np.vstack([np.asarray(res.x)[None], np.asarray(res.population)[order]])
    paths = decode(scenario, cands, p.encoding)
    i, ok = select_path(scenario, paths)
    path = paths[i]
    repaired = 0
    if not ok and not bool(band_ok(scenario, path)):
        # no candidate keeps the above-ground band between its waypoints: repair the
        # best few by the optimizer's objective (the optimizer's best first)
        for j in range(min(BAND_REPAIR_CANDIDATES, len(paths))):
            fixed = band_repair(scenario, paths[j])
            if bool(feasible(scenario, fixed)):
                path, ok, repaired = fixed, True, len(fixed) - len(paths[j])
                i = j
                break
    reason = ""
    if not ok:
        _, reason = path_verdict(scenario, path)
        reason = reason or "no valid path"
    runtime = time.perf_counter() - t0
    return PlanResult(
        planner=method, path=path, status="exact" if ok else "failed", reason=reason,
        cost=cost_dict(scenario, path), metrics=path_metrics(scenario, path),
        history=np.asarray(res.history, dtype=float), nfev=int(res.nfev), nit=int(res.nit),
        runtime_s=runtime,
        extra={"encoding": p.encoding, "n_waypoints": p.n_waypoints, "x": cands[i], "band_waypoints": repaired,
               "objective": float(res.fun), "message": res.message, "info": dict(res.info)},
    )


def _make_planner(method: str) -> Callable[..., PlanResult]:
    def planner(scenario: Scenario, *, params: TerrainPlannerParams | None = None,
                rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
        return plan_terrain(scenario, method=method, params=params, rng=rng, callback=callback)

    planner.__name__ = f"plan_{method}"
    planner.__doc__ = (f"Plan over terrain with the {method.upper()} optimizer "
                       "(see :class:`TerrainPlannerParams`).")
    return planner


for _m in METHODS:
    register_planner(_m, kinds=("terrain",))(_make_planner(_m))

__all__ = ["ENCODINGS", "METHODS", "TerrainPlannerParams", "band_ok", "band_repair", "decision_bounds", "decode", "n_genes",
           "feasible", "leg_spacing", "path_verdict", "plan_terrain", "select_path", "swarm_objective"]
