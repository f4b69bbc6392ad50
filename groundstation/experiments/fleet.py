"""``bench fleet``: fleets crossing each other, planned, deconflicted and flown (issue 23).

For every scenario and fleet size ``n`` the fleet is :func:`planners.fleet.crossing_fleet`
(starts along the west edge, goals along the east edge in reverse order, so that every
path crosses every other); each run plans it with its own child of the seed's generator
(:func:`groundstation.pipeline.fleet.run_fleet_plan`) and, for the first ``fly_runs``
runs, flies it on the emulator (:func:`sitl.emulator.fleet.fly_offline`: the emulator's
vehicles, mission executors, flight model and separation count, without the network,
as fast as the CPU allows). Reported per scenario and size:

* plan time: mean and worst wall-clock time of the fleet plan (solo plans included), and
  the mean CPU time of this process (``time.process_time``: on a shared machine, the
  part of the wall time that was ours);
* success: deconflicted plans / runs;
* extra length against each vehicle planned alone: total (sum of lengths / sum of solo
  lengths - 1, mean over runs) and worst vehicle (largest length / solo - 1 over runs);
* least separation planned (over the planned tracks) and flown (on the emulator);
* separation losses and collisions on the emulator, missions completed / flown;
* offset: the largest difference, over vehicles and flown runs, between when a vehicle
  passed a waypoint of its path and when its planned timing does (:func:`time_offsets`;
  vehicles started at their launch time plus :func:`~groundstation.pipeline.fleet.departure_s`,
  as the ground station starts them).

Runs are serial: time is what is measured.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from groundstation.experiments.errors import ExperimentInputError

DEFAULT_VEHICLES = (2, 5, 10, 20)
DEFAULT_SCENARIOS = ("map1", "env3")
#: The issue's targets: planning time for 10 and 20 vehicles (s).
TARGET_PLAN_S = {10: 5.0, 20: 20.0}


@dataclass(frozen=True, kw_only=True)
class FleetBenchSettings:
    vehicles: tuple[int, ...] = DEFAULT_VEHICLES
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    runs: int = 10
    fly_runs: int | None = None  # None: every run
    seed: int = 0
    strategy: str = "layers"

    def __post_init__(self) -> None:
        if not self.vehicles or any(n < 1 or n > 255 for n in self.vehicles):
            raise ExperimentInputError("--vehicles needs fleet sizes 1..255, e.g. 2,5,10,20")
        if self.runs < 1:
            raise ExperimentInputError(f"--runs must be >= 1, got {self.runs}")
        if self.fly_runs is not None and self.fly_runs < 0:
            raise ExperimentInputError(f"--fly-runs must be >= 0, got {self.fly_runs}")
        if not self.scenarios:
            raise ExperimentInputError("--scenarios needs at least one scenario")

    @property
    def flown(self) -> int:
        return self.runs if self.fly_runs is None else min(self.fly_runs, self.runs)


def time_offsets(ref: Any, track: np.ndarray, start_s: float) -> np.ndarray:
    """Flown minus planned time (s) at every waypoint of the path as flown (the launch
    point and touchdown left out): the time the vehicle passes closest to the waypoint
    (``track``: (k, 4) seconds since its start and position; started ``start_s`` after its
    launch) minus the time its reference ``ref`` does. Positive: late."""
    if len(track) == 0:
        return np.zeros(0)
    out = []
    for w in ref.waypoints[1:-1]:
        flown_t = float(track[int(np.argmin(np.linalg.norm(track[:, 1:] - w, axis=1))), 0]) + start_s
        out.append(flown_t - float(ref.t[int(np.argmin(np.linalg.norm(ref.pos - w, axis=1)))]))
    return np.array(out)


def _fly(sc: Any, plan: Any) -> dict[str, Any]:
    """The plan flown on the emulator (offline): separation, losses, collisions, completed,
    and how far each vehicle's flight was from its planned timing."""
    from dataclasses import replace

    from groundstation.pipeline.fleet import flown
    from missions.convert import path_to_mission
    from planners.fleet import vehicle_scenario
    from sitl.emulator.config import config_for_scenario
    from sitl.emulator.fleet import FleetEmulator, fleet_configs, fly_offline
    from sitl.fleet import reference_of

    ms = plan.members
    refs = [reference_of(flown(replace(sc, vehicle=m.vehicle.limits or sc.vehicle), m.path),
                         m.vehicle.limits or sc.vehicle, plan.params.dt) for m in ms]
    # started at the departure of their timing, as the ground station starts them
    # (groundstation.pipeline.fleet.departure_s)
    departures = [float(r.waypoint_times[0]) for r in refs]
    base = config_for_scenario(sc)
    cfgs = fleet_configs(base, len(ms), launch_xy=[(m.path[0][0], m.path[0][1]) for m in ms])
    fe = FleetEmulator(cfgs, "udpin:127.0.0.1:0", scenario=sc, separation_m=plan.params.min_separation_m)
    missions = {c.sysid: path_to_mission(vehicle_scenario(sc, m.vehicle), m.path).items
                for c, m in zip(cfgs, ms, strict=True)}
    launches = {c.sysid: m.launch_s + d for c, m, d in zip(cfgs, ms, departures, strict=True)}
    longest = max(m.arrival_s for m in ms)
    t0 = time.perf_counter()
    out = fly_offline(fe, missions, launches, max_s=1.5 * longest + 120.0)
    st = out.status
    offsets = [time_offsets(r, out.tracks.get(c.sysid, np.zeros((0, 4))), d)
               for c, r, d in zip(cfgs, refs, departures, strict=True)]
    worst = [float(o[np.argmax(np.abs(o))]) if len(o) else math.nan for o in offsets]
    return {"flown_min_separation_m": st.least_separation_m, "separation_losses": st.separation_losses,
            "collisions": st.collisions, "completed": len(out.completed), "flown": len(ms),
            "time_offsets_s": worst, "time_offset_s": max((abs(w) for w in worst if math.isfinite(w)), default=math.nan),
            "sim_s": out.sim_s, "fly_wall_s": time.perf_counter() - t0}


def _run(sc: Any, n: int, settings: FleetBenchSettings, rng: np.random.Generator, fly: bool) -> dict[str, Any]:
    from groundstation.pipeline import fleet as fl
    from planners.fleet import crossing_fleet

    vehicles = tuple(crossing_fleet(sc, n))
    t0, c0 = time.perf_counter(), time.process_time()
    plan = fl.run_fleet_plan(sc, vehicles, fl.fleet_params(strategy=settings.strategy), rng=rng)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ok = [m for m in plan.members if m.status == "exact"]
    solo = sum(m.solo_length_m for m in ok)
    extra = [m.length_m / m.solo_length_m - 1 for m in ok if m.solo_length_m > 0]
    row: dict[str, Any] = {
        "status": plan.status, "reason": plan.reason, "plan_s": wall, "plan_cpu_s": cpu, "solo_s": plan.solo_runtime_s,
        "total_extra": (sum(m.length_m for m in ok) / solo - 1) if solo > 0 else math.nan,
        "worst_extra": max(extra, default=math.nan), "planned_min_separation_m": plan.min_separation_m,
        "layers": [m.layer for m in plan.members], "delays_s": [m.delay_s for m in plan.members],
    }
    if fly and plan.success:
        row.update(_fly(sc, plan))
    return row


def _agg(rows: list[dict[str, Any]], n: int) -> dict[str, Any]:
    def vals(k: str) -> list[float]:
        return [float(r[k]) for r in rows if k in r and r[k] is not None and math.isfinite(float(r[k]))]

    flown = [r for r in rows if "flown" in r]
    return {
        "vehicles": n, "runs": len(rows), "success": sum(r["status"] == "exact" for r in rows),
        "plan_s_mean": float(np.mean(vals("plan_s"))), "plan_s_max": max(vals("plan_s")),
        "plan_cpu_s_mean": float(np.mean(vals("plan_cpu_s"))), "plan_cpu_s_max": max(vals("plan_cpu_s")),
        "total_extra_mean": float(np.mean(vals("total_extra"))) if vals("total_extra") else math.nan,
        "worst_extra_max": max(vals("worst_extra"), default=math.nan),
        "planned_min_separation_m": min(vals("planned_min_separation_m"), default=math.nan),
        "flown_runs": len(flown),
        "flown_min_separation_m": min(vals("flown_min_separation_m"), default=math.nan),
        "separation_losses": sum(int(r["separation_losses"]) for r in flown),
        "collisions": sum(int(r["collisions"]) for r in flown),
        "completed": sum(int(r["completed"]) for r in flown), "missions_flown": sum(int(r["flown"]) for r in flown),
        "time_offset_s": max(vals("time_offset_s"), default=math.nan),
        "target_plan_s": TARGET_PLAN_S.get(n),
    }


@dataclass(frozen=True, kw_only=True)
class FleetBenchReport:
    settings: FleetBenchSettings
    table: dict[str, list[dict[str, Any]]]
    runs: dict[str, list[list[dict[str, Any]]]]

    def to_dict(self) -> dict[str, Any]:
        return {"settings": asdict(self.settings), "table": self.table, "runs": self.runs}

    def text(self) -> str:
        head = (f"{'scenario':<9} {'n':>3} {'ok':>5} {'plan s':>7} {'max s':>7} {'cpu s':>7} {'extra':>7} {'worst':>7} "
                f"{'sep plan':>8} {'sep flown':>9} {'losses':>6} {'coll':>5} {'completed':>9} {'offset':>7}")
        lines = [head]
        for name, rows in self.table.items():
            for a in rows:
                comp = f"{a['completed']}/{a['missions_flown']}" if a["flown_runs"] else "-"
                lines.append(
                    f"{name:<9} {a['vehicles']:>3} {a['success']:>2}/{a['runs']:<2} {a['plan_s_mean']:>7.2f} "
                    f"{a['plan_s_max']:>7.2f} {a['plan_cpu_s_mean']:>7.2f} {100 * a['total_extra_mean']:>6.1f}% {100 * a['worst_extra_max']:>6.1f}% "
                    f"{_f(a['planned_min_separation_m'])} {_f(a['flown_min_separation_m'], 9)} "
                    f"{a['separation_losses'] if a['flown_runs'] else '-':>6} "
                    f"{a['collisions'] if a['flown_runs'] else '-':>5} {comp:>9} "
                    f"{_s(a.get('time_offset_s', math.nan))}")
        return "\n".join(lines)


def _s(v: float, w: int = 7) -> str:
    return f"{v:>{w - 2}.1f} s" if math.isfinite(v) else f"{'-':>{w}}"


def _f(v: float, w: int = 8) -> str:
    return f"{v:>{w - 2}.2f} m" if math.isfinite(v) else f"{'-':>{w}}"


def run_fleet_bench(settings: FleetBenchSettings, *, on_run: Any = None) -> FleetBenchReport:
    """Every scenario x size x run; ``on_run(scenario, n, run, row)`` sees each run's row."""
    from groundstation.experiments.common import load

    table: dict[str, list[dict[str, Any]]] = {}
    runs: dict[str, list[list[dict[str, Any]]]] = {}
    root = np.random.default_rng(settings.seed)
    for name in settings.scenarios:
        sc = load(name)
        table[name], runs[name] = [], []
        for n in settings.vehicles:
            rows = []
            for i, rng in enumerate(root.spawn(settings.runs)):
                rows.append(_run(sc, n, settings, rng, fly=i < settings.flown))
                if on_run is not None:
                    on_run(name, n, i, rows[-1])
            table[name].append(_agg(rows, n))
            runs[name].append(rows)
    return FleetBenchReport(settings=settings, table=table, runs=runs)


__all__ = ["FleetBenchReport", "FleetBenchSettings", "run_fleet_bench"]
