"""Open what an operator hands us: a scenario, a path file or a mission file.

One set of rules for the CLI, the app and the demo:

* a path file's status is always recomputed against the path's own scenario (the one
  the file names, or the one given); what the file says about itself is not trusted;
* a path file of another scenario than the one it is opened against is refused, naming
  both;
* a mission file (``.waypoints``, ``.plan``) is checked against the scenario given, else
  it is shown against the nearest bundled scenario (the app), else it stays unchecked
  ("unchecked: no scenario").

Inputs are read only from regular files of at most :data:`MAX_INPUT_BYTES` (a FIFO or a
device such as ``/dev/zero`` would hang or grow without end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.pipeline.errors import PipelineError
from missions.limits import MAX_INPUT_BYTES  # noqa: F401 (the named limit, re-exported)
from planners.result import PlanResult
from planners.scenario import Scenario

#: A mission file is shown against a bundled scenario whose home is this close (m).
NEAREST_SCENARIO_M = 20e3


def read_text(path: str | Path) -> str:
    """The UTF-8 text of a regular file (PipelineError naming the file otherwise):
    :func:`missions.limits.read_input`, the one reader with the named size limit."""
    from missions.limits import LimitError, read_input

    try:
        return read_input(path)
    except LimitError as e:
        raise PipelineError(str(e)) from None


def load_scenario(ref: str | Path) -> Scenario:
    """A bundled scenario name or a scenario TOML file."""
    from missions.scenarios import ScenarioError
    from missions.scenarios import load_scenario as _load

    try:
        return _load(str(ref))
    except ScenarioError as e:
        raise PipelineError(str(e)) from None


def scenario_ref(ref: str) -> str:
    """How a path file names its scenario: the bundled name, or the file's absolute path."""
    p = Path(ref)
    return str(p.resolve()) if p.is_file() else ref


def file_kind(path: str | Path) -> str:
    """``scenario`` (.toml), ``path`` (.json), ``mission`` (.waypoints/.plan/...) or ``file``."""
    ext = Path(path).suffix.lower()
    if ext == ".toml":
        return "scenario"
    if ext == ".json":
        return "path"
    if ext in (".waypoints", ".mission", ".txt", ".plan"):
        return "mission"
    return "file"


# ----------------------------------------------------------------------------- status
def path_status(scenario: Scenario, path: np.ndarray, label: str) -> PlanResult:
    """A :class:`PlanResult` for a path from a file: status, cost and metrics recomputed."""
    from planners.cost import cost_dict
    from planners.metrics import path_metrics
    from planners.terrain_planner import band_ok

    p = np.asarray(path, dtype=float)
    try:
        m = path_metrics(scenario, p)
        cost = cost_dict(scenario, p)
    except ValueError as e:
        raise PipelineError(f"{label}: {e}") from None
    in_band = bool(band_ok(scenario, p)) and bool(m.get("in_bounds", True))
    if not m.get("collision_free"):
        leg = m.get("collision_leg")
        status, reason = "failed", (f"collision on leg {leg}" if leg is not None else "collision")
    elif not m.get("reaches_goal"):
        status, reason = "approximate", "does not reach the goal"
    elif not in_band:
        status, reason = "approximate", "outside the bounds or altitude band"
    else:
        status, reason = "exact", ""
    return PlanResult(planner=label, path=p, status=status, reason=reason,  # type: ignore[arg-type]
                      cost=cost, metrics=m)


# ----------------------------------------------------------------------------- files
@dataclass(frozen=True, eq=False, kw_only=True)
class Opened:
    """A scenario and, when a path or mission file was opened, what it holds.

    ``result`` is the path's recomputed status (a :class:`PlanResult`), ``mission`` the
    mission of a mission file, ``checked_against`` how the scenario was chosen
    (``given``, ``file``, ``shown``: the one on screen, ``nearest``, or ``none``: a flat
    stand-in, so the mission is unchecked).
    """

    scenario: Scenario
    path: np.ndarray | None = None
    result: PlanResult | None = None
    label: str = ""
    source: str = ""
    mission: Any = None  # missions.mission.Mission for mission files
    kind: str = "scenario"  # "scenario" | "path" | "mission"
    checked_against: str = "given"
    scenario_ref: str = ""
    seed: int | None = None

    @property
    def note(self) -> str:
        """The one-line notice of what was opened (the recomputed status, never the file's)."""
        if self.kind == "scenario":
            return ""
        r = self.result
        what = f"{r.status}" + (f" ({r.reason})" if r is not None and r.reason else "") if r else ""
        if self.kind == "mission":
            n = len(self.mission.items)
            if self.checked_against == "none":
                return f"{n} items; unchecked: no scenario"
            return f"{n} items on {self.scenario.name}: {what}"
        return f"{what} on {self.scenario.name}"


def open_path_file(path: str | Path, *, scenario: str | None = None,
                   against: Scenario | None = None) -> Opened:
    """A path file with its status recomputed against its own scenario.

    ``scenario`` (a name or file) overrides the one the file names; ``against`` is the
    scenario the operator has open: a file that names another scenario is refused.
    """
    from missions import pathfile

    p = Path(path).expanduser()
    try:
        doc = pathfile.loads(read_text(p))
    except pathfile.PathFileError as e:
        raise PipelineError(f"{p}: {e}") from None
    ref = scenario or doc.scenario
    if not ref:
        if against is None:
            raise PipelineError(f"{p}: the path file names no scenario; give --scenario")
        sc, how = against, "shown"
    else:
        sc, how = load_scenario(ref), ("given" if scenario else "file")
        if against is not None and sc.name != against.name:
            raise PipelineError(f"{p}: the path is for scenario {sc.name}, not {against.name}; "
                                f"open it from the start screen to see it on {sc.name}")
        if against is not None:
            sc = against  # the same scenario: keep the object on screen
    wp = np.asarray(doc.waypoints, dtype=float)
    label = f"{doc.planner or 'path'} ({p.name})"
    return Opened(scenario=sc, path=wp, result=path_status(sc, wp, label), label=label, source=str(p),
                  kind="path", checked_against=how, scenario_ref=ref or sc.name,
                  seed=getattr(doc, "seed", None))


def open_mission_file(path: str | Path, *, scenario: str | None = None,
                      against: Scenario | None = None, guess: bool = False) -> Opened:
    """A ``.waypoints`` / ``.plan`` file and its path in a scenario's frame.

    The scenario is ``scenario`` if given, else ``against``, else (with ``guess``, the
    app's choice) the nearest bundled one; without any the mission stays unchecked and
    is placed on a flat stand-in scenario named ``flat``.
    """
    from missions import formats
    from missions.convert import mission_to_path
    from missions.mission import MissionFileError

    p = Path(path).expanduser()
    text = read_text(p)
    try:
        fmt = formats.format_for(p)
    except ValueError:
        fmt = formats.detect(text) or ""
        if fmt not in formats.READABLE:
            raise PipelineError(f"{p}: not a scenario, path or mission file "
                                "(.toml, .json, .waypoints, .plan)") from None
    try:
        mission = formats.loads(text, fmt)
    except (MissionFileError, ValueError) as e:
        raise PipelineError(f"{p}: {e}" if str(p) not in str(e) else str(e)) from None
    if not mission.items and not mission.fence and not mission.rally:
        raise PipelineError(f"{p}: the file holds no mission items")
    how = "given"
    if scenario:
        sc = load_scenario(scenario)
    elif against is not None:
        sc, how = against, "shown"
    else:
        near = nearest_scenario(mission) if guess else None
        sc, how = (near, "nearest") if near is not None else (flat_scenario_for(mission), "none")
    path_local = None
    result = None
    if mission.items:
        try:
            path_local = mission_to_path(sc, mission)
        except ValueError as e:
            raise PipelineError(f"{p}: {e}") from None
        if len(path_local) >= 2:
            result = path_status(sc, path_local, f"mission ({p.name})")
        else:
            path_local = None
    return Opened(scenario=sc, path=path_local, result=result, label=f"mission ({p.name})",
                  source=str(p), mission=mission, kind="mission", checked_against=how,
                  scenario_ref=scenario or (sc.name if how != "none" else ""))


def open_ref(ref: str, *, against: Scenario | None = None, scenario: str | None = None,
             guess: bool = True) -> Opened:
    """Open a bundled scenario name, a scenario TOML, a path file or a mission file."""
    from missions.scenarios import scenario_names

    if ref in scenario_names() or ref.endswith(".toml"):
        return Opened(scenario=load_scenario(ref), source=ref, kind="scenario", scenario_ref=ref)
    p = Path(ref).expanduser()
    kind = file_kind(p)
    if kind == "file":
        text = read_text(p)
        kind = "path" if text.lstrip().startswith("{") and '"waypoints"' in text else "mission"
    if kind == "path":
        return open_path_file(p, scenario=scenario, against=against)
    return open_mission_file(p, scenario=scenario, against=against, guess=guess)


# ----------------------------------------------------------------------------- catalogue
@dataclass(frozen=True)
class Entry:
    """One line of a catalogue: a bundled scenario or a file named by the operator."""

    ref: str  # bundled name or file path
    title: str
    description: str
    kind: str  # "scenario" | "path" | "mission" | "file"


def catalogue(files: list[str] | tuple[str, ...] = ()) -> list[Entry]:
    """Files named by the operator first, then every bundled scenario with its description."""
    import tomllib
    from importlib import resources

    from groundstation.pipeline.fleet import is_fleet_plan_file
    from missions.scenarios import DATA, scenario_names

    out: list[Entry] = []
    for f in files:
        kind = ("scenario" if f in scenario_names()
                else "fleet plan" if is_fleet_plan_file(f) else file_kind(f))
        out.append(Entry(ref=f, title=Path(f).name if kind != "scenario" or "/" in f else f,
                         description=f"{kind} file from the command line: {f}", kind=kind))
    root = resources.files("missions") / DATA
    for name in scenario_names():
        try:  # the description only: parsing the whole scenario (DEMs) is for "open"
            doc = tomllib.loads((root / f"{name}.toml").read_text(encoding="utf-8"))
            desc = str(doc.get("description", ""))
        except (OSError, tomllib.TOMLDecodeError):
            desc = ""
        out.append(Entry(ref=name, title=name, description=desc, kind="scenario"))
    return out


def nearest_scenario(mission: Any, within_m: float = NEAREST_SCENARIO_M) -> Scenario | None:
    """The bundled scenario a mission belongs to: among those whose home is within
    ``within_m`` of the mission's, the smallest whose bounds hold every waypoint
    horizontally (else the one with the nearest home)."""
    import tomllib
    from importlib import resources

    from groundstation.pipeline.checks import horizontal_distance_m
    from missions.convert import geodetic_to_enu
    from missions.scenarios import DATA, scenario_names

    root = resources.files("missions") / DATA
    near: list[tuple[float, str]] = []
    for name in scenario_names():
        try:
            h = tomllib.loads((root / f"{name}.toml").read_text(encoding="utf-8")).get("home")
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if isinstance(h, dict) and "lat" in h and "lon" in h:
            d = horizontal_distance_m((mission.home[0], mission.home[1]),
                                      (float(h["lat"]), float(h["lon"]), float(mission.home[2])))
            if d <= within_m:
                near.append((d, name))
    if not near:
        return None
    nav = [it for it in mission.items if it.x != 0 or it.y != 0]
    fits: list[tuple[float, Scenario]] = []
    for _, name in sorted(near):
        sc = load_scenario(name)
        if nav:
            xyz = geodetic_to_enu(sc.home, np.array([it.x for it in nav]), np.array([it.y for it in nav]),
                                  np.full(len(nav), sc.home.alt))
            (x0, x1), (y0, y1) = sc.bounds.x, sc.bounds.y
            if np.all((xyz[:, 0] >= x0 - 1) & (xyz[:, 0] <= x1 + 1) & (xyz[:, 1] >= y0 - 1)
                      & (xyz[:, 1] <= y1 + 1)):
                fits.append(((x1 - x0) * (y1 - y0), sc))
    if fits:
        return min(fits, key=lambda f: f[0])[1]
    return load_scenario(min(near)[1])


def flat_scenario_for(mission: Any) -> Scenario:
    """A flat, empty scenario named ``flat`` around a mission's waypoints (home = the
    mission's home): where a mission of no known scenario is drawn, unchecked."""
    from missions.convert import geodetic_to_enu
    from planners.scenario import Bounds, Home

    home = Home(lat=mission.home[0], lon=mission.home[1], alt=mission.home[2])
    nav = [it for it in mission.items if it.x != 0 or it.y != 0]
    lat = np.array([it.x for it in nav] or [home.lat])
    lon = np.array([it.y for it in nav] or [home.lon])
    xyz = geodetic_to_enu(home, lat, lon, np.full(lat.shape, home.alt))
    lo, hi = xyz.min(axis=0) - 50.0, xyz.max(axis=0) + 50.0
    top = max(float(max((it.z for it in mission.items), default=0.0)) + 50.0, 100.0)
    return Scenario(name="flat", kind="obstacles", description="flat ground around the mission",
                    bounds=Bounds(x=(float(lo[0]), float(hi[0])), y=(float(lo[1]), float(hi[1])), z=(0.0, top)),
                    start=(float(xyz[0, 0]), float(xyz[0, 1]), 0.0),
                    goal=(float(xyz[-1, 0]), float(xyz[-1, 1]), 0.0), home=home)


# ----------------------------------------------------------------------------- import / evaluate
def read_mission(path: str | Path, fmt: str | None = None) -> tuple[str, Any]:
    """(format, Mission) of a ``.waypoints`` / ``.plan`` file (format from ``fmt``, the
    extension, or the content)."""
    from missions import formats
    from missions.mission import MissionFileError

    p = Path(path)
    text = read_text(p)
    if fmt is None:
        try:
            fmt = formats.format_for(p)
        except ValueError:
            fmt = formats.detect(text)
            if fmt is None:
                raise PipelineError(f"{p}: cannot tell the format (not .waypoints/.plan); give --format") from None
    try:
        return fmt, formats.loads(text, fmt)
    except MissionFileError as e:
        raise PipelineError(f"{p}: {e}") from None


def read_kml_line(path: str | Path) -> np.ndarray:
    """The (lat, lon, alt AMSL) rows of a KML file's path line."""
    from missions import kml
    from missions.mission import MissionFileError

    try:
        return kml.loads(read_text(path))
    except MissionFileError as e:
        raise PipelineError(f"{path}: {e}") from None


def mission_path(scenario: Scenario, mission: Any, source: str) -> np.ndarray:
    """The path (n, 3) a mission flies in ``scenario``'s local frame."""
    from missions.convert import mission_to_path

    try:
        return mission_to_path(scenario, mission)
    except ValueError as e:
        raise PipelineError(f"{source}: {e}") from None


def write_imported_path(path: np.ndarray, out: str | Path, scenario: str, name: str, what: str,
                        source: str) -> Path:
    """An imported path as a path file naming ``scenario`` as given (at least 2 points)."""
    from groundstation.pipeline.build import write_output
    from missions import pathfile

    if len(path) < 2:
        raise PipelineError(f"{source}: fewer than 2 {what}; no path to write")
    return write_output(out, pathfile.dumps(pathfile.PathDoc(waypoints=path, scenario=scenario,
                                                             planner=f"import:{name}", status="exact")))


#: Relative tolerance when comparing a file's stored cost with the recomputed one.
STORED_RTOL = 1e-6


def _same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return math.isclose(a, b, rel_tol=STORED_RTOL, abs_tol=1e-9)


def evaluate_path_file(scenario: str, path_file: str | Path, *, dense: bool | None = None) -> dict[str, Any]:
    """Cost terms and metrics of a path file recomputed on ``scenario``, and whether the
    cost the file stores agrees (``uavplan evaluate``)."""
    from missions import pathfile
    from planners.cost import cost_dict
    from planners.metrics import path_metrics

    sc = load_scenario(scenario)
    try:
        doc = pathfile.loads(read_text(path_file))
    except pathfile.PathFileError as e:
        raise PipelineError(f"{path_file}: {e}") from None
    c = cost_dict(sc, doc.waypoints, dense=dense)
    m = path_metrics(sc, doc.waypoints)
    stored = {k: v for k, v in doc.cost.items() if k in c}
    mismatch = sorted(k for k, v in stored.items() if not _same(v, c[k]))
    from groundstation.pipeline.checks import collision_reason

    collision = "" if m["collision_free"] else collision_reason(sc, doc.waypoints)
    return {"scenario": sc.name, "path_file": str(path_file), "file_scenario": doc.scenario,
            "planner": doc.planner, "status": doc.status, "cost": c, "metrics": m, "stored_cost": stored,
            "stored_cost_matches": not mismatch, "stored_cost_mismatch": mismatch, "collision": collision}


def import_geojson(path: str | Path, out: str | Path, *, height_property: str = "height",
                   name: str | None = None, home_alt_m: float = 0.0) -> tuple[Scenario, Path]:
    """A GeoJSON city (buildings and no-fly zones, :mod:`missions.geojson`) written as a
    WGS84 scenario TOML; the document is validated as a scenario before anything is
    written (atomically). Bad input is a one-line :class:`PipelineError`."""
    import tomli_w

    from groundstation.pipeline.build import write_output
    from missions import geojson
    from missions.scenarios import ScenarioError, scenario_from_dict

    p = Path(path)
    try:
        opt = geojson.ImportOptions(name=name or p.stem, height_property=height_property,
                                    home_alt_m=home_alt_m)
        doc = geojson.loads(read_text(p), opt)
        sc = scenario_from_dict(doc, source=str(p))
    except (geojson.GeoJSONError, ScenarioError, ValueError) as e:
        msg = str(e)
        raise PipelineError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    return sc, write_output(out, tomli_w.dumps(doc))
