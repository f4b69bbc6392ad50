"""``uavplan bench obstacles`` and ``uavplan plan`` with the obstacle planners (issue 6)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import JobFailed, UserError, app
from groundstation.experiments.obstacles import aggregate, ahp_scores, format_tables

runner = CliRunner()


def invoke(args: list[str]) -> tuple[int, str]:
    """Run a command as ``main()`` would: UserError -> 2, JobFailed -> 1."""
    r = runner.invoke(app, args)
    if isinstance(r.exception, UserError):
        return 2, str(r.exception)
    if isinstance(r.exception, JobFailed):
        return 1, r.output + str(r.exception)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return r.exit_code, r.output

RING_TOML = """
name = "ring"
kind = "obstacles"
bounds = { x = [0, 200], y = [0, 200], z = [0, 100] }
start = [20, 20, 15]
goal = [150, 150, 15]
home = { lat = 47.397742, lon = 8.545594, alt = 488.0 }
obstacles = [
%s
]
"""


def ring_file(tmp_path):
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    rows = ",\n".join(f"  {{ center = [{150 + 20 * np.cos(a):.3f}, {150 + 20 * np.sin(a):.3f}], "
                      f"height = 100, radius = 4 }}" for a in ang)
    f = tmp_path / "ring.toml"
    f.write_text(RING_TOML % rows)
    return f


def test_bench_obstacles_tables_json_and_plots(tmp_path):
    out = tmp_path / "b.json"
    r = runner.invoke(app, ["bench", "obstacles", "--scenarios", "env1,env4", "--planners", "fpapf,tapf,rrt",
                            "--runs", "2", "--time-limit", "0.2", "--json", str(out), "--plot", str(tmp_path),
                            "--no-progress"])
    assert r.exit_code == 0, r.output
    for title in ("Success", "Path length", "Avg safety", "Min safety", "Planning time", "AHP score"):
        assert title in r.output
    doc = json.loads(out.read_text())
    cell = doc["table"]["env1"]["fpapf"]
    assert cell["runs"] == 2 and 0 <= cell["success_rate"] <= 1
    assert len(doc["runs"]["env4/tapf"]) == 2
    assert all(run["status"] in ("exact", "approximate", "failed") for run in doc["runs"]["env1/rrt"])
    for env in ("env1", "env4"):
        assert (tmp_path / f"obstacles_{env}_3d.png").read_bytes()[:4] == b"\x89PNG"
        assert (tmp_path / f"obstacles_{env}_top.png").read_bytes()[:4] == b"\x89PNG"


def test_bench_obstacles_same_seed_same_numbers(tmp_path):
    args = ["bench", "obstacles", "--scenarios", "env2", "--planners", "fpapf", "--runs", "2", "--no-progress"]
    docs = []
    for name in ("a", "b"):
        r = runner.invoke(app, args + ["--seed", "5", "--json", str(tmp_path / name)])
        assert r.exit_code == 0, r.output
        runs = json.loads((tmp_path / name).read_text())["runs"]["env2/fpapf"]
        docs.append([{k: v for k, v in run.items() if k != "runtime_s"} for run in runs])
    assert docs[0] == docs[1]
    assert docs[0][0]["path"] != docs[0][1]["path"]  # the two runs have their own seeds


def test_bench_obstacles_bad_input_is_one_line_exit_2():
    code, msg = invoke(["bench", "obstacles", "--planners", "fpapf,nosuch", "--runs", "1"])
    assert code == 2 and "unknown obstacle planner 'nosuch'" in msg and "\n" not in msg
    code, msg = invoke(["bench", "obstacles", "--scenarios", "map1", "--planners", "fpapf", "--runs", "1"])
    assert code == 2 and "not an obstacle field" in msg


def test_plan_fpapf_json_and_failure_exit_1(tmp_path):
    r = runner.invoke(app, ["plan", "env3", "--planner", "fpapf", "--seed", "0", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["status"] == "exact" and doc["metrics"]["collision_free"]
    code, out = invoke(["plan", str(ring_file(tmp_path)), "--planner", "fpapf", "--seed", "0"])
    assert code == 1
    assert "local minimum" in out or "oscillation" in out


def test_aggregate_and_ahp_rank_failures_last():
    ok = {"success": True, "length": 200.0, "avg_clearance": 10.0, "min_clearance": 2.0, "runtime_s": 0.1}
    bad = {"success": False, "runtime_s": 0.3}
    cells = {"a": aggregate([ok, dict(ok, length=220.0)]), "b": aggregate([bad, bad])}
    assert cells["a"]["successes"] == 2 and cells["a"]["length"] == 210.0
    assert cells["b"]["success_rate"] == 0 and np.isnan(cells["b"]["length"])
    scores = ahp_scores(cells)
    assert scores["a"] > scores["b"] == float("-inf")
    for name, s in scores.items():
        cells[name]["ahp"] = s
    text = format_tables({"env1": cells}, ["a", "b"])
    assert "0/2" in text and "2/2" in text


def test_bench_obstacles_json_to_stdout():
    """``--json -``: the JSON document alone on stdout, the tables on stderr."""
    r = runner.invoke(app, ["bench", "obstacles", "--scenarios", "env1", "--planners", "fpapf", "--runs", "1",
                            "--no-progress", "--executor", "serial", "--json", "-"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["table"]["env1"]["fpapf"]["runs"] == 1
    assert "bench obstacles:" in r.stderr and "bench obstacles:" not in r.stdout
