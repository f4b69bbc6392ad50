"""Numerical hostility: NaN/inf/huge coordinates, zero-length legs, duplicate waypoints,
start == goal, obstacles over the start or goal, empty scenarios, one-waypoint paths.

Planners answer with a status (never an exception for a well-formed scenario, never NaN
in the result); cost and metrics give numbers or +inf, never NaN; the verifier and the
exporter either answer or raise a clear ValueError; files written never hold NaN.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401
from groundstation.cli.app import app
from missions import formats, pathfile
from missions.convert import path_to_mission
from missions.items import wire_problem
from missions.scenarios import load_scenario
from planners import plan, planner_names
from planners.cost import cost_dict
from planners.metrics import path_metrics
from planners.obstacle_planners import OMPLParams
from planners.obstacle_planners.gwoapf import GWOAPFParams
from planners.result import PlanResult
from planners.scenario import Bounds, Cylinder, Home, Scenario
from planners.terrain import Peak, PeakTerrain
from planners.terrain_planner import TerrainPlannerParams

runner = CliRunner()
HOME = Home(lat=47.397742, lon=8.545594, alt=488.0)


def quick(name: str, kind: str):
    if kind == "terrain":
        return TerrainPlannerParams(pop_size=8, max_iter=3, n_waypoints=3)  # pagmo: pop >= 7
    if name in ("rrt", "rrtstar", "informed-rrtstar", "bitstar") or name.endswith("-clearance"):
        return OMPLParams(time_limit_s=5.0, max_checks=60)
    if name == "gwoapf":
        return GWOAPFParams(pop_size=4, max_iter=2)
    return None


def field(**kw) -> Scenario:
    base = dict(name="hostile", kind="obstacles",
                bounds=Bounds(x=(0.0, 100.0), y=(0.0, 100.0), z=(0.0, 50.0)),
                start=(5.0, 5.0, 10.0), goal=(95.0, 95.0, 10.0), home=HOME,
                obstacles=(Cylinder(center=(50.0, 50.0), radius=8.0, height=40.0),))
    base.update(kw)
    return Scenario(**base)


def hills(**kw) -> Scenario:
    base = dict(name="hills", kind="terrain",
                bounds=Bounds(x=(0.0, 200.0), y=(0.0, 200.0), z=(0.0, 200.0)),
                start=(5.0, 5.0, 20.0), goal=(195.0, 195.0, 30.0), home=HOME,
                terrain=PeakTerrain(peaks=(Peak(center=(100.0, 100.0), height=80.0, spread=(30.0, 30.0)),)))
    base.update(kw)
    return Scenario(**base)


HOSTILE = {
    "start==goal": lambda mk: mk(goal=mk().start),
    "obstacle-on-start": lambda mk: mk(obstacles=(Cylinder(center=mk().start[:2], radius=6.0, height=45.0),)),
    "obstacle-on-goal": lambda mk: mk(obstacles=(Cylinder(center=mk().goal[:2], radius=6.0, height=45.0),)),
    "empty": lambda mk: mk(obstacles=(), terrain=None, radars=()),
    "start-on-bounds-corner": lambda mk: mk(start=(0.0, 0.0, 0.0 if mk().terrain is None else 20.0)),
}


def assert_no_nan(obj, where: str = "result") -> None:
    if isinstance(obj, float):
        assert not math.isnan(obj), where
    elif isinstance(obj, np.ndarray) and obj.dtype.kind == "f":
        assert not np.isnan(obj).any(), where
    elif isinstance(obj, dict):
        for k, v in obj.items():
            assert_no_nan(v, f"{where}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            assert_no_nan(v, f"{where}[{i}]")


def check_result(r: PlanResult) -> None:
    assert r.status in ("exact", "approximate", "failed")
    p = np.asarray(r.path, dtype=float)
    assert p.ndim == 2 and p.shape[1] == 3 and p.shape[0] >= 2, p.shape
    assert np.isfinite(p).all(), "planner returned non-finite waypoints"
    assert_no_nan(r.cost, "cost")
    assert_no_nan(r.metrics, "metrics")
    if r.status != "exact":
        assert r.reason, "a non-exact status needs a reason"
    # the path document (what `plan --out` writes) holds no NaN token
    text = pathfile.dumps(pathfile.path_document(r, scenario="hostile", seed=0))
    json.loads(text, parse_constant=lambda t: pytest.fail(f"{t} in the path file"))


OBSTACLE_PLANNERS = [n for n in planner_names("obstacles") if n not in planner_names("terrain")]


@pytest.mark.parametrize("case", list(HOSTILE))
@pytest.mark.parametrize("name", OBSTACLE_PLANNERS)
def test_obstacle_planners_answer_hostile_scenarios_with_a_status(name, case):
    sc = HOSTILE[case](field)
    r = plan(sc, name, params=quick(name, "obstacles"), rng=np.random.default_rng(0))
    check_result(r)
    if case.startswith("obstacle-on"):
        assert r.status != "exact", "a path from/into an obstacle cannot be exact"


@pytest.mark.parametrize("case", list(HOSTILE))
@pytest.mark.parametrize("name", planner_names("terrain"))
def test_terrain_planners_answer_hostile_scenarios_with_a_status(name, case):
    sc = HOSTILE[case](hills)
    r = plan(sc, name, params=quick(name, "terrain"), rng=np.random.default_rng(0))
    check_result(r)


# ----------------------------------------------------------------------------- cost and metrics
DEGENERATE = {
    "zero-length-legs": [[5, 5, 10], [5, 5, 10], [5, 5, 10], [95, 95, 10]],
    "duplicate-interior": [[5, 5, 10], [30, 20, 10], [30, 20, 10], [95, 95, 10]],
    "all-same": [[5, 5, 10], [5, 5, 10]],
    "back-and-forth": [[5, 5, 10], [90, 5, 10], [5, 5, 10], [95, 95, 10]],
    "tiny-legs": [[5, 5, 10], [5 + 1e-12, 5, 10], [95, 95, 10]],
}


@pytest.mark.parametrize("case", list(DEGENERATE))
@pytest.mark.parametrize("mk", [field, hills, lambda: load_scenario("env4")], ids=["field", "hills", "env4"])
def test_cost_and_metrics_of_degenerate_paths_are_numbers(case, mk):
    sc = mk()
    p = np.array(DEGENERATE[case], dtype=float)
    p[:, 2] += sc.bounds.z[0] + (30 if sc.terrain is not None else 0)
    c = cost_dict(sc, p)
    m = path_metrics(sc, p)
    assert_no_nan(c, "cost")
    assert_no_nan(m, "metrics")
    assert all(v >= 0 for v in c.values())


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e300])
def test_cost_of_non_finite_or_huge_coordinates_is_inf_or_an_error(bad):
    sc = field()
    p = np.array([[5, 5, 10], [50, bad, 10], [95, 95, 10]], dtype=float)
    try:
        c = cost_dict(sc, p)
    except ValueError as e:
        assert str(e) and "\n" not in str(e)
        return
    assert_no_nan(c, "cost")
    assert c["total"] == math.inf or c["total"] > 1e6


def test_single_waypoint_path_is_a_clear_error():
    sc = field()
    for fn in (lambda p: cost_dict(sc, p), lambda p: path_metrics(sc, p),
               lambda p: path_to_mission(sc, p)):
        with pytest.raises(ValueError) as ei:
            fn(np.array([[5.0, 5.0, 10.0]]))
        assert "\n" not in str(ei.value)


# ----------------------------------------------------------------------------- verifier
@pytest.mark.parametrize("case", ["zero-length-legs", "duplicate-interior", "back-and-forth"])
def test_verifier_flies_degenerate_paths_or_says_why(case):
    from sitl.verify import verify

    sc = field()
    p = np.array(DEGENERATE[case], dtype=float)
    try:
        rep = verify(sc, p, controllers=("lqr",), rng=np.random.default_rng(0))
    except ValueError as e:
        assert str(e) and "\n" not in str(e)
        return
    assert_no_nan(rep.to_dict(), "verify report")


def test_verifier_refuses_single_and_non_finite_paths_clearly():
    from sitl.verify import verify

    sc = field()
    for p in (np.array([[5.0, 5.0, 10.0]]), np.array([[5, 5, 10], [np.nan, 5, 10], [95, 95, 10]])):
        with pytest.raises(ValueError) as ei:
            verify(sc, p, controllers=("lqr",), rng=np.random.default_rng(0))
        assert "\n" not in str(ei.value)


# ----------------------------------------------------------------------------- exporter
@pytest.mark.parametrize("case", list(DEGENERATE))
@pytest.mark.parametrize("fmt", ["wpl", "plan", "kml"])
def test_exporter_output_of_degenerate_paths_has_no_nan_coordinates(case, fmt):
    sc = load_scenario("env1")
    p = np.array(DEGENERATE[case], dtype=float)
    m = path_to_mission(sc, p)
    for it in m.items:
        assert wire_problem(it) is None
        assert math.isfinite(it.x) and math.isfinite(it.y) and math.isfinite(it.z)
    text = formats.dumps(m, fmt, scenario=sc)
    if fmt == "plan":
        doc = json.loads(text)
        for item in doc["mission"]["items"]:
            assert None not in item["params"][4:] or item["command"] in (20, 178), item
    elif fmt == "wpl":
        for row in text.splitlines()[1:]:
            assert "nan" not in row.split("\t")[8:11], row
    else:
        assert "nan" not in text.lower()


@pytest.mark.parametrize("coords", [[[0, 0, 10], [1e9, 0, 10]], [[0, 0, 10], [0, 0, 1e39]],
                                    [[0, 0, 10], [0, -1e8, 10]]])
def test_export_of_huge_coordinates_is_exit_2_and_no_file(tmp_path, coords):
    f = tmp_path / "p.json"
    f.write_text(pathfile.dumps({"scenario": "env1", "waypoints": coords}))
    for ext in ("plan", "waypoints", "kml"):
        out = tmp_path / f"m.{ext}"
        r = runner.invoke(app, ["export", str(f), "--out", str(out)])
        assert r.exit_code in (0, 2), r.output
        if r.exit_code == 2:
            err = r.stderr.strip()
            assert err.startswith("error: ") and "\n" not in err, err
            assert not out.exists()
        else:
            assert "nan" not in out.read_text().lower() or ext == "waypoints"


def test_plan_result_with_nan_cost_is_written_as_null_never_nan():
    r = PlanResult(planner="x", path=np.array([[0.0, 0, 1], [1, 1, 1]]), status="failed",
                   reason="test", cost={"total": math.nan, "f1": math.inf},
                   metrics={"length": math.nan})
    text = pathfile.dumps(pathfile.path_document(r, scenario="s", seed=None))
    assert "NaN" not in text and "Infinity" not in text
    back = pathfile.loads(text)
    assert not any(isinstance(v, float) and math.isnan(v) for v in back.cost.values())


def test_scenario_objects_with_nan_do_not_reach_planners_silently():
    sc = field(start=(math.nan, 5.0, 10.0))
    try:
        r = plan(sc, "fpapf", rng=np.random.default_rng(0))
    except ValueError as e:
        assert "\n" not in str(e)
        return
    check_result(r)
    assert r.status == "failed"


def test_huge_scenario_bounds_give_numbers():
    sc = field(bounds=Bounds(x=(0.0, 1e7), y=(0.0, 1e7), z=(0.0, 1e4)),
               goal=(9.9e6, 9.9e6, 100.0))
    r = plan(sc, "fpapf", rng=np.random.default_rng(0))
    check_result(r)


def test_moving_obstacle_scenario_with_start_equal_goal():
    sc = load_scenario("env4")
    sc = replace(sc, goal=sc.start)
    r = plan(sc, "fpapf", rng=np.random.default_rng(0))
    check_result(r)
