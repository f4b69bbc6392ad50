"""``uavplan bench cec2017``: report schema, statistics, resume, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from groundstation.experiments.cec2017 import CecSettings, run_experiment

runner = CliRunner()
SMALL = ["bench", "cec2017", "--methods", "ahapso,pso,gwo", "--functions", "1,5", "--dim", "10",
         "--runs", "3", "--iters", "20", "--pop", "10", "--executor", "serial", "--no-progress"]


def test_json_report_schema_and_plots(tmp_path):
    out = tmp_path / "cec.json"
    r = runner.invoke(app, [*SMALL, "--json", str(out), "--plot", str(tmp_path / "png")])
    assert r.exit_code == 0, r.output
    assert "Friedman" in r.output and "ahapso vs pso" in r.output
    d = json.loads(out.read_text())
    meta = d["_meta"]
    assert meta["methods"] == ["ahapso", "pso", "gwo"] and meta["functions"] == [1, 5]
    assert sorted(meta["friedman_mean_rank"]) == ["ahapso", "gwo", "pso"]
    assert sum(meta["friedman_mean_rank"].values()) == pytest.approx(2 * 3 * (3 + 1) / 2 / 2)
    for m in ("pso", "gwo"):
        assert sum(meta["wtl"][m].values()) == 2
    for m in meta["methods"]:
        for f in ("F1", "F5"):
            cell = d[m][f]
            assert len(cell["values"]) == 3 and len(cell["x"]) == 3 and len(cell["x"][0]) == 10
            assert all(v >= 0 for v in cell["values"])
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == ["cec2017_F1_D10.png", "cec2017_F5_D10.png"]
    assert (tmp_path / "cec.json.runs.jsonl").exists()


def test_resume_reproduces_and_stdout_json(tmp_path):
    runs = tmp_path / "runs.jsonl"
    a = runner.invoke(app, [*SMALL, "--runs-file", str(runs), "--json", "-"])
    assert a.exit_code == 0
    first = json.loads(a.stdout)
    lines = runs.read_text().splitlines()
    runs.write_text("\n".join(lines[: len(lines) // 2]) + "\n")  # as if interrupted half-way
    b = runner.invoke(app, [*SMALL, "--runs-file", str(runs), "--resume", "--json", "-"])
    assert b.exit_code == 0
    second = json.loads(b.stdout)
    for m in ("ahapso", "pso", "gwo"):
        assert first[m] == second[m]


def test_equal_evaluation_budget():
    s = CecSettings(methods=("ahapso", "pso"), functions=(5,), dim=10, runs=2, max_nfev=1500, pop=10)
    rep = run_experiment(s)
    for m in ("ahapso", "pso"):
        assert all(1500 - 3 * 10 < n <= 1500 for n in rep[m]["F5"]["nfev"])
    assert rep["_meta"]["budget_rule"] == {"setting": "equal-evaluations", "iters": None, "max_nfev": 1500}


@pytest.mark.parametrize("args,msg", [
    (["--dim", "12"], "--dim"),
    (["--functions", "2"], "F2"),
    (["--methods", "ahapso,nope"], "nope"),
    (["--methods", "ahapso:bee_dim=one"], "bee_dim"),
    (["--executor", "dask"], "scheduler"),
    (["--resume"], "--resume"),
])
def test_bad_input_is_a_user_error(args, msg):
    r = runner.invoke(app, ["bench", "cec2017", "--runs", "1", "--iters", "2", "--functions", "1", *args])
    assert isinstance(r.exception, UserError), r.output
    assert msg in str(r.exception) and "\n" not in str(r.exception)


def test_bad_input_one_line_exit_2():
    p = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                        "bench", "cec2017", "--functions", "1,2"], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "F2" in lines[0]



@pytest.mark.parametrize("runs_file", [None, "ok"])
def test_unwritable_outputs_are_bad_input_not_an_internal_error(tmp_path, runs_file):
    """/proc takes no new files, even for root: first the runs journal (OUT.runs.jsonl),
    then, with the journal elsewhere, the report itself."""
    args = ["bench", "cec2017", "--dim", "10", "--runs", "1", "--iters", "5", "--functions", "1",
            "--methods", "pso", "--no-progress", "--json", "/proc/uavplan-test.json"]
    if runs_file:
        args += ["--runs-file", str(tmp_path / "runs.jsonl")]
    p = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()", *args],
                       capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "cannot write" in lines[0], p.stderr

@pytest.mark.slow
def test_reduced_paper_comparison_d10():
    """The issue's reduced run: D = 10, 10 runs, F1, F4, F5, F10, F16, F22, F26, 1000 iterations,
    the paper's five methods; prints the table, Friedman ranks and W/T/L, whatever they say."""
    from groundstation.experiments.batch import default_executor
    from groundstation.experiments.cec2017 import format_table

    s = CecSettings(functions=(1, 4, 5, 10, 16, 22, 26), dim=10, runs=10, iters=1000)
    rep = run_experiment(s, executor=default_executor(), workers=2)
    print("\n" + format_table(rep))
    meta = rep["_meta"]
    assert meta["failed_runs"] == 0 and len(meta["complete_functions"]) == 7
    assert sum(meta["friedman_mean_rank"].values()) == pytest.approx(15.0)
    for m in s.methods:  # every method improves far beyond random sampling on the easy F1
        assert meta["summary"]["F1"][m]["mean"] < 1e9


def test_equal_evaluations_by_default_iters_asks_for_equal_iterations():
    from groundstation.experiments.cec2017 import cec_settings

    assert CecSettings(dim=10).budget.to_dict() == {"setting": "equal-evaluations", "iters": None,
                                                     "max_nfev": 100_000}
    assert cec_settings("pso", "1", 30, 1, None, None, 30, 0).max_nfev == 300_000
    assert cec_settings("pso", "1", 30, 1, 1000, None, 30, 0).budget.setting == "equal-iterations"
    assert cec_settings("pso", "1", 30, 1, 1000, 5000, 30, 0).budget.to_dict()["max_nfev"] == 5000
    # the CLI: no budget option is 10,000 x D evaluations, and the report says so
    base = ["bench", "cec2017", "--methods", "pso,ahapso", "--functions", "1", "--dim", "10", "--runs", "1",
            "--pop", "10", "--executor", "serial", "--no-progress", "--json", "-"]
    r = runner.invoke(app, base)
    assert r.exit_code == 0, r.output
    meta = json.loads(r.stdout)["_meta"]
    assert meta["budget_rule"] == {"setting": "equal-evaluations", "iters": None, "max_nfev": 100_000}
    assert "equal evaluations: max_nfev=100000 (10,000 x D)" in r.stderr
    nfev = json.loads(r.stdout)
    assert 100_000 - 3 * 10 < nfev["ahapso"]["F1"]["nfev"][0] <= 100_000
    r = runner.invoke(app, [*base, "--iters", "7"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["_meta"]["budget_rule"] == {"setting": "equal-iterations", "iters": 7,
                                                            "max_nfev": None}
    assert "equal iterations: iters=7" in r.stderr
