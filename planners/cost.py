"""The paper's five-term path cost ("Cost Function" in ``paper.txt``), vectorized over a swarm.

``cost(scenario, paths)`` takes paths shaped ``(..., n, 3)`` -- usually a swarm
``(pop, n, 3)`` -- and returns each term and the weighted total shaped ``(...)``
(``(pop,)`` for a swarm, 0-d arrays for a single ``(n, 3)`` path). One call, no Python
loop over particles, waypoints or samples. Parameters come from ``scenario.cost``
(:class:`~planners.scenario.CostParams`, every default documented there).

Terms (``p_i`` the waypoints, ``i = 1..n``)::

    f1 = sum_i |p_{i+1} - p_i|                                            (length)
    f2 = +inf if any clearance <= 0, else sum c_punk / clearance          (collision)
    f3 = sum_i h_punk ((Z_i - z_mean) / (z_max - z_min))^2 inside the band,
                100 h_punk outside                                        (altitude)
    f4 = sum_{i=2}^{n-1} lambda_turn  max(0, |theta_i| - theta_max)^2
                       + lambda_climb max(0, |phi_i - phi_{i-1}| - phi_max)^2  (smoothness)
    f5 = sum_i sum_j +inf (d_ij <= r_j), omega / (d_ij - r_j) (<= r_j + buffer), else 0
    total = sum_k b_k f_k            (only terms with b_k > 0, so 0 * inf never occurs)

Choices where the paper is silent or loose:

* The turn angle is ``arctan2(|p1 x p2|, p1 . p2)`` on the 3-D leg vectors (the paper's
  ``arctan`` of the ratio loses the sign of the dot product: a U-turn would read as 0).
  Climb angles are ``arctan2(dZ, horizontal distance)``. Zero-length legs give angle 0.
* f2's clearance is the collision clearance of ``planners.geometry``: height above the
  ground (flat ``z = 0`` without terrain), distance to the solid cylinders, prisms and
  no-fly zones (searched only within the ground clearance, which bounds the minimum) and, at the
  time the vehicle gets there flying at cruise speed, to the moving obstacles.
* f2 skips the path's first and last point: they are the scenario's fixed start and
  goal (no optimizer can move them, so they only add a constant), and ground-level
  take-off/landing points (Env 4 starts at ``z = 0``) would make every path infinite.
* Dense form (``CostParams.dense``, default on): f2 and f5 are evaluated on the
  samples of ``geometry.sample_legs`` (waypoints included) and the sum is weighted by
  ``n / m`` (``m`` samples), which keeps the waypoint sum's scale (``n`` terms), so the
  paper's weights keep their meaning; with one sample per leg it is exactly the
  paper's waypoint sum. The waypoint-only form (``dense=False``) is the paper's.
* f3 is evaluated on the waypoints (the paper's form) on absolute z, or on height above
  the ground when the band says ``above_ground``; no altitude band means f3 = 0. An
  above-ground band in the dense form is evaluated on every sample (weighted by
  ``n / m`` like f2): the ground moves under a leg, so a leg can leave such a band
  between two waypoints inside it.
* NaN coordinates give +inf terms; the cost is never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners import geometry, prisms
from planners.scenario import CostParams, Scenario

FloatArray = NDArray[np.float64]

TERM_NAMES = ("f1", "f2", "f3", "f4", "f5")


@dataclass(frozen=True, eq=False)
class CostTerms:
    """The five cost terms and the weighted total, each shaped like the paths' leading shape.

    f1 length (m), f2 collision, f3 altitude, f4 smoothness, f5 radar threat,
    total = sum of b_k f_k (``scenario.cost.weights``).
    """

    f1: FloatArray
    f2: FloatArray
    f3: FloatArray
    f4: FloatArray
    f5: FloatArray
    total: FloatArray

    def as_dict(self, index: int | tuple[int, ...] = ()) -> dict[str, float]:
        """Terms of one path as plain floats (``index`` into the leading shape)."""
        return {k: float(getattr(self, k)[index]) for k in (*TERM_NAMES, "total")}


def _nan_to_inf(a: FloatArray) -> FloatArray:
    return np.where(np.isnan(a), np.inf, a)


def path_length(paths: ArrayLike) -> FloatArray:
    """f1: summed Euclidean leg lengths, shape (...)."""
    return _shape_terms(np.asarray(paths, dtype=float), None)[0]


def _shape_terms(paths: FloatArray, params: CostParams | None) -> tuple[FloatArray, FloatArray]:
    """f1 and (given ``params``) f4 of ``paths`` (..., n, 3) from one pass over the legs.

    By components on (..., n - 1) arrays; the turn angle is ``arctan2(|a x b|, a . b)``
    with ``|a x b|^2 = |a|^2 |b|^2 - (a . b)^2`` (Lagrange's identity) from the squared
    leg lengths f1 needs anyway. That form loses precision only for turns within ~1e-8
    rad of 0 or pi, where the penalty ``max(0, theta - theta_max)^2`` does not resolve
    them either.
    """
    d = np.diff(paths, axis=-2)  # (..., n-1, 3)
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    with np.errstate(over="ignore", invalid="ignore"):  # huge or non-finite input: inf/NaN terms
        h2 = dx * dx + dy * dy
        l2 = h2 + dz * dz
        f1 = np.sqrt(l2).sum(axis=-1)
        if params is None or d.shape[-2] < 2:
            return f1, np.zeros(paths.shape[:-2])
        dot = dx[..., :-1] * dx[..., 1:] + dy[..., :-1] * dy[..., 1:] + dz[..., :-1] * dz[..., 1:]
        cross2 = l2[..., :-1] * l2[..., 1:] - dot * dot
        theta = np.arctan2(np.sqrt(np.maximum(cross2, 0.0)), dot)  # in [0, pi]
        phi = np.arctan2(dz, np.sqrt(h2))
        turn = np.maximum(theta - math.radians(params.theta_max_deg), 0.0)
        climb = np.maximum(np.abs(phi[..., 1:] - phi[..., :-1]) - math.radians(params.phi_max_deg), 0.0)
        return f1, (params.lambda_turn * turn * turn + params.lambda_climb * climb * climb).sum(axis=-1)


def collision_cost(scenario: Scenario, points: FloatArray, times: FloatArray | None,
                   params: CostParams, scale: float, cylinders: FloatArray | None = None) -> FloatArray:
    """f2 on ``points`` (..., m, 3) without their first and last point, times ``scale``;
    ``cylinders`` is the cylinder clearance of ``points`` (..., m) if known."""
    inner = points[..., 1:-1, :]
    clear = geometry.terrain_clearance(scenario, inner)
    if scenario.obstacles:
        cyl = (geometry.cylinder_clearance(scenario, inner) if cylinders is None
               else cylinders[..., 1:-1])
        clear = np.minimum(clear, cyl)
    if scenario.prisms or scenario.no_fly_zones:
        # only solids nearer than the clearance so far can lower it (planners.prisms)
        clear = np.minimum(clear, prisms.prism_clearance(scenario, inner, reach=clear))
    if times is not None and scenario.moving_obstacles:
        clear = np.minimum(clear, geometry.moving_clearance(scenario, inner, times[..., 1:-1]))
    with np.errstate(divide="ignore"):
        term = np.where(clear > 0, params.c_punk / clear, np.inf)
    return scale * term.sum(axis=-1)


def altitude_cost(scenario: Scenario, paths: FloatArray, params: CostParams) -> FloatArray:
    """f3 on the waypoints: quadratic about the band's middle inside, 100 h_punk outside."""
    band = scenario.altitude
    z = paths[..., 2]
    if band is None:
        return np.zeros(z.shape[:-1])
    if getattr(band, "above_ground", False):
        z = geometry.terrain_clearance(scenario, paths)
    span = band.max - band.min
    mean = 0.5 * (band.max + band.min)
    inside = (z > band.min) & (z < band.max)
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = params.h_punk * ((z - mean) / span) ** 2
    return np.where(inside, quad, 100.0 * params.h_punk).sum(axis=-1)


def smoothness_cost(paths: FloatArray, params: CostParams) -> FloatArray:
    """f4: squared excess of turn angle and climb-angle change at interior waypoints."""
    return _shape_terms(np.asarray(paths, dtype=float), params)[1]


def _altitude_term(scenario: Scenario, paths: FloatArray, samples: FloatArray, params: CostParams,
                   scale: float, dense: bool) -> FloatArray:
    """f3 on the waypoints (the paper), or, for a band above the ground in the dense form,
    on every sample (scaled by ``n / m`` like f2): the ground moves under a leg, and a
    leg between two waypoints inside the band can leave it (a DEM's ridges)."""
    band = scenario.altitude
    if dense and band is not None and band.above_ground:
        return scale * altitude_cost(scenario, samples, params)
    return altitude_cost(scenario, paths, params)


#: Samples per leg from which :func:`radar_cost` screens whole legs first: the screen
#: costs about as much as distances at a dozen samples per leg (measured on map1 swarms:
#: at 6 samples per leg direct distances are 2x faster, at 55 the screen is 6x faster).
RADAR_SCREEN_MIN_SAMPLES = 12


def radar_cost(scenario: Scenario, points: FloatArray, params: CostParams, scale: float,
               paths: FloatArray | None = None, leg_index: NDArray[np.intp] | None = None) -> FloatArray:
    """f5 on ``points`` (..., m, 3): +inf inside, omega/(d - r) in the buffer, 0 beyond.

    Most samples lie beyond every buffer. Given the ``paths`` the samples were taken on and
    each sample's ``leg_index`` (``geometry.sample_legs``), and at least
    ``RADAR_SCREEN_MIN_SAMPLES`` samples per leg, legs whose segment stays beyond every
    buffer are skipped by an exact point-to-segment test, and only the samples of the
    remaining legs get distances.
    """
    centers, radii = scenario.radar_arrays
    lead = points.shape[:-2]
    if radii.size == 0:
        return np.zeros(lead)
    m = points.shape[-2]
    rows = math.prod(lead)
    reach = radii + params.radar_buffer_m
    reach2 = reach * reach
    comp = np.moveaxis(points, -1, 0).reshape(3, -1)  # a view for geometry.sample_legs' layout
    sel: NDArray[np.intp] | None = None
    if (paths is not None and leg_index is not None
            and m - 1 >= RADAR_SCREEN_MIN_SAMPLES * (paths.shape[-2] - 1)):
        near_leg = geometry.legs_near_spheres(paths, centers, reach).reshape(-1, paths.shape[-2] - 1)
        sel = np.flatnonzero(near_leg[:, leg_index])  # samples on near legs, flat index
        if not sel.size:
            return np.zeros(lead)
        comp = comp[:, sel]
    # radars on the leading axis, samples on the long inner one
    d2 = np.subtract(comp[0], centers[:, 0:1])
    np.square(d2, out=d2)
    for i in (1, 2):
        t = np.subtract(comp[i], centers[:, i:i + 1])
        np.square(t, out=t)
        d2 += t
    far = d2 > reach2[:, None]  # NaN stays near
    cols = np.flatnonzero(~far.all(axis=0))  # samples near some radar (np.nonzero on the
    if not cols.size:                        # whole (radars, samples) mask costs 7x more)
        return np.zeros(lead)
    k, jj = np.nonzero(~far[:, cols])
    j = cols[jj]
    gap = np.sqrt(d2[k, j]) - radii[k]
    with np.errstate(divide="ignore", invalid="ignore"):  # NaN gap: not > 0, so inf
        vals = np.where(gap > 0, params.omega_radar / gap, np.inf)
    owner = (j if sel is None else sel[j]) // m
    total: FloatArray = np.bincount(owner, weights=vals, minlength=rows).astype(np.float64, copy=False)
    return scale * total.reshape(lead)


def cost(scenario: Scenario, paths: ArrayLike, *, params: CostParams | None = None,
         dense: bool | None = None, spacing: float | None = None,
         cylinders: FloatArray | None = None) -> CostTerms:
    """The paper's cost of every path in ``paths`` (..., n, 3): terms shaped (...).

    ``params`` defaults to ``scenario.cost``; ``dense`` overrides ``params.dense``;
    ``spacing`` overrides the sampling spacing of ``geometry.sample_legs``;
    ``cylinders`` is the cylinder clearance of the dense samples (..., m) when the caller
    has it (the verification shares it with the metrics; ValueError if it is not of the
    dense samples).
    """
    p = np.asarray(paths, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3 or p.shape[-2] < 2:
        raise ValueError(f"paths must have shape (..., n >= 2, 3), got {p.shape}")
    params = scenario.cost if params is None else params
    dense = params.dense if dense is None else dense
    n = p.shape[-2]
    times = None
    if dense:
        pts, leg_index = geometry.sample_legs(scenario, p, spacing)
        if scenario.moving_obstacles:
            times = geometry.sample_times(scenario, p, spacing)
    else:
        pts, leg_index = p, None
        if scenario.moving_obstacles:
            times = geometry.leg_times(scenario, p)
    if cylinders is not None and (not dense or cylinders.shape != pts.shape[:-1]):
        raise ValueError(f"cylinders: expected the clearance of the dense samples {pts.shape[:-1]}, "
                         f"got shape {cylinders.shape}" + ("" if dense else " (sampling is not dense)"))
    scale = n / pts.shape[-2]
    f1, f4 = _shape_terms(p, params)
    terms = [_nan_to_inf(f) for f in (
        f1,
        collision_cost(scenario, pts, times, params, scale, cylinders),
        _altitude_term(scenario, p, pts, params, scale, dense),
        f4,
        radar_cost(scenario, pts, params, scale, p if leg_index is not None else None, leg_index),
    )]
    total = np.zeros(p.shape[:-2])
    for w, f in zip(params.weights, terms, strict=True):
        if w > 0:
            total = total + w * f
    f1, f2, f3, f4, f5 = terms
    return CostTerms(f1=f1, f2=f2, f3=f3, f4=f4, f5=f5, total=total)


def cost_dict(scenario: Scenario, path: ArrayLike, **kw: object) -> dict[str, float]:
    """Cost of one path (n, 3) as ``{"f1": ..., "f5": ..., "total": ...}`` (floats, inf allowed)."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2:
        raise ValueError(f"path must have shape (n, 3), got {p.shape}")
    return cost(scenario, p, **kw).as_dict()  # type: ignore[arg-type]


__all__ = ["CostTerms", "TERM_NAMES", "cost", "cost_dict", "path_length"]
