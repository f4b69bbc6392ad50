"""Path metrics (L, D_avg, D_min, success) and the AHP composite score."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from planners.metrics import ahp_score, path_metrics
from planners.scenario import (
    Cylinder,
    MovingObstacle,
    Peak,
    PeakTerrain,
    Radar,
)

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _tiny_scenarios import LINE, scen  # noqa: E402


def test_line_past_a_cylinder():
    s = scen(obstacles=(Cylinder(center=(50, 6), radius=4, height=30),))
    m = path_metrics(s, LINE)
    assert m["length"] == pytest.approx(100)
    assert m["min_clearance"] == pytest.approx(2.0)          # at x = 50 (a sample)
    # arc-length average of hypot(x - 50, 6) - 4 over x in [0, 100], clipped at 0
    x = np.linspace(0, 100, 200001)
    expect = np.maximum(np.hypot(x - 50, 6) - 4, 0).mean()
    assert m["avg_clearance"] == pytest.approx(expect, rel=2e-3)
    assert m["collision_free"] and m["reaches_goal"] and m["success"]
    assert m["n_waypoints"] == 3 and m["duration_s"] == pytest.approx(20)


def test_collision_and_goal_flags():
    s = scen(obstacles=(Cylinder(center=(25, 0), radius=2, height=30),))
    m = path_metrics(s, LINE)
    assert not m["collision_free"] and not m["success"] and m["min_clearance"] == 0.0
    assert m["collision_leg"] == 0 and path_metrics(scen(), LINE)["collision_leg"] is None
    short = LINE.copy()
    short[-1, 0] = 90
    m2 = path_metrics(scen(), short)
    assert m2["collision_free"] and not m2["reaches_goal"] and not m2["success"]
    assert math.isinf(m2["min_clearance"])     # flat ground, no obstacles: nothing to hit


def test_terrain_counts_ground_and_radar_reported():
    s = scen(kind="terrain", terrain=PeakTerrain(peaks=(Peak(center=(50, 30), height=5, spread=(10, 10)),)),
             radars=(Radar(center=(50, 20, 10), radius=5),))
    m = path_metrics(s, LINE)
    assert m["min_clearance"] == pytest.approx(10 - 5 * math.exp(-9), abs=1e-6)
    assert m["min_radar_clearance"] == pytest.approx(15)


def test_moving_time_aware_clearance():
    mo = MovingObstacle(center=(50, -20, 10), semi_axes=(20, 20), period_s=40, radius=3)
    m = path_metrics(scen(moving_obstacles=(mo,)), LINE)
    assert m["time_aware"] and not m["collision_free"] and m["min_clearance"] <= 0
    m2 = path_metrics(scen(moving_obstacles=(mo,), vehicle=scen().vehicle.__class__(cruise_speed_mps=2.0)), LINE)
    assert m2["collision_free"] and m2["min_clearance"] > 0


def test_ahp_score_formula_and_paper_env1():
    rows = [  # paper, Environment 1: (L, D_avg, D_min)
        ("TAPF", 363, 14.06, 2.61), ("RRT", 293, 25.93, 0.10), ("IAPF", 320, 19.33, 3.99),
        ("MAPF", 377, 7.96, 0.02), ("GWOAPF", 351, 12.81, 1.56), ("FPAPF", 236, 12.42, 2.38)]
    ms = [{"length": L, "avg_clearance": a, "min_clearance": d} for _, L, a, d in rows]
    w = (0.705, 0.211, 0.084)
    scores = ahp_score(ms, w)
    i = 1
    assert scores[i] == pytest.approx(0.705 * (1 - 293 / 377) + 0.211 * 1 + 0.084 * 0.10 / 3.99)
    assert rows[int(np.argmax(scores))][0] == "FPAPF"      # the paper: FPAPF scores highest
    assert ahp_score(ms) == pytest.approx(scores, abs=2e-3)  # default weights: the AHP's


def test_ahp_score_failed_paths_and_edges():
    ms = [{"length": 100, "avg_clearance": 5, "min_clearance": 1, "success": True},
          {"length": 50, "avg_clearance": 50, "min_clearance": 9, "success": False},
          {"length": 200, "avg_clearance": 10, "min_clearance": 2, "success": True}]
    s = ahp_score(ms, (0.5, 0.3, 0.2))
    assert s[1] == -math.inf
    assert s[0] == pytest.approx(0.5 * 0.5 + 0.3 * 0.5 + 0.2 * 0.5)   # maxima from 0 and 2 only
    assert s[2] == pytest.approx(0.0 + 0.3 + 0.2)
    assert ahp_score([]) == []
    inf = ahp_score([{"length": 1, "avg_clearance": math.inf, "min_clearance": math.inf}] * 2)
    assert all(math.isfinite(v) for v in inf)
