"""Fleets in the operator's pipeline: plan, record, check (the gate), verify.

* :func:`run_fleet_plan`: a fleet file's vehicles on a scenario through
  :func:`planners.fleet.plan_fleet`, timed as :mod:`sitl.fleet` verifies them (the path
  *as flown*: the mission :func:`groundstation.pipeline.build.build_mission` makes of it,
  takeoff and landing included);
* :func:`plan_document` / :func:`write_fleet_plan` / :func:`open_fleet_plan`: the fleet
  plan file (:mod:`missions.fleetfile`);
* :func:`check_fleet` and :func:`fleet_gate`: the gate for a fleet. Every vehicle's
  mission goes through :func:`~groundstation.pipeline.checks.check_mission` alone; on top,
  the fleet's separation is recomputed from the paths and launch times in the file (the
  figures recorded there are never trusted) and the recorded timing must be the timing
  of the path. A fleet whose vehicles come closer than the minimum is refused with the
  first conflict, by the CLI, the app and the Python API alike;
* :func:`run_fleet_verify`: all vehicles flown together with disturbances.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.pipeline.checks import GateLimits, MissionCheck, VehicleFacts, Verdict, gate
from groundstation.pipeline.errors import PipelineError
from missions.fleetfile import FleetPlanDoc, FleetSpec, PlannedVehicle
from planners.fleet import FleetParams, FleetPlan, FleetVehicle
from planners.scenario import Scenario, VehicleLimits

#: Recorded waypoint times may differ from the path's own timing by this much (s):
#: rounding in the file, and a newer time parameterisation, but not an edit.
TIMING_TOLERANCE_S = 0.5


def load_fleet(ref: str | Path) -> FleetSpec:
    """A fleet file (TOML); PipelineError naming the file and key otherwise."""
    from groundstation.pipeline.opening import read_text
    from missions.fleetfile import FleetFileError, loads

    text = read_text(ref)
    try:
        return loads(text, source=str(ref))
    except FleetFileError as e:
        raise PipelineError(str(e)) from None


def fleet_params(spec: FleetSpec | None = None, **options: Any) -> FleetParams:
    """:class:`FleetParams` from the fleet file and operator options (``None``: not given)."""
    kw: dict[str, Any] = {}
    if spec is not None and spec.min_separation_m is not None:
        kw["min_separation_m"] = spec.min_separation_m
    if spec is not None and spec.strategy is not None:
        kw["strategy"] = spec.strategy
    kw.update({k: v for k, v in options.items() if v is not None})
    try:
        return FleetParams(**kw)
    except (TypeError, ValueError) as e:
        raise PipelineError(f"fleet: {e}") from None


def vehicle_scenario(scenario: Scenario, start: Any, goal: Any, limits: VehicleLimits | None, name: str) -> Scenario:
    from planners.fleet import FleetVehicle
    from planners.fleet import vehicle_scenario as vs

    return vs(scenario, FleetVehicle(name=name, sysid=1, start=tuple(start), goal=tuple(goal), limits=limits))


def flown(scenario: Scenario, path: np.ndarray) -> np.ndarray:
    """The polyline a vehicle flies for ``path``: its upload mission's takeoff, items,
    landing (the mission items :func:`~groundstation.pipeline.build.build_mission` makes
    with default options; its fence does not change where the vehicle flies)."""
    from missions.convert import flown_path, path_to_mission

    try:
        return flown_path(scenario, path_to_mission(scenario, path))
    except ValueError as e:
        raise PipelineError(f"{scenario.name}: {e}") from None


def make_timing(scenario: Scenario):
    """The :data:`planners.fleet.Timing` of ``scenario``: the flown polyline, timed by
    :func:`sitl.fleet.reference_of`."""
    from sitl.fleet import reference_of

    def timing(path: np.ndarray, limits: VehicleLimits, dt: float) -> np.ndarray:
        sc = replace(scenario, vehicle=limits)
        return reference_of(flown(sc, path), limits, dt).pos

    return timing


def departure_s(v: PlannedVehicle) -> float:
    """Seconds after its launch time at which vehicle ``v`` is started: when its planned
    timing leaves the launch point (``waypoint_times_s[0]``; 0 when none is recorded).

    The time parameterisation (:mod:`sitl.trajectory`) keeps the vehicle at rest for the
    width of its jerk-limiting smoothing (1.5 s at the plan's 0.2 s step: 1.6 s) before
    its profile leaves the launch point, and only starts creeping before that; an
    autopilot climbs the moment it is started. Started at the launch time, every vehicle
    flew that much ahead of its plan (``bench fleet``, map1, before the fix); started at
    its departure, the emulator passes each waypoint within about a second of the plan.
    """
    return float(v.waypoint_times_s[0]) if v.waypoint_times_s else 0.0


def run_fleet_plan(scenario: Scenario, vehicles: tuple[FleetVehicle, ...], params: FleetParams, *,
                   rng: np.random.Generator) -> FleetPlan:
    """Plan and deconflict a fleet (invalid fleets, e.g. starts too close: PipelineError)."""
    from planners.fleet import plan_fleet

    for v in vehicles:
        sc = vehicle_scenario(scenario, v.start, v.goal, v.limits, v.name)
        for what, p in (("start", v.start), ("goal", v.goal)):
            if not bool(sc.bounds.contains(np.asarray(p, dtype=float))):
                raise PipelineError(f"vehicle {v.name}: {what} {list(p)} is outside {scenario.name}'s bounds")
    try:
        return plan_fleet(scenario, vehicles, params, rng=rng, timing=make_timing(scenario))
    except ValueError as e:
        raise PipelineError(f"fleet on {scenario.name}: {e}") from None


def plan_document(plan: FleetPlan, scenario: Scenario, *, scenario_ref: str, seed: int | None) -> FleetPlanDoc:
    """The fleet plan file's content, with each path's timing."""
    from sitl.fleet import reference_of

    rows = []
    for m in plan.members:
        v = m.vehicle
        limits = v.limits or scenario.vehicle
        times: tuple[float, ...] = ()
        flight = math.nan
        if m.status == "exact":
            ref = reference_of(flown(replace(scenario, vehicle=limits), m.path), limits, plan.params.dt)
            times = tuple(round(float(t), 3) for t in ref.waypoint_times)
            flight = round(ref.flight_time_s, 3)
        rows.append(PlannedVehicle(name=v.name, sysid=v.sysid, waypoints=m.path, launch_s=m.launch_s,
                                   waypoint_times_s=times, flight_time_s=flight, layer_m=m.layer_m,
                                   delay_s=m.delay_s, solo_length_m=m.solo_length_m, length_m=m.length_m,
                                   status=m.status, reason=m.reason, limits=v.limits))
    p = plan.params
    return FleetPlanDoc(scenario=scenario_ref, vehicles=tuple(rows), min_separation_m=p.min_separation_m,
                        strategy=p.strategy, seed=seed, status=plan.status, reason=plan.reason,
                        planned_min_separation_m=plan.min_separation_m if math.isfinite(plan.min_separation_m)
                        else None, runtime_s=plan.runtime_s, dt=p.dt,
                        extra={**plan.extra, "margin_m": p.margin_m, "layer_spacing_m": p.layer_spacing_m,
                               "timing_tolerance_s": p.timing_tolerance_s})


def write_fleet_plan(out: str | Path, doc: FleetPlanDoc) -> Path:
    from groundstation.pipeline.build import write_output
    from missions.fleetfile import plan_dumps

    return write_output(out, plan_dumps(doc))


def summary_text(plan: FleetPlan, scenario: Scenario, seed: int | None) -> str:
    """One line per vehicle and the fleet's status (pure text)."""
    lines = [f"fleet of {len(plan.members)} on {scenario.name}: {plan.status}"
             + (f" ({plan.reason})" if plan.reason else ""),
             f"{'vehicle':<10} {'sysid':>5} {'launch':>8} {'delay':>6} {'layer':>6} {'flight':>8} "
             f"{'length':>8} {'solo':>8}  status"]
    for m in plan.members:
        lines.append(f"{m.vehicle.name:<10} {m.vehicle.sysid:>5} {m.launch_s:>7.1f}s {m.delay_s:>5.1f}s "
                     f"{m.layer_m:>5.0f}m {m.flight_time_s:>7.1f}s {m.length_m:>7.1f}m {m.solo_length_m:>7.1f}m  "
                     f"{m.status}" + (f" ({m.reason})" if m.reason else ""))
    least = plan.min_separation_m
    lines.append(f"least planned separation {least:.2f} m (minimum {plan.params.min_separation_m:g} m + margin "
                 f"{plan.params.margin_m:g} m)" if math.isfinite(least) else "one vehicle: no separation to keep")
    lines.append(f"time {plan.runtime_s:.2f} s (solo plans {plan.solo_runtime_s:.2f} s)"
                 + (f"   seed {seed}" if seed is not None else ""))
    return "\n".join(lines)


def plan_summary(plan: FleetPlan, scenario: Scenario, seed: int | None) -> dict[str, Any]:
    return {"scenario": scenario.name, "status": plan.status, "reason": plan.reason, "seed": seed,
            "runtime_s": plan.runtime_s, "solo_runtime_s": plan.solo_runtime_s,
            "min_separation_planned_m": plan.min_separation_m if math.isfinite(plan.min_separation_m) else None,
            "vehicles": [{"name": m.vehicle.name, "sysid": m.vehicle.sysid, "launch_s": m.launch_s,
                          "delay_s": m.delay_s, "layer_m": m.layer_m, "flight_time_s": m.flight_time_s,
                          "length_m": m.length_m, "solo_length_m": m.solo_length_m, "status": m.status,
                          "reason": m.reason} for m in plan.members]}


# ----------------------------------------------------------------------------- fleet plan files
@dataclass(frozen=True, kw_only=True, eq=False)
class OpenedFleet:
    """A fleet plan and its scenario; ``scenarios[i]`` is vehicle i's (its start, goal, limits)."""

    path: Path
    scenario: Scenario
    doc: FleetPlanDoc
    scenarios: tuple[Scenario, ...]

    def index(self, sysid: int) -> int:
        for i, v in enumerate(self.doc.vehicles):
            if v.sysid == sysid:
                return i
        raise PipelineError(f"{self.path}: no vehicle with sysid {sysid}")


def is_fleet_plan_file(path: str | Path) -> bool:
    """Whether ``path`` is a readable fleet plan (False for anything else, unreadable too)."""
    from missions.fleetfile import is_fleet_plan

    if not Path(path).is_file():
        return False  # a FIFO would block the open (issue 25); the reader refuses it in one line
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return is_fleet_plan(f.read(4096))
    except OSError:
        return False


def open_fleet_plan(path: str | Path, *, scenario: str | None = None) -> OpenedFleet:
    from groundstation.pipeline.opening import load_scenario, read_text
    from missions.fleetfile import FleetFileError, plan_loads

    try:
        doc = plan_loads(read_text(path))
    except FleetFileError as e:
        raise PipelineError(f"{path}: {e}") from None
    sc = load_scenario(scenario or doc.scenario)
    scs = []
    for v in doc.vehicles:
        vs = vehicle_scenario(sc, v.waypoints[0], v.waypoints[-1], v.limits, v.name)
        if not bool(np.all(vs.bounds.contains(v.waypoints))):
            raise PipelineError(f"{path}: vehicle {v.name}'s path leaves {sc.name}'s bounds")
        scs.append(vs)
    return OpenedFleet(path=Path(path), scenario=sc, doc=doc, scenarios=tuple(scs))


def planned_tracks(op: OpenedFleet) -> tuple[list[np.ndarray], list[Any]]:
    """Each vehicle's planned track (every ``doc.dt`` from launch) and its reference."""
    from sitl.fleet import reference_of

    tracks, refs = [], []
    for v, sc in zip(op.doc.vehicles, op.scenarios, strict=True):
        try:
            ref = reference_of(flown(sc, v.waypoints), sc.vehicle, op.doc.dt)
        except ValueError as e:
            raise PipelineError(f"{op.path}: vehicle {v.name}: {e}") from None
        tracks.append(ref.pos)
        refs.append(ref)
    return tracks, refs


def timing_reason(op: OpenedFleet, refs: list[Any]) -> str:
    """``""`` or the first vehicle whose recorded timing is not its path's."""
    for v, ref in zip(op.doc.vehicles, refs, strict=True):
        rec = np.asarray(v.waypoint_times_s, dtype=float)
        own = np.asarray(ref.waypoint_times, dtype=float)
        if rec.size == 0:
            continue
        if rec.shape != own.shape:
            return (f"vehicle {v.name}: the plan records {rec.size} waypoint times, its path has "
                    f"{own.size} waypoints")
        bad = np.flatnonzero(np.abs(rec - own) > TIMING_TOLERANCE_S)
        if bad.size:
            k = int(bad[0])
            return (f"vehicle {v.name}: the recorded timing is not its path's (waypoint {k} at {rec[k]:.1f} s, "
                    f"the path reaches it at {own[k]:.1f} s)")
    return ""


def separation_reason(op: OpenedFleet, tracks: list[np.ndarray]) -> tuple[str, float]:
    """(``""`` or the first conflict of the planned tracks at the recorded launch times,
    the least separation)."""
    from planners.fleet import first_conflict, horizon_steps, positions_at

    doc = op.doc
    launches = [v.launch_s for v in doc.vehicles]
    K = horizon_steps(tracks, launches, doc.dt)
    least, c = first_conflict([v.name for v in doc.vehicles], positions_at(tracks, launches, doc.dt, K), doc.dt,
                              doc.min_separation_m)
    return ("" if c is None else c.message(doc.min_separation_m)), least


@dataclass(frozen=True, kw_only=True, eq=False)
class FleetCheck:
    """Each vehicle's :class:`MissionCheck` and the fleet's own reasons."""

    fleet: OpenedFleet
    checks: tuple[MissionCheck, ...]
    separation: str = ""
    timing: str = ""
    least_separation_m: float = math.inf

    @property
    def reasons(self) -> tuple[str, ...]:
        own = tuple(r for r in (self.timing, self.separation) if r)
        each = tuple(f"vehicle {v.name}: {r}" for v, c in zip(self.fleet.doc.vehicles, self.checks, strict=False)
                     for r in c.reasons)
        return own + each


def check_fleet(op: OpenedFleet, *, rng: np.random.Generator, controllers: tuple[str, ...] | None = None,
                alone: bool = True) -> FleetCheck:
    """The fleet's separation and timing and (``alone``) every vehicle's own mission check."""
    from groundstation.pipeline.build import build_mission
    from groundstation.pipeline.checks import check_mission

    tracks, refs = planned_tracks(op)
    sep, least = separation_reason(op, tracks)
    checks = []
    if alone:
        rngs = rng.spawn(len(op.scenarios))
        for v, sc, r in zip(op.doc.vehicles, op.scenarios, rngs, strict=True):
            built = build_mission(sc, v.waypoints, source=f"{op.path}: {v.name}")
            checks.append(check_mission(built.mission, scenario=sc, path=v.waypoints, rng=r, controllers=controllers,
                                        source=f"{op.path}: {v.name}"))
    return FleetCheck(fleet=op, checks=tuple(checks), separation=sep, timing=timing_reason(op, refs),
                      least_separation_m=least)


def fleet_gate(fc: FleetCheck, *, stage: str = "upload", vehicles: dict[int, VehicleFacts] | None = None,
               aboard: dict[int, Any] | None = None, limits: GateLimits | None = None,
               force: bool = False) -> Verdict:
    """The gate for a fleet: the fleet's own reasons (timing, separation) first, then each
    vehicle's :func:`~groundstation.pipeline.checks.gate` (named by vehicle). A separation
    conflict is never lifted by ``force``: an override is for one vehicle's risk, not two."""
    reasons = list(r for r in (fc.timing, fc.separation) if r)
    final = tuple(reasons)
    notes: list[str] = []
    est = 0.0
    for v, c in zip(fc.fleet.doc.vehicles, fc.checks, strict=False):  # checks: () when not alone
        facts = None if vehicles is None else vehicles.get(v.sysid)
        one = gate(c, stage=stage, vehicle=facts, aboard=None if aboard is None else aboard.get(v.sysid),  # type: ignore[arg-type]
                   limits=limits, force=force)
        reasons += [f"vehicle {v.name}: {r}" for r in one.reasons]
        final += tuple(f"vehicle {v.name}: {r}" for r in one.final)
        notes += [f"vehicle {v.name}: {n}" for n in one.notes]
        est = max(est, v.launch_s + (c.estimate_s if math.isfinite(c.estimate_s) else 0.0))
    return Verdict(stage=stage, reasons=tuple(reasons), notes=tuple(notes),  # type: ignore[arg-type]
                   forced=force and bool(reasons), estimate_s=est, final=final)


def run_fleet_verify(op: OpenedFleet, *, controllers: tuple[str, ...] = ("pid", "lqr", "elqr"), dt: float = 0.02,
                     seed: int | None = 0, calm: bool = False) -> Any:
    """All vehicles flown together (:func:`sitl.fleet.verify_fleet`)."""
    from sitl.dynamics import Disturbance
    from sitl.fleet import FlyingVehicle, verify_fleet

    if not (math.isfinite(dt) and 0 < dt <= 0.5):
        raise PipelineError(f"--dt: expected a step in (0, 0.5] s, got {dt}")
    fl = [FlyingVehicle(name=v.name, scenario=sc, path=v.waypoints, flown=flown(sc, v.waypoints), launch_s=v.launch_s)
          for v, sc in zip(op.doc.vehicles, op.scenarios, strict=True)]
    try:
        return verify_fleet(fl, rng=np.random.default_rng(seed), min_separation_m=op.doc.min_separation_m,
                            controllers=controllers, dt=dt, disturbance=Disturbance.calm() if calm else None)
    except ValueError as e:
        raise PipelineError(f"{op.path}: {e}") from None


# ----------------------------------------------------------------------------- link and flight
@dataclass(frozen=True, kw_only=True, eq=False)
class FleetFlight:
    """How a fleet's flight went: the upload verdict and per vehicle (by sysid) its
    flight report, or the exception that ended its flight (a refusal, a lost link)."""

    verdict: Verdict
    reports: dict[int, Any]

    @property
    def completed(self) -> int:
        return sum(1 for r in self.reports.values() if getattr(r, "outcome", None) == "landed")


async def connect_fleet(url: str, sysids: tuple[int, ...], *, timeout_s: float = 10.0,
                        signing_key: Any = None) -> dict[int, Any]:
    """One link per vehicle (``LinkConfig.target_system``), all to the same ``url``."""
    from groundstation.link import LinkConfig, Vehicle

    out: dict[int, Any] = {}
    try:
        for sid in sysids:
            out[sid] = await Vehicle.connect(url, config=LinkConfig(target_system=sid), signing_key=signing_key,
                                             timeout_s=timeout_s)
    except BaseException:
        for v in out.values():
            await v.close()
        raise
    return out


async def upload_fleet(links: dict[int, Any], fc: FleetCheck, *, force: bool = False,
                       limits: GateLimits | None = None, verify: bool = True) -> Verdict:
    """The fleet gate at ``upload`` (each vehicle's state asked), then every mission to its
    vehicle, each verified by read-back. Raises :class:`Refused` naming the first reason."""
    from groundstation.pipeline.errors import Refused
    from groundstation.pipeline.vehicle import upload, vehicle_facts

    facts = {sid: await vehicle_facts(v) for sid, v in links.items()}
    verdict = fleet_gate(fc, stage="upload", vehicles=facts, limits=limits, force=force)
    if not verdict.allowed:
        raise Refused(verdict)
    for v, c in zip(fc.fleet.doc.vehicles, fc.checks, strict=True):
        await upload(links[v.sysid], c, force=force, limits=limits, verify=verify)
    return verdict


async def fly_fleet(links: dict[int, Any], fc: FleetCheck, *, time_scale: float = 1.0, force: bool = False,
                    limits: GateLimits | None = None, verify: bool = True, upload_missions: bool = True,
                    timeout_s: float | None = None, on_status: Any = None) -> FleetFlight:
    """Upload every mission (gated), then start each vehicle at its launch time plus its
    :func:`departure_s` (the plan's seconds times ``time_scale`` wall seconds: 1 for real
    vehicles, 1/speedup for an emulator) through the gate at ``start``, and follow all
    until landed."""
    from groundstation.pipeline.vehicle import fly

    verdict = (await upload_fleet(links, fc, force=force, limits=limits, verify=verify) if upload_missions
               else fleet_gate(fc, stage="upload", limits=limits, force=force))
    if not verdict.allowed:
        from groundstation.pipeline.errors import Refused

        raise Refused(verdict)
    loop = asyncio.get_running_loop()
    t0 = loop.time()

    async def one(v: PlannedVehicle, c: MissionCheck) -> Any:
        await asyncio.sleep(max(0.0, t0 + (v.launch_s + departure_s(v)) * time_scale - loop.time()))
        cb = None if on_status is None else (lambda s, sid=v.sysid: on_status(sid, s))
        return await fly(links[v.sysid], c, force=force, limits=limits, verify=verify, upload_mission=False,
                         timeout_s=timeout_s, on_status=cb)

    results = await asyncio.gather(*(one(v, c) for v, c in zip(fc.fleet.doc.vehicles, fc.checks, strict=True)),
                                   return_exceptions=True)
    reports: dict[int, Any] = {}
    for v, r in zip(fc.fleet.doc.vehicles, results, strict=True):
        if isinstance(r, BaseException) and not isinstance(r, Exception):
            raise r
        reports[v.sysid] = r
    return FleetFlight(verdict=verdict, reports=reports)


def start_builtin_fleet(op: OpenedFleet, *, speedup: float = 1.0, seed: int = 0) -> tuple[Any, str]:
    """A fleet emulator for ``op`` on a free loopback port, in a thread of its own (its
    simulation must not stall the links' loop), each vehicle on its launch point with
    its plan's sysid: the started :class:`~sitl.emulator.fleet.FleetEmulatorThread` and
    the URL to reach it."""
    from sitl.emulator.config import config_for_scenario
    from sitl.emulator.fleet import FleetEmulator, FleetEmulatorThread, fleet_configs

    base = config_for_scenario(op.scenario, speedup=speedup)
    starts = [(float(v.waypoints[0][0]), float(v.waypoints[0][1])) for v in op.doc.vehicles]
    cfgs = [replace(c, sysid=v.sysid) for c, v in
            zip(fleet_configs(base, len(starts), launch_xy=starts), op.doc.vehicles, strict=True)]
    th = FleetEmulatorThread(FleetEmulator(cfgs, "udpin:127.0.0.1:0", scenario=op.scenario,
                                           rng=np.random.default_rng(seed),
                                           separation_m=op.doc.min_separation_m)).start()
    return th, f"udpout:127.0.0.1:{th.addresses[0][1]}"


# ----------------------------------------------------------------------------- the app's fleet
def nearest_separations(positions: dict[int, np.ndarray | None]) -> dict[int, float]:
    """Each vehicle's distance (m) to the nearest other vehicle whose position is known
    (``nan`` when its own is unknown or it is alone)."""
    known = {k: np.asarray(p, dtype=float) for k, p in positions.items() if p is not None}
    out: dict[int, float] = {}
    for k in positions:
        if k not in known:
            out[k] = math.nan
            continue
        d = [float(np.linalg.norm(known[k] - p)) for j, p in known.items() if j != k]
        out[k] = min(d) if d else math.nan
    return out


@dataclass(frozen=True)
class FleetRow:
    """What the app's fleet table shows of one vehicle."""

    sysid: int
    name: str
    connected: bool
    link_ok: bool
    armed: bool
    mode: str
    battery_pct: float
    current: int
    total: int
    nearest_m: float
    position: np.ndarray | None


class FleetSession:
    """The app's fleet: one link per vehicle of a fleet plan (to ``url``, or to a built-in
    fleet emulator), the fleet's check, and every action through the fleet gate or, for
    one vehicle, through the same pipeline functions as the single vehicle's
    (:func:`groundstation.pipeline.vehicle.command`, ``start``).

    Coroutines run on the app's asyncio loop; link errors propagate as
    :class:`groundstation.link.LinkError`, refusals as :class:`Refused`.
    """

    def __init__(self, fleet: OpenedFleet, *, url: str | None = None, speedup: float = 1.0, seed: int = 0,
                 limits: GateLimits | None = None, connect_timeout_s: float = 10.0) -> None:
        self.fleet = fleet
        self.requested_url = url
        self.url = url or ""
        self.speedup = speedup
        self.seed = seed
        self.limits = limits or GateLimits()
        self.connect_timeout_s = connect_timeout_s
        self.links: dict[int, Any] = {}
        self.emulator: Any = None  # sitl.emulator.fleet.FleetEmulatorThread
        self.check: FleetCheck | None = None
        self.uploaded = False
        self._launches: list[asyncio.Task] = []

    @property
    def sysids(self) -> tuple[int, ...]:
        return tuple(v.sysid for v in self.fleet.doc.vehicles)

    @property
    def connected(self) -> bool:
        return bool(self.links)

    @property
    def armed(self) -> bool:
        return any(v.telemetry.status.armed for v in self.links.values())

    @property
    def time_scale(self) -> float:
        """Wall seconds per plan second of the launch times: 1 on real vehicles, 1/speedup
        on the built-in emulator (which runs that much faster)."""
        return 1.0 if self.requested_url else 1.0 / self.speedup

    def run_check(self, *, rng: np.random.Generator | None = None) -> FleetCheck:
        """The fleet's check (separation, timing, every mission alone): CPU work, for a thread."""
        self.check = check_fleet(self.fleet, rng=rng if rng is not None else np.random.default_rng(self.seed))
        return self.check

    # -- lifecycle --------------------------------------------------------------------
    async def connect(self) -> str:
        if self.connected:
            return self.url
        if self.requested_url is None:
            self.emulator, self.url = await asyncio.to_thread(start_builtin_fleet, self.fleet, speedup=self.speedup,
                                                              seed=self.seed)
        try:
            self.links = await connect_fleet(self.url, self.sysids, timeout_s=self.connect_timeout_s)
        except BaseException:
            self._stop_emulator()
            raise
        return self.url

    def _stop_emulator(self) -> None:
        if self.emulator is not None:
            self.emulator.stop()
        self.emulator = None
        if self.requested_url is None:
            self.url = ""

    async def close(self) -> None:
        for t in self._launches:
            t.cancel()
        self._launches.clear()
        links, self.links = self.links, {}
        for v in links.values():
            await v.close()
        self._stop_emulator()
        self.uploaded = False

    def _need(self, sysid: int | None = None) -> Any:
        from groundstation.link.errors import LinkError

        if not self.links:
            raise LinkError("not connected (press c to connect)")
        if sysid is not None and sysid not in self.links:
            raise PipelineError(f"no vehicle with sysid {sysid} in this fleet")
        return self.links if sysid is None else self.links[sysid]

    def _need_check(self) -> FleetCheck:
        if self.check is None:
            raise PipelineError("the fleet is not checked yet (it is checked when opened)")
        return self.check

    # -- state ------------------------------------------------------------------------
    def positions(self) -> dict[int, np.ndarray | None]:
        """Each vehicle's position in the scenario's local ENU frame (m), if known."""
        from missions.convert import geodetic_to_enu

        home = self.fleet.scenario.home
        out: dict[int, np.ndarray | None] = {}
        for sid in self.sysids:
            link = self.links.get(sid)
            p = link.telemetry.status.position if link is not None else None
            out[sid] = (None if p is None else
                        np.asarray(geodetic_to_enu(home, p.lat_deg, p.lon_deg, p.alt_amsl_m), dtype=float).reshape(3))
        return out

    def rows(self) -> list[FleetRow]:
        pos = self.positions()
        near = nearest_separations(pos)
        out = []
        for v in self.fleet.doc.vehicles:
            link = self.links.get(v.sysid)
            st = link.telemetry.status if link is not None else None
            bat = st.battery.remaining_pct if st is not None and st.battery is not None else math.nan
            chk = self.check.checks[self.fleet.index(v.sysid)] if self.check is not None and self.check.checks \
                else None
            total = len(chk.mission.items) if chk is not None else 0
            out.append(FleetRow(sysid=v.sysid, name=v.name, connected=link is not None,
                                link_ok=bool(st is not None and st.link_ok), armed=bool(st is not None and st.armed),
                                mode=st.mode if st is not None else "", battery_pct=bat,
                                current=st.mission.current if st is not None else 0, total=total,
                                nearest_m=near[v.sysid], position=pos[v.sysid]))
        return out

    # -- actions ----------------------------------------------------------------------
    async def upload_verdict(self) -> Verdict:
        """What the fleet gate says to uploading every mission now (no upload)."""
        from groundstation.pipeline.vehicle import vehicle_facts

        links = self._need()
        facts = {sid: await vehicle_facts(v) for sid, v in links.items()}
        return fleet_gate(self._need_check(), stage="upload", vehicles=facts, limits=self.limits)

    async def upload(self, *, force: bool = False) -> Verdict:
        """Every mission to its vehicle (the fleet gate first; each verified by read-back)."""
        verdict = await upload_fleet(self._need(), self._need_check(), force=force, limits=self.limits)
        self.uploaded = True
        return verdict

    async def start_verdict(self, sysid: int) -> Verdict:
        """The gate at ``start`` for one vehicle: its mission read back, its state now."""
        from groundstation.pipeline.vehicle import start_verdict

        fc = self._need_check()
        return await start_verdict(self._need(sysid), fc.checks[self.fleet.index(sysid)], limits=self.limits)

    async def start(self, *, force: bool = False,
                    on_launch: Callable[[int, str, bool], None] | None = None) -> list[str]:
        """Start every vehicle at its launch time plus its :func:`departure_s` (from now,
        scaled by :attr:`time_scale`), each through the gate at ``start`` (asked of all
        before the first is armed, and again at each launch); the fleet's own reasons
        (separation, timing) are final.
        Returns a line per vehicle; ``on_launch(sysid, message, failed)`` hears each launch."""
        from groundstation.pipeline.errors import Refused
        from groundstation.pipeline.vehicle import start

        fc = self._need_check()
        links = self._need()
        verdict = fleet_gate(fc, stage="upload", limits=self.limits, force=force)
        if not verdict.allowed:
            raise Refused(verdict)
        for sid in self.sysids:  # every vehicle's gate before the first is armed
            v = await self.start_verdict(sid)
            if not v.ok and (not force or v.final):  # an override lifts a vehicle's own risk only
                raise Refused(v)
        loop = asyncio.get_running_loop()
        t0 = loop.time()

        async def launch(pv: PlannedVehicle, chk: MissionCheck) -> None:
            await asyncio.sleep(max(0.0, t0 + (pv.launch_s + departure_s(pv)) * self.time_scale - loop.time()))
            try:
                await start(links[pv.sysid], chk, force=force, limits=self.limits)
            except Refused as e:
                msg, failed = f"{pv.name}: {e.verdict.refusal()}", True
            except Exception as e:  # a lost link: reported, the other launches go on
                msg, failed = f"{pv.name}: start failed: {type(e).__name__}: {e}", True
            else:
                msg, failed = f"{pv.name} (sysid {pv.sysid}) started", False
            if on_launch is not None:
                on_launch(pv.sysid, msg, failed)

        lines = []
        for pv, chk in zip(self.fleet.doc.vehicles, fc.checks, strict=True):
            self._launches.append(asyncio.ensure_future(launch(pv, chk)))
            lines.append(f"{pv.name} (sysid {pv.sysid}) starts at +{pv.launch_s + departure_s(pv):.1f} s")
        return lines

    async def command(self, sysid: int, what: str, seq: int | None = None) -> str:
        """An in-flight command to one vehicle (:func:`groundstation.pipeline.vehicle.command`)."""
        from groundstation.pipeline.vehicle import command

        name = self.fleet.doc.vehicles[self.fleet.index(sysid)].name
        return f"{name}: " + await command(self._need(sysid), what, seq)


__all__ = ["FleetCheck", "OpenedFleet", "TIMING_TOLERANCE_S", "check_fleet", "fleet_gate", "fleet_params", "flown", "departure_s",
           "is_fleet_plan_file", "load_fleet", "make_timing", "open_fleet_plan", "plan_document", "plan_summary",
           "planned_tracks", "run_fleet_plan", "run_fleet_verify", "separation_reason", "summary_text",
           "timing_reason", "write_fleet_plan", "FleetFlight", "connect_fleet", "upload_fleet", "fly_fleet", "FleetRow", "FleetSession",
           "nearest_separations", "start_builtin_fleet"]
