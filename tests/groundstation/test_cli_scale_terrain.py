"""``uavplan bench scale --terrain`` (issue 22): routes over a synthetic DEM, on a tiny raster."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from groundstation.experiments.scale import ScaleSettings, terrain_route_m

runner = CliRunner()


def test_terrain_rows_alone(tmp_path):
    out = tmp_path / "t.json"
    r = runner.invoke(app, ["bench", "scale", "--sizes", "none", "--terrain", "400", "--seeds", "1",
                            "--json", str(out)])
    assert r.exit_code == 0, r.output
    assert "terrain: synthetic DEM 400 x 400 cells of 5 m" in r.output
    doc = json.loads(out.read_text())
    assert doc["table"] == {} and doc["settings"]["terrain"]["dem_side_cells"] == 400
    t = doc["terrain"]
    assert set(t["table"]) == {"ahapso", "ahapso, 100-300 m AGL"}  # the terrain default, without and with the band
    cell = t["table"]["ahapso"]
    assert cell["runs"] == 1 and cell["successes"] == 1 and cell["peak_rss_mb"] > 0
    assert cell["time_per_m_ms"] > 0 and cell["time_max_s"] >= cell["time_s"] > 0
    assert t["dem"]["cells"] == 160_000 and t["dem"]["route_m"] == terrain_route_m(ScaleSettings(sizes=(), terrain_cells=400))
    # a 400-cell raster cannot carry the 25 M cells and 20 km: the verdict says so
    assert t["targets"][0].startswith("terrain: ahapso exact 1/1") and t["targets"][0].endswith("MISSES")


def test_route_is_shortened_to_fit_the_raster():
    assert terrain_route_m(ScaleSettings(sizes=(), terrain_cells=5000)) == 20_000.0
    small = terrain_route_m(ScaleSettings(sizes=(), terrain_cells=1000))
    assert 4_000 < small < 4_300  # 5 km square, 1 km margin


@pytest.mark.parametrize("args, words", [
    (["--terrain", "5"], "--terrain must be 0 (none) or a DEM side"),
    (["--sizes", "none"], "--sizes needs positive obstacle counts"),  # nothing left to run
    (["--sizes", "none", "--terrain", "400", "--terrain-planners", "fpapf"], "unknown terrain planner 'fpapf'"),
])
def test_bad_terrain_input_is_one_line(args, words):
    r = runner.invoke(app, ["bench", "scale", *args])
    assert isinstance(r.exception, UserError) and words in str(r.exception)
