"""``uavplan bench scale`` and ``tools/make_field.py`` (issue 22), on tiny fields."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from groundstation.experiments.scale import ScaleReport, ScaleSettings, aggregate
from missions.scenarios import load_scenario

runner = CliRunner()
TOOL = Path(__file__).resolve().parents[2] / "tools" / "make_field.py"


@pytest.mark.slow  # plans on two small fields (~25 s on two busy cores)
def test_bench_scale_table_json_and_plot(tmp_path):
    out = tmp_path / "scale.json"
    r = runner.invoke(app, ["bench", "scale", "--sizes", "64,80", "--seeds", "1", "--planners", "fpapf",
                            "--json", str(out), "--plot", str(tmp_path / "figs")])
    assert r.exit_code == 0, r.output
    assert "n=64: FPAPF success" in r.output and "time per metre grows" in r.output
    doc = json.loads(out.read_text())
    assert set(doc["table"]) == {"64", "80"}
    cell = doc["table"]["80"]["fpapf"]
    assert cell["runs"] == 1 and cell["successes"] == 1 and cell["peak_rss_mb"] > 0
    assert (tmp_path / "figs" / "scale_time_vs_size.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, words", [
    (["--sizes", "10,x"], "--sizes: expected comma-separated integers"),
    (["--sizes", "0"], "--sizes needs positive obstacle counts"),
    (["--planners", "nope", "--sizes", "10"], "unknown obstacle planner 'nope'"),
])
def test_bench_scale_bad_input_is_one_line(args, words):
    r = runner.invoke(app, ["bench", "scale", *args])
    assert isinstance(r.exception, UserError) and words in str(r.exception)


def test_make_field_tool_writes_a_loadable_scenario(tmp_path, monkeypatch, capsys):
    out = tmp_path / "f.toml"
    monkeypatch.setattr(sys, "argv", ["make_field.py", "120", "--seed", "5", "--out", str(out)])
    with pytest.raises(SystemExit) as e:
        runpy.run_path(str(TOOL), run_name="__main__")
    assert e.value.code == 0
    sc = load_scenario(out)
    assert len(sc.obstacles) == 120 and sc.name == "field120"
    monkeypatch.setattr(sys, "argv", ["make_field.py", "0", "--out", str(tmp_path / "g.toml")])
    with pytest.raises(SystemExit) as e:
        runpy.run_path(str(TOOL), run_name="__main__")
    assert e.value.code == 2 and "n must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "g.toml").exists()


def _run(ok, length, t, first=None, budget=None):
    r = {"success": ok, "length": length, "runtime_s": t}
    if budget is not None:
        r |= {"budget_s": budget, "first_solution_s": first}
    return r


def test_aggregate_pairs_lengths_per_seed_and_censors_first_solutions():
    runs = {"fpapf": [_run(True, 110, 1.0), _run(True, 200, 2.0), _run(False, 50, 3.0)],
            "bitstar": [_run(True, 100, 2.0, 0.5, 2.0), _run(False, 10, 4.0, None, 4.0),
                        _run(True, 40, 6.0, 1.0, 6.0)]}
    cells = aggregate(runs, 99.0)
    f, b = cells["fpapf"], cells["bitstar"]
    assert f["successes"] == 2 and f["success_rate"] == pytest.approx(2 / 3)
    assert f["length_vs_bitstar"] == pytest.approx(1.1)  # only seed 0 has both successful
    assert f["time_per_m_ms"] == pytest.approx((1e3 / 110 + 2e3 / 200) / 2)
    assert b["first_solution_s"] == pytest.approx((0.5 + 4.0 + 1.0) / 3)  # none found: its budget
    assert b["first_solution_censored"] == 1 and f["peak_rss_mb"] == 99.0
    rep = ScaleReport(ScaleSettings(sizes=(10, 20), seeds=3), {10: cells, 20: cells}, {}, 1.0)
    text = rep.text()
    assert "n=10: FPAPF success 67% (target >= 95%): MISSES" in text
    assert "FPAPF length / BIT* 1.100 (target <= 1.05): MISSES" in text
    assert ">1.83" in text and "time per metre grows 1.00x" in text
