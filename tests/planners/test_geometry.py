"""Clearance, sampling and whole-segment checks of planners.geometry against hand cases."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import geometry as g
from planners.scenario import (
    Bounds,
    Cylinder,
    MovingObstacle,
    Peak,
    PeakTerrain,
    Radar,
    Scenario,
)
from planners.terrain import GridTerrain

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _tiny_scenarios import scen  # noqa: E402


def flat(**kw) -> Scenario:
    return scen(**{"start": (0, 0, 5), "goal": (100, 100, 5), **kw})


def peak_scenario(height=100.0, spread=20.0) -> Scenario:
    terrain = PeakTerrain(peaks=(Peak(center=(50, 50), height=height, spread=(spread, spread)),))
    return flat(kind="terrain", terrain=terrain, bounds=Bounds(x=(0, 100), y=(0, 100), z=(0, 200)))


CYL = Cylinder(center=(50.0, 50.0), radius=5.0, height=20.0)


def brute_hits_cylinder(a, b, cyl, n=20001):
    t = np.linspace(0, 1, n)[:, None]
    p = a + t * (b - a)
    rho = np.hypot(p[:, 0] - cyl.center[0], p[:, 1] - cyl.center[1])
    inside = (rho <= cyl.radius - 1e-9) & (p[:, 2] >= 1e-9) & (p[:, 2] <= cyl.height - 1e-9)
    return bool(np.any(inside))  # margins: tangent cases are a rounding coin toss


# ---------------------------------------------------------------- clearance
def test_terrain_clearance_flat_and_peak():
    s = flat()
    assert g.terrain_clearance(s, [3.0, 4.0, 7.5]) == pytest.approx(7.5)
    sp = peak_scenario(height=100, spread=20)
    # at (60, 50): 100 * exp(-(10/20)^2) = 77.88
    assert g.terrain_clearance(sp, [60.0, 50.0, 100.0]) == pytest.approx(100 - 100 * math.exp(-0.25))
    assert g.terrain_clearance(sp, [50.0, 50.0, 50.0]) == pytest.approx(-50.0)


def test_cylinder_clearance_cases():
    s = flat(obstacles=(CYL,))
    pts = np.array([
        [50, 50, 10],     # inside
        [58, 50, 10],     # 3 m outside the side
        [50, 52, 26],     # 6 m above the top cap
        [58, 54, 24],     # beyond the rim: to the rim circle
        [55, 50, 20],     # on the rim
    ], dtype=float)
    rim = math.hypot(math.hypot(8, 4) - 5, 4)
    np.testing.assert_allclose(g.cylinder_clearance(s, pts), [0, 3, 6, rim, 0])
    assert np.all(np.isinf(g.cylinder_clearance(flat(), pts)))
    # any leading shape, nearest cylinder wins
    s2 = flat(obstacles=(CYL, Cylinder(center=(70, 50), radius=2, height=5)))
    grid = np.array([[[60, 50, 1]] * 4] * 2, dtype=float)
    out = g.cylinder_clearance(s2, grid)
    assert out.shape == (2, 4)
    np.testing.assert_allclose(out, 5.0)


def test_radar_clearance_signed():
    s = flat(radars=(Radar(center=(10, 10, 0), radius=5), Radar(center=(90, 10, 0), radius=20)))
    np.testing.assert_allclose(g.radar_clearance(s, [[10, 10, 2], [10, 25, 0], [80, 10, 0]]),
                               [-3, 10, -10])
    assert np.isinf(g.radar_clearance(flat(), [1, 2, 3]))


def test_moving_clearance_follows_the_ellipse():
    mo = MovingObstacle(center=(50, 50, 10), semi_axes=(20, 10), period_s=40, radius=3)
    s = flat(moving_obstacles=(mo,))
    # t = 0: centre (70, 50, 10); t = 10 (quarter period): (50, 60, 10)
    pts = np.array([[70, 50, 10], [70, 50, 10]], dtype=float)
    out = g.moving_clearance(s, pts, [0.0, 10.0])
    np.testing.assert_allclose(out, [-3, math.hypot(20, 10) - 3])
    # broadcasting: one point, many times
    assert g.moving_clearance(s, [70, 50, 10], np.zeros((3, 2))).shape == (3, 2)
    assert np.isinf(g.moving_clearance(flat(), [0, 0, 0], 1.0))


def test_obstacle_clearance_ground_only_with_terrain():
    s = flat(obstacles=(CYL,))
    p = [[58.0, 50.0, 1.0]]
    assert g.obstacle_clearance(s, p)[0] == pytest.approx(3.0)       # flat field: obstacles only
    assert g.obstacle_clearance(s, p, ground=True)[0] == pytest.approx(1.0)
    sp = peak_scenario()
    q = [[0.0, 0.0, 4.0]]
    assert g.obstacle_clearance(sp, q)[0] == pytest.approx(4.0 - 100 * math.exp(-12.5))


# ---------------------------------------------------------------- sampling
def test_sample_legs_rule_and_layout():
    s = flat(obstacles=(CYL,))
    k = g.samples_per_leg(s)
    diag = math.sqrt(100**2 + 100**2 + 50**2)
    assert k == math.ceil(diag / (s.min_feature / 2))
    paths = np.random.default_rng(0).uniform(0, 50, size=(4, 6, 3))
    samples, leg = g.sample_legs(s, paths)
    assert samples.shape == (4, 5 * k + 1, 3)
    np.testing.assert_allclose(samples[:, ::k], paths)
    assert leg.shape == (5 * k + 1,) and leg[0] == 0 and leg[-1] == 4
    # spacing between consecutive samples never exceeds min_feature / 2 for legs in bounds
    gaps = np.linalg.norm(np.diff(samples, axis=-2), axis=-1)
    assert gaps.max() <= s.min_feature / 2 + 1e-9
    # a swarm is sampled like each path alone
    np.testing.assert_allclose(g.sample_legs(s, paths[2])[0], samples[2])


def test_leg_times_cruise_speed():
    s = flat()
    t = g.leg_times(s, [[0, 0, 0], [3, 4, 0], [3, 4, 10]])
    np.testing.assert_allclose(t, np.array([0, 5, 15]) / s.vehicle.cruise_speed_mps)
    st_ = g.sample_times(s, np.array([[0, 0, 0], [10, 0, 0.0]]))
    assert st_[0] == 0 and st_[-1] == pytest.approx(10 / s.vehicle.cruise_speed_mps)


# ---------------------------------------------------------------- segments
def test_leg_between_clear_waypoints_crosses_a_peak():
    s = peak_scenario(height=100, spread=20)
    path = np.array([[0, 50, 30], [100, 50, 30]], dtype=float)
    assert np.all(g.terrain_clearance(s, path) > 0)        # waypoints are clear ...
    assert not g.path_collision_free(s, path)               # ... the leg is not
    leg, point = g.first_collision(s, path)
    assert leg == 0 and g.terrain_clearance(s, point) < 0


def test_terrain_graze_resolved_below_sampling():
    """A leg whose only dip into the ground lies between two samples is still caught."""
    s = peak_scenario(height=100, spread=20)
    a, b = np.array([0, 50, 99.99]), np.array([100, 50, 99.99])   # 1 cm into the apex
    samples, _ = g.sample_legs(s, np.array([a, b]))
    assert np.all(g.terrain_clearance(s, samples) > 0)   # dense sampling alone misses it
    assert not g.segments_clear(s, a, b)
    assert g.segments_clear(s, a + [0, 0, 0.02], b + [0, 0, 0.02])  # 1 cm above: clear


def test_cylinder_exact_graze_and_top():
    s = flat(obstacles=(CYL,))
    # tangent line at x = 55 - eps: inside by eps
    assert not g.segments_clear(s, [54.999, 0, 10], [54.999, 100, 10])
    assert g.segments_clear(s, [55.001, 0, 10], [55.001, 100, 10])
    # above the cap, and descending through it
    assert g.segments_clear(s, [0, 50, 20.01], [100, 50, 20.01])
    assert not g.segments_clear(s, [40, 50, 30], [60, 50, 10])
    # the same with waypoints well clear on both sides (paper's waypoint-only check passes)
    assert not g.path_collision_free(s, np.array([[30, 50, 10], [70, 50, 10]]))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(0, 100), min_size=6, max_size=6))
def test_cylinder_check_agrees_with_brute_force(c):
    s = flat(obstacles=(CYL,))
    a = np.array([c[0], c[1], c[2] / 4])
    b = np.array([c[3], c[4], c[5] / 4])
    clear = bool(g.segments_clear(s, a, b))
    brute = brute_hits_cylinder(a, b, CYL)
    if brute:
        assert not clear
    if not clear:
        hit = g.first_collision(s, np.array([a, b]))
        assert hit is not None and g.cylinder_clearance(s, hit[1]) <= 1e-6


def test_an_all_but_level_segment_is_judged_without_an_overflow_warning():
    import warnings

    s = flat(obstacles=(CYL,))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the slab test's 1/dz may overflow: no warning, the right answer
        # |dz| = 1e-310: the cap's height / dz is beyond the largest float
        assert not g.segments_clear(s, [40.0, 50.0, 0.0], [60.0, 50.0, 1e-310])
        assert g.segments_clear(s, [40.0, 20.0, 0.0], [60.0, 20.0, 1e-310])


def test_segments_clear_vectorized_matches_loop():
    s = peak_scenario()
    s = flat(kind="terrain", terrain=s.terrain, obstacles=(CYL,), bounds=s.bounds)
    rng = np.random.default_rng(3)
    a = rng.uniform([0, 0, 0], [100, 100, 120], size=(5, 7, 3))
    b = rng.uniform([0, 0, 0], [100, 100, 120], size=(5, 7, 3))
    out = g.segments_clear(s, a, b)
    assert out.shape == (5, 7)
    loop = np.array([[bool(g.segments_clear(s, a[i, j], b[i, j])) for j in range(7)] for i in range(5)])
    np.testing.assert_array_equal(out, loop)
    assert out.any() and not out.all()


def test_ground_contact_allowed_below_is_not():
    s = flat()
    assert g.segments_clear(s, [0, 0, 0], [10, 0, 5])     # take-off from the ground
    assert not g.segments_clear(s, [0, 0, 1], [10, 0, -0.5])


def test_moving_obstacle_depends_on_time():
    mo = MovingObstacle(center=(50, 50, 10), semi_axes=(20, 20), period_s=40, radius=3)
    s = flat(moving_obstacles=(mo,))
    a, b = np.array([70, 40, 10.0]), np.array([70, 60, 10.0])   # crosses (70, 50)
    assert not g.segments_clear(s, a, b, 0.0, 2.0)      # obstacle is there at t = 0..2
    assert g.segments_clear(s, a, b, 18.0, 22.0)        # it is on the far side then
    assert g.segments_clear(s, a, b)                    # no times: moving ignored


def test_grid_terrain_certified():
    h = np.zeros((11, 11))
    h[5, 5] = 50.0
    grid = GridTerrain(x0=0, y0=0, dx=10, dy=10, heights=h)
    s = flat(kind="terrain", terrain=grid)
    assert g.terrain_lipschitz(s) == pytest.approx(math.sqrt(1 + (5 * math.sqrt(2)) ** 2))
    assert not g.segments_clear(s, [0, 50, 49.9], [100, 50, 49.9])
    assert g.segments_clear(s, [0, 50, 50.1], [100, 50, 50.1])


def test_collision_free_path_and_none():
    s = flat(obstacles=(CYL,))
    path = np.array([[0, 0, 5], [30, 70, 5], [100, 100, 5]], dtype=float)
    assert g.path_collision_free(s, path) is True
    assert g.first_collision(s, path) is None
    swarm = np.stack([path, np.array([[0, 0, 5], [50, 50, 5], [100, 100, 5]], dtype=float)])
    np.testing.assert_array_equal(g.path_collision_free(s, swarm), [True, False])


def _brute_terrain_hit(s, a, b, n=100001):
    t = np.linspace(0, 1, n)[:, None]
    # deeper than the certificate's tolerance (shallower dips may be missed by design)
    return bool((g.terrain_clearance(s, a + t * (b - a)) < -2 * g.SEGMENT_TOL_M).any())


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 100), min_size=6, max_size=6))
def test_terrain_certificate_agrees_with_brute_force(c):
    terrain = PeakTerrain(peaks=(Peak(center=(40, 50), height=60, spread=(8, 15)),
                                 Peak(center=(70, 30), height=40, spread=(5, 5))))
    s = flat(kind="terrain", terrain=terrain, bounds=Bounds(x=(0, 100), y=(0, 100), z=(0, 100)))
    a = np.array([c[0], c[1], 30 + c[2] * 0.4])
    b = np.array([c[3], c[4], 30 + c[5] * 0.4])
    clear = bool(g.segments_clear(s, a, b))
    if _brute_terrain_hit(s, a, b):
        assert not clear
    else:
        # nothing deeper than tol can hide: the segment 1 mm higher is certified clear
        assert g.segments_clear(s, a + [0, 0, g.SEGMENT_TOL_M], b + [0, 0, g.SEGMENT_TOL_M])
    if not clear:
        hit = g.first_collision(s, np.array([a, b]))
        assert hit is not None and g.terrain_clearance(s, hit[1]) < 0


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 40), st.floats(-10, 10))
def test_moving_certificate_agrees_with_brute_force(t0, y0):
    mo = MovingObstacle(center=(50, 50, 10), semi_axes=(15, 10), period_s=30, radius=2,
                        vertical_amplitude=3, vertical_period_s=11)
    s = flat(moving_obstacles=(mo,))
    a, b = np.array([0, 50 + y0, 10.0]), np.array([100, 50 - y0, 10.0])
    t1 = t0 + 100 / s.vehicle.cruise_speed_mps
    u = np.linspace(0, 1, 200001)
    c = g.moving_clearance(s, a + u[:, None] * (b - a), t0 + u * (t1 - t0))
    brute = bool((c < -2 * g.SEGMENT_TOL_M).any())
    clear = bool(g.segments_clear(s, a, b, t0, t1))
    if brute:
        assert not clear


def test_segment_along_the_surface_terminates():
    """Zero clearance along a whole leg cannot be certified: bounded work, a collision."""
    h = np.full((11, 11), 10.0)
    s = flat(kind="terrain", terrain=GridTerrain(x0=0, y0=0, dx=10, dy=10, heights=h))
    import time
    t0 = time.perf_counter()
    assert not g.segments_clear(s, [0, 50, 10.0], [100, 50, 10.0])
    assert time.perf_counter() - t0 < 5
    assert g.segments_clear(s, [0, 50, 10.5], [100, 50, 10.5])
    assert g.segments_clear(s, [0, 50, 10.0], [100, 50, 30.0])      # take-off from the surface


def test_fast_peak_kernel_matches_terrain_height():
    from missions.scenarios import load_scenario

    s = load_scenario("map1")
    rng = np.random.default_rng(5)
    x, y = rng.uniform(-200, 1200, size=(2, 4, 333))
    np.testing.assert_array_equal(g.ground_height(s, x, y), s.terrain_height(x, y))
    assert g.ground_height(s, 500.0, 500.0) == pytest.approx(float(s.terrain_height(500.0, 500.0)))


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 100), st.floats(0, 100), st.floats(-50, 80),
                          st.floats(4, 30), st.floats(4, 30)), min_size=1, max_size=4))
def test_peak_slope_bound_is_an_upper_bound(peaks):
    terrain = PeakTerrain(peaks=tuple(Peak(center=(x, y), height=h, spread=(a, b))
                                      for x, y, h, a, b in peaks))
    s = flat(kind="terrain", terrain=terrain)
    # the slope itself: sqrt(K^2 - 1) loses it to rounding when the slope is below ~1e-7
    bound = g._peak_slope(terrain, s)
    assert math.isclose(g.terrain_lipschitz(s), math.sqrt(1 + bound * bound))
    crude = sum(abs(p.height) * math.sqrt(2 / math.e) / min(p.spread) for p in terrain.peaks)
    xs = np.linspace(-60, 160, 881)
    x, y = np.meshgrid(xs, xs)
    gy, gx = np.gradient(s.terrain_height(x, y), xs[1] - xs[0])
    true_max = float(np.hypot(gx, gy).max())
    assert true_max <= bound * 1.01 + 1e-9      # 1 % for the finite-difference error
    assert bound <= crude + 1e-9
