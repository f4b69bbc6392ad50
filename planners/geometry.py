"""Vectorized geometric queries on a :class:`~planners.scenario.Scenario`.

Every function takes points shaped ``(..., 3)`` (any leading shape: one point, a path
``(n, 3)``, a swarm ``(pop, n, 3)``) in the scenario's local ENU frame (metres) and
answers with arrays of the leading shape. No Python loop runs over points, paths or
samples; the only loops are over refinement levels of :func:`segments_clear` (at most
a few dozen, each one vectorized over every undecided interval).

Clearance conventions (a point "collides" when its clearance says so):

terrain
    ``z - ground(x, y)``; signed (negative below ground). Flat ground ``z = 0`` when the
    scenario has no terrain. Collision means strictly below the ground (``< 0``):
    touching the ground is allowed so that take-off and landing points (Env 4 starts at
    ``z = 0``) are valid. NaN ground (DEM nodata) counts as a collision.
cylinders
    Euclidean distance to the nearest point of the nearest solid cylinder
    (``0 <= z <= height``); ``0`` inside or on the surface (collision: ``<= 0``).
radars
    Signed distance to the nearest detection sphere: ``|p - c| - r``, negative inside.
    Radars are threats, not solids: they never make a path collide; the cost (f5)
    penalises them.
moving obstacles
    Signed distance ``|p - c(t)| - r`` to the nearest moving sphere at time ``t``
    (negative inside; collision: ``<= 0``).
prisms and no-fly zones
    Euclidean distance to the nearest polygon solid ``{xy in polygon, zmin <= z <=
    zmax}`` (``planners.prisms``), 0 inside or on it (collision: ``<= 0``); segments
    are tested exactly (slab interval, then a GEOS segment/polygon predicate).

Sampling rule (:func:`sample_legs`): every leg of a path is sampled with the same count
``k = ceil(diagonal / spacing)`` of evenly spaced points (``diagonal`` of the scenario
bounds, the longest leg a path inside the bounds can have), ``spacing =
min_feature / 2`` by default. Any leg inside the bounds is therefore sampled at least
every ``min_feature / 2`` metres: a cylinder of radius ``R`` gets at least 4 samples
across its diameter, a peak of spread ``s`` a sample every ``s / 2``. The count depends
only on the scenario and ``n``, so a swarm is one array and the cost of a path does
not depend on the other paths of the swarm. ``k`` is capped at ``MAX_SAMPLES_PER_LEG``
(256) so that a fine DEM (5 m cells on a 7 km map) does not need millions of samples
per swarm; the cap does not bind on map1/map2 (k = 55) or Env 1-4 (k <= 150), and it
does not weaken :func:`segments_clear`, whose certificate refines wherever the samples
are too sparse (only DEM nodata/outside walls then rely on the coarser samples).

Large fields (``planners.spatial.INDEX_MIN_CYLINDERS`` cylinders or more): cylinder
clearance and the exact segment tests ask a k-d tree over the cylinder centres
(``planners.spatial``) for the candidates near each point or segment instead of measuring
every cylinder; the answers are the same (tested against brute force), the cost follows
the obstacles near the query. The paper's worlds (8-12 cylinders) keep brute force.

Whole-segment checks (:func:`segments_clear`) do not rely on sampling alone: cylinders
are tested exactly (segment against solid cylinder, closed form), and so is flat ground
(a straight segment stays above ``z = 0`` iff both ends do); terrain and moving
obstacles are sampled by the rule above and every interval between two samples is
*certified* with a Lipschitz bound on the clearance (see :func:`terrain_lipschitz`);
intervals that cannot be certified are bisected until they are, or until the largest
penetration that could hide in them is below ``tol`` (1 mm by default).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners import prisms, spatial
from planners.scenario import Scenario
from planners.terrain import GridTerrain, PeakTerrain, RasterTerrain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Default sampling spacing as a fraction of ``scenario.min_feature``.
SPACING_FRACTION = 0.5
#: Cap on samples per leg (bounds memory on fine DEMs: 5 m cells over a 7 km map).
MAX_SAMPLES_PER_LEG = 256
#: Point-cylinder distances computed at once by :func:`cylinder_clearance` (2 arrays of
#: this many float64: 128 MB); more points are taken in chunks, so memory per obstacle is
#: bounded (see ``planners.limits``).
CLEARANCE_CHUNK_DISTANCES = 8_000_000
#: Largest interpolation matrix of :func:`_sample` (float64 elements: 32 MB). The swarms'
#: short paths (12 waypoints x 6 samples per leg: 800 elements) stay far below it.
INTERP_MATRIX_MAX_ELEMENTS = 4_000_000
#: Largest penetration (m) a certified segment check may miss.
SEGMENT_TOL_M = 1e-3
_MAX_REFINE = 40
#: Undecided intervals one segment may keep alive before it counts as a collision.
MAX_INTERVALS_PER_SEGMENT = 20_000


def _points(points: ArrayLike) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {p.shape}")
    return p


# ---------------------------------------------------------------------------- clearance
def ground_height(scenario: Scenario, x: ArrayLike, y: ArrayLike) -> FloatArray:
    """``scenario.terrain_height`` (flat 0 without terrain), fast path for peaks."""
    if isinstance(scenario.terrain, PeakTerrain):
        # contiguous copies: broadcasting a strided (..., m, 3) view costs more than the copy
        return scenario.terrain.height(np.ascontiguousarray(x, dtype=float),
                                       np.ascontiguousarray(y, dtype=float))
    return scenario.terrain_height(x, y)


def terrain_clearance(scenario: Scenario, points: ArrayLike) -> FloatArray:
    """Height above ground ``z - ground(x, y)``, shape ``points.shape[:-1]`` (signed)."""
    p = _points(points)
    return p[..., 2] - ground_height(scenario, p[..., 0], p[..., 1])


def cylinder_clearance(scenario: Scenario, points: ArrayLike) -> FloatArray:
    """Distance to the nearest solid cylinder (0 inside; above the top: to the top cap).

    Returns ``+inf`` everywhere when the scenario has no cylinders.
    """
    p = _points(points)
    centers, radii, heights = scenario.cylinder_arrays
    if radii.size == 0:
        return np.full(p.shape[:-1], np.inf)
    index = spatial.cylinder_index(scenario)
    if index is not None and spatial.all_finite(p):
        return index.clearance(p)  # large fields: the k nearest centres, certified exact
    n_points = int(np.prod(p.shape[:-1], dtype=np.int64))
    if n_points * radii.size > CLEARANCE_CHUNK_DISTANCES and n_points > 1:
        # many points x many cylinders: in chunks of points, so that the temporaries stay
        # at 2 x CLEARANCE_CHUNK_DISTANCES floats whatever the number of obstacles
        flat = p.reshape(-1, 3)
        step = max(1, CLEARANCE_CHUNK_DISTANCES // radii.size)
        out = np.empty(n_points)
        for i in range(0, n_points, step):
            out[i:i + step] = cylinder_clearance(scenario, flat[i:i + step])
        return out.reshape(p.shape[:-1])
    # in place on contiguous components: this runs on every dense sample of a swarm
    x, y, z = (np.ascontiguousarray(p[..., i])[..., None] for i in range(3))
    with np.errstate(over="ignore"):  # astronomically far points: distance inf, as it should be
        radial = np.subtract(x, centers[:, 0])
        np.square(radial, out=radial)
        tmp = np.subtract(y, centers[:, 1])
        np.square(tmp, out=tmp)
        radial += tmp
        np.sqrt(radial, out=radial)
        radial -= radii
        np.maximum(radial, 0.0, out=radial)
        np.square(radial, out=radial)
        np.subtract(z, heights, out=tmp)  # above the top: z - H; below the ground: -z
        np.maximum(tmp, -z, out=tmp)
        np.maximum(tmp, 0.0, out=tmp)
        np.square(tmp, out=tmp)
        radial += tmp
    return np.sqrt(radial.min(axis=-1))


def radar_clearance(scenario: Scenario, points: ArrayLike) -> FloatArray:
    """Signed distance to the nearest radar sphere ``|p - c| - r`` (negative inside).

    Returns ``+inf`` everywhere when the scenario has no radars.
    """
    p = _points(points)
    centers, radii = scenario.radar_arrays
    if radii.size == 0:
        return np.full(p.shape[:-1], np.inf)
    d = np.linalg.norm(p[..., None, :] - centers, axis=-1)
    return (d - radii).min(axis=-1)


def moving_clearance(scenario: Scenario, points: ArrayLike, times: ArrayLike) -> FloatArray:
    """Signed distance to the nearest moving sphere at ``times`` (negative inside).

    ``points`` (..., 3) and ``times`` (...) broadcast; ``+inf`` when there are none.
    """
    p = _points(points)
    t = np.asarray(times, dtype=float)
    shape = np.broadcast_shapes(p.shape[:-1], t.shape)
    if not scenario.moving_obstacles:
        return np.full(shape, np.inf)
    pos = scenario.moving_positions(t)  # t.shape + (k, 3)
    d2 = np.zeros(shape + (pos.shape[-2],))
    for i in range(3):
        diff = p[..., i, None] - pos[..., i]
        np.square(diff, out=diff)
        d2 += diff
    np.sqrt(d2, out=d2)
    d2 -= scenario.moving_radii
    return d2.min(axis=-1)


def obstacle_clearance(scenario: Scenario, points: ArrayLike, times: ArrayLike | None = None,
                       *, ground: bool | None = None, cylinders: FloatArray | None = None) -> FloatArray:
    """The physical safety distance: min of terrain, cylinder and moving clearance.

    Radars are excluded (threats, not solids). ``times`` (broadcasting with the
    points' leading shape) adds the moving obstacles; without it they are ignored.
    ``ground`` says whether the ground counts as an obstacle; the default
    (``None``) counts it only when the scenario has a terrain, so that on the flat
    ground of the obstacle fields (Env 1-4) the safety distance is the distance to the
    obstacles, as in the paper's tables.
    ``cylinders``: :func:`cylinder_clearance` of the same points when the caller has it
    already (the verification computes it once for its metrics and its cost:
    ``planners.obstacle_planners._rollout.finish``).
    """
    p = _points(points)
    c = cylinder_clearance(scenario, p) if cylinders is None else cylinders
    if scenario.prisms or scenario.no_fly_zones:
        c = np.minimum(c, prisms.prism_clearance(scenario, p, reach=c))
    if ground or (ground is None and scenario.terrain is not None):
        c = np.minimum(c, terrain_clearance(scenario, p))
    if times is not None:
        c = np.minimum(c, moving_clearance(scenario, p, times))
    return c


# ---------------------------------------------------------------------------- sampling
def samples_per_leg(scenario: Scenario, spacing: float | None = None) -> int:
    """Samples per leg ``k = min(ceil(diagonal / spacing), MAX_SAMPLES_PER_LEG)``."""
    if spacing is None:
        spacing = SPACING_FRACTION * scenario.min_feature
    if not spacing > 0:
        raise ValueError("spacing must be > 0")
    diag = float(np.linalg.norm(scenario.bounds.hi - scenario.bounds.lo))
    if not math.isfinite(spacing) or diag == 0:
        return 1
    return max(1, min(MAX_SAMPLES_PER_LEG, math.ceil(diag / spacing)))


@functools.lru_cache(maxsize=64)
def _interp_matrix(n: int, k: int) -> FloatArray:
    """``W.T`` (n, m) of the sampling: sample ``i k + j`` is ``(1 - j/k) p_i + (j/k) p_{i+1}``."""
    m = (n - 1) * k + 1
    w = np.zeros((n, m))
    t = np.arange(k) / k
    cols = np.arange(m - 1)
    w[cols // k, cols] = np.tile(1.0 - t, n - 1)
    w[cols // k + 1, cols] = np.tile(t, n - 1)
    w[n - 1, m - 1] = 1.0
    w.setflags(write=False)
    return w


def _sample(values: FloatArray, k: int) -> FloatArray:
    """Linear samples of every leg of ``values`` (..., n, d): (..., (n-1)k + 1, d).

    Sample ``j`` of leg ``a -> b`` is ``(1 - j/k) a + (j/k) b``: one matrix product of
    every coordinate row with the (n, m) interpolation matrix (a BLAS call, 4x faster
    than broadcasting over the short per-leg axes); waypoints are reproduced exactly
    (weights 1 and 0). The result is a view of a coordinate-major array (d, ..., m):
    each coordinate's samples are contiguous, which is what the clearance and radar
    passes read (strided columns cost them ~2x). A non-finite coordinate would spread
    through the product (0 * inf), so such input takes the leg-by-leg form, where it
    spoils only its own two legs.
    """
    lead, (n, dim) = values.shape[:-2], values.shape[-2:]
    m = (n - 1) * k + 1
    comp = np.ascontiguousarray(np.moveaxis(values, -1, 0))  # (d, ..., n)
    # the (n, m) matrix grows with n^2 k: long paths (a recorded flight, an imported
    # mission) take the leg-by-leg form, whose memory grows with m only
    if n * m <= INTERP_MATRIX_MAX_ELEMENTS and np.isfinite(comp).all():
        out = (comp.reshape(-1, n) @ _interp_matrix(n, k)).reshape((dim,) + lead + (m,))
    else:
        out = np.empty((dim,) + lead + (m,))
        body = out[..., :-1].reshape((dim,) + lead + (n - 1, k))  # a view: splits one axis
        t = np.arange(k) / k
        with np.errstate(invalid="ignore"):
            np.add(comp[..., :-1, None] * (1.0 - t), comp[..., 1:, None] * t, out=body)
        out[..., ::k] = comp  # waypoints exactly (0 * nan would spoil the one before a nan)
    return np.moveaxis(out, 0, -1)


def sample_legs(scenario: Scenario, paths: ArrayLike,
                spacing: float | None = None) -> tuple[FloatArray, NDArray[np.intp]]:
    """Densely sample every leg of ``paths`` (..., n, 3).

    Returns ``(samples, leg_index)``: samples (..., m, 3) with ``m = (n - 1) k + 1``
    (``k`` from :func:`samples_per_leg`), waypoint ``i`` at sample ``i k``; and
    ``leg_index`` (m,), the leg each sample lies on (the last waypoint on leg n - 2).
    """
    p = _points(paths)
    if p.ndim < 2 or p.shape[-2] < 2:
        raise ValueError("paths must have shape (..., n >= 2, 3)")
    k = samples_per_leg(scenario, spacing)
    n = p.shape[-2]
    leg = np.minimum(np.arange((n - 1) * k + 1) // k, n - 2)
    return _sample(p, k), leg


def leg_times(scenario: Scenario, path: ArrayLike) -> FloatArray:
    """Time (s) at each waypoint flying at ``vehicle.cruise_speed_mps``: (..., n)."""
    p = _points(path)
    legs = np.linalg.norm(np.diff(p, axis=-2), axis=-1)
    t = np.cumsum(legs, axis=-1) / scenario.vehicle.cruise_speed_mps
    return np.concatenate([np.zeros(t.shape[:-1] + (1,)), t], axis=-1)


def sample_times(scenario: Scenario, paths: ArrayLike, spacing: float | None = None) -> FloatArray:
    """Times at the samples of :func:`sample_legs` (..., m) (cruise speed)."""
    k = samples_per_leg(scenario, spacing)
    return _sample(leg_times(scenario, paths)[..., None], k)[..., 0]


# ---------------------------------------------------------------------------- Lipschitz
def terrain_lipschitz(scenario: Scenario) -> float:
    """Bound ``K`` on |d clearance / d s| along any straight line (per metre flown).

    ``K = sqrt(1 + G^2)`` with ``G`` a bound on the ground slope: for peaks, a gridded
    bound with an explicit error term (:func:`_peak_slope`);
    for grids, the largest cell difference over the spacing, per axis; for DEM rasters
    the same over the finite cells, through the raster's affine map. ``inf`` for grids
    with non-finite cells or a non-clamped edge (segment checks then rely on sampling).
    Cached on the scenario (like ``functools.cached_property``).
    """
    cache = scenario.__dict__
    if "_terrain_lipschitz" not in cache:
        terrain = scenario.terrain
        if terrain is None:
            g = 0.0
        elif isinstance(terrain, PeakTerrain):
            g = _peak_slope(terrain, scenario)
        elif isinstance(terrain, GridTerrain):
            h = terrain.heights
            if not np.isfinite(h).all() or (terrain.outside != "clamp"
                                            and not math.isfinite(float(terrain.outside))):
                g = math.inf
            else:
                gx = np.abs(np.diff(h, axis=1)).max() / terrain.dx
                gy = np.abs(np.diff(h, axis=0)).max() / terrain.dy
                g = float(math.hypot(gx, gy))
                if terrain.outside != "clamp":  # a step at the grid edge
                    g = math.inf
        elif isinstance(terrain, RasterTerrain):
            g = _raster_slope(terrain)
        else:
            g = math.inf
        cache["_terrain_lipschitz"] = math.sqrt(1 + g * g)
    return float(cache["_terrain_lipschitz"])


def _peak_slope(terrain: PeakTerrain, scenario: Scenario, cell_m: float = 5.0) -> float:
    """A rigorous slope bound for a sum of Gaussian peaks, close to the true maximum.

    ``|grad h|`` is evaluated exactly on a grid of ``cell_m`` spacing over the bounds
    and the peaks, widened by 3 spreads; between nodes it grows by at most
    ``L * cell_m / sqrt(2)`` with ``L = sum_i 2.5 h_i / s_min,i^2`` (the Hessian norm of
    one peak is at most ``2 e^{-1/2} h / s_min^2``, and |grad h| is L-Lipschitz).
    Beyond the grid every peak is more than 3 spreads away, where its slope is below
    ``2 * 3 e^{-9} h / s_min``. Falls back to the global per-peak sum
    ``sum_i h_i sqrt(2/e) / s_min,i`` when that is smaller. Map 1: 12.5 (true maximum
    7.4; the per-peak sum gives 40).
    """
    if not terrain.peaks:
        return 0.0
    xc, yc, ixs, iys, hsigned = terrain._arrays
    h = np.abs(hsigned)
    smin = np.minimum(1 / ixs, 1 / iys)
    smax = np.maximum(1 / ixs, 1 / iys)
    crude = float((h * math.sqrt(2 / math.e) / smin).sum())
    pad = 3 * float(smax.max())
    lo = np.minimum(scenario.bounds.lo[:2], [xc.min(), yc.min()]) - pad
    hi = np.maximum(scenario.bounds.hi[:2], [xc.max(), yc.max()]) + pad
    nx, ny = (int(v) + 2 for v in np.ceil((hi - lo) / cell_m))
    if nx * ny > 4_000_000:  # huge map: the crude bound is good enough
        return crude
    x = lo[0] + cell_m * np.arange(nx)
    y = lo[1] + cell_m * np.arange(ny)
    gx = np.zeros((ny, nx))
    gy = np.zeros((ny, nx))
    for cx, cy, ax, ay, hs in zip(xc, yc, ixs, iys, hsigned, strict=True):  # a few peaks
        u = (x - cx) * ax
        v = (y - cy) * ay
        e = -2 * hs * np.exp(-(v * v))[:, None] * np.exp(-(u * u))[None, :]
        gx += e * (u * ax)[None, :]
        gy += e * (v * ay)[:, None]
    lip_f = float((2.5 * h / smin**2).sum())
    inside = float(np.hypot(gx, gy).max()) + lip_f * cell_m / math.sqrt(2)
    outside = float((2 * 3 * math.exp(-9) * h / smin).sum())
    return min(crude, max(inside, outside))


def _raster_slope(terrain: RasterTerrain) -> float:
    """Slope bound of a DEM over its finite cells (per metre, through the affine map).

    Infinite cells (nodata or outside as obstacles) are walls, not slopes: they are
    found by the samples only (see ``segments_clear``). The raster's steps come from one
    cached scan of its rows (``RasterTerrain.max_cell_steps``), not a copy of it.
    """
    grad_cells = math.hypot(*terrain.max_cell_steps())  # per cell index
    m = np.array([terrain.col_per_m, terrain.row_per_m], dtype=float)  # d(col,row)/d(x,y)
    return grad_cells * float(np.linalg.norm(m, 2))


def moving_speed_bound(scenario: Scenario) -> float:
    """Largest speed (m/s) of any moving obstacle centre."""
    vmax = 0.0
    for m in scenario.moving_obstacles:
        w = 2 * math.pi / m.period_s
        wz = 2 * math.pi / m.vertical_period_s
        vmax = max(vmax, math.hypot(max(m.semi_axes) * w, m.vertical_amplitude * wz))
    return vmax


# ---------------------------------------------------------------------------- segments
def _cylinder_hits(a: FloatArray, b: FloatArray, scenario: Scenario) -> tuple[BoolArray, FloatArray]:
    """Exact segment-vs-solid-cylinder test: (hit (...), first hit parameter t (...))."""
    centers, radii, heights = scenario.cylinder_arrays
    shape = a.shape[:-1]
    if radii.size == 0:
        return np.zeros(shape, dtype=bool), np.full(shape, np.inf)
    index = spatial.cylinder_index(scenario)
    if index is not None and a.ndim == 2 and spatial.all_finite(a) and spatial.all_finite(b):
        # large fields: the exact test on the (segment, cylinder) pairs that can meet only
        seg, cyl = index.segment_pairs(a, b)
        hit_p, t_p = _cylinder_hit_params(a[seg], b[seg], centers[cyl][:, None], radii[cyl][:, None],
                                          heights[cyl][:, None])
        hit = np.zeros(shape, dtype=bool)
        hit[seg[hit_p]] = True
        t_hit = np.full(shape, np.inf)
        np.minimum.at(t_hit, seg, t_p)
        return hit, t_hit
    return _cylinder_hit_params(a, b, centers, radii, heights)


def _cylinder_hit_params(a: FloatArray, b: FloatArray, centers: FloatArray, radii: FloatArray,
                         heights: FloatArray) -> tuple[BoolArray, FloatArray]:
    """:func:`_cylinder_hits` of segments (..., 3) against cylinders (k, 2), (k,), (k,)
    broadcasting against ``(..., k)``: (hit (...), first hit parameter (...))."""
    d = b - a
    az, dz = a[..., None, 2], d[..., None, 2]
    # a segment all but level (|dz| ~ 1e-300) overflows to +-inf here: the slab test's answer
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t1 = (0.0 - az) / dz
        t2 = (heights - az) / dz
    flat = dz == 0
    inside_z = (az >= 0) & (az <= heights)
    lo = np.where(flat, np.where(inside_z, 0.0, np.inf), np.maximum(0.0, np.minimum(t1, t2)))
    hi = np.where(flat, np.where(inside_z, 1.0, -np.inf), np.minimum(1.0, np.maximum(t1, t2)))
    # horizontal squared distance q(t) = |e + t u|^2 with e = a_xy - c, u = d_xy
    ex = a[..., None, 0] - centers[..., 0]
    ey = a[..., None, 1] - centers[..., 1]
    ux, uy = d[..., None, 0], d[..., None, 1]
    uu = ux * ux + uy * uy
    eu = ex * ux + ey * uy
    ee = ex * ex + ey * ey - radii * radii
    with np.errstate(divide="ignore", invalid="ignore"):
        tstar = np.where(uu > 0, -eu / uu, 0.0)
        tc = np.clip(tstar, lo, hi)
        hit = (lo <= hi) & (ee + 2 * tc * eu + tc * tc * uu <= 0)
        # first entry: smaller root of q(t) = R^2, not before lo
        disc = np.maximum(eu * eu - uu * ee, 0.0)
        root = np.where(uu > 0, (-eu - np.sqrt(disc)) / uu, lo)
    t_hit = np.where(hit, np.maximum(lo, np.minimum(root, tc)), np.inf)
    return hit.any(axis=-1), t_hit.min(axis=-1)


def _certified(clear_fn, collides, a: FloatArray, b: FloatArray, ta: FloatArray | None,
               tb: FloatArray | None, lipschitz: FloatArray, k: int,
               tol: float) -> tuple[BoolArray, FloatArray]:
    """Sampled + Lipschitz-certified check of segments a->b (s, 3).

    ``clear_fn(points, times)`` gives a clearance, ``collides(c)`` the collision mask;
    ``lipschitz`` (s,) bounds |dc/ds|. Returns (hit (s,), parameter of a hit (s,)).
    """
    d = b - a
    seg_len = np.linalg.norm(d, axis=-1)
    t0 = np.zeros(a.shape[0]) if ta is None else ta
    dt = np.zeros(a.shape[0]) if ta is None or tb is None else tb - ta
    t = np.arange(k + 1) / k

    def at(idx: NDArray[np.intp], u: FloatArray) -> FloatArray:
        return clear_fn(a[idx] + u[:, None] * d[idx], t0[idx] + u * dt[idx])

    c = clear_fn(a[:, None, :] + t[:, None] * d[:, None, :], t0[:, None] + t * dt[:, None])
    bad = collides(c)
    hit = bad.any(axis=-1)
    t_hit = np.where(bad, t, np.inf).min(axis=-1)
    # undecided intervals: clear samples at both ends but no certificate
    with np.errstate(invalid="ignore"):
        width = seg_len / k
        undecided = (c[:, :-1] + c[:, 1:] <= (lipschitz * width)[:, None]) & ~hit[:, None]
    if not np.isfinite(lipschitz).all():
        undecided &= np.isfinite(lipschitz)[:, None]
    idx, i = np.nonzero(undecided)
    u0 = i / k
    w = np.full(idx.shape, 1.0 / k)
    c0, c1 = c[idx, i], c[idx, i + 1]
    for _ in range(_MAX_REFINE):
        if idx.size == 0:
            break
        # the deepest possible dip between two clear samples is K*len/2 - (c0+c1)/2 <= K*len/2
        small = lipschitz[idx] * seg_len[idx] * w / 2 <= tol
        keep = ~small & ~hit[idx]
        idx, u0, w, c0, c1 = idx[keep], u0[keep], w[keep], c0[keep], c1[keep]
        if idx.size == 0:
            break
        um = u0 + w / 2
        cm = at(idx, um)
        bm = collides(cm)
        if bm.any():
            hit[idx[bm]] = True
            np.minimum.at(t_hit, idx[bm], um[bm])
        w = w / 2
        idx = np.concatenate([idx, idx])
        u0 = np.concatenate([u0, um])
        lc = np.concatenate([c0, cm])
        rc = np.concatenate([cm, c1])
        w = np.concatenate([w, w])
        ok = np.concatenate([~bm, ~bm]) & (lc + rc <= lipschitz[idx] * seg_len[idx] * w)
        idx, u0, w, c0, c1 = idx[ok], u0[ok], w[ok], lc[ok], rc[ok]
        # a segment lying along the surface (clearance ~0 for many metres) would need
        # exponentially many intervals: past the budget it counts as touching = collision
        crowded = np.bincount(idx, minlength=hit.size) > MAX_INTERVALS_PER_SEGMENT
        if crowded.any():
            hit |= crowded
            np.minimum.at(t_hit, idx[crowded[idx]], u0[crowded[idx]])
    return hit, t_hit


def _segment_hits(scenario: Scenario, a: FloatArray, b: FloatArray, ta: FloatArray | None,
                  tb: FloatArray | None, tol: float) -> tuple[BoolArray, FloatArray]:
    """(hit (s,), first hit parameter t in [0, 1] or inf (s,)) for flat segment arrays."""
    hit, t_hit = _cylinder_hits(a, b, scenario)
    if scenario.prisms or scenario.no_fly_zones:
        ph, pt, _ = prisms.segments_hit_prisms(scenario, a, b)
        hit = hit | ph
        t_hit = np.minimum(t_hit, pt)
    k = samples_per_leg(scenario)
    n_seg = a.shape[0]
    if scenario.terrain is None:
        # flat ground z = 0: a straight segment dips below it iff an endpoint does
        za, zb = a[..., 2], b[..., 2]
        th = ~((za >= 0) & (zb >= 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = np.where(za < 0, 0.0, np.where(th, za / (za - zb), np.inf))
    else:
        lip = np.full(n_seg, terrain_lipschitz(scenario))
        th, tt = _certified(lambda p, _t: terrain_clearance(scenario, p),
                            lambda c: ~(c >= 0), a, b, None, None, lip, k, tol)
    hit |= th
    t_hit = np.minimum(t_hit, tt)
    if scenario.moving_obstacles and ta is not None and tb is not None:
        seg_len = np.linalg.norm(b - a, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.where(seg_len > 0, np.abs(tb - ta) / seg_len, np.inf)
        lip_m = 1.0 + moving_speed_bound(scenario) * rate
        mh, mt = _certified(lambda p, t: moving_clearance(scenario, p, t),
                            lambda c: ~(c > 0), a, b, ta, tb, lip_m, k, tol)
        hit |= mh
        t_hit = np.minimum(t_hit, mt)
    return hit, t_hit


def segments_clear(scenario: Scenario, a: ArrayLike, b: ArrayLike,
                   times_a: ArrayLike | None = None, times_b: ArrayLike | None = None,
                   *, tol: float = SEGMENT_TOL_M) -> BoolArray:
    """Whether each straight segment ``a -> b`` (..., 3) is collision-free: bool (...).

    Checks the ground (strictly below is a collision), the solid cylinders, prisms and
    no-fly zones (exactly) and,
    when ``times_a``/``times_b`` (...) are given, the moving obstacles with time
    interpolated linearly along the segment. Radars are not solids and are ignored.
    A collision that penetrates less than ``tol`` metres into terrain or a moving
    obstacle may be missed; nothing deeper can hide (see the module docstring). A
    segment that runs within ``tol`` of the ground for a long stretch (it would need
    more than ``MAX_INTERVALS_PER_SEGMENT`` intervals to certify) counts as colliding.
    """
    pa, pb = np.broadcast_arrays(_points(a), _points(b))
    shape = pa.shape[:-1]
    fa, fb = pa.reshape(-1, 3), pb.reshape(-1, 3)
    ta = tb = None
    if times_a is not None and times_b is not None:
        ta = np.broadcast_to(np.asarray(times_a, dtype=float), shape).reshape(-1)
        tb = np.broadcast_to(np.asarray(times_b, dtype=float), shape).reshape(-1)
    hit, _ = _segment_hits(scenario, fa, fb, ta, tb, tol)
    return ~hit.reshape(shape)


def _legs(scenario: Scenario, path: FloatArray):
    a, b = path[..., :-1, :], path[..., 1:, :]
    if scenario.moving_obstacles:
        t = leg_times(scenario, path)
        return a, b, t[..., :-1], t[..., 1:]
    return a, b, None, None


def path_collision_free(scenario: Scenario, path: ArrayLike) -> bool | BoolArray:
    """Whether every leg of ``path`` (n, 3) is clear; for (..., n, 3) a bool array (...).

    Moving obstacles are checked at the times of :func:`leg_times` (cruise speed).
    """
    p = _points(path)
    if p.ndim < 2 or p.shape[-2] < 1:
        raise ValueError("path must have shape (..., n, 3)")
    if p.shape[-2] == 1:
        ok = np.asarray(segments_clear(scenario, p[..., 0, :], p[..., 0, :]))
    else:
        ok = np.asarray(segments_clear(scenario, *_legs(scenario, p)).all(axis=-1))
    return bool(ok) if ok.ndim == 0 else ok


def first_collision(scenario: Scenario, path: ArrayLike) -> tuple[int, FloatArray] | None:
    """The first colliding leg of ``path`` (n, 3) and a point of it inside an obstacle.

    ``None`` when the path is collision-free. The point is the earliest colliding
    point found along that leg (exact entry point for cylinders).
    """
    p = _points(path)
    if p.ndim != 2 or p.shape[0] < 2:
        raise ValueError("path must have shape (n >= 2, 3)")
    a, b, ta, tb = _legs(scenario, p)
    hit, t_hit = _segment_hits(scenario, a, b, ta, tb, SEGMENT_TOL_M)
    if not hit.any():
        return None
    leg = int(np.argmax(hit))
    u = float(min(max(t_hit[leg], 0.0), 1.0))
    return leg, a[leg] + u * (b[leg] - a[leg])


def legs_near_spheres(paths: ArrayLike, centers: ArrayLike, reach: ArrayLike) -> BoolArray:
    """Whether each leg of ``paths`` (..., n, 3) comes within ``reach`` (k,) of any of the
    sphere ``centers`` (k, 3) (distance <= reach): bool (..., n - 1), from the exact
    point-to-segment distance (NaN legs count as near). Radar screening and checks.

    By components on (..., n - 1, k) arrays: reductions over a length-3 axis cost
    several times more than the arithmetic here.
    """
    paths = _points(paths)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    reach = np.asarray(reach, dtype=float)
    a = paths[..., :-1, :]
    ab = paths[..., 1:, :] - a
    abx, aby, abz = (ab[..., i, None] for i in range(3))  # (..., n-1, 1)
    acx, acy, acz = (centers[:, i] - a[..., i, None] for i in range(3))  # (..., n-1, k)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        den = abx * abx + aby * aby + abz * abz
        t = acx * abx + acy * aby + acz * abz
        t /= np.where(den > 0, den, np.inf)  # a zero-length leg: t = 0, the point itself
        np.clip(t, 0.0, 1.0, out=t)
        d2 = np.square(acx - t * abx)
        d2 += np.square(acy - t * aby)
        d2 += np.square(acz - t * abz)
        far = d2 > reach * reach
    return ~far.all(axis=-1)


__all__ = [
    "cylinder_clearance", "first_collision", "ground_height", "leg_times", "legs_near_spheres", "moving_clearance",
    "moving_speed_bound", "obstacle_clearance", "path_collision_free", "radar_clearance",
    "sample_legs", "sample_times", "samples_per_leg", "segments_clear", "terrain_clearance",
    "terrain_lipschitz",
]
