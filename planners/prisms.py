"""Prisms and no-fly zones: polygon footprints with a height range, vectorised queries.

A :class:`~planners.scenario.Prism` (a building: footprint, ``zmin..zmax``) and a
:class:`~planners.scenario.NoFlyZone` (a 2-D polygon with an altitude band) are the same
solid to geometry: ``{(x, y) in polygon, zmin <= z <= zmax}``, closed (touching the wall
or the roof is a collision, as for cylinders). :func:`prism_set` gathers both kinds of a
scenario into one :class:`PrismSet` (prisms first, then zones), cached on the scenario.

Queries (the conventions of ``planners.geometry``):

:func:`prism_clearance`
    Euclidean 3-D distance to the nearest solid, 0 inside or on it; ``+inf`` without
    prisms. ``reach`` (per point) bounds the search: prisms farther than it are not
    looked at, so the answer is exact where it is below ``reach`` and ``+inf`` (meaning
    ">= reach") elsewhere -- what a ``min`` with another clearance below ``reach`` needs.
:func:`segments_hit_prisms`
    Exact segment-against-solid test with the first entry parameter and which prism:
    the part of the segment inside the slab ``zmin <= z <= zmax`` is a parameter
    interval (closed form); the segment hits iff the horizontal projection of that
    part meets the closed polygon (a GEOS predicate, exact for concave footprints and
    holes, no sampling).
:func:`horizontal_vectors`
    Horizontal distance to each footprint's boundary (negative inside) and the unit
    vector away from its nearest point, for potential-field repulsion.

What shapely 2 buys (a dependency since issue 22):

* ``STRtree``: the candidate (query, prism) pairs come from one bulk query in C per
  call (``predicate="intersects"`` for legs; widened bounding boxes of runs of samples
  for clearances; ``query_nearest`` for an unbounded search), so the work of a segment
  check or a cost evaluation grows with the prisms *near* the path, not with all the
  prisms of a city (measured on a loaded machine: a 50 x 12 swarm's cost on random
  fields of 100, 1,000 and 10,000 boxes at one density took 3.0, 5.6 and 15 s; on the
  bundled city 3.8x Env 3's 25 cylinders in the same run).
* GEOS predicates on arrays (``shapely.intersects``, ``intersection``): robust,
  exact segment/polygon tests for any simple polygon with holes, which a hand-written
  crossing test gets wrong on collinear edges and vertices.
* ``is_valid_reason`` for imported footprints (``missions.geojson``): a
  self-intersection is named with where it is.

The per-point distances on the candidate pairs are numpy (every ring's edges padded to
one array per prism): creating one GEOS point per sample costs more than the distance
arithmetic itself on the swarm's tens of thousands of samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from planners.scenario import NoFlyZone, Prism, Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Most vertices in one ring of a footprint. OpenStreetMap ways have at most 2,000 nodes;
#: a ring of more is a tracing, not a building, and each vertex costs every query.
MAX_RING_VERTICES = 10_000
#: Largest ``solids x longest ring`` of one scenario: every solid's edges are padded to the
#: longest (two float64 arrays of 2 x this many: 128 MB); 10,000 buildings of up to 400
#: vertices, or 2,000 of up to 2,000 (``missions.scenarios`` refuses more).
MAX_PADDED_EDGES = 4_000_000
#: Samples per screened run of :func:`prism_clearance` (one bounding box per run, widened
#: by the run's largest reach, is queried against the tree instead of every sample): 16
#: keeps the query count 16x below the sample count while a run of a swarm's dense
#: samples stays a few metres long; a per-point bounding-box test then drops the pairs
#: beyond each sample's own reach before any edge is looked at.
RUN_SAMPLES = 16
#: Candidate (point, edge) distances computed at once (two float64 arrays of this many
#: elements: 64 MB); more are taken in chunks.
CHUNK_EDGE_DISTANCES = 4_000_000


@dataclass(frozen=True, eq=False)
class PrismSet:
    """The prisms and no-fly zones of one scenario as arrays (prisms first, then zones).

    ``polygons`` (n,) shapely Polygons in the local frame; ``zmin``, ``zmax`` (n,);
    ``edge_a``, ``edge_b`` (n, E, 2): every ring's edges, padded with zero-length edges
    (which neither cross a ray nor come nearer than a real edge); ``tree`` indexes the
    polygons; ``n_prisms`` how many of them are prisms (the rest are zones).
    """

    polygons: NDArray[Any]
    zmin: FloatArray
    zmax: FloatArray
    edge_a: FloatArray
    edge_b: FloatArray
    tree: shapely.STRtree
    n_prisms: int
    names: tuple[str, ...]
    bbox: FloatArray  # (n, 4) xmin, ymin, xmax, ymax
    memo: dict[str, Any] = field(default_factory=dict)  # last solids_near query

    def __len__(self) -> int:
        return int(self.zmin.size)

    def describe(self, i: int) -> str:
        """How a message names solid ``i``: ``building 3 ('Town hall')``, ``no-fly zone 0``."""
        kind, k = ("building", i) if i < self.n_prisms else ("no-fly zone", i - self.n_prisms)
        name = self.names[i]
        return f"{kind} {k} ({name!r})" if name else f"{kind} {k}"


def polygon_of(shape: Prism | NoFlyZone) -> shapely.Polygon:
    """The footprint as a shapely Polygon (exterior ring and holes)."""
    return shapely.Polygon(shape.vertices, holes=shape.holes or None)


def _rings(poly: shapely.Polygon) -> list[FloatArray]:
    """Vertices of every ring of ``poly`` (k, 2), not closed."""
    rings = [poly.exterior, *poly.interiors]
    return [np.asarray(r.coords, dtype=float)[:-1, :2] for r in rings]


def build_prism_set(shapes: tuple[Prism | NoFlyZone, ...], n_prisms: int) -> PrismSet:
    """A :class:`PrismSet` of ``shapes`` (the first ``n_prisms`` are prisms)."""
    polys = np.array([polygon_of(s) for s in shapes], dtype=object)
    return _from_polygons(polys, np.array([s.zmin for s in shapes], dtype=float),
                          np.array([s.zmax for s in shapes], dtype=float), n_prisms,
                          tuple(s.name for s in shapes))


def _from_polygons(polys: NDArray[Any], zmin: FloatArray, zmax: FloatArray, n_prisms: int,
                   names: tuple[str, ...]) -> PrismSet:
    edges = []
    for poly in polys:
        rings = _rings(poly)
        a = np.concatenate(rings)
        b = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
        edges.append((a, b))
    e_max = max((len(a) for a, _ in edges), default=1)
    edge_a = np.zeros((len(polys), e_max, 2))
    edge_b = np.zeros((len(polys), e_max, 2))
    for i, (a, b) in enumerate(edges):
        edge_a[i, :len(a)], edge_b[i, :len(b)] = a, b
        edge_a[i, len(a):] = edge_b[i, len(b):] = a[0]  # zero-length padding at a vertex
    return PrismSet(polygons=polys, zmin=zmin, zmax=zmax, edge_a=edge_a, edge_b=edge_b,
                    tree=shapely.STRtree(polys), n_prisms=n_prisms, names=names,
                    bbox=np.asarray(shapely.bounds(polys), dtype=float).reshape(-1, 4))


#: Segments per quarter circle of a grown footprint's rounded corners (shapely's default).
_QUAD_SEGS = 8


def prism_set(scenario: Scenario, grow_m: float = 0.0) -> PrismSet | None:
    """The scenario's prisms and zones (cached on it), or None when it has none.

    ``grow_m`` > 0 gives every solid grown by at least that much in every direction (a
    superset of the points within ``grow_m`` of it): the footprint buffered with round
    corners, the buffer widened by ``1 / cos(pi / (4 * 8))`` so that its polygonal
    corners (8 segments per quarter circle, vertices on the circle) still contain the
    true round ones, and the band widened by ``grow_m`` both ways.
    """
    cache = scenario.__dict__.setdefault("_prism_sets", {})
    if grow_m not in cache:
        shapes: tuple[Prism | NoFlyZone, ...] = (*scenario.prisms, *scenario.no_fly_zones)
        if not shapes:
            cache[grow_m] = None
        elif grow_m == 0.0:
            cache[grow_m] = build_prism_set(shapes, len(scenario.prisms))
        else:
            base = prism_set(scenario)
            assert base is not None
            widen = grow_m / np.cos(np.pi / (4 * _QUAD_SEGS))
            polys = shapely.buffer(base.polygons, widen, quad_segs=_QUAD_SEGS)
            cache[grow_m] = _from_polygons(polys, base.zmin - grow_m, base.zmax + grow_m,
                                           base.n_prisms, base.names)
    ps: PrismSet | None = cache[grow_m]
    return ps


# ----------------------------------------------------------------------------- distances
def _pair_distances(ps: PrismSet, xyz: FloatArray, gi: IntArray) -> FloatArray:
    """3-D distance of points ``xyz`` (p, 3) to solids ``gi`` (p,): (p,), 0 inside."""
    out = np.empty(len(gi))
    step = max(1, CHUNK_EDGE_DISTANCES // max(ps.edge_a.shape[1], 1))
    for s in range(0, len(gi), step):
        p, g = xyz[s:s + step], gi[s:s + step]
        a, b = ps.edge_a[g], ps.edge_b[g]  # (q, E, 2)
        x, y = p[:, 0, None], p[:, 1, None]
        ux, uy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
        wx, wy = x - a[..., 0], y - a[..., 1]
        uu = ux * ux + uy * uy
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip((wx * ux + wy * uy) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
            dx, dy = wx - t * ux, wy - t * uy
            dh = np.sqrt((dx * dx + dy * dy).min(axis=-1))
            # even-odd rule over every ring's edges (holes toggle back to outside)
            crosses = (a[..., 1] > y) != (b[..., 1] > y)
            x_at = a[..., 0] + (y - a[..., 1]) * ux / np.where(uy != 0, uy, 1.0)
        inside = (np.count_nonzero(crosses & (x < x_at), axis=-1) % 2).astype(bool)
        dh = np.where(inside, 0.0, dh)
        z = p[:, 2]
        dz = np.maximum(np.maximum(z - ps.zmax[g], ps.zmin[g] - z), 0.0)
        out[s:s + step] = np.hypot(dh, dz)
    return out


def prism_clearance(scenario: Scenario, points: ArrayLike,
                    reach: ArrayLike | None = None) -> FloatArray:
    """3-D distance to the nearest prism or no-fly zone, shape ``points.shape[:-1]``.

    0 inside or on a solid; ``+inf`` without any. With ``reach`` (broadcasting to the
    points' leading shape) only solids within ``reach`` of a point (horizontally) are
    looked at: the answer is exact where it is below ``reach``, else ``+inf``.
    """
    p = np.asarray(points, dtype=float)
    shape = p.shape[:-1]
    ps = prism_set(scenario)
    if ps is None or p.size == 0:
        return np.full(shape, np.inf)
    flat = p.reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=1)
    out = np.full(len(flat), np.inf)
    if not finite.all():
        out[~finite] = np.nan
    rows = np.flatnonzero(finite)
    if reach is None:
        # a bound per point: its distance to the horizontally nearest footprint; no other
        # solid can be nearer in 3-D than this one is
        pts = shapely.points(flat[rows, :2])
        _, near = ps.tree.query_nearest(pts, all_matches=False)
        bound = _pair_distances(ps, flat[rows], near)
    else:
        bound = np.broadcast_to(np.asarray(reach, dtype=float), shape).reshape(-1)[rows]
    look = np.isfinite(bound) & (bound >= 0)
    if not look.all():  # an infinite reach: the exact search for these points
        inf_rows = ~look & ~(bound < 0)
        if inf_rows.any():
            out[rows[inf_rows]] = prism_clearance(scenario, flat[rows[inf_rows]])
        rows, bound = rows[look], bound[look]
    if rows.size == 0:
        return out.reshape(shape)
    xyz = flat[rows]
    # each run of samples as its bounding box widened by its largest reach: a bounding-box
    # query (no GEOS distance per candidate); the per-point filter below does the rest
    starts = np.arange(0, len(rows), RUN_SAMPLES)
    r = np.maximum.reduceat(bound, starts)
    boxes = shapely.box(np.minimum.reduceat(xyz[:, 0], starts) - r, np.minimum.reduceat(xyz[:, 1], starts) - r,
                        np.maximum.reduceat(xyz[:, 0], starts) + r, np.maximum.reduceat(xyz[:, 1], starts) + r)
    ri, gi = ps.tree.query(boxes)
    if ri.size == 0:
        return out.reshape(shape)
    # expand (run, solid) pairs to (point, solid) pairs
    k = np.arange(RUN_SAMPLES)
    pi = (ri[:, None] * RUN_SAMPLES + k).reshape(-1)
    gg = np.repeat(gi, RUN_SAMPLES)
    ok = pi < len(rows)
    pi, gg = pi[ok], gg[ok]
    # per point: drop the pairs whose bounding box (and band) is already beyond its reach
    p3, box = xyz[pi], ps.bbox[gg]
    dx = np.maximum(np.maximum(box[:, 0] - p3[:, 0], p3[:, 0] - box[:, 2]), 0.0)
    dy = np.maximum(np.maximum(box[:, 1] - p3[:, 1], p3[:, 1] - box[:, 3]), 0.0)
    dz = np.maximum(np.maximum(p3[:, 2] - ps.zmax[gg], ps.zmin[gg] - p3[:, 2]), 0.0)
    ok = dx * dx + dy * dy + dz * dz <= bound[pi] * bound[pi] * (1 + 1e-9) + 1e-12  # rounding
    pi, gg = pi[ok], gg[ok]
    d = _pair_distances(ps, xyz[pi], gg)
    best = np.full(len(rows), np.inf)
    np.minimum.at(best, pi, d)
    out[rows] = best
    return out.reshape(shape)


# ----------------------------------------------------------------------------- segments
def _lines(a2: FloatArray, b2: FloatArray) -> NDArray[Any]:
    """2-D segments a -> b (s, 2) as geometries (a point where a == b)."""
    geoms = np.empty(len(a2), dtype=object)
    same = (a2 == b2).all(axis=1)
    if (~same).any():
        coords = np.stack([a2[~same], b2[~same]], axis=1)
        geoms[~same] = shapely.linestrings(coords)
    if same.any():
        geoms[same] = shapely.points(a2[same])
    return geoms


def segments_hit_prisms(scenario: Scenario, a: FloatArray, b: FloatArray,
                        grow_m: float = 0.0) -> tuple[BoolArray, FloatArray, IntArray]:
    """Exact test of segments ``a -> b`` (s, 3) against every prism and zone.

    Returns ``hit`` (s,), the first entry parameter ``t`` in [0, 1] (``inf`` where no
    hit) and the index of the solid entered first (-1 where no hit) into
    :func:`prism_set`'s order. Non-finite segments count as hits at ``t = 0``. With
    ``grow_m`` the solids grown by it (``prism_set(scenario, grow_m)``): a segment that
    does not hit them keeps more than ``grow_m`` from every prism and zone.
    """
    s = a.shape[0]
    hit = np.zeros(s, dtype=bool)
    t_hit = np.full(s, np.inf)
    which = np.full(s, -1, dtype=np.intp)
    ps = prism_set(scenario, grow_m)
    if ps is None or s == 0:
        return hit, t_hit, which
    finite = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if not finite.all():
        hit[~finite], t_hit[~finite], which[~finite] = True, 0.0, 0
    rows = np.flatnonzero(finite)
    a, b = a[rows], b[rows]
    si, gi = ps.tree.query(_lines(a[:, :2], b[:, :2]), predicate="intersects")
    if si.size == 0:
        return hit, t_hit, which
    az, dz = a[si, 2], b[si, 2] - a[si, 2]
    zlo, zhi = ps.zmin[gi], ps.zmax[gi]
    flat = dz == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (zlo - az) / dz, (zhi - az) / dz
    in_slab = (az >= zlo) & (az <= zhi)
    lo = np.where(flat, np.where(in_slab, 0.0, np.inf), np.maximum(0.0, np.minimum(t1, t2)))
    hi = np.where(flat, np.where(in_slab, 1.0, -np.inf), np.minimum(1.0, np.maximum(t1, t2)))
    keep = lo <= hi
    si, gi, lo, hi = si[keep], gi[keep], lo[keep], hi[keep]
    if si.size == 0:
        return hit, t_hit, which
    a2, d2 = a[si, :2], (b[si, :2] - a[si, :2])
    sub = _lines(a2 + lo[:, None] * d2, a2 + hi[:, None] * d2)
    meets = shapely.intersects(sub, ps.polygons[gi])
    si, gi, lo, sub = si[meets], gi[meets], lo[meets], sub[meets]
    if si.size == 0:
        return hit, t_hit, which
    # entry: the earliest point of the part of the sub-segment inside the polygon
    inter = shapely.intersection(sub, ps.polygons[gi])
    xy, owner = shapely.get_coordinates(inter, return_index=True)
    dd = d2[meets][owner]
    uu = (dd * dd).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(uu > 0, ((xy - a2[meets][owner]) * dd).sum(axis=1) / uu, lo[owner])
    entry = np.full(len(si), np.inf)
    np.minimum.at(entry, owner, np.clip(u, 0.0, 1.0))
    entry = np.where(np.isfinite(entry), np.maximum(entry, lo), lo)
    seg_first = np.full(len(rows), np.inf)
    np.minimum.at(seg_first, si, entry)
    first = entry <= seg_first[si]
    w = np.full(len(rows), -1, dtype=np.intp)
    w[si[first]] = gi[first]
    hit[rows] = np.isfinite(seg_first)
    t_hit[rows] = seg_first
    which[rows] = w
    return hit, t_hit, which


def legs_clear(scenario: Scenario, a: ArrayLike, b: ArrayLike, floor_m: float = 0.0) -> BoolArray:
    """Whether legs ``a -> b`` (..., 3) keep more than ``floor_m`` from every prism and
    zone (exact against the grown solids; ``floor_m = 0``: do not touch them): (...)."""
    pa, pb = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    shape = pa.shape[:-1]
    hit, _, _ = segments_hit_prisms(scenario, pa.reshape(-1, 3), pb.reshape(-1, 3), floor_m)
    return ~hit.reshape(shape)


def solid_at(scenario: Scenario, point: ArrayLike, tol: float = 1e-6) -> int:
    """Index (into :func:`prism_set`) of a solid within ``tol`` of ``point``, else -1."""
    ps = prism_set(scenario)
    if ps is None:
        return -1
    p = np.asarray(point, dtype=float).reshape(1, 3)
    d = _pair_distances(ps, np.repeat(p, len(ps), axis=0), np.arange(len(ps)))
    i = int(np.argmin(d))
    return i if d[i] <= tol else -1


# ----------------------------------------------------------------------------- repulsion
def solids_near(ps: PrismSet, q: ArrayLike, radius_m: float) -> IntArray:
    """Indices of the solids whose footprint is within ``radius_m`` of ``q`` horizontally
    (one tree query): a planner step that cannot reach further needs only these."""
    q = np.asarray(q, dtype=float)
    key = (float(q[0]), float(q[1]), float(radius_m))
    if ps.memo.get("near_key") != key:  # a planner step asks the same question many times
        idx = ps.tree.query(shapely.points(q[:2]), predicate="dwithin", distance=radius_m)
        ps.memo["near_key"], ps.memo["near"] = key, np.sort(np.asarray(idx, dtype=np.intp))
    near: IntArray = ps.memo["near"]
    return near


def solid_distances(ps: PrismSet, points: ArrayLike, idx: IntArray) -> FloatArray:
    """3-D distance of ``points`` (..., 3) to each solid ``idx`` (k,): (..., k), 0 inside.

    Broadcast over (points, solids, edges): for the few solids near a planner's step."""
    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, 3)
    if idx.size == 0 or flat.shape[0] == 0:
        return np.zeros(p.shape[:-1] + (idx.size,))
    a, b = ps.edge_a[idx], ps.edge_b[idx]  # (k, E, 2)
    x, y = flat[:, 0, None, None], flat[:, 1, None, None]  # (P, 1, 1)
    ux, uy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]  # (k, E)
    uu = np.where(ux * ux + uy * uy > 0, ux * ux + uy * uy, 1.0)
    wx, wy = x - a[..., 0], y - a[..., 1]  # (P, k, E)
    t = np.clip((wx * ux + wy * uy) / uu, 0.0, 1.0)
    wx -= t * ux
    wy -= t * uy
    dh = np.sqrt((wx * wx + wy * wy).min(axis=-1))  # (P, k)
    crosses = (a[..., 1] > y) != (b[..., 1] > y)
    x_at = a[..., 0] + (y - a[..., 1]) * ux / np.where(uy != 0, uy, 1.0)
    inside = (np.count_nonzero(crosses & (x < x_at), axis=-1) % 2).astype(bool)
    dh[inside] = 0.0
    z = flat[:, 2, None]
    dz = np.maximum(np.maximum(z - ps.zmax[idx], ps.zmin[idx] - z), 0.0)
    return np.hypot(dh, dz).reshape(p.shape[:-1] + (idx.size,))


def horizontal_vectors(ps: PrismSet, q: ArrayLike,
                       idx: IntArray | None = None) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Potential-field terms of every solid (or of solids ``idx``) at one point ``q`` (3,).

    Returns ``rho`` (n,): horizontal distance to the footprint's boundary (negative
    inside), ``away`` (n, 3): horizontal unit vector from the nearest boundary point to
    ``q`` (reversed inside, so it still points out), and ``active`` (n,): ``q`` is within
    the solid's altitude band (the paper's ``z <= h`` condition for cylinders).
    """
    q = np.asarray(q, dtype=float)
    a, b = (ps.edge_a, ps.edge_b) if idx is None else (ps.edge_a[idx], ps.edge_b[idx])
    zmin, zmax = (ps.zmin, ps.zmax) if idx is None else (ps.zmin[idx], ps.zmax[idx])
    ux, uy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    wx, wy = q[0] - a[..., 0], q[1] - a[..., 1]
    uu = ux * ux + uy * uy
    t = np.clip((wx * ux + wy * uy) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
    dx, dy = wx - t * ux, wy - t * uy
    d2 = dx * dx + dy * dy
    j = np.argmin(d2, axis=1)
    n = np.arange(len(j))
    dist = np.sqrt(d2[n, j])
    crosses = (a[..., 1] > q[1]) != (b[..., 1] > q[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        x_at = a[..., 0] + (q[1] - a[..., 1]) * ux / np.where(uy != 0, uy, 1.0)
    inside = (np.count_nonzero(crosses & (q[0] < x_at), axis=1) % 2).astype(bool)
    sign = np.where(inside, -1.0, 1.0)
    vx, vy = dx[n, j] * sign, dy[n, j] * sign
    norm = np.maximum(np.hypot(vx, vy), 1e-9)
    away = np.stack([vx / norm, vy / norm, np.zeros_like(vx)], axis=-1)
    active = (q[2] >= zmin) & (q[2] <= zmax)
    return sign * dist, away, active


__all__ = [
    "MAX_PADDED_EDGES", "MAX_RING_VERTICES", "PrismSet", "build_prism_set", "horizontal_vectors", "legs_clear", "polygon_of",
    "prism_clearance", "prism_set", "segments_hit_prisms", "solid_at", "solid_distances", "solids_near",
]
