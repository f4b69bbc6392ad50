"""groundstation/experiments/: a library under the CLI, not part of it.

No module of the package imports typer or groundstation.cli, none prints, bad input is
an ExperimentInputError (a ValueError), and every report names its budget setting.
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import groundstation.experiments as experiments
from groundstation.experiments import ExperimentFailed, ExperimentInputError
from planners.benchmarks.budget import Budget

PACKAGE = Path(experiments.__file__).parent
MODULES = sorted(f"groundstation.experiments.{m.name}" for m in pkgutil.iter_modules([str(PACKAGE)]))


def test_the_package_has_every_experiment():
    for name in ("cec2017", "terrain", "obstacles", "tracking", "reliability", "batch", "plots"):
        assert f"groundstation.experiments.{name}" in MODULES


@pytest.mark.parametrize("module", MODULES)
def test_importing_pulls_in_neither_typer_nor_the_cli_and_prints_nothing(module):
    code = (f"import sys, {module}\n"
            "bad = sorted(m for m in sys.modules if m == 'typer' or m.startswith(('typer.', 'click', "
            "'groundstation.cli')))\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout == ""


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_no_print_and_no_cli_import_in_the_source(path):
    """Also the imports inside functions, which the subprocess test cannot see."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id != "print", f"{path.name}:{node.lineno} prints"
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for n in names:
            assert n != "typer" and not n.startswith(("typer.", "click", "groundstation.cli")), \
                f"{path.name}:{node.lineno} imports {n}"


def build(planner, **options):  # a stand-in for the CLI's parameter builder
    from planners.terrain_planner import TerrainPlannerParams

    return TerrainPlannerParams(pop_size=options["pop"], max_iter=options["iters"], max_nfev=options["max_nfev"])


def test_terrain_experiment_without_the_cli():
    from groundstation.experiments.terrain import TerrainSettings, run_terrain

    s = TerrainSettings(scenarios=("map1",), planners=("pso", "ahapso"), runs=2, pop=6,
                        budget=Budget(iters=4, max_nfev=200), seed=3)
    rep = run_terrain(s, build, executor="serial")
    doc = rep.to_dict()
    assert doc["settings"]["budget_rule"] == {"setting": "equal-evaluations", "iters": None, "max_nfev": 200}
    for p in ("pso", "ahapso"):
        assert all(0 < r["nfev"] <= 200 for r in doc["runs"][f"map1/{p}"])
    assert "equal evaluations: 200 per run" in rep.text()
    again = run_terrain(s, build, executor="serial")
    assert [r["fitness"] for r in again.runs["map1", "pso"]] == [r["fitness"] for r in rep.runs["map1", "pso"]]


def _terrain(**kw):
    from groundstation.experiments.terrain import TerrainSettings, run_terrain

    return run_terrain(TerrainSettings(runs=1, **kw), build, executor="serial")


def _obstacles(**kw):
    from groundstation.experiments.obstacles import ObstacleSettings, run_obstacles

    return run_obstacles(ObstacleSettings(runs=1, **kw), executor="serial")


def _cec_f2():
    from groundstation.experiments.cec2017 import cec_settings

    return cec_settings("pso", "2", 10, 1, 1, None, 10, 0)


def _tracking_dt0():
    from groundstation.experiments.tracking import tracking_tables

    return tracking_tables(0, 0.0)


def _reliability_setting():
    from groundstation.experiments.reliability import check_settings

    return check_settings(("loss-99",))


def _dask_without_scheduler():
    from groundstation.experiments.common import resolve_executor

    return resolve_executor("dask", None)


@pytest.mark.parametrize("call,msg", [
    (lambda: _terrain(scenarios=("map1",), planners=("nope",)), "nope"),
    (lambda: _terrain(scenarios=("map1",), planners=("fpapf",), budget=Budget(iters=3, max_nfev=50)),
     "not an optimizer method"),
    (lambda: _terrain(scenarios=("no-such-map",), planners=("pso",)), "no-such-map"),
    (lambda: _obstacles(scenarios=("map1",), planners=("fpapf",)), "not an obstacle field"),
    (_cec_f2, "F2"),
    (_tracking_dt0, "--dt"),
    (_reliability_setting, "loss-99"),
    (_dask_without_scheduler, "--scheduler"),
])
def test_bad_input_is_an_experiment_input_error(call, msg):
    with pytest.raises(ExperimentInputError, match=msg) as e:
        call()
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)


def test_tracking_without_a_fallback_is_an_experiment_failure():
    from groundstation.experiments.common import load
    from groundstation.experiments.tracking import tracking_path

    with pytest.raises(ExperimentFailed, match="no fallback path for map2"):
        tracking_path(load("map2"), "noplanner", np.random.default_rng(0))


def test_every_report_names_its_budget_setting():
    from groundstation.experiments.cec2017 import CecSettings, run_experiment
    from groundstation.experiments.obstacles import ObstacleSettings, run_obstacles
    from groundstation.experiments.tracking import tracking_tables

    cec = run_experiment(CecSettings(methods=("pso",), functions=(1,), dim=10, runs=1, iters=3, pop=6))
    assert cec["_meta"]["budget_rule"] == {"setting": "equal-iterations", "iters": 3, "max_nfev": None}
    obs = run_obstacles(ObstacleSettings(scenarios=("env2",), planners=("fpapf",), runs=1), executor="serial")
    assert obs.to_dict()["settings"]["budget_rule"]["setting"] == "planner-defaults"
    trk = tracking_tables(0, 0.05, {"noplanner": ("env2",)}, runs=1)
    assert trk["budget_rule"]["setting"] == "planner-defaults"
