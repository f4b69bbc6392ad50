"""Prisms and no-fly zones (planners.prisms) against brute force.

The brute force knows nothing of shapely, of the tree screening or of the slab
intervals: point-in-polygon by the winding number of the ring vertices, distance to a
footprint edge by edge, a segment by thousands of points along it.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from planners import geometry, metrics, prisms
from planners.cost import cost
from planners.scenario import Cylinder, NoFlyZone, Prism

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _tiny_scenarios import scen  # noqa: E402

# a concave L-shaped building with a courtyard-free notch, a box with a hole, a zone
L_SHAPE = ((20.0, 20.0), (50.0, 20.0), (50.0, 30.0), (30.0, 30.0), (30.0, 60.0), (20.0, 60.0))
RING = ((60.0, 50.0), (90.0, 50.0), (90.0, 80.0), (60.0, 80.0))
HOLE = ((70.0, 60.0), (80.0, 60.0), (80.0, 70.0), (70.0, 70.0))
ZONE = ((5.0, 70.0), (40.0, 75.0), (25.0, 95.0))


def _scenario(**kw):
    return scen(prisms=(Prism(vertices=L_SHAPE, zmax=25.0, name="L"),
                        Prism(vertices=RING, holes=(HOLE,), zmin=5.0, zmax=30.0, name="court")),
                no_fly_zones=(NoFlyZone(vertices=ZONE, zmin=10.0, zmax=40.0, name="heliport"),), **kw)


def _winding_inside(xy: np.ndarray, ring: tuple) -> np.ndarray:
    """Inside a simple ring by the winding number (angles summed over the vertices)."""
    v = np.asarray(ring, dtype=float)
    d = v[None, :, :] - xy[:, None, :]
    ang = np.arctan2(d[..., 1], d[..., 0])
    turn = np.diff(np.concatenate([ang, ang[:, :1]], axis=1), axis=1)
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    return np.abs(turn.sum(axis=1)) > np.pi


def _edge_distance(xy: np.ndarray, ring: tuple) -> np.ndarray:
    """Distance to the ring's edges, each edge point by point (closed form per edge)."""
    v = np.asarray(ring, dtype=float)
    w = np.roll(v, -1, axis=0)
    best = np.full(len(xy), np.inf)
    for p0, p1 in zip(v, w, strict=True):
        u = p1 - p0
        t = np.clip(((xy - p0) @ u) / (u @ u), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(xy - (p0 + t[:, None] * u), axis=1))
    return best


def _brute_inside(p: np.ndarray, shape) -> np.ndarray:
    ins = _winding_inside(p[:, :2], shape.vertices)
    for h in shape.holes:
        ins &= ~_winding_inside(p[:, :2], h)
    return ins & (p[:, 2] >= shape.zmin) & (p[:, 2] <= shape.zmax)


def _brute_distance(p: np.ndarray, shape) -> np.ndarray:
    ins = _winding_inside(p[:, :2], shape.vertices)
    dh = _edge_distance(p[:, :2], shape.vertices)
    for h in shape.holes:
        in_h = _winding_inside(p[:, :2], h)
        dh = np.where(ins & ~in_h, 0.0, np.minimum(dh, _edge_distance(p[:, :2], h)))
        ins &= ~in_h
    dh = np.where(ins, 0.0, dh)
    dz = np.maximum(np.maximum(p[:, 2] - shape.zmax, shape.zmin - p[:, 2]), 0.0)
    return np.hypot(dh, dz)


def test_clearance_matches_brute_force():
    sc = _scenario()
    rng = np.random.default_rng(1)
    p = rng.uniform([0, 0, 0], [100, 100, 50], (400, 3))
    got = prisms.prism_clearance(sc, p)
    shapes = (*sc.prisms, *sc.no_fly_zones)
    want = np.min([_brute_distance(p, s) for s in shapes], axis=0)
    assert np.allclose(got, want, atol=1e-9)
    inside = np.any([_brute_inside(p, s) for s in shapes], axis=0)
    assert inside.any() and np.array_equal(got == 0, inside)


def test_reach_is_exact_below_it_and_inf_beyond():
    sc = _scenario()
    p = np.random.default_rng(2).uniform([0, 0, 0], [100, 100, 50], (300, 3))
    exact = prisms.prism_clearance(sc, p)
    reach = np.full(len(p), 8.0)
    got = prisms.prism_clearance(sc, p, reach=reach)
    near = exact < 8.0
    assert near.any() and (~near).any()
    assert np.allclose(got[near], exact[near]) and np.all(np.isinf(got[~near]) | (got[~near] >= 8.0))


def test_segments_match_dense_sampling():
    sc = _scenario()
    rng = np.random.default_rng(3)
    a = rng.uniform([0, 0, 0], [100, 100, 45], (120, 3))
    b = rng.uniform([0, 0, 0], [100, 100, 45], (120, 3))
    b[:10, :2] = a[:10, :2]  # vertical segments
    b[10:20, 2] = a[10:20, 2]  # level segments
    hit, t_hit, which = prisms.segments_hit_prisms(sc, a, b)
    t = np.linspace(0, 1, 1001)
    shapes = (*sc.prisms, *sc.no_fly_zones)
    pts = (a[:, None, :] + t[:, None] * (b - a)[:, None, :]).reshape(-1, 3)
    d = np.min([_brute_distance(pts, s) for s in shapes], axis=0).reshape(len(a), len(t))
    step = np.linalg.norm(b - a, axis=1) / 1000
    # no sample inside a solid is missed; none clear by more than a sample step is hit
    assert np.all(hit[(d == 0).any(axis=1)])
    assert not np.any(hit[d.min(axis=1) > step])
    for i in np.flatnonzero(hit):
        # the entry point lies on the solid named; no sample before it is inside any
        entry = a[i] + t_hit[i] * (b[i] - a[i])
        assert _brute_distance(entry[None], shapes[which[i]])[0] < 1e-6
        assert np.all(d[i, t < t_hit[i] - 1e-3] > 0)
    assert np.all(d[~hit].min(axis=1) > 0)
    assert 10 < hit.sum() < 110


def test_geometry_paths_and_first_collision_name_the_building():
    sc = _scenario()
    through = np.array([[0, 25, 10], [100, 25, 10]], dtype=float)  # across the L at 10 m
    over = np.array([[0, 25, 27], [55, 25, 27]], dtype=float)  # above its 25 m roof
    assert not geometry.path_collision_free(sc, through)
    assert geometry.path_collision_free(sc, over)
    leg, point = geometry.first_collision(sc, np.array([[0, 5, 10], [10, 25, 10], *through[1:]]))
    assert leg == 1 and point[0] == pytest.approx(20.0)
    assert prisms.prism_set(sc).describe(prisms.solid_at(sc, point)) == "building 0 ('L')"
    # the courtyard is not part of the building: down into it and up again is clear
    court = np.array([[75, 65, 35], [75, 65, 10], [75, 65, 35]], dtype=float)
    assert geometry.path_collision_free(sc, court)
    zone = np.array([[0, 80, 20], [40, 85, 20]], dtype=float)
    hit = geometry.first_collision(sc, zone)
    assert hit is not None
    assert prisms.prism_set(sc).describe(prisms.solid_at(sc, hit[1])) == "no-fly zone 0 ('heliport')"
    # under the zone's floor is allowed
    assert geometry.path_collision_free(sc, zone - [0, 0, 15])


def test_cost_and_metrics_see_the_prisms():
    sc = _scenario()
    swarm = np.random.default_rng(4).uniform([0, 0, 1], [100, 100, 45], (30, 5, 3))
    swarm[:, 0], swarm[:, -1] = sc.start, sc.goal
    terms = cost(sc, swarm)
    samples, _ = geometry.sample_legs(sc, swarm)
    inner = samples[:, 1:-1]
    brute = np.minimum(inner[..., 2], np.min([_brute_distance(inner.reshape(-1, 3), s).reshape(inner.shape[:-1])
                                              for s in (*sc.prisms, *sc.no_fly_zones)], axis=0))
    scale = swarm.shape[1] / samples.shape[1]
    with np.errstate(divide="ignore"):
        want = scale * np.where(brute > 0, sc.cost.c_punk / brute, np.inf).sum(axis=-1)
    fin = np.isfinite(want)
    assert fin.any() and (~fin).any()
    assert np.array_equal(np.isfinite(terms.f2), fin)
    assert np.allclose(terms.f2[fin], want[fin], rtol=1e-2)
    m = metrics.path_metrics(sc, np.array([[0, 5, 10], [100, 5, 10]], dtype=float))
    assert m["collision_free"] and m["min_clearance"] == pytest.approx(15.0)
    m = metrics.path_metrics(sc, np.array([[0, 25, 10], [100, 25, 10]], dtype=float))
    assert not m["collision_free"] and m["collision_leg"] == 0 and m["min_clearance"] == 0.0


def test_prisms_beside_cylinders():
    sc = _scenario(obstacles=(Cylinder(center=(10.0, 40.0), radius=3.0, height=20.0),))
    p = np.array([[10.0, 45.0, 5.0], [25.0, 40.0, 10.0]])
    c = geometry.obstacle_clearance(sc, p)
    assert c[0] == pytest.approx(2.0) and c[1] == 0.0
    assert math.isinf(float(prisms.prism_clearance(scen(), p).min()))


def test_horizontal_vectors_point_out():
    ps = prisms.prism_set(_scenario())
    rho, away, active = prisms.horizontal_vectors(ps, np.array([24.0, 40.0, 5.0]))
    # inside the L, 4 m from its west wall: negative distance, pointing west (out)
    assert rho[0] == pytest.approx(-4.0) and away[0] == pytest.approx([-1.0, 0.0, 0.0])
    rho, away, _ = prisms.horizontal_vectors(ps, np.array([55.0, 25.0, 5.0]))
    assert rho[0] == pytest.approx(5.0) and away[0] == pytest.approx([1.0, 0.0, 0.0])
    assert active[0] and active[1] and not active[2]  # the zone starts at 10 m


def test_planner_queries_agree_with_the_clearance():
    sc = _scenario()
    ps = prisms.prism_set(sc)
    pts = np.random.default_rng(5).uniform([0, 0, 0], [100, 100, 50], (2, 40, 3))
    near = prisms.solids_near(ps, np.array([40.0, 40.0, 10.0]), 200.0)
    assert np.array_equal(near, np.arange(len(ps)))
    assert np.allclose(prisms.solid_distances(ps, pts, near).min(axis=-1), prisms.prism_clearance(sc, pts))
    # a leg 1 m beside the L's west wall: clear, but not clear of a 2 m floor
    leg_a, leg_b = np.array([19.0, 10.0, 10.0]), np.array([19.0, 70.0, 10.0])
    assert prisms.legs_clear(sc, leg_a, leg_b, 0.0) and prisms.legs_clear(sc, leg_a, leg_b, 0.9)
    assert not prisms.legs_clear(sc, leg_a, leg_b, 1.0)
    # 1 m past the rounded corner at (20, 60), diagonally: within a 1.1 m floor
    corner = np.array([20.0, 60.0]) + np.array([-1.0, 1.0]) / np.sqrt(2) * 1.05
    a, b = np.array([*corner - [5, 5], 10.0]), np.array([*corner + [5, 5], 10.0])
    assert prisms.legs_clear(sc, a, b, 1.0)  # grown corners widened by 0.5 %, not more
    assert not prisms.legs_clear(sc, a, b, 1.1)
