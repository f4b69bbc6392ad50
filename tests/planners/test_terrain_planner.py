"""Terrain planners (issue 5): encodings, honest status, determinism, straight line, enclosed goal."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from missions.scenarios import load_scenario
from planners import plan, planner_names
from planners.cost import cost
from planners.geometry import path_collision_free, segments_clear
from planners.optimize import method_names
from planners.scenario import AltitudeBand, Bounds, Home, Radar, Scenario
from planners.terrain import Peak, PeakTerrain
from planners.terrain_planner import (
    ENCODINGS,
    METHODS,
    TerrainPlannerParams,
    band_ok,
    decision_bounds,
    decode,
    feasible,
    n_genes,
    path_verdict,
    select_path,
    swarm_objective,
)

HOME = Home(lat=47.397742, lon=8.545594, alt=488.0)
SMALL = TerrainPlannerParams(pop_size=20, max_iter=40)


@pytest.fixture(scope="module")
def maps() -> dict[str, Scenario]:
    return {m: load_scenario(m) for m in ("map1", "map2")}


def flat_scenario(**kw) -> Scenario:
    """A 1000 m cube with one low hill far from the start-goal line (the line is clear)."""
    base = dict(name="flat", kind="terrain", bounds=Bounds(x=(0, 1000), y=(0, 1000), z=(0, 1000)),
                start=(50.0, 50.0, 200.0), goal=(950.0, 800.0, 300.0), home=HOME,
                terrain=PeakTerrain(peaks=(Peak(center=(900, 100), height=80, spread=(60, 60)),)),
                altitude=AltitudeBand(min=0, max=1000))
    base.update(kw)
    return Scenario(**base)


def enclosed_scenario() -> Scenario:
    """The goal sits in a crater whose rim (>= 1000 m) rises above the band's top (500 m)."""
    k = 16
    ang = 2 * np.pi * np.arange(k) / k
    rim = tuple(Peak(center=(500 + 200 * np.cos(a), 500 + 200 * np.sin(a)), height=800, spread=(60, 60))
                for a in ang)
    return Scenario(name="crater", kind="terrain", bounds=Bounds(x=(0, 1000), y=(0, 1000), z=(0, 1200)),
                    start=(50.0, 50.0, 100.0), goal=(500.0, 500.0, 100.0), home=HOME,
                    terrain=PeakTerrain(peaks=rim), altitude=AltitudeBand(min=0, max=500))


def assert_honest(sc: Scenario, r) -> None:
    """exact <=> valid; a failed result says why."""
    assert r.path.shape[1] == 3
    np.testing.assert_array_equal(r.path[0], sc.start)
    np.testing.assert_array_equal(r.path[-1], sc.goal)
    valid = (bool(path_collision_free(sc, r.path)) and bool(band_ok(sc, r.path))
             and np.isfinite(cost(sc, r.path).total))
    if r.status == "exact":
        assert valid
        # every leg, independently, by the segment check
        assert segments_clear(sc, r.path[:-1], r.path[1:]).all()
        assert r.reason == ""
    else:
        assert r.status == "failed" and r.reason


# ----------------------------------------------------------------------------- registry
def test_every_optimizer_is_a_terrain_planner():
    names = planner_names("terrain")
    assert set(METHODS) <= set(names)
    assert set(METHODS) == set(method_names()) >= {"ahapso", "pso", "gwo", "dbo", "ssa", "clspso", "sapso",
                                                   "cmaes", "de"}


def test_params_validate():
    with pytest.raises(ValueError):
        TerrainPlannerParams(encoding="polar")
    with pytest.raises(ValueError):
        TerrainPlannerParams(n_waypoints=0)
    with pytest.raises(TypeError):
        TerrainPlannerParams(popsize=10)  # a misspelled parameter raises
    with pytest.raises(TypeError):
        plan(flat_scenario(), "pso", params=object(), rng=np.random.default_rng(0))


# ----------------------------------------------------------------------------- encoding
@pytest.mark.parametrize("encoding", ENCODINGS)
def test_decode_endpoints_bounds_band(maps, encoding):
    sc = maps["map1"]
    b = decision_bounds(sc, 7, encoding)
    dim = 3 * n_genes(7, encoding)
    assert b.shape == (dim, 2) and np.all(b[:, 0] < b[:, 1])
    rng = np.random.default_rng(1)
    X = rng.uniform(b[:, 0], b[:, 1], (64, dim))
    P = decode(sc, X, encoding)
    assert P.shape == (64, 9, 3)
    assert np.all(P[:, 0] == sc.start) and np.all(P[:, -1] == sc.goal)
    assert np.all(sc.bounds.contains(P)) and band_ok(sc, P).all()
    np.testing.assert_array_equal(decode(sc, X[3], encoding), P[3])  # one particle = its row


def test_spherical_straight_particle_is_the_straight_line():
    sc = flat_scenario(terrain=None)
    n = 9
    d = np.asarray(sc.goal) - np.asarray(sc.start)
    L = np.linalg.norm(d)
    psi = np.arcsin(d[2] / L)
    phi = np.arctan2(d[1], d[0])
    x = np.tile([L / (n + 1), psi, phi], n)
    assert np.all((x >= decision_bounds(sc, n, "spherical")[:, 0]) & (x <= decision_bounds(sc, n, "spherical")[:, 1]))
    path = decode(sc, x, "spherical")
    expect = np.asarray(sc.start) + np.linspace(0, 1, n + 2)[:, None] * d
    np.testing.assert_allclose(path, expect, atol=1e-9)


def test_closed_walk_straight_particle_and_closure():
    sc = flat_scenario(terrain=None)
    n = 9
    d = np.asarray(sc.goal) - np.asarray(sc.start)
    L = np.linalg.norm(d)
    leg = [L / (n + 1), np.arcsin(d[2] / L), np.arctan2(d[1], d[0])]
    path = decode(sc, np.tile(leg, n + 1), "spherical-closed")
    expect = np.asarray(sc.start) + np.linspace(0, 1, n + 2)[:, None] * d
    np.testing.assert_allclose(path, expect, atol=1e-9)
    # a walk that stops short is stretched onto the goal: legs stay equal, the path straight
    short = decode(sc, np.tile([0.5 * leg[0], leg[1], leg[2]], n + 1), "spherical-closed")
    np.testing.assert_allclose(short, expect, atol=1e-9)


def test_closed_walk_keeps_legs_short_and_above_ground(maps):
    sc = maps["map1"]
    b = decision_bounds(sc, 10, "spherical-closed")
    X = np.random.default_rng(5).uniform(b[:, 0], b[:, 1], (400, b.shape[0]))
    closed = decode(sc, X, "spherical-closed")
    bo = decision_bounds(sc, 10, "spherical")
    open_ = decode(sc, np.random.default_rng(5).uniform(bo[:, 0], bo[:, 1], (400, bo.shape[0])), "spherical")
    last = lambda P: np.linalg.norm(P[:, -1] - P[:, -2], axis=1)  # noqa: E731
    assert np.median(last(closed)) < 0.5 * np.median(last(open_))
    ground = sc.terrain_height(closed[:, 1:-1, 0], closed[:, 1:-1, 1])
    assert np.all(closed[:, 1:-1, 2] > ground)
    assert feasible(sc, closed).mean() > 3 * feasible(sc, open_).mean()


def test_cartesian_agl_never_below_ground(maps):
    sc = maps["map2"]
    b = decision_bounds(sc, 10, "cartesian-agl")
    X = np.random.default_rng(2).uniform(b[:, 0], b[:, 1], (100, 30))
    P = decode(sc, X, "cartesian-agl")
    ground = sc.terrain_height(P[:, 1:-1, 0], P[:, 1:-1, 1])
    under_roof = ground <= sc.bounds.z[1]  # map2's highest summits poke through the 1000 m roof
    assert under_roof.mean() > 0.9
    assert np.all(P[:, 1:-1, 2][under_roof] >= ground[under_roof] - 1e-9)


def test_objective_is_the_swarm_cost_and_per_particle_agrees(maps):
    sc = maps["map1"]
    f = swarm_objective(sc, "spherical", samples_per_leg=8)
    b = decision_bounds(sc, 10, "spherical")
    X = np.random.default_rng(3).uniform(b[:, 0], b[:, 1], (300, 30))
    swarm = f(X)
    one = np.array([f(x) for x in X])
    assert swarm.shape == (300,)
    np.testing.assert_allclose(swarm, one, rtol=1e-12)
    diag = float(np.linalg.norm(sc.bounds.hi - sc.bounds.lo))
    np.testing.assert_allclose(swarm, cost(sc, decode(sc, X, "spherical"), spacing=diag / 8).total)
    assert np.isinf(swarm).any() and np.isfinite(swarm).any()  # random paths: some collide


# ----------------------------------------------------------------------------- planners
@pytest.mark.parametrize("planner", METHODS)
def test_every_planner_valid_or_honest_on_maps(maps, planner):
    exact = 0
    for sc in maps.values():
        for seed in (0, 1):
            r = plan(sc, planner, params=SMALL, rng=np.random.default_rng(seed))
            assert r.planner == planner and r.history.size == r.nit
            # every iteration, or a library adapter's own convergence test ended the run
            assert r.nit == SMALL.max_iter or r.extra["message"].startswith(("scipy:", "cma:"))
            assert_honest(sc, r)
            assert np.all(np.diff(r.history) <= 0)  # best-so-far
            exact += r.success
    assert exact >= 3  # of 4 runs, even at this small budget (all 4 when written)


def test_ahapso_finds_valid_paths_on_both_maps(maps):
    """The method of the paper, at a small budget, must succeed (not only be honest)."""
    ok = [plan(sc, "ahapso", params=SMALL, rng=np.random.default_rng(s)).success
          for sc in maps.values() for s in range(3)]
    assert all(ok)


def test_same_seed_same_path_different_seed_different_path(maps):
    sc = maps["map2"]
    for planner in ("ahapso", "dbo"):
        a = plan(sc, planner, params=SMALL, rng=np.random.default_rng(7))
        b = plan(sc, planner, params=SMALL, rng=np.random.default_rng(7))
        c = plan(sc, planner, params=SMALL, rng=np.random.default_rng(8))
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.history, b.history)
        assert not np.array_equal(a.path, c.path)


def test_vectorized_and_per_particle_give_the_same_path(maps):
    sc = maps["map1"]
    p = TerrainPlannerParams(pop_size=10, max_iter=10)
    a = plan(sc, "ahapso", params=p, rng=np.random.default_rng(4))
    b = plan(sc, "ahapso", params=dataclasses.replace(p, vectorized=False), rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a.path, b.path)
    assert a.nfev == b.nfev


def test_clear_straight_line_gives_near_straight_path():
    sc = flat_scenario()
    straight = float(np.linalg.norm(np.subtract(sc.goal, sc.start)))
    for seed in (0, 1):
        r = plan(sc, "ahapso", params=TerrainPlannerParams(pop_size=30, max_iter=150),
                 rng=np.random.default_rng(seed))
        assert r.success
        length = float(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum())
        assert length < 1.03 * straight, (length, straight)
        # no waypoint strays far from the line
        d = np.subtract(sc.goal, sc.start) / straight
        rel = r.path - np.asarray(sc.start)
        off = np.linalg.norm(rel - (rel @ d)[:, None] * d, axis=1)
        assert off.max() < 0.08 * straight


def test_goal_enclosed_above_band_fails_cleanly():
    sc = enclosed_scenario()
    assert float(sc.terrain_height(500, 300)) > sc.altitude.max  # the rim is above the band
    for planner in ("ahapso", "pso"):
        r = plan(sc, planner, params=SMALL, rng=np.random.default_rng(0))
        assert r.status == "failed" and r.reason
        assert not feasible(sc, r.path)
        assert_honest(sc, r)


def test_radar_sphere_entry_is_not_exact():
    sc = flat_scenario(radars=(Radar(center=(500, 425, 250), radius=60),))
    straight = decode(sc, np.tile([np.linalg.norm(np.subtract(sc.goal, sc.start)) / 10,
                                   np.arcsin(100 / np.linalg.norm(np.subtract(sc.goal, sc.start))),
                                   np.arctan2(750, 900)], 9), "spherical")
    ok, reason = path_verdict(sc, straight)
    assert not ok and "radar" in reason
    r = plan(sc, "ahapso", params=SMALL, rng=np.random.default_rng(0))
    assert_honest(sc, r)
    if r.success:
        assert np.isfinite(cost(sc, r.path).f5)


def test_select_path_prefers_valid_then_cheapest(maps):
    sc = maps["map1"]
    t = np.linspace(0, 1, 12)[:, None]
    straight = np.asarray(sc.start) + t * np.subtract(sc.goal, sc.start)  # through a mountain
    def over(z):
        p = straight.copy()
        p[1:-1, 2] = z
        return p
    cands = np.stack([straight, over(950.0), over(870.0), over(990.0)])
    assert not feasible(sc, straight) and feasible(sc, cands[1:]).all()
    i, ok = select_path(sc, cands)
    full = cost(sc, cands).total
    assert ok and i == 1 + int(np.argmin(full[1:]))
    i, ok = select_path(sc, cands[:1])
    assert (i, ok) == (0, False)


@pytest.mark.slow
def test_paper_setting_ahapso_always_valid_and_on_par_with_pso(maps):
    """Paper setting (pop 50, 300 iterations), 10 independent runs per map.

    Not "AHAPSO beats PSO": on these maps every method converges to nearly the same
    route over the ridge and the means differ by a few tenths of a percent either way
    (map1, these seeds: AHAPSO 156.0, PSO 155.7); AHAPSO must be valid every time and
    within 1% of PSO's mean.
    """
    for sc in maps.values():
        means = {}
        for planner in ("ahapso", "pso"):
            rs = [plan(sc, planner, rng=g) for g in np.random.default_rng(2026).spawn(10)]
            for r in rs:
                assert_honest(sc, r)
            if planner == "ahapso":
                assert all(r.success for r in rs)
            means[planner] = np.mean([r.cost["total"] for r in rs])
        assert means["ahapso"] <= 1.01 * means["pso"], means
