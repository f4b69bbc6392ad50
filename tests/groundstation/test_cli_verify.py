"""``uavplan verify`` and ``uavplan bench tracking``: tables, JSON, exit codes, plot."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from missions.pathfile import dumps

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
