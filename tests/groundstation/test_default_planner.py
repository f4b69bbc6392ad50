"""The default planner: one choice (``pipeline.planning.default_planner``) for the CLI, the
app and the demo; AHAPSO on terrain (issue 24's study: 100 % success
on map1, map2 and spso at equal evaluations), FPAPF on obstacle scenarios."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from groundstation.cli.app import app
from groundstation.demo import DEFAULT_CASES
from groundstation.pipeline import planning
from missions.scenarios import load_scenario


def test_terrain_default_is_ahapso_obstacles_fpapf():
    for name in ("map1", "map2", "spso"):
        assert planning.default_planner(load_scenario(name)) == "ahapso" == planning.TERRAIN_DEFAULT
    assert planning.default_planner(load_scenario("env3")) == "fpapf" == planning.OBSTACLE_DEFAULT


def test_cli_plan_without_planner_uses_the_scenarios_default():
    for scenario, want, budget in (("map1", "ahapso", ["--pop", "10", "--iters", "5"]), ("env1", "fpapf", [])):
        r = CliRunner().invoke(app, ["plan", scenario, "--seed", "0", *budget, "--json"])
        assert r.exit_code in (0, 1), r.output
        assert json.loads(r.stdout)["planner"] == want


def test_demo_cases_take_the_default():
    assert all(c.planner is None for c in DEFAULT_CASES)
