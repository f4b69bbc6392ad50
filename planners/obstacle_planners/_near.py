"""The cylinders near one planner step as flat arrays, and the step's queries on them.

FPAPF's step in a large field (``planners.spatial`` index, static cylinders only) asks
the same few questions hundreds of times per plan: which cylinders can act on this
step, the swarm's penalty at 80 points (40 candidates and the middles of their legs),
the Gaussian repulsion at q_t, whether a handful of legs are clear, and how far the
vehicle can fly towards the goal before a wall comes near. The answers are the same
as :class:`~planners.obstacle_planners._field.ObstacleField`'s (tested equal); what
differs is the cost per call. With a few cylinders in range each query is a few
microseconds of arithmetic, and numpy's per-call overhead (about a microsecond per
ufunc on a loaded machine, several for ``np.sum``, ``np.stack`` or
``dataclasses.replace``) is most of the time. So:

* one k-d tree ball query per step (:func:`near_cylinders`) and one gather of an
  ``(n, 4)`` array (centre, radius, height) instead of a new field object;
* the penalty of all candidates *and* their legs' middles in one ``(2m, k)`` array pass
  (:meth:`NearCylinders.penalty`), reductions with ``ufunc.reduce``;
* the guard's candidate legs tested in one batch (:meth:`NearCylinders.first_clear`);
* a free run's length by one ray cast against the cylinders grown by the step's radius
  (:func:`free_run_steps`) instead of a lower bound on the nearest wall, so a run of
  free steps ends where a wall actually comes near the line, not where one is nearest.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planners import spatial
from planners.obstacle_planners._field import segments_hit_cylinders

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_add, _max = np.add.reduce, np.maximum


@dataclass(frozen=True, eq=False)
class NearCylinders:
    """Cylinders near one step: centres ``cx``, ``cy``, radii ``r``, heights ``h``, each (k,)."""

    cx: FloatArray
    cy: FloatArray
    r: FloatArray
    h: FloatArray
    h_min: float  # the lowest top (inf without cylinders)
    cz: NDArray[np.complex128]  # centres as complex numbers x + iy (k,)

    @property
    def size(self) -> int:
        return int(self.r.size)

    def wall_distance(self, p: FloatArray) -> FloatArray:
        """Horizontal distance of points p (m, 3) to each cylinder's wall: (m, k), < 0 inside."""
        dx = p[:, 0:1] - self.cx
        dy = p[:, 1:2] - self.cy
        return np.sqrt(dx * dx + dy * dy) - self.r

    def distance(self, p: FloatArray) -> FloatArray:
        """3-D distance of points p (m, 3) to each solid cylinder: (m, k), 0 inside
        (``ObstacleField.cylinder_distance``'s formula)."""
        dx = p[:, 0:1] - self.cx
        dy = p[:, 1:2] - self.cy
        dh = _max(np.sqrt(dx * dx + dy * dy) - self.r, 0.0)
        z = p[:, 2:3]
        dz = _max(z - self.h, 0.0) + _max(-z, 0.0)
        return np.sqrt(dh * dh + dz * dz)

    def penalty(self, x: FloatArray, q: FloatArray, *, margin_m: float, per_m: float,
                collision: float, tabu: FloatArray | None = None, tabu_m: FloatArray | float = 0.0) -> FloatArray:
        """FPAPF's ``sum_k P_k`` at candidates x (m, 3) and at the middles of the legs
        q -> x: linear in the intrusion into the margin, plus ``collision`` inside; with
        ``tabu`` (t, 3), vertical columns of radii ``tabu_m`` (t,) around those points
        penalised like a margin: (m,)."""
        m = x.shape[0]
        pts = np.empty((2, m, 3))
        pts[0] = x
        np.add(x, q, out=pts[1])
        pts[1] *= 0.5
        if self.size:
            # horizontal distances as complex moduli: one ufunc instead of six
            d = np.abs(pts[..., :2].copy().view(np.complex128) - self.cz)  # (2, m, k)
            d -= self.r
            z = pts[..., 2]
            if z.max() > self.h_min or z.min() < 0.0:  # some point above a top (or below 0)
                zz = z[..., None]
                dz = _max(zz - self.h, 0.0) + _max(-zz, 0.0)
                _max(d, 0.0, out=d)
                d = np.sqrt(d * d + dz * dz)
            # per point and cylinder: per_m x the intrusion into the margin, and the
            # collision penalty on top inside (d <= 0: the intrusion is the whole margin)
            per = np.where(d <= 0.0, per_m * margin_m + collision, per_m * _max(margin_m - d, 0.0))
            s = _add(per, axis=(0, 2))
        else:
            s = np.zeros(m)
        if tabu is not None and tabu.size:
            dt = np.sqrt(_add((pts[..., None, :2] - tabu[:, :2]) ** 2, axis=-1))  # (2, m, t)
            s = s + per_m * _add(_max(tabu_m - dt, 0.0), axis=(0, 2))
        return s

    def relative_penalty(self, q: FloatArray, m: int, *, margin_m: float, per_m: float, collision: float,
                         tabu: FloatArray | None = None, tabu_m: FloatArray | float = 0.0,
                         z_lo: float = 0.0) -> Callable[[FloatArray], FloatArray]:
        """:meth:`penalty` as a function of candidates relative to q, ``y = x - q`` (m, 3),
        for a swarm that moves around one q_t: the per-step constants once (cylinders
        and tabu columns relative to q, one buffer for the candidates and their legs'
        middles whose x + iy pairs are read as complex numbers in place), then a dozen
        array operations per call. ``z_lo``: the lowest altitude a candidate can have
        (the bounds' floor; below 0 the distance to a cylinder's base counts)."""
        buf = np.zeros((2, m, 4))  # candidates, middles; x, y, z, pad
        xy = buf.view(np.complex128)[..., 0]  # (2, m): x + iy, a view
        z = buf[..., 2]
        qz = float(q[2])
        cz = self.cz - complex(q[0], q[1])
        h_rel, h_min_rel, below = self.h - qz, self.h_min - qz, z_lo < 0.0
        inside = per_m * margin_m + collision
        r = self.r
        tz = None if tabu is None or not tabu.size else (tabu[:, 0] - q[0]) + 1j * (tabu[:, 1] - q[1])

        def pen(y: FloatArray) -> FloatArray:
            buf[0, :, :3] = y
            np.multiply(y, 0.5, out=buf[1, :, :3])
            s: FloatArray = np.zeros(m)
            if r.size:
                d = np.abs(xy[..., None] - cz)  # (2, m, k) horizontal centre distances
                d -= r
                if z.max() > h_min_rel or (below and z.min() < -qz):  # above a top, below 0
                    zz = z[..., None]
                    dz = _max(zz - h_rel, 0.0) + _max(-qz - zz, 0.0)
                    _max(d, 0.0, out=d)
                    d = np.sqrt(d * d + dz * dz)
                s = _add(np.where(d <= 0.0, inside, per_m * _max(margin_m - d, 0.0)), axis=(0, 2))
            if tz is not None:
                dt = np.abs(xy[..., None] - tz)  # (2, m, t)
                s = s + per_m * _add(_max(tabu_m - dt, 0.0), axis=(0, 2))
            return s

        return pen

    def repulsion(self, q: FloatArray, *, k_rep: float, zeta: float, sigma: float) -> FloatArray:
        """The paper's Gaussian repulsion of these cylinders at q (3,): ``gaussian_repulsion``
        on the wall distances, for the cylinders whose top is not below q."""
        dx, dy = q[0] - self.cx, q[1] - self.cy
        r_h = np.sqrt(dx * dx + dy * dy)
        rho = r_h - self.r
        rho_c = _max(rho, 1e-3)
        mag = (k_rep * np.exp(-((rho_c - zeta) ** 2) / (2.0 * sigma**2))
               * (1.0 / rho_c - 1.0 / zeta) / rho_c**2)
        mag = np.where((q[2] <= self.h) & (rho <= zeta), mag, 0.0) / _max(r_h, 1e-9)
        return np.array([float(mag @ dx), float(mag @ dy), 0.0])

    def first_clear(self, q: FloatArray, cands: FloatArray, floor_m: float = 0.0) -> int:
        """Index of the first of the legs q -> cands (c, 3) clear of every cylinder grown by
        ``floor_m`` (exact, ``segments_hit_cylinders``), or -1 if none is."""
        if not self.size:
            return 0
        hit = segments_hit_cylinders(q, cands, np.stack([self.cx, self.cy], axis=-1), self.r + floor_m,
                                     self.h + floor_m)
        ok = np.flatnonzero(~hit)
        return int(ok[0]) if ok.size else -1


def near_cylinders(index: spatial.CylinderIndex, table: FloatArray, centres: NDArray[np.complex128],
                   q: FloatArray, radius_m: float) -> NearCylinders:
    """The cylinders whose wall is within ``radius_m`` of q horizontally (``CylinderIndex.within``,
    in the index's order); ``table`` is :func:`cylinder_table`'s ``(n, 4)`` array and
    ``centres`` the same centres as complex numbers x + iy (n,)."""
    cand = index.tree.query_ball_point(q[:2], radius_m + index.r_max, return_sorted=True)
    i = np.asarray(cand, dtype=np.intp)
    cz = centres[i]
    keep = np.abs(complex(q[0], q[1]) - cz) - table[i, 2] <= radius_m  # a hypot, as ``within``'s
    if not keep.all():
        i, cz = i[keep], cz[keep]
    sub = table[i]
    return NearCylinders(sub[:, 0], sub[:, 1], sub[:, 2], sub[:, 3],
                         float(sub[:, 3].min()) if i.size else np.inf, cz)


#: Steps of the first window of :func:`free_run_steps` (doubled for each next one): 32
#: steps of 2.85 m are about half the mean free path of a 10 m wide ray at Env 3's density.
FREE_RUN_WINDOW = 32


def free_run_steps(index: spatial.CylinderIndex, q: FloatArray, step: FloatArray, radius_m: float,
                   max_steps: int) -> int:
    """How many of the points ``q + j step`` (j = 1, 2, ..., ``max_steps``) in a row have no
    cylinder wall within ``radius_m`` horizontally: the free steps after the one at q.

    A ray cast: the points inside a cylinder's circle grown by ``radius_m`` are the
    parameters ``j`` in ``[j1, j2]`` (a quadratic's roots); the first whole ``j`` there
    over the cylinders near the run (``CylinderIndex.segment_pairs``) ends the run. A
    circle the points step over (no whole ``j`` in it) does not, as for single steps.
    The run is cast in windows of doubling length (``FREE_RUN_WINDOW`` steps first), so
    an 8 km route to the goal is not searched for cylinders beyond the first one met.
    """
    sx, sy = float(step[0]), float(step[1])
    aa = sx * sx + sy * sy
    j0, width = 0, FREE_RUN_WINDOW
    while j0 < max_steps:
        j_end = min(max_steps, j0 + width)
        _, cyl = index.segment_pairs((q + j0 * step)[None], (q + j_end * step)[None], radius_m)
        if cyl.size:
            ox, oy = q[0] - index.centers[cyl, 0], q[1] - index.centers[cyl, 1]
            if aa == 0.0:
                return max_steps if bool((np.hypot(ox, oy) - index.radii[cyl] > radius_m).all()) else 0
            rr = index.radii[cyl] + radius_m
            bb = ox * sx + oy * sy
            disc = bb * bb - aa * (ox * ox + oy * oy - rr * rr)
            ok = disc >= 0
            root = np.sqrt(disc[ok])
            j1 = np.maximum(np.ceil((-bb[ok] - root) / aa), 1.0)
            j2 = (-bb[ok] + root) / aa
            first = j1[j1 <= j2]
            if first.size and float(first.min()) <= j_end:
                return int(min(max_steps, float(first.min()) - 1))
        j0, width = j_end, 2 * width
    return max(max_steps, 0)


def cylinder_table(index: spatial.CylinderIndex) -> FloatArray:
    """The index's cylinders as one ``(n, 4)`` array: x, y, radius, height."""
    return np.column_stack([index.centers, index.radii, index.heights])


__all__ = ["FREE_RUN_WINDOW", "NearCylinders", "cylinder_table", "free_run_steps", "near_cylinders"]
