"""``terrain_planner.band_repair``: waypoints where a leg leaves an above-ground band."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from planners.scenario import AltitudeBand, Bounds, Peak, PeakTerrain
from planners.terrain_planner import band_ok, band_repair, feasible

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _tiny_scenarios import scen  # noqa: E402


def _ridge(band: AltitudeBand | None):
    """A 30 m ridge across the middle of a 100 m route over flat ground."""
    terrain = PeakTerrain(peaks=(Peak(center=(50, 50), height=30, spread=(8, 1e6)),))
    return scen(kind="terrain", terrain=terrain, bounds=Bounds(x=(0, 100), y=(0, 100), z=(0, 80)),
                start=(0, 50, 15), goal=(100, 50, 15), altitude=band)


def test_a_leg_over_a_ridge_gets_a_waypoint_that_follows_the_ground():
    sc = _ridge(AltitudeBand(min=5, max=25, above_ground=True))
    straight = np.array([[0, 50, 15], [100, 50, 15.0]])
    assert not band_ok(sc, straight)  # the leg is 15 m under the ridge's crest
    fixed = band_repair(sc, straight)
    assert band_ok(sc, fixed) and bool(feasible(sc, fixed))
    np.testing.assert_array_equal(fixed[[0, -1]], straight)  # same ends, waypoints between
    assert 3 <= len(fixed) <= 2 + 2**6
    crest = fixed[np.argmin(np.abs(fixed[:, 0] - 50))]
    assert 30 + 5 <= crest[2] <= 30 + 25  # over the crest, inside the band above it


def test_a_path_inside_the_band_or_without_an_above_ground_band_is_unchanged():
    sc = _ridge(AltitudeBand(min=5, max=25, above_ground=True))
    straight = np.array([[0, 50, 15], [100, 50, 15.0]])
    fixed = band_repair(sc, straight)
    assert len(fixed) > 2 and band_ok(sc, fixed)
    np.testing.assert_array_equal(band_repair(sc, fixed), fixed)  # nothing left to repair
    for band in (None, AltitudeBand(min=5, max=70)):  # no band, an absolute band
        np.testing.assert_array_equal(band_repair(_ridge(band), straight), straight)
