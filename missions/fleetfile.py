"""Fleet files (TOML, what to plan) and fleet plans (JSON, what was planned).

A **fleet file** lists the vehicles of one scenario::

    scenario = "map1"            # optional: the scenario it is for (the CLI's argument wins)
    min_separation_m = 5.0       # optional: planners.fleet.MIN_SEPARATION_M
    strategy = "layers"          # optional: layers | delay | earliest

    [[vehicle]]
    name = "uav1"                # optional: "uav<sysid>"
    sysid = 1                    # optional: its position in the file, from 1
    start = [50, 100, 1]         # local ENU metres, as a scenario's start
    goal = [950, 900, 1]
    launch_s = 0                 # optional: earliest launch, seconds after the fleet's start
    limits = { cruise_speed_mps = 5 }   # optional: planners.scenario.VehicleLimits fields

A **scenario file** may carry its fleet instead, in a ``fleet`` table of the same schema
(everything but ``scenario``: the fleet is for the scenario it is in)::

    name = "crossing"
    kind = "obstacles"
    ...
    [fleet]
    strategy = "layers"

    [[fleet.vehicle]]
    start = [50, 100, 1]
    goal = [950, 900, 1]

``uavplan plan crossing.toml --fleet crossing.toml`` (or ``sitl --fleet crossing.toml``)
reads it; the scenario loader checks the table with the scenario (a bad one is a
scenario error, keys named ``fleet.vehicle[0].start``). Positions are local ENU metres,
so a ``frame = "wgs84"`` scenario takes its fleet from a fleet file.

A **fleet plan** (``uavplan plan SCENARIO --fleet FLEET --out FLEETPLAN.json``) holds,
per vehicle, its path, its launch time and the timing of its path (the time it passes
each waypoint and its flight time, from launch), the layer and delay that deconflicted
it, and the solo path's length; at the top the scenario, seed, separation and strategy.
``kind = "uavplan-fleet-plan"`` tells it from a single path file. Readers recompute
separation from the paths and launch times: the recorded figures are for people.

Formats are pure (text in, data out); only the front-ends open files. Validation is
strict: unknown keys, wrong types, NaN/inf raise :class:`FleetFileError` naming the key.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from missions.scenarios import ScenarioError, _Ctx, _dataclass_from
from planners.fleet import STRATEGIES, FleetVehicle
from planners.scenario import VehicleLimits

PLAN_KIND = "uavplan-fleet-plan"
PLAN_VERSION = 1
MAX_VEHICLES = 255  # one MAVLink system id each


class FleetFileError(ValueError):
    """A fleet file or fleet plan is malformed; the message names the key."""


@dataclass(frozen=True, kw_only=True)
class FleetSpec:
    """A parsed fleet file."""

    vehicles: tuple[FleetVehicle, ...]
    scenario: str = ""
    min_separation_m: float | None = None
    strategy: str | None = None


_TOP = {"scenario", "min_separation_m", "strategy", "vehicle"}
_VEHICLE = {"name", "sysid", "start", "goal", "launch_s", "limits"}


def loads(text: str, *, source: str = "") -> FleetSpec:
    """Parse a fleet file (TOML), or the ``fleet`` table of a scenario file."""
    from missions import limits

    ctx = _Ctx(source)
    try:
        limits.check_nesting(text, "TOML", toml=True)
        d = tomllib.loads(text)
    except limits.LimitError as e:
        raise FleetFileError(str(ctx.err("", str(e)))) from None
    except tomllib.TOMLDecodeError as e:
        raise FleetFileError(f"{source + ': ' if source else ''}not valid TOML: {e}") from None
    try:
        if "fleet" in d or "bounds" in d:  # a scenario file
            return scenario_fleet(ctx, d)
        return _spec(ctx, d)
    except ScenarioError as e:
        raise FleetFileError(str(e)) from None


def scenario_fleet(ctx: _Ctx, d: Mapping[str, Any]) -> FleetSpec:
    """The fleet of a scenario document's ``fleet`` table (ScenarioError naming the key)."""
    if "fleet" not in d:
        raise ctx.err("fleet", "missing: this is a scenario file without a fleet table ([fleet] with "
                               "[[fleet.vehicle]] entries)")
    if d.get("frame", "local") == "wgs84":
        raise ctx.err("fleet", "not supported in a wgs84 scenario (fleet positions are local metres): "
                               "use a fleet file")
    t = ctx.table(d["fleet"], "fleet")
    return _spec(ctx, t, prefix="fleet.", top=_TOP - {"scenario"})


def _spec(ctx: _Ctx, d: Mapping[str, Any], *, prefix: str = "", top: set[str] = _TOP) -> FleetSpec:
    ctx.keys(d, prefix.rstrip("."), top, {"vehicle"})
    rows = ctx.items(d["vehicle"], f"{prefix}vehicle")
    if not rows:
        raise ctx.err(f"{prefix}vehicle", "a fleet needs at least one vehicle")
    if len(rows) > MAX_VEHICLES:
        raise ctx.err(f"{prefix}vehicle",
                      f"at most {MAX_VEHICLES} vehicles (one MAVLink system id each), got {len(rows)}")
    vehicles = []
    for i, t in enumerate(rows):
        key = f"{prefix}vehicle[{i}]"
        ctx.keys(t, key, _VEHICLE, {"start", "goal"})
        sysid = t.get("sysid", i + 1)
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ctx.err(f"{key}.sysid", f"expected an integer 1..255, got {sysid!r}")
        name = ctx.string(t["name"], f"{key}.name") if "name" in t else f"uav{sysid}"
        if not name or not name.isprintable() or len(name) > 32:
            raise ctx.err(f"{key}.name", "expected 1-32 printable characters")
        limits = (_dataclass_from(ctx, VehicleLimits, ctx.table(t["limits"], f"{key}.limits"), f"{key}.limits")
                  if "limits" in t else None)
        start = ctx.vec(t["start"], f"{key}.start", 3)
        goal = ctx.vec(t["goal"], f"{key}.goal", 3)
        launch = ctx.num(t.get("launch_s", 0.0), f"{key}.launch_s", nonneg=True)
        try:
            vehicles.append(FleetVehicle(name=name, sysid=sysid, start=start, goal=goal,  # type: ignore[arg-type]
                                         launch_s=launch, limits=limits))
        except ValueError as e:
            raise ctx.err(key, str(e)) from None
    for attr in ("name", "sysid"):
        seen: dict[Any, int] = {}
        for i, v in enumerate(vehicles):
            val = getattr(v, attr)
            if val in seen:
                raise ctx.err(f"{prefix}vehicle[{i}].{attr}", f"{val!r} is also {prefix}vehicle[{seen[val]}]'s")
            seen[val] = i
    sep = (ctx.num(d["min_separation_m"], f"{prefix}min_separation_m", positive=True)
           if "min_separation_m" in d else None)
    strategy = ctx.string(d["strategy"], f"{prefix}strategy") if "strategy" in d else None
    if strategy is not None and strategy not in STRATEGIES:
        raise ctx.err(f"{prefix}strategy", f"expected one of {', '.join(STRATEGIES)}, got {strategy!r}")
    scenario = ctx.string(d["scenario"], "scenario") if "scenario" in d else ""
    return FleetSpec(vehicles=tuple(vehicles), scenario=scenario, min_separation_m=sep, strategy=strategy)


def dumps(spec: FleetSpec) -> str:
    """A fleet file (TOML) that :func:`loads` reads back to ``spec``."""
    lines = []
    if spec.scenario:
        lines.append(f"scenario = {json.dumps(spec.scenario)}")
    if spec.min_separation_m is not None:
        lines.append(f"min_separation_m = {spec.min_separation_m!r}")
    if spec.strategy is not None:
        lines.append(f"strategy = {json.dumps(spec.strategy)}")
    for v in spec.vehicles:
        lines += ["", "[[vehicle]]", f"name = {json.dumps(v.name)}", f"sysid = {v.sysid}",
                  f"start = [{', '.join(repr(float(c)) for c in v.start)}]",
                  f"goal = [{', '.join(repr(float(c)) for c in v.goal)}]", f"launch_s = {float(v.launch_s)!r}"]
        if v.limits is not None:
            kv = ", ".join(f"{k} = {float(x)!r}" for k, x in v.limits.__dict__.items())
            lines.append(f"limits = {{ {kv} }}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- fleet plans
@dataclass(frozen=True, kw_only=True, eq=False)
class PlannedVehicle:
    """One vehicle of a fleet plan."""

    name: str
    sysid: int
    waypoints: NDArray[np.float64]
    launch_s: float
    waypoint_times_s: tuple[float, ...] = ()
    flight_time_s: float = math.nan
    layer_m: float = 0.0
    delay_s: float = 0.0
    solo_length_m: float = math.nan
    length_m: float = math.nan
    status: str = "exact"
    reason: str = ""
    limits: VehicleLimits | None = None


@dataclass(frozen=True, kw_only=True, eq=False)
class FleetPlanDoc:
    """A parsed fleet plan."""

    scenario: str
    vehicles: tuple[PlannedVehicle, ...]
    min_separation_m: float
    strategy: str = "layers"
    seed: int | None = None
    status: str = "exact"
    reason: str = ""
    planned_min_separation_m: float | None = None
    runtime_s: float | None = None
    dt: float = 0.2
    extra: dict[str, Any] = field(default_factory=dict)


def _plain(o: Any) -> Any:
    from missions.pathfile import _plain as plain

    return plain(o)


def plan_dumps(doc: FleetPlanDoc) -> str:
    """JSON text of a fleet plan."""
    d = {
        "kind": PLAN_KIND, "version": PLAN_VERSION, "scenario": doc.scenario, "seed": doc.seed,
        "status": doc.status, "reason": doc.reason, "strategy": doc.strategy,
        "min_separation_m": doc.min_separation_m, "planned_min_separation_m": doc.planned_min_separation_m,
        "runtime_s": doc.runtime_s, "dt": doc.dt, **({"extra": doc.extra} if doc.extra else {}),
        "vehicles": [{
            "name": v.name, "sysid": v.sysid, "launch_s": v.launch_s, "delay_s": v.delay_s, "layer_m": v.layer_m,
            "flight_time_s": v.flight_time_s, "waypoint_times_s": list(v.waypoint_times_s),
            "length_m": v.length_m, "solo_length_m": v.solo_length_m, "status": v.status, "reason": v.reason,
            **({"limits": dict(v.limits.__dict__)} if v.limits is not None else {}),
            "waypoints": np.asarray(v.waypoints, dtype=float).tolist(),
        } for v in doc.vehicles],
    }
    return json.dumps(_plain(d), indent=2, allow_nan=False) + "\n"


def is_fleet_plan(text: str) -> bool:
    """Whether ``text`` looks like a fleet plan (a JSON object of our kind)."""
    head = text.lstrip()[:4096]
    return head.startswith("{") and f'"{PLAN_KIND}"' in head


def _num(v: Any, key: str, *, nonneg: bool = False, optional: bool = False) -> float:
    if v is None and optional:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FleetFileError(f"{key}: expected a finite number, got {v!r}"[:120])
    if nonneg and v < 0:
        raise FleetFileError(f"{key}: must be >= 0, got {v}")
    return float(v)


def plan_loads(text: str) -> FleetPlanDoc:
    """Parse a fleet plan (strict: FleetFileError naming the field)."""
    try:
        d = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as e:
        raise FleetFileError(f"not valid JSON: {e}") from None
    if not isinstance(d, dict) or d.get("kind") != PLAN_KIND:
        raise FleetFileError(f"not a fleet plan (kind must be {PLAN_KIND!r})")
    if d.get("version") != PLAN_VERSION:
        raise FleetFileError(f"version: expected {PLAN_VERSION}, got {d.get('version')!r}")
    rows = d.get("vehicles")
    if not isinstance(rows, list) or not rows or len(rows) > MAX_VEHICLES:
        raise FleetFileError(f"vehicles: expected a list of 1..{MAX_VEHICLES} vehicles")
    out = []
    for i, r in enumerate(rows):
        key = f"vehicles[{i}]"
        if not isinstance(r, dict):
            raise FleetFileError(f"{key}: expected an object")
        name, sysid = r.get("name"), r.get("sysid")
        if not isinstance(name, str) or not name.isprintable() or not 0 < len(name) <= 32:
            raise FleetFileError(f"{key}.name: expected 1-32 printable characters")
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise FleetFileError(f"{key}.sysid: expected an integer 1..255")
        wp = r.get("waypoints")
        try:
            arr = np.asarray(wp, dtype=float)
        except (TypeError, ValueError):
            raise FleetFileError(f"{key}.waypoints: expected a list of [x, y, z]") from None
        if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < 2 or not np.isfinite(arr).all():
            raise FleetFileError(f"{key}.waypoints: expected at least 2 finite [x, y, z]")
        times = r.get("waypoint_times_s", [])
        if not isinstance(times, list):
            raise FleetFileError(f"{key}.waypoint_times_s: expected a list")
        lim = None
        if r.get("limits") is not None:
            if not isinstance(r["limits"], dict):
                raise FleetFileError(f"{key}.limits: expected an object")
            try:
                lim = VehicleLimits(**{k: _num(v, f"{key}.limits.{k}") for k, v in r["limits"].items()})
            except TypeError as e:
                raise FleetFileError(f"{key}.limits: {e}") from None
            except ValueError as e:
                raise FleetFileError(f"{key}.limits: {e}") from None
        out.append(PlannedVehicle(
            name=name, sysid=sysid, waypoints=arr, launch_s=_num(r.get("launch_s"), f"{key}.launch_s", nonneg=True),
            waypoint_times_s=tuple(_num(t, f"{key}.waypoint_times_s[{k}]") for k, t in enumerate(times)),
            flight_time_s=_num(r.get("flight_time_s"), f"{key}.flight_time_s", optional=True),
            layer_m=_num(r.get("layer_m", 0.0), f"{key}.layer_m"),
            delay_s=_num(r.get("delay_s", 0.0), f"{key}.delay_s"),
            solo_length_m=_num(r.get("solo_length_m"), f"{key}.solo_length_m", optional=True),
            length_m=_num(r.get("length_m"), f"{key}.length_m", optional=True),
            status=str(r.get("status", "exact")), reason=str(r.get("reason", "")), limits=lim))
    for attr in ("name", "sysid"):
        vals = [getattr(v, attr) for v in out]
        if len(set(vals)) != len(vals):
            raise FleetFileError(f"vehicles: duplicate {attr}")
    scenario = d.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise FleetFileError("scenario: expected the scenario's name or file")
    seed = d.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise FleetFileError("seed: expected an integer or null")
    dt = _num(d.get("dt", 0.2), "dt")
    if not 0 < dt <= 1:
        raise FleetFileError(f"dt: expected a step in (0, 1] s, got {dt}")
    sep = _num(d.get("min_separation_m"), "min_separation_m")
    if sep <= 0:
        raise FleetFileError("min_separation_m: must be > 0")
    strategy = d.get("strategy", "layers")
    if strategy not in STRATEGIES:
        raise FleetFileError(f"strategy: expected one of {', '.join(STRATEGIES)}")
    pms = d.get("planned_min_separation_m")
    return FleetPlanDoc(scenario=scenario, vehicles=tuple(out), min_separation_m=sep, strategy=strategy, seed=seed,
                        status=str(d.get("status", "exact")), reason=str(d.get("reason", "")),
                        planned_min_separation_m=None if pms is None else _num(pms, "planned_min_separation_m"),
                        runtime_s=None if d.get("runtime_s") is None else _num(d["runtime_s"], "runtime_s"),
                        dt=dt, extra=dict(d["extra"]) if isinstance(d.get("extra"), dict) else {})


def launch_points(text: str, *, source: str = "") -> list[tuple[int, tuple[float, float]]]:
    """(sysid, launch point x, y) of every vehicle of a fleet plan (JSON) or fleet file (TOML)."""
    if is_fleet_plan(text):
        doc = plan_loads(text)
        return [(v.sysid, (float(v.waypoints[0][0]), float(v.waypoints[0][1]))) for v in doc.vehicles]
    spec = loads(text, source=source)
    return [(v.sysid, (float(v.start[0]), float(v.start[1]))) for v in spec.vehicles]


__all__ = ["FleetFileError", "launch_points", "scenario_fleet", "FleetPlanDoc", "FleetSpec", "PLAN_KIND", "PlannedVehicle", "dumps", "is_fleet_plan",
           "loads", "plan_dumps", "plan_loads"]
