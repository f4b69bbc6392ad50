"""The headless demo end to end (reduced budget): every step runs, every file is valid."""

import json
import xml.etree.ElementTree as ET

import pytest

from groundstation.demo import DEFAULT_CASES, format_summary, run_demo
from groundstation.pipeline.planning import default_planner
from missions import pathfile, qgcplan, wpl
from missions.scenarios import load_scenario
from planners.geometry import path_collision_free


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    lines = []
    rep = run_demo(out, seed=1, budget={"pop": 20, "iters": 60}, speedup=60.0, log=lines.append)
    return out, rep, lines


def test_demo_all_steps_succeed(demo):
    out, rep, lines = demo
    assert rep.ok, rep.failures
    names = [f"{c.scenario}-{default_planner(load_scenario(c.scenario))}" for c in DEFAULT_CASES]
    assert sorted(rep.cases) == sorted(names)  # each case planned with its default planner
    for name in names:
        row = rep.cases[name]
        assert row["status"] == "exact"
        assert row["executable"] is True
        assert row["flight"] == "landed"
        assert row["upload_verified"] is True
        assert row["max_item"] >= row["mission_items"] - 2  # reached the last waypoints
    assert any(line.startswith("fly") for line in lines)
    text = format_summary(rep)
    assert "all steps succeeded" in text and names[0] in text


def test_demo_files_exist_and_are_valid(demo):
    out, rep, _ = demo
    for f in rep.files:
        if f.endswith(".rrd"):
            continue
        p = out / f.split("/")[-1]
        assert p.is_file() and p.stat().st_size > 0, f
    for case in DEFAULT_CASES:
        name = f"{case.scenario}-{default_planner(load_scenario(case.scenario))}"
        doc = pathfile.loads((out / f"{name}.json").read_text())
        assert path_collision_free(load_scenario(case.scenario), doc.waypoints)
        m1 = wpl.loads((out / f"{name}.waypoints").read_text())
        m2 = qgcplan.loads((out / f"{name}.plan").read_text())
        assert len(m1.items) == len(m2.items) == rep.cases[name]["mission_items"]
        assert json.loads((out / f"{name}.plan").read_text())["fileType"] == "Plan"
        ET.fromstring((out / f"{name}.kml").read_text())
        for png in (f"{name}-path.png", f"{name}-tracking.png"):
            assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_demo_recording_holds_the_whole_run(demo):
    from rerun.chunk import RrdReader

    out, rep, _ = demo
    rrd = out / "demo.rrd"
    assert str(rrd) in rep.files and rrd.stat().st_size > 0
    entities = {ch.entity_path.lstrip("/") for ch in RrdReader(rrd).stream().to_chunks()}
    for sc in ("map1", "env3"):
        assert any(e.startswith(f"{sc}/scene") for e in entities), sc
        assert any(e.startswith(f"{sc}/plan") for e in entities), sc
        assert any(e.startswith(f"{sc}/flight") for e in entities), sc
