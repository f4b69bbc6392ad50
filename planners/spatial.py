"""Spatial index over a scenario's cylinders: queries whose cost follows the obstacles nearby.

The brute-force geometry (``planners.geometry``, ``planners.obstacle_planners._field``)
measures every point or leg against every cylinder: fine for the paper's 8-12, but a
city of 10,000 buildings makes each swarm evaluation 10,000 times dearer although only a
handful of buildings are near any point. :class:`CylinderIndex` puts the cylinder
centres in a ``scipy.spatial.cKDTree`` (a C k-d tree, built once per scenario in
O(n log n)) and answers the same questions exactly from candidates near the query:

* :meth:`CylinderIndex.clearance` (distance to the nearest solid cylinder) from the
  ``k`` nearest centres, with a certificate: a cylinder outside those ``k`` has its
  centre at least ``d_k`` away, so its distance is at least ``d_k - r_max``; points
  where the best candidate is not below that bound are asked again with ``4k``
  (doubling rounds stay vectorised over the undecided points), ending with every
  cylinder. Exact, equal to brute force (tested on random fields).
* :meth:`CylinderIndex.within` (cylinders whose wall lies within a radius of a point)
  from one ball query of radius ``radius + r_max``, filtered exactly.
* :meth:`CylinderIndex.segment_pairs` (the (segment, cylinder) pairs that may meet)
  from ball queries at points every ``chunk_m`` along each segment (radius
  ``chunk_m / 2 + r_max + reach``, a superset of the cylinders whose centre is within
  ``r_max + reach`` of the segment); the exact segment test then runs on these pairs
  only. Its cost grows with the segments' length, not with the field's size.

Why a k-d tree over centres rather than shapely's STRtree: the queries are points and
short balls, which cKDTree answers vectorised in C; shapely's ``dwithin`` on a long
diagonal leg tests every centre in the leg's bounding box (measured: 900 legs of
~1.5 km over 10,000 cylinders took 3.9 s in an STRtree query, against milliseconds for
chunked balls). The index is worth its overhead from :data:`INDEX_MIN_CYLINDERS`
cylinders; below that (the paper's worlds) callers keep brute force, whose numbers are
therefore unchanged.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: From this many cylinders the geometry routines use the index (measured on random
#: fields at Env 3's density: below ~50 brute force over all cylinders is as fast).
INDEX_MIN_CYLINDERS = 64
#: Nearest centres asked first by :meth:`CylinderIndex.clearance` (a point has rarely
#: more than a few cylinders close enough to matter).
CLEARANCE_K = 8
#: Spacing (m) of the ball queries along a segment in :meth:`CylinderIndex.segment_pairs`:
#: about twice Env 3's largest radius, so a ball holds one or two cylinders.
SEGMENT_CHUNK_M = 16.0


def _flatten(lists: object, n: int) -> tuple[IntArray, IntArray]:
    """(owner, value) arrays of a cKDTree list-of-lists answer (owner: its query index)."""
    arr = np.asarray(lists, dtype=object).reshape(-1)
    counts = np.fromiter(map(len, arr), dtype=np.intp, count=n)
    values = np.fromiter(itertools.chain.from_iterable(arr), dtype=np.intp, count=int(counts.sum()))
    return np.repeat(np.arange(n), counts), values


@dataclass(frozen=True, eq=False)
class CylinderIndex:
    """k-d tree over cylinder centres (n, 2) with their radii and heights."""

    centers: FloatArray
    radii: FloatArray
    heights: FloatArray
    tree: Any = field(init=False, repr=False)  # scipy.spatial.cKDTree
    r_max: float = field(init=False)

    def __post_init__(self) -> None:
        from scipy.spatial import cKDTree  # here: importing scipy.spatial costs ~0.3 s

        object.__setattr__(self, "tree", cKDTree(self.centers))
        object.__setattr__(self, "r_max", float(self.radii.max(initial=0.0)))

    # ------------------------------------------------------------------ points
    def distances(self, p: FloatArray, idx: IntArray) -> FloatArray:
        """3-D distance of points p (m, 3) to the solid cylinders idx (m, k): (m, k)."""
        c = self.centers[idx]
        dh = np.maximum(np.hypot(p[:, None, 0] - c[..., 0], p[:, None, 1] - c[..., 1]) - self.radii[idx], 0.0)
        z = p[:, None, 2]
        dz = np.maximum(np.maximum(z - self.heights[idx], -z), 0.0)
        return np.sqrt(dh * dh + dz * dz)

    def clearance(self, points: FloatArray) -> FloatArray:
        """Distance (...) of finite points (..., 3) to the nearest solid cylinder (exact)."""
        p = np.asarray(points, dtype=float)
        flat = p.reshape(-1, 3)
        n = self.radii.size
        out = np.full(flat.shape[0], np.inf)
        todo = np.arange(flat.shape[0])
        k = min(CLEARANCE_K, n)
        while todo.size:
            d_k, idx = self.tree.query(flat[todo, :2], k=k)
            d_k = d_k.reshape(todo.size, -1)
            idx = idx.reshape(todo.size, -1)
            best = self.distances(flat[todo], idx).min(axis=-1)
            out[todo] = best
            if k >= n:
                break
            # a cylinder beyond the k nearest centres is at least d_k - r_max away
            done = best <= d_k[:, -1] - self.r_max
            todo = todo[~done]
            k = min(4 * k, n)
        return out.reshape(p.shape[:-1])

    def wall_distance(self, xy: FloatArray) -> float:
        """A lower bound on the horizontal distance from ``xy`` (2,) to every cylinder's wall
        (exact when a wall is nearer than the ``CLEARANCE_K``-th centre minus ``r_max``)."""
        k = min(CLEARANCE_K, self.radii.size)
        d, idx = self.tree.query(xy, k=k)
        d, idx = np.atleast_1d(d), np.atleast_1d(idx)
        nearest = float((d - self.radii[idx]).min())
        return nearest if k == self.radii.size else min(nearest, float(d[-1]) - self.r_max)

    def within(self, xy: FloatArray, radius: float) -> IntArray:
        """Sorted indices of the cylinders whose wall is within ``radius`` of ``xy`` (2,)
        horizontally (wall distance ``|xy - c| - r <= radius``)."""
        cand = np.asarray(self.tree.query_ball_point(xy, radius + self.r_max), dtype=np.intp)
        if cand.size == 0:
            return cand
        d = np.hypot(xy[0] - self.centers[cand, 0], xy[1] - self.centers[cand, 1]) - self.radii[cand]
        return np.sort(cand[d <= radius])

    # ------------------------------------------------------------------ segments
    def segment_pairs(self, a: FloatArray, b: FloatArray, reach: float = 0.0) -> tuple[IntArray, IntArray]:
        """(segment, cylinder) index pairs of segments a -> b (s, 3) that may come within
        ``reach`` of a cylinder horizontally: every pair whose centre is within
        ``r_max + reach`` of the segment is included (a superset; unique pairs)."""
        s = a.shape[0]
        if s == 0:
            return np.zeros(0, np.intp), np.zeros(0, np.intp)
        d = b[:, :2] - a[:, :2]
        length = np.hypot(d[:, 0], d[:, 1])
        chunks = np.maximum(1, np.ceil(length / SEGMENT_CHUNK_M)).astype(np.intp)
        seg = np.repeat(np.arange(s), chunks)
        first = np.cumsum(chunks) - chunks
        u = (np.arange(seg.size) - first[seg] + 0.5) / chunks[seg]  # chunk midpoints
        mids = a[seg, :2] + u[:, None] * d[seg]
        half = 0.5 * length[seg] / chunks[seg]
        r = half + self.r_max + reach + 1e-6
        lists = self.tree.query_ball_point(mids, r, return_sorted=False)
        owner, cyl = _flatten(lists, mids.shape[0])
        key = np.unique(seg[owner] * self.radii.size + cyl)
        return key // self.radii.size, key % self.radii.size


def cylinder_index(scenario: Scenario) -> CylinderIndex | None:
    """The scenario's index (built once, cached on the scenario), or None below
    :data:`INDEX_MIN_CYLINDERS` cylinders."""
    cache = scenario.__dict__
    if "_cylinder_index" not in cache:
        c, r, h = scenario.cylinder_arrays
        cache["_cylinder_index"] = CylinderIndex(c, r, h) if r.size >= INDEX_MIN_CYLINDERS else None
    out: CylinderIndex | None = cache["_cylinder_index"]
    return out


def all_finite(p: FloatArray) -> bool:
    """Whether every coordinate is finite (the index answers finite points only)."""
    return bool(np.isfinite(p).all())


__all__ = ["CLEARANCE_K", "INDEX_MIN_CYLINDERS", "CylinderIndex", "all_finite", "cylinder_index"]
