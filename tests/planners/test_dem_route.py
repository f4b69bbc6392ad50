"""Long routes over synthetic kilometre-scale DEMs (issue 22), planned with the terrain
default planner and certified by the exact segment check against the raster."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.pipeline.planning import TERRAIN_DEFAULT, default_planner
from missions.scenarios import loads
from missions.synthetic_dem import SyntheticDem, route_scenario_toml, write_synthetic_dem
from planners import plan
from planners.geometry import path_collision_free, sample_legs
from planners.terrain_planner import TerrainPlannerParams


def _route(tmp_path, side: int, route_m: float):
    f = tmp_path / "dem.tif"
    write_synthetic_dem(f, SyntheticDem(side_cells=side, cell_m=5.0, seed=1))
    return loads(route_scenario_toml(f, dem_ref=f.name, route_m=route_m), source="route.toml", base_dir=tmp_path)


def _check_exact(sc, res):
    assert res.status == "exact", res.reason
    assert path_collision_free(sc, res.path)
    # densely sampled (1 m), every point of every leg is above the raster
    pts, _ = sample_legs(sc, res.path[None], spacing=1.0)
    ground = sc.terrain_height(pts[0, :, 0], pts[0, :, 1])
    assert np.all(pts[0, :, 2] >= ground)
    assert np.all(np.isfinite(ground))  # never off the raster


def test_mid_size_dem_route_is_planned_exact_with_a_small_budget(tmp_path):
    sc = _route(tmp_path, 1600, 8_000.0)  # 2.6 million cells, an 8 km route
    assert default_planner(sc) == TERRAIN_DEFAULT
    res = plan(sc, TERRAIN_DEFAULT, params=TerrainPlannerParams(pop_size=20, max_iter=40),
               rng=np.random.default_rng(0))
    _check_exact(sc, res)
    assert res.metrics["length"] < 1.05 * 8_000


@pytest.mark.slow  # writes a 100 MB GeoTIFF (25 million cells, ~3 s) and plans at the paper's budget
def test_20_km_route_over_25_million_cells_in_5_s(tmp_path):
    sc = _route(tmp_path, 5000, 20_000.0)
    assert sc.terrain.cells.size == 25_000_000 and isinstance(sc.terrain.cells.base, np.memmap)
    res = plan(sc, default_planner(sc), rng=np.random.default_rng(0))  # pop 50, 300 iterations
    _check_exact(sc, res)
    # the target is 5 s (measured in ``bench scale --terrain``); 2x for a busy CI machine
    assert res.runtime_s < 10.0, res.runtime_s
