"""The swarm hot path's fast forms agree with their plain definitions.

* peak heights by one matrix product (expanded exponents) vs the per-peak form, and the
  fallback far from the peaks;
* leg sampling by one matrix product vs ``a + t (b - a)``, and non-finite waypoints;
* f1 and f4 from one pass over the legs vs the textbook angle formulas;
* the closed-walk decode vs a plain prefix-sum walk;
* ``evolve`` copies a state like ``dataclasses.replace``.
"""

import dataclasses
import math

import numpy as np
import pytest

from missions.scenarios import load_scenario
from planners import cost as C
from planners import geometry as g
from planners import terrain_planner as tp
from planners.optimize._core import evolve
from planners.optimize._swarm import Swarm
from planners.terrain import EXPANSION_MAX_SCALE, Peak, PeakTerrain


@pytest.mark.parametrize("name", ["map1", "map2"])
def test_expanded_peak_heights_match_direct(name):
    t = load_scenario(name).terrain
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-300, 1300, (2, 40, 70))
    fast = t.height(x, y)
    direct = t._height_direct(x, y, x.shape)
    np.testing.assert_allclose(fast, direct, rtol=1e-9, atol=1e-9 * direct.max())
    assert t.height(3.0, 4.0).shape == () and t.height([1.0, 2.0], 3.0).shape == (2,)
    assert np.isnan(t.height(np.nan, 1.0))


def test_sharp_peaks_far_away_fall_back_to_the_direct_form():
    t = PeakTerrain(peaks=(Peak(center=(0.0, 0.0), height=100.0, spread=(1.0, 1.0)),
                           Peak(center=(5.0, 0.0), height=50.0, spread=(2.0, 1.0))))
    x = np.array([0.0, 5.0, 2.0e4, -3.0e4])  # scale a^2 (u + cu)^2 far beyond the guard
    y = np.array([0.0, 0.0, 1.0, 2.0])
    ox, _, _, a2max, offset = t._expanded
    assert a2max * (np.abs(x - ox).max() + offset) ** 2 > EXPANSION_MAX_SCALE
    np.testing.assert_array_equal(t.height(x, y), t._height_direct(x, y, x.shape))
    # near the peaks the expanded form is used and still right
    xs, ys = np.linspace(-3, 8, 50), np.linspace(-2, 2, 50)
    np.testing.assert_allclose(t.height(xs, ys), t._height_direct(xs, ys, xs.shape), rtol=1e-9, atol=1e-9)


def test_sampling_matches_linear_interpolation_and_keeps_waypoints():
    rng = np.random.default_rng(1)
    p = rng.uniform(-50, 50, (7, 9, 3))
    k = 5
    s = g._sample(p, k)
    assert s.shape == (7, 8 * k + 1, 3)
    np.testing.assert_array_equal(s[:, ::k], p)  # waypoints exactly
    t = np.arange(k) / k
    ref = p[:, :-1, None, :] + t[:, None] * (p[:, 1:, None, :] - p[:, :-1, None, :])
    np.testing.assert_allclose(s[:, :-1].reshape(7, 8, k, 3), ref, rtol=0, atol=1e-12)


def test_a_non_finite_waypoint_spoils_only_its_own_legs():
    p = np.random.default_rng(2).uniform(0, 10, (3, 6, 3))
    bad = p.copy()
    bad[1, 2, 0] = np.nan
    k = 4
    s, sb = g._sample(p, k), g._sample(bad, k)
    np.testing.assert_allclose(s[[0, 2]], sb[[0, 2]], rtol=0, atol=1e-12)
    spoiled = np.isnan(sb[1]).any(axis=-1)
    assert spoiled.sum() == 2 * k - 1 and spoiled[k + 1:3 * k].all()  # inside legs 1 and 2 only
    np.testing.assert_allclose(s[1][~spoiled], sb[1][~spoiled], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sb[1, ::k][[0, 1, 3, 4, 5]], bad[1, [0, 1, 3, 4, 5]])


def _shape_reference(p, params):
    d = np.diff(p, axis=0)
    f1 = float(np.linalg.norm(d, axis=1).sum())
    f4 = 0.0
    for a, b in zip(d[:-1], d[1:], strict=True):
        theta = math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b))
        pa = math.atan2(a[2], math.hypot(a[0], a[1]))
        pb = math.atan2(b[2], math.hypot(b[0], b[1]))
        turn = max(0.0, theta - math.radians(params.theta_max_deg))
        climb = max(0.0, abs(pb - pa) - math.radians(params.phi_max_deg))
        f4 += params.lambda_turn * turn ** 2 + params.lambda_climb * climb ** 2
    return f1, f4


def test_length_and_smoothness_match_the_textbook_formulas():
    sc = load_scenario("map1")
    rng = np.random.default_rng(3)
    paths = rng.uniform(0, 500, (40, 8, 3))
    paths[0, 3] = paths[0, 4]  # a zero-length leg
    paths[1, 2] = paths[1, 1] + (paths[1, 1] - paths[1, 0])  # a straight continuation
    f1, f4 = C._shape_terms(paths, sc.cost)
    for i, p in enumerate(paths):
        r1, r4 = _shape_reference(p, sc.cost)
        assert f1[i] == pytest.approx(r1, rel=1e-12)
        assert f4[i] == pytest.approx(r4, rel=1e-9, abs=1e-9)


def test_closed_walk_matches_a_plain_prefix_sum_walk():
    sc = load_scenario("map2")
    b = tp.decision_bounds(sc, 10, "spherical-closed")
    v = np.random.default_rng(4).uniform(b[:, 0], b[:, 1], (30, b.shape[0])).reshape(30, -1, 3)
    w = tp._closed_walk(sc, v)
    r, psi, phi = v[..., 0], v[..., 1], v[..., 2]
    s, goal = sc.start_array, sc.goal_array
    start_agl, goal_agl = tp._endpoint_agl(sc)
    q = np.stack([s[0] + np.cumsum(r * np.cos(psi) * np.cos(phi), axis=1),
                  s[1] + np.cumsum(r * np.cos(psi) * np.sin(phi), axis=1),
                  start_agl + np.cumsum(r * np.sin(psi), axis=1)], axis=-1)
    m = v.shape[1]
    frac = (np.arange(1, m) / m)[:, None]
    ref = q[:, :-1] + frac * (np.array([goal[0], goal[1], goal_agl]) - q[:, -1:])
    zlo, zhi = tp._z_limits(sc)
    h = ref[..., 2]
    h -= np.minimum(0.0, np.minimum.accumulate(h - tp.AGL_FLOOR_FRACTION * (zhi - zlo), axis=1))
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-9)


def test_evolve_is_replace_without_revalidation():
    z = np.zeros((2, 2))
    s = Swarm(x=z, v=z, f=z[0], pbest=z, pbest_f=z[0], vmax=z[0])
    x2 = np.ones((2, 2))
    e = evolve(s, x=x2)
    r = dataclasses.replace(s, x=x2)
    assert type(e) is Swarm and e.x is x2 and e.v is s.v and s.x is z
    assert all(getattr(e, f.name) is getattr(r, f.name) for f in dataclasses.fields(Swarm))
    with pytest.raises(TypeError, match="no field"):
        evolve(s, y=1)
