"""``uavplan bench terrain`` and ``uavplan bench tracking`` (:mod:`groundstation.cli.cmd_bench`
over :mod:`groundstation.experiments.terrain` and :mod:`groundstation.experiments.tracking`)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401  (registers the commands)
from groundstation.cli.app import JobFailed, UserError, app
from groundstation.experiments.tracking import FALLBACK_PATHS, format_tracking, tracking_tables
from missions.scenarios import load_scenario
from planners.geometry import path_collision_free

runner = CliRunner()


def invoke(args: list[str]) -> tuple[int, str]:
    """Run a command as ``main()`` would: UserError -> 2, JobFailed -> 1."""
    r = runner.invoke(app, args)
    if isinstance(r.exception, UserError):
        return 2, str(r.exception)
    if isinstance(r.exception, JobFailed):
        return 1, r.output
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return r.exit_code, r.output


def run_main(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()", *args],
                          capture_output=True, text=True)


def test_bench_terrain_table_json_plots(tmp_path):
    out = tmp_path / "t.json"
    code, text = invoke(["bench", "terrain", "--scenarios", "map1", "--planners", "ahapso,dbo", "--runs", "3",
                         "--pop", "10", "--iters", "15", "--seed", "2", "--json", str(out),
                         "--plot", str(tmp_path)])
    assert code == 0, text
    assert "AHAPSO" in text and "Worst" in text and "Success" in text
    d = json.loads(out.read_text())
    for p in ("ahapso", "dbo"):
        row = d["table"]["map1"][p]
        runs = d["runs"][f"map1/{p}"]
        fit = np.array([np.inf if r["fitness"] is None else r["fitness"] for r in runs])
        assert row["runs"] == 3 == len(runs)
        if np.isfinite(fit).all():
            assert row["best"] == fit.min() and row["worst"] == fit.max()
            assert np.isclose(row["mean"], fit.mean()) and np.isclose(row["std"], fit.std(ddof=1))
        assert row["success_rate"] == np.mean([r["success"] for r in runs])
        assert len(d["convergence"]["map1"][p]) == 15
    for name in ("convergence_map1.png", "paths_map1.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    # the same seed repeats the experiment exactly
    code, _ = invoke(["bench", "terrain", "--scenarios", "map1", "--planners", "ahapso,dbo", "--runs", "3",
                      "--pop", "10", "--iters", "15", "--seed", "2", "--json", str(tmp_path / "u.json")])
    assert code == 0
    again = json.loads((tmp_path / "u.json").read_text())["runs"]
    for key, runs in d["runs"].items():
        assert [r["fitness"] for r in again[key]] == [r["fitness"] for r in runs]
        assert [r["path"] for r in again[key]] == [r["path"] for r in runs]


def test_bench_terrain_equal_budget(tmp_path):
    from planners.benchmarks.budget import iters_for_budget

    assert iters_for_budget("pso", 50, 15050) == 300  # 50 + 300 x 50
    assert iters_for_budget("ahapso", 50, 15050) < 150  # two to three swarms per iteration
    out = tmp_path / "b.json"
    code, text = invoke(["bench", "terrain", "--scenarios", "map2", "--planners", "ahapso,pso", "--runs", "2",
                         "--pop", "10", "--budget", "400", "--json", str(out)])
    assert code == 0, text
    d = json.loads(out.read_text())
    assert d["settings"]["budget_rule"] == {"setting": "equal-evaluations", "iters": None, "max_nfev": 400}
    assert "equal evaluations: 400 per run" in text
    for p in ("ahapso", "pso"):
        assert all(0 < r["nfev"] <= 400 for r in d["runs"][f"map2/{p}"])
    assert len(d["convergence"]["map2"]["ahapso"]) < len(d["convergence"]["map2"]["pso"])
    assert invoke(["bench", "terrain", "--planners", "fpapf", "--budget", "100", "--runs", "1"])[0] == 2
    # --max-nfev is the same option, as in bench cec2017
    code, msg = invoke(["bench", "terrain", "--planners", "fpapf", "--max-nfev", "100", "--runs", "1"])
    assert code == 2 and "not an optimizer method" in msg


def test_bench_terrain_json_to_stdout():
    """``--json -``: the JSON document alone on stdout, the table on stderr."""
    r = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                        "bench", "terrain", "--scenarios", "map1",
                        "--planners", "pso", "--runs", "2", "--pop", "6", "--iters", "4", "--executor", "serial",
                        "--json", "-"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["table"]["map1"]["pso"]["runs"] == 2 and len(doc["runs"]["map1/pso"]) == 2
    assert "PSO" in r.stderr and "bench terrain:" in r.stderr


def test_ctrl_c_says_interrupted_and_exits_130():
    """Typer hands Ctrl-C back as exit code 130; the one line must still be printed."""
    code = ("import groundstation.experiments.batch as b\n"
            "def stop(*a, **k):\n"
            "    raise KeyboardInterrupt\n"
            "b.run_tasks = stop\n"
            "from groundstation.cli.app import main\n"
            "main()\n")
    r = subprocess.run([sys.executable, "-c", code, "bench", "terrain", "--runs", "1", "--executor", "serial"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "interrupted" and "Traceback" not in r.stderr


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


def test_bench_terrain_equal_evaluations_by_default(tmp_path):
    """No budget option: every planner gets 15,050 evaluations (PSO's in 300 iterations at
    pop 50), and the header and JSON say so; --iters asks for equal iterations."""
    out = tmp_path / "d.json"
    code, text = invoke(["bench", "terrain", "--scenarios", "map1", "--planners", "pso,ahapso", "--runs", "1",
                         "--executor", "serial", "--json", str(out)])
    assert code == 0, text
    d = json.loads(out.read_text())
    assert d["settings"]["budget_rule"] == {"setting": "equal-evaluations", "iters": None, "max_nfev": 15050}
    assert "equal evaluations: 15050 per run" in text
    for p in ("pso", "ahapso"):
        assert 15050 - 3 * 50 < d["runs"][f"map1/{p}"][0]["nfev"] <= 15050
    code, text = invoke(["bench", "terrain", "--scenarios", "map1", "--planners", "pso", "--runs", "1",
                         "--pop", "6", "--iters", "5", "--executor", "serial", "--json", str(out)])
    assert code == 0, text
    assert json.loads(out.read_text())["settings"]["budget_rule"] == {"setting": "equal-iterations", "iters": 5,
                                                                      "max_nfev": None}
    assert "equal iterations: 5 per run" in text


def test_terrain_table_marks_each_planner_against_the_best_by_wilcoxon():
    from groundstation.experiments.terrain import format_table, mark_against_best

    rng = np.random.default_rng(0)
    a = 150 + rng.random(10)
    fit = {"a": a, "b": a + 0.01, "c": 160 + rng.random(10),
           "d": np.array([150.0, np.inf, 151, 152, 150.5, 150.2, 150.1, 150.3, 150.4, 150.6])}
    table = {p: {"mean": float(np.mean(f))} for p, f in fit.items()}
    mark_against_best(table, fit)
    assert table["a"]["vs_best"] == "best"  # lowest mean (d's inf makes its mean inf)
    assert table["b"]["vs_best"] == "tie" and table["c"]["vs_best"] == "worse"
    few = {p: f[:3] for p, f in fit.items()}
    table = {p: {"mean": float(np.mean(f))} for p, f in few.items()}
    mark_against_best(table, few)
    assert table["c"]["vs_best"] == "-"  # too few runs to test
    rows = {m: {p: {k: 1.0 for k in ("worst", "best", "mean", "std", "success_rate", "mean_time_s")} | r
                for p, r in table.items()} for m in ("map1",)}
    assert "vs best" in format_table(rows, list(table))


def test_bench_fleet_progress_line_shows_the_runs_timing_offset():
    """Each flown run's progress line carries the table's offset column (the largest
    difference between when a vehicle passed a waypoint and when the plan said)."""
    code, out = invoke(["bench", "fleet", "--vehicles", "2", "--scenarios", "env3", "--runs", "1"])
    assert code == 0, out
    line = next(ln for ln in out.splitlines() if ln.startswith("env3 n=2 run 1:"))
    assert "flown: 2/2 completed" in line
    offset = float(line.split("timing offset ")[1].split(" s")[0])
    table = next(ln for ln in out.splitlines() if ln.startswith("env3 ") and "n=" not in ln)
    assert table.rstrip().endswith(f"{offset:.1f} s")  # the same figure as the table's column


def test_bench_replan_refuses_an_unknown_traffic_margin_in_one_line_before_flying():
    code, msg = invoke(["bench", "replan", "--scenarios", "env4", "--trials", "1", "--traffic-margin", "cone"])
    assert code == 2 and "--traffic-margin: expected cylinder or sphere, got 'cone'" in msg and "\n" not in msg
