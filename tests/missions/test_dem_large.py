"""Kilometre-scale DEMs (issue 22): memory-mapped reads, queries without copies, the
synthetic generator and its tool. Rasters are small and written to tmp_path."""

from __future__ import annotations

import runpy
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import tifffile

from missions.dem import DemError, place, raster_center_home, read_geotiff
from missions.scenarios import load_scenario
from missions.synthetic_dem import SyntheticDem, geotiff_tags, height_blocks, write_synthetic_dem
from planners import terrain
from planners.geometry import terrain_lipschitz

TOOL = Path(__file__).resolve().parents[2] / "tools" / "make_dem.py"


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    path = tmp_path_factory.mktemp("dem") / "d.tif"
    write_synthetic_dem(path, SyntheticDem(side_cells=1200, cell_m=5.0, seed=3))
    return path


def _random_points(t, n, rng):
    (x0, x1), (y0, y1) = t.extent()
    return rng.uniform(x0 - 50, x1 + 50, n), rng.uniform(y0 - 50, y1 + 50, n)  # some outside


def test_memory_mapped_read_gives_the_full_reads_heights(dem):
    mapped, full = read_geotiff(dem), read_geotiff(dem, memory_map=False)
    assert mapped.memory_mapped and isinstance(mapped.cells, np.memmap) and not mapped.cells.flags.writeable
    assert not full.memory_mapped and not isinstance(full.cells, np.memmap)
    assert mapped.cells.dtype == np.float32  # never widened to float64
    np.testing.assert_array_equal(mapped.heights, full.heights)
    home = raster_center_home(mapped)
    assert raster_center_home(full) == home
    tm, tf = place(mapped, home), place(full, home)
    x, y = _random_points(tm, 20_000, np.random.default_rng(0))
    np.testing.assert_array_equal(tm.height(x, y), tf.height(x, y))
    assert np.isinf(tm.height(x, y)).any()  # points off the raster are obstacles
    assert tm.max_cell_steps() == tf.max_cell_steps() and tm.max_height == tf.max_height
    # the fast float32 scan and the general float64 one agree (to the float32 rounding)
    general = tm._local_steps(tm.heights)
    assert all(g <= f <= g * (1 + 1e-6) for f, g in zip(tm.max_cell_steps(), general, strict=True))


def test_generator_is_seeded_and_georeferenced(dem, tmp_path):
    s = SyntheticDem(side_cells=300, cell_m=4.0, seed=9)
    a, b = tmp_path / "a.tif", tmp_path / "b.tif"
    write_synthetic_dem(a, s)
    write_synthetic_dem(b, s)
    assert a.read_bytes() == b.read_bytes()
    write_synthetic_dem(b, SyntheticDem(side_cells=300, cell_m=4.0, seed=10))
    assert a.read_bytes() != b.read_bytes()
    r = read_geotiff(a)
    assert r.crs.to_epsg() == 32633 and r.cell_e == r.cell_n == 4.0
    # the centre of the raster is the settings' centre; cell (0, 0)'s centre half a cell in
    assert r.e0 == pytest.approx(s.centre_en[0] - 600 + 2) and r.n0 == pytest.approx(s.centre_en[1] + 600 - 2)
    h = r.heights
    assert s.base_m <= h.min() < h.max() <= s.base_m + s.relief_m
    # blocks are the same raster as one piece: the block size does not show in the relief
    np.testing.assert_array_equal(np.vstack(list(height_blocks(s))), r.cells)


def test_queries_do_not_copy_the_raster(dem):
    r = read_geotiff(dem)
    t = place(r, raster_center_home(r))
    assert np.shares_memory(t.cells, r.cells)  # the terrain holds the memory map itself
    t.max_cell_steps()  # the cached whole-raster scan, done before measuring
    x, y = _random_points(t, 3_000, np.random.default_rng(1))  # a swarm's samples: 50 x 60
    tracemalloc.start()
    try:
        t.height(x, y)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    raster_bytes = r.cells.size * 8  # a float64 copy of the raster: 11.5 MB
    assert peak < 40 * 3_000 * 8 < raster_bytes / 10, peak  # ~a dozen query-sized arrays


def test_whole_raster_scans_work_in_blocks(dem, monkeypatch):
    monkeypatch.setattr(terrain, "SCAN_ROWS", 100)  # a twelfth of the raster's rows
    r = read_geotiff(dem)
    t = place(r, raster_center_home(r))
    tracemalloc.start()
    try:
        steps = t.max_cell_steps()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    h = t.heights  # the full copy, to check the blocked scan against
    exact = (np.abs(np.diff(h, axis=1)).max(), np.abs(np.diff(h, axis=0)).max())
    # float32 differences, raised by 2^-22 so as to bound the exact ones from above
    assert all(e <= s_ <= e * (1 + 1e-6) for s_, e in zip(steps, exact, strict=True)), (steps, exact)
    assert peak < h.nbytes / 3, peak  # a few blocks' worth, not the raster
    assert t.min_height == h.min() and t.max_height == h.max()


def test_nodata_sentinel_in_a_memory_map(tmp_path):
    s = SyntheticDem(side_cells=64, cell_m=10.0)
    cells = np.vstack(list(height_blocks(s)))
    cells[10:14, 20:30] = -9999.0
    f = tmp_path / "holes.tif"
    tags = geotiff_tags(s) + [(42113, "s", 0, "-9999", False)]
    tifffile.imwrite(f, cells, extratags=tags, metadata=None)
    mapped, full = read_geotiff(f), read_geotiff(f, memory_map=False)
    assert mapped.memory_mapped and mapped.nodata == -9999.0
    assert np.isnan(mapped.heights[11, 25]) and np.isnan(full.heights[11, 25])
    home = raster_center_home(mapped)
    for policy in ("obstacle", 50.0):
        tm, tf = place(mapped, home, nodata=policy), place(full, home, nodata=policy)
        x, y = tm.local_of(np.array([25.0, 25.5, 40.0]), np.array([11.0, 12.5, 40.0]))
        z = tm.height(x, y)
        np.testing.assert_array_equal(z, tf.height(x, y))
        if policy == "obstacle":
            assert np.isinf(z[:2]).all() and np.isfinite(z[2])
        else:
            assert z[0] == pytest.approx(50.0)
    # nodata walls are not slopes: the Lipschitz bound is the relief's
    assert tm.max_cell_steps()[0] < 100


def test_compressed_raster_is_read_once_in_its_dtype(tmp_path):
    s = SyntheticDem(side_cells=64, cell_m=10.0)
    cells = np.vstack(list(height_blocks(s)))
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, cells, extratags=geotiff_tags(s), compression="zlib", metadata=None)
    r = read_geotiff(f)
    assert not r.memory_mapped and r.cells.dtype == np.float32 and not r.cells.flags.writeable
    np.testing.assert_array_equal(r.cells, cells)


def test_large_dem_lipschitz_is_cached_on_the_terrain(dem):
    sc = load_scenario_text(dem)
    assert terrain_lipschitz(sc) > 1.0
    assert "_cell_steps" in sc.terrain.__dict__


def load_scenario_text(dem: Path):
    from missions.scenarios import loads
    from missions.synthetic_dem import route_scenario_toml

    return loads(route_scenario_toml(dem, dem_ref=dem.name, route_m=4000), source="r.toml", base_dir=dem.parent)


def test_make_dem_tool(tmp_path, monkeypatch, capsys):
    out, scen = tmp_path / "d.tif", tmp_path / "s" / "r.toml"
    scen.parent.mkdir()
    monkeypatch.setattr(sys, "argv", ["make_dem.py", "--out", str(out), "--side", "1000", "--scenario", str(scen),
                                      "--route-km", "4", "--seed", "2"])
    with pytest.raises(SystemExit) as e:
        runpy.run_path(str(TOOL), run_name="__main__")
    assert e.value.code == 0
    capsys.readouterr()
    sc = load_scenario(scen)  # the DEM named relative to the scenario
    assert sc.terrain.cells.shape == (1000, 1000) and isinstance(sc.terrain.cells.base, np.memmap)
    assert np.linalg.norm(np.subtract(sc.goal, sc.start)[:2]) == pytest.approx(4000, abs=0.01)
    for p in (sc.start, sc.goal):
        assert p[2] - float(sc.terrain_height(p[0], p[1])) == pytest.approx(150.0, abs=0.01)
    monkeypatch.setattr(sys, "argv", ["make_dem.py", "--out", str(tmp_path / "e.tif"), "--side", "100",
                                      "--scenario", str(tmp_path / "e.toml")])
    with pytest.raises(SystemExit) as e:
        runpy.run_path(str(TOOL), run_name="__main__")
    err = capsys.readouterr().err
    assert e.value.code == 2 and "does not fit" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "e.tif").exists() and not (tmp_path / "e.toml").exists()


def test_compressed_raster_beyond_the_decode_limit_is_refused(tmp_path, monkeypatch):
    import missions.dem

    s = SyntheticDem(side_cells=64, cell_m=10.0)
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, np.vstack(list(height_blocks(s))), extratags=geotiff_tags(s), compression="zlib",
                     metadata=None)
    monkeypatch.setattr(missions.dem, "MAX_DECODED_BYTES", 64 * 64 * 4 - 1)
    with pytest.raises(DemError, match="needs 0.0 GB decoded.*store it uncompressed"):
        read_geotiff(f)
    write_synthetic_dem(f, s)  # the same raster uncompressed is memory-mapped: no limit
    assert read_geotiff(f).memory_mapped


def test_truncated_raster_is_one_clear_error(dem, tmp_path):
    f = tmp_path / "cut.tif"
    f.write_bytes(dem.read_bytes()[:1_000_000])  # header intact, cells cut
    with pytest.raises(DemError, match="truncated: the raster's cells end at byte"):
        read_geotiff(f)


def test_route_scenario_with_an_agl_band(dem):
    from missions.scenarios import loads
    from missions.synthetic_dem import route_scenario_toml

    sc = loads(route_scenario_toml(dem, dem_ref=dem.name, route_m=4000, agl_band=(100.0, 300.0)),
               source="r.toml", base_dir=dem.parent)
    assert sc.altitude.above_ground and (sc.altitude.min, sc.altitude.max) == (100.0, 300.0)
    assert "kept 100-300 m above the ground" in sc.description
    assert load_scenario_text(dem).altitude is None
