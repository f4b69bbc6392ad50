"""``uavplan plan`` and ``uavplan bench terrain`` (issue 5): outputs, exit codes, files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401  (registers the commands)
from groundstation.cli.app import JobFailed, UserError, app
from missions import pathfile
from missions.scenarios import load_scenario
from planners.geometry import path_collision_free

runner = CliRunner()
FAST = ["--pop", "20", "--iters", "30"]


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


CRATER = """
name = "crater"
kind = "terrain"
description = "goal in a crater whose rim is above the altitude band"
bounds = { x = [0, 1000], y = [0, 1000], z = [0, 1200] }
start = [50, 50, 100]
goal = [500, 500, 100]
home = { lat = 47.397742, lon = 8.545594, alt = 488.0 }
altitude = { min = 0, max = 500 }

[terrain]
peaks = [
%s
]
"""


def crater_toml(tmp_path):
    ang = 2 * np.pi * np.arange(16) / 16
    peaks = ",\n".join(f"  {{ center = [{500 + 200 * np.cos(a):.3f}, {500 + 200 * np.sin(a):.3f}], "
                       f"height = 800, spread = [60, 60] }}" for a in ang)
    f = tmp_path / "crater.toml"
    f.write_text(CRATER % peaks)
    return f


def test_plan_json_out_plot(tmp_path):
    out, png = tmp_path / "p.json", tmp_path / "p.png"
    code, text = invoke(["plan", "map1", "--planner", "ahapso", "--seed", "1", *FAST,
                         "--out", str(out), "--plot", str(png), "--json"])
    assert code == 0, text
    d = json.loads(text)
    assert d["status"] == "exact" and d["planner"] == "ahapso" and d["scenario"] == "map1"
    assert set(d["cost"]) >= {"f1", "f2", "f3", "f4", "f5", "total"}
    assert d["metrics"]["collision_free"] is True
    doc = pathfile.loads(out.read_text())
    np.testing.assert_allclose(np.asarray(doc.waypoints), np.asarray(d["path"]))
    sc = load_scenario("map1")
    assert path_collision_free(sc, np.asarray(doc.waypoints))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_summary_text_and_same_seed_same_path(tmp_path):
    code, text = invoke(["plan", "map2", "--planner", "pso", "--seed", "3", *FAST])
    assert code in (0, 1)
    assert f"pso on map2: {'exact' if code == 0 else 'failed'}" in text
    assert "length" in text and "min clearance" in text and "total=" in text
    paths = []
    for name in ("a.json", "b.json"):
        code, _ = invoke(["plan", "map2", "--planner", "gwo", "--seed", "5", *FAST, "--out",
                          str(tmp_path / name)])
        assert code in (0, 1)
        paths.append(np.asarray(pathfile.loads((tmp_path / name).read_text()).waypoints))
    np.testing.assert_array_equal(*paths)


def test_waypoints_option_sets_the_path_size():
    code, text = invoke(["plan", "map1", "--seed", "0", *FAST, "--waypoints", "6", "--json"])
    assert code in (0, 1)
    assert len(json.loads(text)["path"]) == 8


def test_enclosed_goal_exit_1_one_line(tmp_path):
    f = crater_toml(tmp_path)
    out = tmp_path / "fail.json"
    p = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                        "plan", str(f), "--planner", "ahapso", "--seed", "0", *FAST, "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert "failed" in p.stdout
    lines = p.stderr.strip().splitlines()
    assert lines[0].startswith("planning: ahapso on ")  # the start line, then one error line
    err = lines[1:]
    assert len(err) == 1 and err[0].startswith("error: ") and "Traceback" not in p.stderr
    assert pathfile.loads(out.read_text()).status == "failed"  # the attempt is still written


def test_bad_input_exit_2():
    assert invoke(["plan", "map1", "--planner", "nosuch"])[0] == 2
    assert invoke(["plan", "no_such_map.toml"])[0] == 2
    assert invoke(["plan", "map1", "--encoding", "polar"])[0] == 2
    assert invoke(["plan", "map1", "--pop", "1"])[0] == 2
    code, msg = invoke(["plan", "env1", "--planner", "fpapf", "--waypoints", "5"])
    assert code == 2 and "n_waypoints" in msg
    assert invoke(["bench", "terrain", "--planners", "ahapso,nosuch", "--runs", "1"])[0] == 2


def test_plan_is_generic_over_registered_planners():
    from planners import planner_names

    obstacle = [n for n in planner_names("obstacles") if n not in planner_names("terrain")]
    assert obstacle, "the obstacle planners should be registered"
    code, text = invoke(["plan", "env1", "--planner", obstacle[0], "--seed", "0", "--json"])
    assert code in (0, 1)
    assert json.loads(text)["planner"] == obstacle[0]


def test_ctrl_c_while_the_cli_imports_is_one_line_too():
    code = ("import sys\n"
            "class Stop:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'groundstation.cli.app':\n"
            "            raise KeyboardInterrupt\n"
            "sys.meta_path.insert(0, Stop())\n"
            "from groundstation.console import main\n"
            "main()\n")
    r = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130 and r.stderr == "interrupted\n", r.stderr


def test_a_run_without_seed_draws_one_prints_and_records_it(tmp_path):
    """Every result can be repeated: without --seed the drawn seed is shown and kept."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    code, out = invoke(["plan", "map1", "--iters", "5", "--pop", "10", "--out", str(a)])
    assert code == 0, out
    seed = pathfile.loads(a.read_text()).seed
    assert isinstance(seed, int) and seed >= 0 and f"seed {seed}" in out
    code, out = invoke(["plan", "map1", "--iters", "5", "--pop", "10", "--seed", str(seed), "--out", str(b)])
    assert code == 0, out
    assert np.array_equal(pathfile.loads(a.read_text()).waypoints, pathfile.loads(b.read_text()).waypoints)
    code, out = invoke(["plan", "map1", "--iters", "5", "--pop", "10", "--json"])
    assert code == 0 and isinstance(json.loads(out)["seed"], int)
