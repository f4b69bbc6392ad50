"""Fuzz every parser: scenario TOML, path JSON, ``.waypoints``, ``.plan``, KML.

Inputs are random text and, more usefully, valid documents with a few random edits
(a value replaced by anything, a key deleted or added). Properties:

* only the documented error type, with a one-line message naming where (file, key,
  line/column or JSON field);
* whatever is accepted is sane: finite numbers, and a mission can be written back,
  read back to the same mission, and encoded as MISSION_ITEM_INT for the link.

``make test`` runs a few dozen examples per parser; the slow run (``make
experiments``) 1000 each.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Callable
from importlib import resources
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from missions import kml, pathfile, qgcplan, scenarios, wpl
from missions.mavlink import item_to_message
from missions.mission import Mission, MissionFileError
from missions.pathfile import PathFileError
from missions.scenarios import ScenarioError

FAST = settings(max_examples=100, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
SLOW = settings(max_examples=1000, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))


def fuzz(name: str, *strategies: Any, fast: int | None = None
         ) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Register ``test_<name>`` (FAST, or ``fast`` examples) and ``test_<name>_slow``
    (SLOW, marked slow)."""

    def deco(body: Callable[..., None]) -> Callable[..., None]:
        g = globals()
        quick = FAST if fast is None else settings(FAST, max_examples=fast)
        g[f"test_{name}"] = quick(given(*strategies)(body))
        g[f"test_{name}_slow"] = pytest.mark.slow(SLOW(given(*strategies)(body)))
        return body

    return deco


# ----------------------------------------------------------------------------- strategies
NUMBERS = (st.integers(-10**12, 10**12) | st.floats(allow_nan=True, allow_infinity=True)
           | st.sampled_from([0, -1, 1e308, -1e308, 1e-320, 2**31, 2**63, 90.0000001, 180.5]))
SCALARS = NUMBERS | st.booleans() | st.text(max_size=8)
TOML_VALUES = st.recursive(SCALARS, lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.text(max_size=6), c, max_size=3), max_leaves=8)
JSON_VALUES = st.recursive(SCALARS | st.none(), lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.text(max_size=6), c, max_size=3), max_leaves=8)


def _slots(doc: Any, out: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
    """Every (container, key) of a nested document."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((doc, k))
            _slots(v, out)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append((doc, i))
            _slots(v, out)
    return out


@st.composite
def mutated(draw: Any, base: Any, values: Any) -> Any:
    """``base`` with 1-3 random edits: replace a value, delete it, or add a key."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        slots = _slots(doc, [])
        if not slots:
            break
        parent, key = draw(st.sampled_from(slots))
        action = draw(st.sampled_from(("replace", "replace", "delete", "add")))
        if action == "replace":
            parent[key] = draw(values)
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(values)
        else:
            parent.insert(key, draw(values))
    return doc


def _bundled(name: str) -> dict[str, Any]:
    text = (resources.files("missions") / "data" / f"{name}.toml").read_text()
    return tomllib.loads(text)


GRID = {"name": "g", "kind": "terrain", "bounds": {"x": [0, 100], "y": [0, 100], "z": [0, 100]},
        "start": [10, 10, 50], "goal": [90, 90, 50],
        "home": {"lat": 47.0, "lon": 8.0, "alt": 400.0},
        "terrain": {"grid": {"x0": 0, "y0": 0, "dx": 50, "dy": 50,
                             "heights": [[0, 5, 10], [5, 10, 20], [0, 0, 30]]}},
        "altitude": {"min": 5, "max": 90, "above_ground": True}}
SCENARIO_BASES = [_bundled(n) for n in ("map1", "env1", "env4")] + [GRID]


# ----------------------------------------------------------------------------- checks
def one_line(msg: str) -> None:
    assert msg and "\n" not in msg and "Traceback" not in msg, msg


def check_scenario_text(text: str) -> None:
    try:
        sc = scenarios.loads(text, source="fuzz.toml")
    except ScenarioError as e:
        one_line(str(e))
        assert str(e).startswith("fuzz.toml: "), str(e)
        return
    pts = np.array([sc.start, sc.goal], dtype=float)
    assert np.isfinite(pts).all()
    assert bool(np.all(sc.bounds.contains(pts)))
    assert np.isfinite(sc.terrain_height(pts[:, 0], pts[:, 1])).all()
    # what is accepted writes back to the same scenario
    again = scenarios.loads(scenarios.dumps(sc), source="again.toml")
    assert scenarios.scenario_to_dict(again) == scenarios.scenario_to_dict(sc)


_MAV = mavlink.MAVLink(None, 255, 190)


def check_mission(m: Mission) -> None:
    """An accepted mission is finite where it must be, round-trips and can be sent."""
    assert all(math.isfinite(v) for v in m.home)
    for it in m.items + m.fence + m.rally:
        assert math.isfinite(it.x) and math.isfinite(it.y) and not math.isinf(it.z), it
        item_to_message(it, target=(1, 1)).pack(_MAV)
    assert wpl.loads(wpl.dumps(Mission(home=m.home, items=m.items))).same_as(
        Mission(home=m.home, items=m.items))
    assert qgcplan.loads(qgcplan.dumps(m)).same_as(m)


def check_wpl_text(text: str) -> None:
    try:
        m = wpl.loads(text)
    except MissionFileError as e:
        one_line(str(e))
        assert str(e).startswith("line "), str(e)  # every fault names its line (reach too)
        return
    check_mission(m)


def check_plan_text(text: str) -> None:
    try:
        m = qgcplan.loads(text)
    except MissionFileError as e:
        one_line(str(e))
        return
    check_mission(m)


def check_path_text(text: str) -> None:
    try:
        doc = pathfile.loads(text)
    except PathFileError as e:
        one_line(str(e))
        return
    w = doc.waypoints
    assert w.ndim == 2 and w.shape[1] == 3 and w.shape[0] >= 2 and np.isfinite(w).all()
    again = pathfile.loads(pathfile.dumps(doc))
    assert np.array_equal(again.waypoints, w)
    assert again.cost == doc.cost and again.status == doc.status


def check_kml_text(text: str) -> None:
    try:
        rows = kml.loads(text)
    except MissionFileError as e:
        one_line(str(e))
        return
    assert rows.ndim == 2 and rows.shape[1] == 3 and np.isfinite(rows).all()
    assert (np.abs(rows[:, 0]) <= 90).all() and (np.abs(rows[:, 1]) <= 180).all()


# ----------------------------------------------------------------------------- scenario TOML
@fuzz("scenario_random_text", st.text(max_size=300))
def _scenario_text(text: str) -> None:
    check_scenario_text(text)


@fuzz("scenario_mutated", st.sampled_from(SCENARIO_BASES).flatmap(lambda b: mutated(b, TOML_VALUES)))
def _scenario_mutated(doc: dict[str, Any]) -> None:
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):  # not representable as TOML (e.g. a key-less table)
        return
    check_scenario_text(text)


def test_bundled_scenarios_pass_the_check():
    for name in scenarios.scenario_names():
        if name == "spso":
            continue  # DEM: read from a file next to it (tested in tests/missions)
        text = (resources.files("missions") / "data" / f"{name}.toml").read_text()
        check_scenario_text(text)


# ----------------------------------------------------------------------------- path JSON
PATH_BASE = {"scenario": "env1", "planner": "fpapf", "seed": 3, "status": "exact", "reason": "",
             "waypoints": [[8.0, 12.0, 10.0], [100.0, 100.0, 20.0], [185.0, 125.0, 15.0]],
             "cost": {"f1": 1.0, "total": 2.5}, "metrics": {"length": 250.0, "collision_free": True},
             "runtime_s": 0.5, "nfev": 100}


@fuzz("pathfile_random_text", st.text(max_size=200))
def _path_text(text: str) -> None:
    check_path_text(text)


@fuzz("pathfile_mutated", mutated(PATH_BASE, JSON_VALUES))
def _path_mutated(doc: dict[str, Any]) -> None:
    check_path_text(json.dumps(doc))  # NaN / Infinity tokens included, as Python writes them


# ----------------------------------------------------------------------------- .waypoints
TOKENS = st.sampled_from(["0", "1", "2", "3", "6", "10", "16", "21", "22", "178", "5001", "-1",
                          "65536", "256", "nan", "inf", "-inf", "1e308", "3.5e38", "1e39",
                          "47.3977", "8.5455", "91", "-181", "30", "1e6", "2147483648",
                          "abc", "", "0x10", "1_000", "\u0663", "+5", " 7 "])
ROW = st.lists(TOKENS, min_size=10, max_size=13).map("\t".join)
VALID_ROW = st.tuples(st.sampled_from([0, 1]), st.sampled_from([0, 3, 5, 6, 10, 1, 2]),
                      st.sampled_from([16, 22, 21, 178, 20]),
                      st.lists(TOKENS, min_size=7, max_size=7))


@st.composite
def wpl_texts(draw: Any) -> str:
    lines = [draw(st.sampled_from(["QGC WPL 110", "QGC WPL 110", "QGC WPL 120", "", "\ufeffQGC WPL 110"]))]
    lines.append(draw(st.sampled_from(["0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t500\t1", ""])) or draw(ROW))
    n = draw(st.integers(0, 5))
    for i in range(n):
        if draw(st.booleans()):
            cur, frame, cmd, rest = draw(VALID_ROW)
            lines.append("\t".join([str(i + 1), str(cur), str(frame), str(cmd), *rest, "1"]))
        else:
            lines.append(draw(ROW))
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n", "\n\n#c\n"]))


@fuzz("wpl_rows", wpl_texts())
def _wpl(text: str) -> None:
    check_wpl_text(text)


@fuzz("wpl_random_text", st.text(max_size=200).map(lambda t: "QGC WPL 110\n" + t))
def _wpl_text(text: str) -> None:
    check_wpl_text(text)


# ----------------------------------------------------------------------------- .plan
PLAN_BASE = json.loads(qgcplan.dumps(Mission(
    home=(47.0, 8.0, 500.0),
    items=tuple(wpl.loads("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t500\t1\n"
                          "1\t0\t6\t22\t0\t0\t0\tnan\t47.0\t8.0\t20\t1\n"
                          "2\t0\t6\t16\t0\t2\t0\tnan\t47.001\t8.001\t20\t1\n").items))))
PLAN_BASE["geoFence"]["circles"] = [{"circle": {"center": [47.0, 8.0], "radius": 300.0},
                                     "inclusion": True, "version": 1}]
PLAN_BASE["geoFence"]["polygons"] = [{"inclusion": False, "version": 1, "polygon": [
    [47.0005, 8.0005], [47.0006, 8.0005], [47.0006, 8.0006]]}]
PLAN_BASE["rallyPoints"]["points"] = [[47.0002, 8.0002, 30.0]]


@fuzz("plan_mutated", mutated(PLAN_BASE, JSON_VALUES))
def _plan(doc: dict[str, Any]) -> None:
    check_plan_text(json.dumps(doc))


@fuzz("plan_random_text", st.text(max_size=200))
def _plan_text(text: str) -> None:
    check_plan_text(text)


# ----------------------------------------------------------------------------- KML
COORD = st.tuples(TOKENS, TOKENS, TOKENS).map(",".join) | TOKENS


@fuzz("kml_coordinates", st.lists(COORD, max_size=6))
def _kml(coords: list[str]) -> None:
    text = (f'<kml xmlns="{kml.NS}"><Document><Placemark><LineString><coordinates>'
            f'{" ".join(coords)}</coordinates></LineString></Placemark></Document></kml>')
    check_kml_text(text)


@fuzz("kml_random_text", st.text(max_size=200))
def _kml_text(text: str) -> None:
    check_kml_text(text)


# ----------------------------------------------------------------------------- the CLI
def run_main(args: list[str]) -> tuple[int, str, str]:
    """``uavplan ARGS`` in-process through the real entry point (exit code, stdout, stderr)."""
    import contextlib
    import io
    import sys
    from unittest import mock

    from groundstation.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    code: Any = 0
    with mock.patch.object(sys, "argv", ["uavplan", *args]), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        try:
            main()
        except SystemExit as e:
            code = e.code
    return (code if isinstance(code, int) else 1), out.getvalue(), err.getvalue()


def check_cli(code: int, out: str, err: str, *, allowed: tuple[int, ...] = (0, 1, 2),
              where: str | None = None) -> None:
    assert code in allowed, (code, err)
    assert "Traceback" not in out + err and "internal error" not in err, err
    if code == 2 and "Usage:" in out and not err.strip():
        return  # a group without a subcommand prints its help (click's no_args_is_help)
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
        assert len(lines) == 1 and err.strip() == lines[0].strip(), err
        if where is not None:
            assert where in lines[0], (where, err)


def strict_json(text: str) -> Any:
    def no_nan(tok: str) -> Any:
        raise AssertionError(f"non-finite number {tok} in JSON output")

    return json.loads(text, parse_constant=no_nan)


def _tmpdir() -> Any:
    import tempfile

    return tempfile.TemporaryDirectory(prefix="uavplan-fuzz-")


@fuzz("cli_import", wpl_texts() | mutated(PLAN_BASE, JSON_VALUES).map(json.dumps),
      st.booleans(), fast=25)
def _cli_import(text: str, with_out: bool) -> None:
    from pathlib import Path

    with _tmpdir() as d:
        f = Path(d) / ("m.waypoints" if text.startswith(("Q", "\ufeff")) or not text.startswith("{")
                       else "m.plan")
        f.write_text(text)
        out = Path(d) / "p.json"
        args = ["import", str(f), "--json"] + (["--scenario", "env1", "--out", str(out)] if with_out else [])
        code, stdout, err = run_main(args)
        check_cli(code, stdout, err, allowed=(0, 2), where=str(f) if not with_out else None)
        if code == 0:
            strict_json(stdout)
            if with_out and out.exists():
                pathfile.loads(out.read_text())
        else:
            assert not out.exists()
        assert sorted(p.name for p in Path(d).iterdir()) in ([f.name], sorted([f.name, out.name]))


EXPORT_OPTS = st.lists(st.sampled_from([
    ("--simplify", st.sampled_from(["0.5", "nan", "-1", "1e308", "abc", "inf", "0"])),
    ("--min-clearance", st.sampled_from(["0.5", "nan", "-1", "1e308"])),
    ("--speed", st.sampled_from(["5", "nan", "-3", "0", "1e40", "inf"])),
    ("--acceptance-radius", st.sampled_from(["2", "nan", "-1", "0", "1e40"])),
    ("--hold", st.sampled_from(["1", "nan", "-1", "1e40"])),
    ("--frame", st.sampled_from(["relative", "amsl", "terrain", "bogus"])),
    ("--end", st.sampled_from(["land", "rtl", "fly-away"])),
    ("--format", st.sampled_from(["wpl", "plan", "kml", "xyz"])),
    ("--scenario", st.sampled_from(["env1", "map1", "nope", "env4"])),
]).flatmap(lambda kv: kv[1].map(lambda v: [kv[0], v])), max_size=3).map(lambda xs: sum(xs, []))


@fuzz("cli_export", mutated(PATH_BASE, JSON_VALUES) | st.just(PATH_BASE), EXPORT_OPTS,
      st.sampled_from(["m.plan", "m.waypoints", "m.kml"]), st.booleans(), fast=25)
def _cli_export(doc: dict[str, Any], opts: list[str], name: str, existing: bool) -> None:
    from pathlib import Path

    with _tmpdir() as d:
        src = Path(d) / "p.json"
        src.write_text(json.dumps(doc))
        out = Path(d) / name
        if existing:
            out.write_text("OLD\n")
        code, stdout, err = run_main(["export", str(src), "--out", str(out), *opts])
        check_cli(code, stdout, err)
        names = sorted(p.name for p in Path(d).iterdir())
        assert names == sorted({src.name, out.name}) or (not existing and code != 0 and names == [src.name]), names
        if code != 0:
            assert (out.read_text() == "OLD\n") if existing else not out.exists()
            return
        text = out.read_text()
        assert "nan" not in text.lower().replace("\tnan\t", "\t\t") or name.endswith(".waypoints")
        if name.endswith(".plan") and "--format" not in opts:
            m = qgcplan.loads(text)
            check_mission(m)
        elif name.endswith(".waypoints") and "--format" not in opts:
            m = wpl.loads(text)
            check_mission(m)
            for row in text.splitlines()[1:]:
                cells = row.split("\t")
                assert "nan" not in cells[8:11], row  # lat, lon, alt always numbers


@fuzz("cli_evaluate", mutated(PATH_BASE, JSON_VALUES) | st.just(PATH_BASE),
      st.sampled_from(["env1", "env4", "map1"]), st.booleans(), fast=25)
def _cli_evaluate(doc: dict[str, Any], scenario: str, waypoint_only: bool) -> None:
    from pathlib import Path

    with _tmpdir() as d:
        src = Path(d) / "p.json"
        src.write_text(json.dumps(doc))
        args = ["evaluate", scenario, str(src), "--json"] + (["--waypoint-only"] if waypoint_only else [])
        code, stdout, err = run_main(args)
        check_cli(code, stdout, err)
        if code in (0, 1) and stdout.strip():
            strict_json(stdout)


@fuzz("cli_scenario_check", st.sampled_from(SCENARIO_BASES).flatmap(lambda b: mutated(b, TOML_VALUES)), fast=25)
def _cli_scenario_check(doc: dict[str, Any]) -> None:
    from pathlib import Path

    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return
    with _tmpdir() as d:
        f = Path(d) / "s.toml"
        f.write_text(text)
        code, stdout, err = run_main(["scenario", "check", str(f)])
        check_cli(code, stdout, err, allowed=(0, 2), where=str(f))


ARG_TOKENS = st.sampled_from(["scenario", "list", "show", "check", "map1", "env9", "import",
                              "export", "evaluate", "ahp", "--matrix", "1,4;1/4,1", "1,0;0,1",
                              "1,nan;1,1", "1,2,3", "--json", "--out", "/nonexistent/x.plan",
                              "--format", "wpl", "kml", "--scenario", "env1", "--help", "-x",
                              "--simplify", "nan", "1e999", "", "--", "\u00e9", "1/0,1;1,1"])


@fuzz("cli_random_argv", st.lists(ARG_TOKENS, max_size=6), fast=25)
def _cli_argv(argv: list[str]) -> None:
    code, stdout, err = run_main(argv)
    check_cli(code, stdout, err)
