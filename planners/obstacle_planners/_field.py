"""Per-obstacle geometry the potential-field planners need, vectorized over points.

``planners.geometry`` answers "how far is this point from the nearest solid"; a
potential field needs more: the distance to *each* obstacle and the unit vector
pointing away from it, at many points at once (a swarm of 40 candidates, or a
population of roll-outs). :class:`ObstacleField` caches the scenario's arrays once
and answers those queries with broadcasting, no Python loop over obstacles or points.

Conventions (the same as ``planners.geometry``, checked against it in the tests):

* A cylinder is the solid ``{r_h <= R, 0 <= z <= H}``; the distance of a point to it
  is the Euclidean distance to the nearest point of that solid (to the side wall
  below the top, to the top cap's rim or face above it), 0 inside.
* A moving obstacle is a sphere whose centre is ``scenario.moving_positions(t)``.
* A vehicle that leaves the start at t = 0 and flies at the cruise speed reaches a
  point at arc length ``s`` at ``t = s / cruise_speed_mps``.

Large fields (``planners.spatial.INDEX_MIN_CYLINDERS`` cylinders or more): the field
carries the scenario's k-d tree (``index``), and :meth:`ObstacleField.clearance`,
:meth:`ObstacleField.legs_clear` and :meth:`ObstacleField.near` ask it for the cylinders
near the query instead of measuring all of them (same answers; tested against brute
force). Per-obstacle queries (``cylinder_distance``, ``cylinder_horizontal``) stay brute
force: the planners call them on ``near`` subsets of a few cylinders.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from planners import spatial
from planners.prisms import legs_clear as prism_legs_clear
from planners.prisms import prism_clearance
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
#: Times: one per point (broadcasting), a scalar, or None (moving obstacles ignored).
Times = FloatArray | float

_TINY = 1e-9


@dataclass(frozen=True, eq=False)
class ObstacleField:
    """Cached obstacle arrays of one scenario."""

    scenario: Scenario
    centers: FloatArray  # (n, 2)
    radii: FloatArray  # (n,)
    heights: FloatArray  # (n,)
    speed_mps: float
    lo: FloatArray  # (3,)
    hi: FloatArray  # (3,)
    #: k-d tree over all the scenario's cylinders (large fields only; None on subsets)
    index: spatial.CylinderIndex | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> ObstacleField:
        c, r, h = scenario.cylinder_arrays
        return cls(scenario, c, r, h, float(scenario.vehicle.cruise_speed_mps),
                   scenario.bounds.lo, scenario.bounds.hi, spatial.cylinder_index(scenario))

    @property
    def moving(self) -> bool:
        return bool(self.scenario.moving_obstacles)

    @cached_property
    def _motion(self) -> tuple[FloatArray, ...]:
        mo = self.scenario.moving_obstacles
        return (np.array([m.center for m in mo], dtype=float),
                np.array([m.semi_axes for m in mo], dtype=float),
                2 * np.pi / np.array([m.period_s for m in mo]),
                2 * np.pi / np.array([m.vertical_period_s for m in mo]),
                np.array([m.phase for m in mo]), np.array([m.phase_z for m in mo]),
                np.array([m.vertical_amplitude for m in mo]))

    @cached_property
    def _moving_radii(self) -> FloatArray:
        return self.scenario.moving_radii

    def moving_positions(self, t: Times) -> FloatArray:
        """``Scenario.moving_positions`` with the obstacles' arrays cached (tested equal)."""
        t = np.asarray(t, dtype=float)[..., None]
        if not self.moving:
            return np.zeros(t.shape[:-1] + (0, 3))
        c, ab, w, wz, ph, phz, az = self._motion
        return np.stack([c[:, 0] + ab[:, 0] * np.cos(w * t + ph),
                         c[:, 1] + ab[:, 1] * np.sin(w * t + ph),
                         c[:, 2] + az * np.sin(wz * t + phz)], axis=-1)

    # -- static cylinders -------------------------------------------------------------
    def cylinder_horizontal(self, p: FloatArray) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Horizontal wall distance and outward direction of every cylinder.

        Returns ``rho`` (..., n): horizontal distance to the side wall (negative inside),
        ``away`` (..., n, 3): horizontal unit vector from the axis to ``p`` (z = 0), and
        ``below`` (..., n): ``p`` is at or below the cylinder's top (the paper's
        ``z <= h`` condition for repulsion).
        """
        d = p[..., None, :2] - self.centers  # (..., n, 2)
        r_h = np.sqrt(np.sum(d * d, axis=-1))
        unit = d / np.maximum(r_h, _TINY)[..., None]
        away = np.concatenate([unit, np.zeros(unit.shape[:-1] + (1,))], axis=-1)
        below = p[..., None, 2] <= self.heights
        return r_h - self.radii, away, below

    def cylinder_distance(self, p: FloatArray) -> FloatArray:
        """3-D distance of ``p`` (..., 3) to each solid cylinder: (..., n), 0 inside."""
        d = p[..., None, :2] - self.centers
        r_h = np.sqrt(np.sum(d * d, axis=-1))
        dh = np.maximum(r_h - self.radii, 0.0)
        dz = np.maximum(p[..., None, 2] - self.heights, 0.0) + np.maximum(-p[..., None, 2], 0.0)
        return np.sqrt(dh * dh + dz * dz)

    # -- moving spheres ---------------------------------------------------------------
    def moving_vectors(self, p: FloatArray, t: Times) -> tuple[FloatArray, FloatArray]:
        """Surface distance (..., k) and unit vector away (..., k, 3) of every moving sphere.

        ``t`` has the shape of ``p[..., 0]``: the time the vehicle is at each point.
        """
        c = self.moving_positions(t)  # (..., k, 3)
        d = p[..., None, :] - c
        dist = np.sqrt(np.sum(d * d, axis=-1))
        away = d / np.maximum(dist, _TINY)[..., None]
        return dist - self._moving_radii, away

    def moving_distance(self, p: FloatArray, t: Times) -> FloatArray:
        """Distance of ``p`` to each moving sphere's surface at times ``t``: (..., k), 0 inside."""
        if not self.moving:
            return np.zeros(p.shape[:-1] + (0,))
        d = p[..., None, :] - self.moving_positions(t)
        return np.maximum(np.sqrt(np.sum(d * d, axis=-1)) - self._moving_radii, 0.0)

    # -- combined ---------------------------------------------------------------------
    def clearance(self, p: FloatArray, t: Times | None = None) -> FloatArray:
        """Distance to the nearest obstacle (cylinders, and moving spheres if ``t``): (...)."""
        out = np.full(p.shape[:-1], np.inf)
        if self.index is not None and spatial.all_finite(p):
            out = self.index.clearance(p)
        elif self.radii.size:
            out = np.minimum(out, self.cylinder_distance(p).min(axis=-1))
        if t is not None and self.moving:
            out = np.minimum(out, self.moving_distance(p, t).min(axis=-1))
        if self.scenario.prisms or self.scenario.no_fly_zones:
            out = np.minimum(out, prism_clearance(self.scenario, p, reach=out))
        return out

    def leg_clearance(self, a: FloatArray, b: FloatArray, ta: Times | None = None,
                      tb: Times | None = None, spacing: float = 0.25) -> FloatArray:
        """Minimum clearance along straight legs ``a -> b`` (..., 3), sampled every ``spacing`` m.

        Every leg is sampled with the same count (from the longest leg) so a batch of
        legs stays one array; times are interpolated linearly along the leg.
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        longest = float(np.max(np.linalg.norm(b - a, axis=-1), initial=0.0))
        m = max(2, int(np.ceil(longest / spacing)) + 1)
        s = np.linspace(0.0, 1.0, m)
        pts = a[..., None, :] + (b - a)[..., None, :] * s[:, None]
        ts = None
        if ta is not None and tb is not None and self.moving:
            t0, t1 = np.asarray(ta, dtype=float), np.asarray(tb, dtype=float)
            ts = t0[..., None] + (t1 - t0)[..., None] * s
        return self.clearance(pts, ts).min(axis=-1)

    def legs_clear(self, a: FloatArray, b: FloatArray, ta: Times | None = None,
                   tb: Times | None = None, floor_m: float = 0.0) -> BoolArray:
        """Whether legs ``a -> b`` (..., 3) keep more than ``floor_m`` from every obstacle.

        Cylinders exactly (closed form, against the cylinder grown by ``floor_m`` in
        radius and height, a superset of the points within ``floor_m`` of it); moving
        spheres sampled every 0.25 m at linearly interpolated times.
        """
        a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        ok = np.ones(a.shape[:-1], dtype=bool)
        if self.index is not None and spatial.all_finite(a) and spatial.all_finite(b):
            # large fields: the exact test on the (leg, cylinder) pairs that can meet only
            fa, fb = a.reshape(-1, 3), b.reshape(-1, 3)
            seg, cyl = self.index.segment_pairs(fa, fb, floor_m)
            hit = segments_hit_cylinders(fa[seg], fb[seg], self.centers[cyl][:, None],
                                         self.radii[cyl][:, None] + floor_m,
                                         self.heights[cyl][:, None] + floor_m)
            bad = np.zeros(fa.shape[0], dtype=bool)
            bad[seg[hit]] = True
            ok &= ~bad.reshape(ok.shape)
        elif self.radii.size:
            ok &= ~segments_hit_cylinders(a, b, self.centers, self.radii + floor_m,
                                          self.heights + floor_m)
        if self.scenario.prisms or self.scenario.no_fly_zones:  # exact, against grown solids
            ok &= prism_legs_clear(self.scenario, a, b, floor_m)
        if self.moving and ta is not None and tb is not None:
            d = self.leg_clearance(a, b, ta, tb) if a.ndim == 1 else self._moving_leg(a, b, ta, tb)
            ok &= d > floor_m
        return ok

    def _moving_leg(self, a: FloatArray, b: FloatArray, ta: Times, tb: Times) -> FloatArray:
        longest = float(np.max(np.linalg.norm(b - a, axis=-1), initial=0.0))
        m = max(2, int(np.ceil(longest / 0.25)) + 1)
        s = np.linspace(0.0, 1.0, m)
        pts = a[..., None, :] + (b - a)[..., None, :] * s[:, None]
        t0, t1 = np.asarray(ta, dtype=float), np.asarray(tb, dtype=float)
        ts = t0[..., None] + (t1 - t0)[..., None] * s
        return self.moving_distance(pts, ts).min(axis=(-1, -2))

    def near(self, q: FloatArray, radius_m: float) -> ObstacleField:
        """The same field with only the cylinders whose wall is within ``radius_m`` of q
        horizontally (moving obstacles kept): for queries that cannot reach further.
        Large fields ask the k-d tree; the subset keeps the cylinders' order."""
        if self.index is not None and spatial.all_finite(q):
            idx = self.index.within(q[:2], radius_m)
            return replace(self, centers=self.centers[idx], radii=self.radii[idx],
                           heights=self.heights[idx], index=None)
        d = np.hypot(*(q[:2] - self.centers).T) - self.radii if self.radii.size else self.radii
        keep = d <= radius_m
        if keep.all():
            return self
        return replace(self, centers=self.centers[keep], radii=self.radii[keep],
                       heights=self.heights[keep], index=None)

    def clip(self, p: FloatArray) -> FloatArray:
        """Keep points inside the scenario's bounds (``np.clip``'s result at a third of its
        call overhead, which counts: this runs on every swarm update)."""
        return np.minimum(np.maximum(p, self.lo), self.hi)


def segments_hit_cylinders(a: FloatArray, b: FloatArray, c: FloatArray, r: FloatArray,
                           h: FloatArray) -> BoolArray:
    """Whether segments a -> b (..., 3) meet any solid cylinder {|xy - c| <= r, 0 <= z <= h}.

    Exact: the part of a segment with 0 <= z <= h is a parameter interval [u0, u1]; on it
    the horizontal distance to the axis is smallest at the projection of the centre onto
    the horizontal segment, clipped to the interval. Vectorized over segments and
    cylinders; returns (...).
    """
    a = np.asarray(a, dtype=float)[..., None, :]  # (..., 1, 3)
    b = np.asarray(b, dtype=float)[..., None, :]
    dz = b[..., 2] - a[..., 2]  # (..., 1)
    flat = np.abs(dz) < 1e-12
    safe = np.where(flat, 1.0, dz)
    ua, ub = (0.0 - a[..., 2]) / safe, (h - a[..., 2]) / safe  # (..., n)
    lo = np.where(flat, np.where((a[..., 2] >= 0) & (a[..., 2] <= h), 0.0, 1.0),
                  np.maximum(np.minimum(ua, ub), 0.0))
    hi = np.where(flat, np.where((a[..., 2] >= 0) & (a[..., 2] <= h), 1.0, 0.0),
                  np.minimum(np.maximum(ua, ub), 1.0))
    d2 = (b - a)[..., :2]  # (..., 1, 2)
    dd = np.sum(d2 * d2, axis=-1)  # (..., 1)
    u = np.sum((c - a[..., :2]) * d2, axis=-1) / np.where(dd > 1e-18, dd, 1.0)
    u = np.clip(u, lo, np.maximum(lo, hi))
    q = a[..., :2] + u[..., None] * d2
    near = np.sum((q - c) ** 2, axis=-1) <= r * r
    return np.any(near & (lo <= hi), axis=-1)


def path_times(path: FloatArray, speed_mps: float) -> FloatArray:
    """Time at each waypoint (n,) flying the path at constant ``speed_mps`` from t = 0."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)]) / speed_mps


def path_clearance(field: ObstacleField, path: FloatArray, spacing: float = 0.25) -> float:
    """Minimum clearance along a whole path (time-aware when obstacles move)."""
    if len(path) < 2:
        return float(field.clearance(path, np.zeros(len(path))).min(initial=np.inf))
    t = path_times(path, field.speed_mps)
    return float(field.leg_clearance(path[:-1], path[1:], t[:-1], t[1:], spacing).min())
