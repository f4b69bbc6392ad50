"""The paper's five cost terms against hand-computed cases, the swarm form, infinities."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planners import geometry
from planners.cost import cost, cost_dict
from planners.scenario import (
    AltitudeBand,
    CostParams,
    Cylinder,
    MovingObstacle,
    Peak,
    PeakTerrain,
    Radar,
)

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _tiny_scenarios import LINE, scen  # noqa: E402

B = (0.1, 0.3, 0.3, 0.2, 0.1)


def test_straight_line_over_flat_ground():
    s = scen(altitude=AltitudeBand(min=0, max=40))
    c = cost_dict(s, LINE, dense=False)
    assert c["f1"] == pytest.approx(100.0)
    assert c["f2"] == pytest.approx(100.0 / 10)          # interior waypoint, 10 m up
    assert c["f3"] == pytest.approx(3 * ((10 - 20) / 40) ** 2)
    assert c["f4"] == 0.0 and c["f5"] == 0.0
    assert c["total"] == pytest.approx(0.1 * 100 + 0.3 * 10 + 0.3 * 3 / 16)
    # dense: every interior sample is 10 m up; weight n/m keeps the waypoint scale
    d = cost_dict(s, LINE)
    m = 2 * geometry.samples_per_leg(s) + 1
    assert d["f2"] == pytest.approx(3 / m * (m - 2) * 10.0)
    assert d["f1"] == c["f1"] and d["f3"] == c["f3"]


def test_dense_with_one_sample_per_leg_is_the_paper_form():
    s = scen(radars=(Radar(center=(50, 20, 10), radius=10),),
             obstacles=(Cylinder(center=(50, 8, ), radius=3, height=30),))
    path = np.array([[0, 0, 10], [30, 2, 12], [60, 1, 15], [100, 0, 10]], dtype=float)
    a = cost_dict(s, path, dense=False)
    b = cost_dict(s, path, dense=True, spacing=1e9)
    assert a == pytest.approx(b)


def test_grazing_a_cylinder():
    cyl = Cylinder(center=(50, 5.5, ), radius=5.0, height=30)
    s = scen(obstacles=(cyl,))
    c = cost_dict(s, LINE, dense=False)
    assert c["f2"] == pytest.approx(100.0 / 0.5)         # 0.5 m from the side
    assert math.isfinite(cost_dict(s, LINE)["f2"])
    s_in = scen(obstacles=(Cylinder(center=(50, 4.9), radius=5.0, height=30),))
    assert cost_dict(s_in, LINE, dense=False)["f2"] == math.inf
    # clear waypoints, cylinder between them: only the dense form sees it
    s_mid = scen(obstacles=(Cylinder(center=(25, 0), radius=2.0, height=30),))
    assert math.isfinite(cost_dict(s_mid, LINE, dense=False)["f2"])
    assert cost_dict(s_mid, LINE)["f2"] == math.inf


def test_through_a_radar_buffer():
    s = scen(radars=(Radar(center=(50, 20, 10), radius=10),))
    c = cost_dict(s, LINE, dense=False)
    end_gap = math.hypot(50, 20) - 10                  # 43.85 m: inside the 50 m buffer
    assert c["f5"] == pytest.approx(100 / 10 + 2 * 100 / end_gap)
    far = scen(radars=(Radar(center=(50, 80, 10), radius=10),))
    assert cost_dict(far, LINE)["f5"] == 0.0             # beyond r + buffer everywhere
    inside = scen(radars=(Radar(center=(50, 5, 10), radius=10),))
    assert cost_dict(inside, LINE, dense=False)["f5"] == math.inf
    # leg passes through the sphere between clear waypoints
    between = scen(radars=(Radar(center=(25, 0, 10), radius=5),))
    assert math.isfinite(cost_dict(between, LINE, dense=False)["f5"])
    assert cost_dict(between, LINE)["f5"] == math.inf


def test_waypoints_clear_but_leg_crosses_a_peak():
    terrain = PeakTerrain(peaks=(Peak(center=(25, 0), height=40, spread=(8, 8)),))
    s = scen(kind="terrain", terrain=terrain)
    assert np.all(geometry.terrain_clearance(s, LINE) > 0)
    c = cost_dict(s, LINE, dense=False)
    assert c["f2"] == pytest.approx(100 / (10 - 40 * math.exp(-(25 / 8) ** 2)))
    assert cost_dict(s, LINE)["f2"] == math.inf
    assert cost_dict(s, LINE)["total"] == math.inf


def test_smoothness_turns_and_climbs():
    s = scen()
    p = s.cost
    right = np.array([[0, 0, 10], [10, 0, 10], [10, 10, 10]], dtype=float)  # 90 deg turn
    assert cost_dict(s, right)["f4"] == pytest.approx(p.lambda_turn * (math.pi / 4) ** 2)
    uturn = np.array([[0, 0, 10], [10, 0, 10], [0, 0, 10]], dtype=float)
    # arctan of the ratio would give 0 here; arctan2 gives pi
    assert cost_dict(s, uturn)["f4"] == pytest.approx(p.lambda_turn * (3 * math.pi / 4) ** 2)
    climb = np.array([[0, 0, 10], [10, 0, 10], [20, 0, 20]], dtype=float)   # 0 -> 45 deg
    # turn 45 deg (not beyond 45), climb change 45 deg beyond 30 by 15
    assert cost_dict(s, climb)["f4"] == pytest.approx(p.lambda_climb * (math.pi / 12) ** 2)
    gentle = np.array([[0, 0, 10], [10, 0, 10], [20, 3, 11]], dtype=float)
    assert cost_dict(s, gentle)["f4"] == 0.0
    # zero-length legs do not produce NaN
    assert cost_dict(s, np.array([[0, 0, 10], [0, 0, 10], [0, 0, 10.0]]))["f4"] == 0.0


def test_altitude_band_outside():
    s = scen(altitude=AltitudeBand(min=5, max=30))
    path = np.array([[0, 0, 10], [50, 0, 40], [100, 0, 4]], dtype=float)
    assert cost_dict(s, path)["f3"] == pytest.approx(((10 - 17.5) / 25) ** 2 + 200)
    assert cost_dict(scen(), path)["f3"] == 0.0      # no band


def test_moving_obstacle_is_time_aware():
    # cruise 5 m/s along y = 0: the vehicle is at (50, 0) at t = 10 s, i.e. a quarter
    # period (40 s) in, when obstacle A is exactly there; B runs the same ellipse half a
    # period later and is at (50, 0) only at t = 30 s, after the flight (t <= 20 s).
    s0 = scen()
    assert s0.vehicle.cruise_speed_mps == 5.0
    a = MovingObstacle(center=(50, -20, 10), semi_axes=(20, 20), period_s=40, radius=3)
    b = replace(a, phase=math.pi)
    hit = cost_dict(scen(moving_obstacles=(a,)), LINE, dense=False)
    miss = cost_dict(scen(moving_obstacles=(b,)), LINE, dense=False)
    assert hit["f2"] == math.inf
    assert miss["f2"] == pytest.approx(100 / 10)     # only the ground counts
    assert cost_dict(scen(moving_obstacles=(b,)), LINE)["f2"] < math.inf
    assert not geometry.path_collision_free(scen(moving_obstacles=(a,)), LINE)
    assert geometry.path_collision_free(scen(moving_obstacles=(b,)), LINE)


def test_swarm_matches_loop_and_shapes():
    rng = np.random.default_rng(7)
    terrain = PeakTerrain(peaks=(Peak(center=(30, 40), height=20, spread=(15, 10)),
                                 Peak(center=(70, 60), height=35, spread=(10, 20))))
    s = scen(kind="terrain", terrain=terrain, radars=(Radar(center=(50, 50, 20), radius=8),),
             obstacles=(Cylinder(center=(20, 80), radius=4, height=30),),
             moving_obstacles=(MovingObstacle(center=(60, 20, 20), semi_axes=(10, 5),
                                              period_s=30, radius=4),),
             altitude=AltitudeBand(min=5, max=45))
    swarm = rng.uniform([0, 0, 30], [100, 100, 60], size=(12, 6, 3))
    swarm[0, :, 2] = 1.0                                 # one path through the ground: inf
    for dense in (False, True):
        terms = cost(s, swarm, dense=dense)
        assert terms.total.shape == (12,)
        for i in range(12):
            one = cost_dict(s, swarm[i], dense=dense)
            np.testing.assert_allclose([one[k] for k in one], list(terms.as_dict(i).values()))
        assert math.isinf(terms.total[0]) and np.isfinite(terms.total[1:]).any()
        assert not np.isnan(terms.total).any()
    single = cost(s, swarm[3])
    assert single.total.shape == ()
    assert cost(s, swarm.reshape(3, 4, 6, 3)).total.shape == (3, 4)


def test_infinities_never_nan():
    s = scen(radars=(Radar(center=(50, 0, 10), radius=5),))
    # f5 infinite but weight 0: total stays finite (no 0 * inf)
    p = replace(s.cost, weights=(0.1, 0.3, 0.3, 0.2, 0.0))
    c = cost(s, LINE, params=p)
    assert math.isinf(c.f5) and math.isfinite(c.total)
    # NaN coordinates -> inf, never NaN
    bad = LINE.copy()
    bad[1, 2] = np.nan
    t = cost(s, np.stack([LINE, bad]))
    assert not np.isnan([t.f1, t.f2, t.f3, t.f4, t.f5, t.total]).any()
    assert math.isinf(t.total[1])
    # an optimizer's comparisons: inf is worse than every finite cost
    assert int(np.argmin(t.total)) in (0, 1) and np.all(t.total >= t.total.min())
    terms = cost(scen(), np.stack([LINE, LINE * [1, 1, -1]]))
    assert terms.total[0] < terms.total[1] == math.inf


def test_cost_params_defaults_documented():
    p = CostParams()
    assert p.weights == B and abs(sum(p.weights) - 1) < 1e-12
    for name in ("c_punk", "h_punk", "lambda_turn", "lambda_climb", "theta_max_deg",
                 "phi_max_deg", "omega_radar", "radar_buffer_m", "dense"):
        assert name in (CostParams.__doc__ or "")


def test_altitude_band_above_ground():
    terrain = PeakTerrain(peaks=(Peak(center=(50, 0), height=20, spread=(1e6, 1e6)),))  # ~flat 20 m
    s = scen(kind="terrain", terrain=terrain, altitude=AltitudeBand(min=5, max=45, above_ground=True))
    path = LINE + [0, 0, 20]                     # 30 m above absolute z, 10 m above ground
    h = 20 * np.exp(-((path[:, 0] - 50) / 1e6) ** 2)
    expect = (((path[:, 2] - h) - 25) / 40) ** 2
    assert cost_dict(s, path)["f3"] == pytest.approx(expect.sum())


@pytest.mark.parametrize("name", ["map1", "env1", "env4", "spso"])
def test_bundled_scenarios_random_swarm_never_nan(name):
    from missions.scenarios import load_scenario

    s = load_scenario(name)
    rng = np.random.default_rng(1)
    swarm = rng.uniform(s.bounds.lo, s.bounds.hi, size=(6, 5, 3))
    swarm[:, 0], swarm[:, -1] = s.start_array, s.goal_array
    for dense in (False, True):
        t = cost(s, swarm, dense=dense)
        assert t.total.shape == (6,)
        assert not np.isnan([t.f1, t.f2, t.f3, t.f4, t.f5, t.total]).any()
        assert np.all(t.total >= 0)
