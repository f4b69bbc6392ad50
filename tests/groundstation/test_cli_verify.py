"""``uavplan verify`` and ``uavplan bench tracking``: tables, JSON, exit codes, plot."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from groundstation.cli.cmd_verify import FALLBACK_PATHS, format_tracking, tracking_tables
from missions.pathfile import dumps
from missions.scenarios import load_scenario
from planners.geometry import path_collision_free

runner = CliRunner()
ENV1_PATH = [[8, 12, 10], [66, 28, 15], [96, 58, 15], [166, 106, 15], [185, 125, 15]]
HAIRPIN = [[10, 150, 20], [70, 150, 20], [20, 180, 20]]


def run_main(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()", *args],
                          capture_output=True, text=True)


@pytest.fixture
def files(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(dumps({"scenario": "env1", "planner": "hand", "waypoints": ENV1_PATH}))
    hairpin = tmp_path / "hairpin.json"
    hairpin.write_text(dumps({"scenario": "env1", "waypoints": HAIRPIN}))
    anon = tmp_path / "anon.json"
    anon.write_text(dumps({"waypoints": ENV1_PATH}))
    return good, hairpin, anon


def test_verify_prints_the_table_and_verdict(files):
    r = runner.invoke(app, ["verify", str(files[0]), "--seed", "1"])
    assert r.exit_code == 0, r.output
    for word in ("RMSE", "Max Error", "Final Error", "Mean Jerk", "Max Jerk", "PID", "LQR", "ELQR",
                 "verdict: executable (best: elqr)", "planned flight time"):
        assert word in r.output
    assert "PID   NOT executable: tracking_error" in r.output


def test_verify_json_one_controller_and_seeded(files):
    args = ["verify", str(files[0]), "--controller", "lqr", "--dt", "0.05", "--seed", "3", "--json"]
    a, b = runner.invoke(app, args), runner.invoke(app, args)
    assert a.exit_code == 0, a.output
    d = json.loads(a.output)
    assert d == json.loads(b.output)                           # same seed, same report
    assert list(d["controllers"]) == ["lqr"] and d["executable"] is True and d["dt"] == 0.05
    m = d["controllers"]["lqr"]["metrics"]
    assert 0 < m["rmse_m"] <= m["max_error_m"] < 2 and m["min_clearance_m"] > 0
    # the scenario can come from the command line when the file names none
    r = runner.invoke(app, ["verify", str(files[2]), "--scenario", "env1", "-c", "elqr", "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["scenario"] == "env1"


def test_verify_plot_writes_a_png(files, tmp_path):
    out = tmp_path / "v.png"
    r = runner.invoke(app, ["verify", str(files[0]), "--seed", "0", "--plot", str(out), "--dt", "0.05"])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_verify_exit_codes_and_one_line_errors(files, tmp_path):
    good, hairpin, anon = files
    same = tmp_path / "same.json"
    same.write_text(dumps({"waypoints": [[20, 20, 10], [20, 20, 10]]}))
    # through the real entry point (one line on stderr, exit code): 1 = not executable, 2 = bad input
    for args, code, word in [(("verify", str(hairpin), "--at-speed", "-c", "elqr", "--seed", "0"), 1, " at t="),
                             (("verify", str(tmp_path / "missing.json")), 2, "missing.json")]:
        p = run_main(*args)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == code, (args, p.stderr)
        assert len(lines) == 1 and lines[0].startswith("error: ") and word in lines[0], (args, p.stderr)
        if code == 1:   # the table was still printed, with the reason
            assert "NOT executable" in p.stdout and "not executable" in lines[0]
    # the other bad inputs raise UserError (main() turns it into "error: ...", exit 2)
    for args, word in [(("verify", str(good), "--controller", "mpc"), "--controller"),
                       (("verify", str(good), "--dt", "0"), "--dt"),
                       (("verify", str(anon)), "--scenario"),
                       (("verify", str(good), "--scenario", "nosuch"), "nosuch"),
                       (("verify", str(same), "--scenario", "env1"), "distinct"),
                       (("verify", str(good), "--speed", "-1"), "--speed")]:
        r = runner.invoke(app, list(args))
        assert isinstance(r.exception, UserError) and word in str(r.exception), (args, r.exception)
        assert "\n" not in str(r.exception)


def test_fallback_paths_are_collision_free():
    for name, path in FALLBACK_PATHS.items():
        sc = load_scenario(name)
        p = np.array(path, dtype=float)
        assert np.allclose(p[0], sc.start) and np.allclose(p[-1], sc.goal), name
        assert path_collision_free(sc, p), name


def test_tracking_tables_fall_back_when_the_planner_is_missing():
    res = tracking_tables(0, 0.05, {"noplanner": ("env2",)}, runs=3)
    t = res["tables"]["noplanner"]["env2"]
    assert t["path_source"].startswith("fallback polyline") and "noplanner" in t["path_source"]
    rows = t["controllers"]
    assert rows["lqr"]["executable_runs"] == 3 and rows["pid"]["executable_runs"] == 0
    assert rows["lqr"]["std"]["rmse_m"] > 0                     # three different draws
    assert rows["elqr"]["metrics"]["rmse_m"] < rows["lqr"]["metrics"]["rmse_m"] < rows["pid"]["metrics"]["rmse_m"]
    text = format_tracking(res)
    assert "NOPLANNER path" in text and "RMSE" in text and "fallback" in text


def test_bench_tracking_json_file_or_stdout(tmp_path):
    """``--json OUT`` as for the other experiments (``make experiments`` passes a file)."""
    out = tmp_path / "tracking.json"
    r = run_main("bench", "tracking", "--runs", "1", "--dt", "0.05", "--json", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["runs"] == 1 and set(doc["tables"]) == {"fpapf", "ahapso"}
    assert "== FPAPF path ==" in r.stdout and "RMSE" in r.stdout
    r = run_main("bench", "tracking", "--runs", "1", "--dt", "0.05", "--json", "-")
    assert r.returncode == 0, r.stderr
    def numbers(d):  # wall times aside, the same seed gives the same numbers
        return {k: numbers(v) if isinstance(v, dict) else v for k, v in d.items() if k not in ("plan_s", "sim_s")}

    assert numbers(json.loads(r.stdout)["tables"]) == numbers(doc["tables"])
    assert "== FPAPF path ==" in r.stderr
    r = run_main("bench", "tracking", "--json", str(tmp_path / "no" / "t.json"))
    assert r.returncode == 2 and r.stderr.startswith("error: --json") and "Traceback" not in r.stderr


@pytest.mark.slow
def test_paper_ordering_elqr_lqr_pid_over_seeds():
    """The paper's claim, ELQR < LQR << PID in RMSE, on both tables over 20 draws each."""
    res = tracking_tables(0, 0.01, runs=20)
    print(format_tracking(res))
    for table in res["tables"].values():
        for name, t in table.items():
            c = t["controllers"]
            r = {k: c[k]["metrics"]["rmse_m"] for k in c}
            assert r["elqr"] < r["lqr"] < 0.2 * r["pid"], (name, r)
            assert c["elqr"]["metrics"]["max_error_m"] < c["lqr"]["metrics"]["max_error_m"], name
            assert c["elqr"]["executable_runs"] == 20, name


def test_verify_without_seed_prints_the_seed_that_repeats_it(files):
    r = runner.invoke(app, ["verify", str(files[0]), "-c", "lqr", "--json"])
    assert r.exit_code == 0, r.output
    first = json.loads(r.output)
    assert isinstance(first["seed"], int)
    again = json.loads(runner.invoke(app, ["verify", str(files[0]), "-c", "lqr", "--json",
                                           "--seed", str(first["seed"])]).output)
    assert again == first
    text = runner.invoke(app, ["verify", str(files[0]), "-c", "lqr", "--seed", "7"]).output
    assert text.rstrip().endswith("seed 7")
