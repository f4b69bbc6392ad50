"""``uavplan export`` / ``uavplan import``: files, JSON, exit codes, atomic writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
import groundstation.fileio
from groundstation.cli.app import app
from missions import kml, qgcplan, wpl
from missions.convert import mission_to_path
from missions.pathfile import dumps, loads
from missions.scenarios import load_scenario
from planners.geometry import path_collision_free

runner = CliRunner()


def dense_env1_path() -> np.ndarray:
    coarse = np.array([(8.0, 12.0, 10.0), (40.0, 15.0, 12.0), (60.0, 65.0, 15.0),
                       (90.0, 62.0, 25.0), (120.0, 100.0, 25.0), (140.0, 125.0, 15.0),
                       (185.0, 125.0, 15.0)])
    seg = np.linalg.norm(np.diff(coarse, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    u = np.linspace(0, s[-1], 300)
    return np.column_stack([np.interp(u, s, coarse[:, k]) for k in range(3)])


@pytest.fixture
def path_file(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(dumps({"scenario": "env1", "planner": "hand",
                        "waypoints": dense_env1_path().tolist()}))
    return f


@pytest.mark.parametrize("fmt,ext", [("wpl", "waypoints"), ("plan", "plan"), ("kml", "kml")])
def test_export_every_format(path_file, tmp_path, fmt, ext):
    out = tmp_path / f"m.{ext}"
    r = runner.invoke(app, ["export", str(path_file), "--format", fmt, "--out", str(out),
                            "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["format"] == fmt and d["items"] == 300 + 2 and d["out"] == str(out)
    text = out.read_text()
    s = load_scenario("env1")
    if fmt == "wpl":
        m = wpl.loads(text)
        assert d["fence_items"] == 0
    elif fmt == "plan":
        m = qgcplan.loads(text)
        assert len(m.fence) == d["fence_items"] > 0
    else:
        assert len(kml.loads(text)) == 301       # 300 waypoints + landing
        return
    np.testing.assert_allclose(mission_to_path(s, m), dense_env1_path(), atol=0.01)


def test_export_simplify_reports_before_after(path_file, tmp_path):
    out = tmp_path / "m.plan"
    r = runner.invoke(app, ["export", str(path_file), "--out", str(out), "--simplify", "1",
                            "--end", "rtl", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    simp = d["simplify"]
    assert simp["waypoints_before"] == 300 and simp["waypoints_after"] < 30
    assert d["items_before"] == 302 and d["items"] == simp["waypoints_after"] + 2
    m = qgcplan.loads(out.read_text())
    assert m.items[-1].command == 20
    s = load_scenario("env1")
    assert path_collision_free(s, mission_to_path(s, m))
    r = runner.invoke(app, ["export", str(path_file), "--out", str(out), "--simplify", "1"])
    assert r.exit_code == 0 and "300 -> " in r.stdout and "items" in r.stdout


def test_import_json_and_path_file(path_file, tmp_path):
    out = tmp_path / "m.waypoints"
    assert runner.invoke(app, ["export", str(path_file), "--out", str(out)]).exit_code == 0
    r = runner.invoke(app, ["import", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["format"] == "wpl" and len(d["items"]) == 302 and d["path"] is None
    assert d["items"][0]["name"] == "NAV_TAKEOFF"
    back = tmp_path / "back.json"
    r = runner.invoke(app, ["import", str(out), "--scenario", "env1", "--out", str(back),
                            "--json"])
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(np.array(json.loads(r.stdout)["path"]), dense_env1_path(),
                               atol=0.01)
    doc = loads(back.read_text())
    assert doc.scenario == "env1"
    np.testing.assert_allclose(doc.waypoints, dense_env1_path(), atol=0.01)


def test_import_kml_gives_its_line_as_the_path(path_file, tmp_path):
    """KML has no MAVLink items: its line (takeoff, waypoints, landing) becomes the path."""
    out = tmp_path / "m.kml"
    assert runner.invoke(app, ["export", str(path_file), "--out", str(out)]).exit_code == 0
    back = tmp_path / "back.json"
    r = runner.invoke(app, ["import", str(out), "--scenario", "env1", "--out", str(back), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["format"] == "kml" and d["items"] == [] and len(d["line"]) == len(d["path"])
    path = loads(back.read_text()).waypoints
    want = dense_env1_path()
    # the waypoints are there, in order, between the takeoff point and the landing point
    np.testing.assert_allclose(path[1:1 + len(want) - 1], want[1:], atol=0.01)
    r = runner.invoke(app, ["import", str(out)])
    assert r.exit_code == 0 and "no mission items" in r.stdout
    bad = tmp_path / "bad.kml"
    bad.write_text('<kml xmlns="http://www.opengis.net/kml/2.2"><Document/></kml>')
    r = runner.invoke(app, ["import", str(bad)])
    assert r.exit_code == 2 and "no LineString" in r.output


def test_import_detects_format_from_content(path_file, tmp_path):
    out = tmp_path / "m.plan"
    runner.invoke(app, ["export", str(path_file), "--out", str(out)])
    odd = tmp_path / "mission.bin"
    odd.write_text(out.read_text())
    r = runner.invoke(app, ["import", str(odd)])
    assert r.exit_code == 0, r.output
    assert "(plan)" in r.stdout


def _one_line_error(r, *fragments):
    assert r.exit_code == 2, r.output
    err = r.stderr.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    assert "Traceback" not in r.output
    for f in fragments:
        assert f in err, err


WPL_HOME = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t500\t1\n"


@pytest.mark.parametrize("name,text,fragments", [
    ("a.waypoints", "QGC WPL 120\n", ["line 1"]),
    ("a.waypoints", WPL_HOME + "1\t0\t6\t16\t0\t0\t0\t0\t47.1\t8.1\t30\n", ["line 3", "12"]),
    ("a.waypoints", WPL_HOME + "1\t0\t6\t16\t0\t0\t0\t0\t47.1\tabc\t30\t1\n",
     ["line 3, column 10 (LON)"]),
    ("a.plan", '{"fileType": "Plan",\n "version": 1,\n "mission": {"version": 2,,}}',
     ["line 3, column"]),
    ("a.plan", json.dumps({"fileType": "Plan", "version": 1, "mission": {
        "version": 2, "plannedHomePosition": [47, 8, 500],
        "items": [{"type": "SimpleItem", "command": 16, "frame": 6, "autoContinue": True,
                   "params": [0, 0, 0, 0, 47, 8]}]}}), ["mission.items[0].params"]),
    ("a.plan", json.dumps({"fileType": "Plan", "version": 1}), ["mission: missing"]),
    ("a.kml", "<kml/>", ["no LineString"]),
    ("a.bin", "hello", ["cannot tell the format"]),
])
def test_import_malformed_exit_2_naming_line_or_field(tmp_path, name, text, fragments):
    f = tmp_path / name
    f.write_text(text)
    _one_line_error(runner.invoke(app, ["import", str(f)]), str(f), *fragments)


def test_import_missing_file(tmp_path):
    _one_line_error(runner.invoke(app, ["import", str(tmp_path / "nope.plan")]), "cannot read")


@pytest.mark.parametrize("doc,fragments", [
    ('{"scenario": "env1", "waypoints": [[0, 0, 1]]}', ["waypoints"]),
    ('{"scenario": "env1", "waypoints": [[0, 0, 1], [1, 2, "x"]]}', ["waypoints[1][2]"]),
    ('{"scenario": "env1", "waypoints": [[0, 0, 1], [1, 2, 3]],\n "typo": 1}', ["typo"]),
    ('{"waypoints": [[0, 0, 1], [1, 2, 3]]}', ["--scenario"]),
    ('{"scenario": "nowhere", "waypoints": [[0, 0, 1], [1, 2, 3]]}', ["nowhere"]),
    ('{"scenario": "env1", "waypoints": [[0, 0, 1], [1, 2, 3]', ["p.json"]),
])
def test_export_bad_path_file(tmp_path, doc, fragments):
    f = tmp_path / "p.json"
    f.write_text(doc)
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path / "m.plan")])
    _one_line_error(r, *fragments)
    assert not (tmp_path / "m.plan").exists()


@pytest.mark.parametrize("args,fragments", [
    (["--out", "m.xyz"], ["m.xyz", "--format"]),
    (["--out", "m.waypoints", "--fence"], ["--fence"]),
    (["--out", "m.waypoints", "--rally"], ["--rally"]),
    (["--out", "m.plan", "--simplify", "-1"], ["--simplify"]),
    (["--out", "m.plan", "--speed", "-3"], ["speed_mps"]),
    (["--out", "m.plan", "--scenario", "map9"], ["map9"]),
])
def test_export_bad_options(path_file, tmp_path, args, fragments):
    args = [a if not a.startswith("m.") else str(tmp_path / a) for a in args]
    _one_line_error(runner.invoke(app, ["export", str(path_file), *args]), *fragments)


def test_export_warns_about_a_colliding_path(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(dumps({"scenario": "env1", "waypoints": [[60, 50, 10], [80, 50, 10]]}))
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path / "m.plan")])
    assert r.exit_code == 0
    assert "warning: the path collides on leg 0" in r.stderr


def test_unwritable_directory_gives_exit_2_and_no_file(path_file, tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    os.chmod(d, 0o500)
    try:
        if os.access(d, os.W_OK):
            pytest.skip("running as a user who can write to read-only directories")
        r = runner.invoke(app, ["export", str(path_file), "--out", str(d / "m.plan")])
        _one_line_error(r, "cannot write")
        assert list(d.iterdir()) == []
    finally:
        os.chmod(d, 0o700)


def test_failed_write_keeps_existing_file_and_leaves_no_partial(path_file, tmp_path,
                                                                monkeypatch):
    out = tmp_path / "m.plan"
    out.write_text("old content\n")

    def broken_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(groundstation.fileio.os, "fsync", broken_fsync)
    r = runner.invoke(app, ["export", str(path_file), "--out", str(out)])
    _one_line_error(r, "cannot write", "No space left")
    assert out.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.plan", "p.json"]


def test_main_entry_point_one_line_error(tmp_path):
    f = tmp_path / "x.waypoints"
    f.write_text("QGC WPL 110\n0\t1\n")
    r = subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                        "import", str(f)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().startswith("error: ") and "line 2" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("args,frames", [([], {6}), (["--no-int-frames"], {3}),
                                         (["--frame", "amsl"], {5}),
                                         (["--frame", "terrain", "--no-int-frames"], {10})])
def test_export_frames(path_file, tmp_path, args, frames):
    out = tmp_path / "m.waypoints"
    r = runner.invoke(app, ["export", str(path_file), "--out", str(out), *args])
    assert r.exit_code == 0, r.output
    m = wpl.loads(out.read_text())
    assert {it.frame for it in m.items if it.command in (16, 22, 21)} == frames
    np.testing.assert_allclose(mission_to_path(load_scenario("env1"), m), dense_env1_path(),
                               atol=0.01)


def test_export_warns_about_the_takeoff_climb(tmp_path):
    """The path's legs are clear, but climbing to its first waypoint is not."""
    s = load_scenario("env1")
    cyl = s.obstacles[0]
    top = cyl.height + 5
    f = tmp_path / "p.json"
    f.write_text(dumps({"scenario": "env1", "waypoints": [
        [cyl.center[0], cyl.center[1], top], [cyl.center[0] + 30, cyl.center[1] + 40, top]]}))
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path / "m.plan"), "--json"])
    assert r.exit_code == 0
    warnings = json.loads(r.stdout)["warnings"]
    assert sum("takeoff climb" in w for w in warnings) == 1 and len(warnings) == 2
    assert "does not reach the goal" in warnings[0]  # recomputed status of a partial path


def test_export_min_clearance(path_file, tmp_path):
    out = tmp_path / "m.plan"
    loose = json.loads(runner.invoke(app, ["export", str(path_file), "--out", str(out),
                                           "--simplify", "3", "--json"]).stdout)
    tight = json.loads(runner.invoke(app, ["export", str(path_file), "--out", str(out),
                                           "--simplify", "3", "--min-clearance", "6",
                                           "--json"]).stdout)
    assert tight["items"] > loose["items"]      # 6 m is more than some shortcuts keep
    r = runner.invoke(app, ["export", str(path_file), "--out", str(out), "--min-clearance", "2"])
    _one_line_error(r, "--simplify")


def test_export_warns_about_a_failed_plan(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(dumps({"scenario": "env1", "status": "failed", "reason": "stalled",
                        "waypoints": [[10, 190, 80], [190, 190, 80]]}))
    r = runner.invoke(app, ["export", str(f), "--out", str(tmp_path / "m.plan")])
    assert r.exit_code == 0
    # the status is recomputed against env1, not taken from the file
    assert "status on env1 is 'approximate' (does not reach the goal)" in r.stderr
    assert "stalled" not in r.stderr
