"""``uavplan evaluate`` and ``uavplan ahp``: output, JSON, exit codes, one-line errors."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import app, main
from missions.pathfile import dumps
from missions.scenarios import load_scenario
from planners.cost import cost_dict

runner = CliRunner()
MAP1_PATH = [[1, 1, 1], [200, 50, 400], [600, 100, 500], [900, 300, 600], [1000, 900, 600]]


def run_main(monkeypatch, capsys, *args: str) -> tuple[int, str]:
    """Run the console entry point in-process: (exit code, stderr)."""
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        main()
    return int(e.value.code or 0), capsys.readouterr().err


@pytest.fixture
def path_file(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(dumps({"scenario": "map1", "planner": "hand", "waypoints": MAP1_PATH}))
    return f


def test_evaluate_json_recomputes_cost(path_file):
    r = runner.invoke(app, ["evaluate", "map1", str(path_file), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    expect = cost_dict(load_scenario("map1"), np.array(MAP1_PATH, dtype=float))
    assert d["cost"] == pytest.approx(expect)
    assert d["metrics"]["collision_free"] is True and d["metrics"]["success"] is True
    assert d["metrics"]["length"] == pytest.approx(expect["f1"])
    r = runner.invoke(app, ["evaluate", "map1", str(path_file), "--json", "--waypoint-only"])
    paper = cost_dict(load_scenario("map1"), np.array(MAP1_PATH, dtype=float), dense=False)
    assert json.loads(r.output)["cost"] == pytest.approx(paper) and paper["f2"] != expect["f2"]


def test_evaluate_text_and_stored_mismatch(tmp_path):
    f = tmp_path / "q.json"
    f.write_text(dumps({"waypoints": [[1, 1, 1], [1000, 900, 600]], "cost": {"total": 5.0}}))
    r = runner.invoke(app, ["evaluate", "map1", str(f)])
    assert r.exit_code == 0
    assert "f2 inf" in r.output and "collision_free no" in r.output   # straight line hits a peak
    assert "stored cost differs" in r.output


def test_evaluate_strict_and_bad_inputs(tmp_path, path_file, monkeypatch, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"waypoints": [[0, 0, 1]]}')
    straight = tmp_path / "s.json"
    straight.write_text(dumps({"waypoints": [[1, 1, 1], [1000, 900, 600]]}))
    cases = [(("evaluate", "map1", str(straight), "--strict"), 1, "collides"),
             (("evaluate", "map1", str(bad)), 2, "waypoints"),
             (("evaluate", "nosuch", str(path_file)), 2, "nosuch"),
             (("evaluate", "map1", str(tmp_path / "missing.json")), 2, "missing.json"),
             (("ahp", "--matrix", "1,2;3,1"), 2, "reciprocal")]
    for args, code, word in cases:
        rc, err = run_main(monkeypatch, capsys, *args)
        lines = err.strip().splitlines()
        assert rc == code, (args, err)
        assert len(lines) == 1 and lines[0].startswith("error: ") and word in lines[0]
        assert "Traceback" not in err


def test_ahp_default_and_matrix():
    r = runner.invoke(app, ["ahp", "--json"])
    assert r.exit_code == 0
    d = json.loads(r.output)
    assert d["lambda_max"] == pytest.approx(3.032, abs=5e-4)
    assert d["cr"] == pytest.approx(0.028, abs=5e-4) and d["consistent"] is True
    np.testing.assert_allclose(d["weights"], [0.705, 0.211, 0.084], atol=5e-4)
    r = runner.invoke(app, ["ahp", "--matrix", "1,3;1/3,1"])
    assert r.exit_code == 0 and "0.750" in r.output and "0.250" in r.output
    assert "CR" in runner.invoke(app, ["ahp"]).output


def test_absurd_numbers_give_inf_not_numpy_warnings(tmp_path):
    """A waypoint at 1e200 m: the cost is inf and the answer stays clean (numpy's overflow
    warnings are silenced in the programs); that the path leaves the bounds is said."""
    import subprocess

    f = tmp_path / "huge.json"
    f.write_text(dumps({"scenario": "env1", "waypoints": [[8, 12, 10], [1e200, 1e200, 15], [185, 125, 15]]}))
    r = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                        "evaluate", "env1", str(f)], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert "total inf" in r.stdout and "leaves the scenario's bounds" in r.stdout
