"""``uavplan plan SCENARIO --fleet``, ``uavplan verify FLEETPLAN`` and the fleet gate."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import UserError, app
from groundstation.pipeline import fleet as fl

sys.path.insert(0, str(Path(__file__).parent))
from _fleet import FIELD  # noqa: E402

runner = CliRunner()

CROSS = """strategy = "delay"
[[vehicle]]
name = "east"
start = [10, 100, 10]
goal = [190, 100, 10]
[[vehicle]]
name = "north"
start = [100, 10, 10]
goal = [100, 190, 10]
"""


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    d = tmp_path_factory.mktemp("fleet")
    (d / "field.toml").write_text(FIELD)
    (d / "cross.toml").write_text(CROSS)
    out = d / "plan.json"
    r = runner.invoke(app, ["plan", str(d / "field.toml"), "--fleet", str(d / "cross.toml"), "--seed", "2",
                            "--out", str(out)])
    assert r.exit_code == 0, r.output
    return d, out


def test_plan_records_each_paths_timing(planned):
    _, out = planned
    doc = json.loads(out.read_text())
    assert doc["kind"] == "uavplan-fleet-plan"
    east, north = doc["vehicles"]
    assert east["delay_s"] == 0 and north["delay_s"] > 0  # the second waits for the first
    for v in (east, north):
        assert v["flight_time_s"] > 30 and len(v["waypoint_times_s"]) >= 3
        assert v["waypoint_times_s"] == sorted(v["waypoint_times_s"])
    assert doc["planned_min_separation_m"] >= doc["min_separation_m"]


def test_verify_flies_the_fleet_together(planned):
    _, out = planned
    r = runner.invoke(app, ["verify", str(out), "--seed", "1", "--dt", "0.05", "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["ok"] and rep["first_conflict"] is None
    assert rep["least_separation_m"] >= rep["min_separation_m"]
    assert [v["executable"] for v in rep["vehicles"]] == [True, True]


def _collide(planned):
    d, out = planned
    doc = json.loads(out.read_text())
    doc["vehicles"][1]["launch_s"] = doc["vehicles"][0]["launch_s"]  # the delay edited away
    bad = d / "edited.json"
    bad.write_text(json.dumps(doc))
    return bad


def test_edited_timing_is_refused_by_verify(planned):
    r = runner.invoke(app, ["verify", str(_collide(planned)), "--seed", "1", "--dt", "0.05"])
    assert r.exit_code == 1, r.output
    assert "first conflict: vehicles east and north come within" in r.output
    assert "refused: vehicles east and north come within" in str(r.exception)


def test_edited_timing_is_refused_by_the_gate(planned):
    _, out = planned
    good = fl.check_fleet(fl.open_fleet_plan(out), rng=np.random.default_rng(0), controllers=("lqr",))
    assert fl.fleet_gate(good).ok, fl.fleet_gate(good).reasons
    bad = fl.check_fleet(fl.open_fleet_plan(_collide(planned)), rng=np.random.default_rng(0), controllers=("lqr",))
    v = fl.fleet_gate(bad, force=True)
    assert not v.ok and not v.allowed  # a conflict is final: no override lifts it
    assert v.refusal().startswith("refused to upload: vehicles east and north come within")


def test_edited_waypoint_times_are_refused(planned):
    d, out = planned
    doc = json.loads(out.read_text())
    doc["vehicles"][0]["waypoint_times_s"][2] += 5.0
    bad = d / "times.json"
    bad.write_text(json.dumps(doc))
    check = fl.check_fleet(fl.open_fleet_plan(bad), rng=np.random.default_rng(0), alone=False)
    assert "vehicle east: the recorded timing is not its path's" in fl.fleet_gate(check).reason


def test_bad_fleet_file_is_one_line(tmp_path):
    (tmp_path / "f.toml").write_text("[[vehicle]]\nstart = [1, 2]\ngoal = [3, 4, 5]\n")
    r = runner.invoke(app, ["plan", "env1", "--fleet", str(tmp_path / "f.toml")])
    assert isinstance(r.exception, UserError)  # main() prints it as one line, exit 2
    assert str(r.exception) == f"{tmp_path / 'f.toml'}: vehicle[0].start: expected a list of 3 numbers, got [1, 2]"


def _in_scenario(fleet_toml: str) -> str:
    """CROSS as the ``fleet`` table of FIELD (same schema, keys under ``fleet.``)."""
    body = fleet_toml.replace("[[vehicle]]", "[[fleet.vehicle]]")
    return FIELD + "\n[fleet]\n" + body


def test_a_fleet_table_in_the_scenario_plans_as_the_fleet_file(planned, tmp_path):
    d, out = planned
    (tmp_path / "field.toml").write_text(_in_scenario(CROSS))
    sc = tmp_path / "field.toml"
    r = runner.invoke(app, ["plan", str(sc), "--fleet", str(sc), "--seed", "2", "--out", str(tmp_path / "p.json")])
    assert r.exit_code == 0, r.output
    mine, theirs = (json.loads(p.read_text()) for p in (tmp_path / "p.json", out))
    assert mine["strategy"] == "delay"  # the table's own setting
    assert [(v["name"], v["delay_s"], v["waypoints"]) for v in mine["vehicles"]] == \
        [(v["name"], v["delay_s"], v["waypoints"]) for v in theirs["vehicles"]]
    # the scenario with its fleet table is still a scenario for everything else
    r = runner.invoke(app, ["scenario", "check", str(sc)])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("goal = [100, 190, 10]", "goal = [100, 190]"),
     "fleet.vehicle[1].goal: expected a list of 3 numbers, got [100, 190]"),
    (lambda t: t.replace('strategy = "delay"', 'strategy = "fast"'),
     "fleet.strategy: expected one of layers, delay, earliest, got 'fast'"),
    (lambda t: t.replace('name = "north"', 'name = "east"'), "fleet.vehicle[1].name: 'east' is also fleet.vehicle[0]'s"),
    (lambda t: t.replace("[fleet]\n", "[fleet]\nscenario = \"map1\"\n"), "fleet.scenario: unknown key"),
    (lambda t: t.replace("[[fleet.vehicle]]", "[[fleet.vehicles]]"), "fleet.vehicles: unknown key"),
])
def test_a_bad_fleet_table_is_one_line_in_scenario_and_plan(tmp_path, edit, message):
    sc = tmp_path / "field.toml"
    sc.write_text(edit(_in_scenario(CROSS)))
    for args in (["scenario", "check", str(sc)], ["plan", str(sc), "--fleet", str(sc)]):
        r = runner.invoke(app, args)
        if isinstance(r.exception, UserError):  # main() prints it as one line, exit 2
            text = str(r.exception)
        else:  # the command printed it itself
            assert r.exit_code == 2, (args, r.output)
            assert r.output.startswith("error: ") and r.output.count("\n") == 1, (args, r.output)
            text = r.output[len("error: "):].rstrip("\n")
        assert "\n" not in text and text.startswith(f"{sc}: {message}"), (args, text)


def test_a_scenario_without_a_fleet_table_is_no_fleet(tmp_path):
    (tmp_path / "field.toml").write_text(FIELD)
    r = runner.invoke(app, ["plan", "env1", "--fleet", str(tmp_path / "field.toml")])
    assert isinstance(r.exception, UserError)
    assert str(r.exception) == (f"{tmp_path / 'field.toml'}: fleet: missing: this is a scenario file without a "
                                "fleet table ([fleet] with [[fleet.vehicle]] entries)")
