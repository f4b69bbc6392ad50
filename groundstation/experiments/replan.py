"""``uavplan bench replan``: flights through a changing world, with and without replanning.

Each trial draws (from its own child of the seed's generator) a timing of the scenario's
events: the phases of the moving obstacles uniformly in [0, 2 pi), and each timed zone's
appearance at ``U(0.5, 1.5)`` times its file's ``appear_s`` (the zones sit on the route
the vehicle starts with). The route is planned on what is known before take-off (the
static part: no moving obstacles, no zones), checked by the pipeline's gate and flown on
the built-in emulator at ``speedup`` with :func:`groundstation.replan.monitor.fly_replanning`,
and the same trial again without replanning (the baseline row).

Per scenario and mode: missions completed (landed within 5 m of the goal; a hold that
times out is not completed), collisions and clearance violations (the emulator's counts,
:mod:`sitl.emulator.world`), replans per flight, the latency from the report that revealed
a conflict to the new mission's start being accepted (median and p95, wall and vehicle
seconds), and the mean extra length of the flown track (the emulator's odometer) over the
oracle's: the flown polyline of a mission planned knowing every event before take-off (the
zones as static obstacles, the moving obstacles' true motion).

The emulator runs in a process of its own (:class:`sitl.emulator.process.EmulatorProcess`),
as a vehicle runs on its own processor: the ground station's planning does not stall the
vehicle's clock or its side of the link (sharing one interpreter, it did: the latencies of
the first runs included the vehicle's stalls).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.experiments.common import load
from groundstation.experiments.errors import ExperimentInputError
from planners.scenario import Scenario

DEFAULT_SCENARIOS = ("env4", "env3-popup", "map1-popup")
GOAL_TOLERANCE_M = 5.0
BENCH_LINK_TIMEOUT_S = 10.0


@dataclass(frozen=True, kw_only=True)
class ReplanBenchSettings:
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    trials: int = 100
    seed: int = 0
    speedup: float = 4.0
    baseline: bool = True
    replanning: bool = True
    horizon_s: float = 12.0
    margin_m: float = 3.0
    traffic_margin: str = "cylinder"  # ReplanParams.traffic_margin

    def meta(self) -> dict[str, Any]:
        """What a runs journal must match to be resumed (not ``trials``: more extend it)."""
        d = dataclasses.asdict(self)
        del d["trials"]
        return d

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ExperimentInputError("--trials must be >= 1")
        if not (self.replanning or self.baseline):
            raise ExperimentInputError("--no-replan with --no-baseline leaves nothing to fly")
        if not (math.isfinite(self.speedup) and 0 < self.speedup <= 50):
            raise ExperimentInputError("--speedup must be in (0, 50]")
        from groundstation.replan.predict import TRAFFIC_MARGINS

        if self.traffic_margin not in TRAFFIC_MARGINS:
            raise ExperimentInputError(f"--traffic-margin: expected {' or '.join(TRAFFIC_MARGINS)}, "
                                       f"got {self.traffic_margin!r}")


def trial_scenario(sc: Scenario, rng: np.random.Generator) -> Scenario:
    """The scenario with this trial's event timing."""
    mo = tuple(dataclasses.replace(m, phase=float(rng.uniform(0, 2 * math.pi)),
                                   phase_z=float(rng.uniform(0, 2 * math.pi))) for m in sc.moving_obstacles)
    zs = tuple(dataclasses.replace(z, appear_s=float(z.appear_s * rng.uniform(0.5, 1.5)),
                                   disappear_s=z.disappear_s) for z in sc.timed_zones)
    return dataclasses.replace(sc, moving_obstacles=mo, timed_zones=zs)


def _planner(sc: Scenario) -> str:
    return "fpapf" if sc.kind == "obstacles" else "ahapso"


def oracle_length(sc: Scenario, rng: np.random.Generator) -> float:
    """Length of the flown polyline of the mission planned knowing every event."""
    from groundstation.pipeline.build import build_mission
    from missions.convert import flown_path
    from planners.plan import plan

    full = sc.with_zones()
    r = plan(full, _planner(full), rng=rng)
    if r.status != "exact":
        return math.nan
    fp = flown_path(full, build_mission(full, r.path).mission)
    return float(np.linalg.norm(np.diff(fp, axis=0), axis=1).sum())


async def fly_trial(sc: Scenario, *, replanning: bool, speedup: float, rng: np.random.Generator,
                    horizon_s: float = 12.0, margin_m: float = 3.0,
                    traffic_margin: str = "cylinder") -> dict[str, Any]:
    """One flight on the emulator; the row of the trial."""
    from groundstation.link import Vehicle
    from groundstation.link.connection import LinkConfig
    from groundstation.pipeline import vehicle as ops
    from groundstation.pipeline.build import build_mission
    from groundstation.pipeline.checks import check_mission
    from groundstation.replan.monitor import fly_replanning
    from groundstation.replan.predict import ReplanParams
    from groundstation.replan.replanner import GATE_CONTROLLERS, static_part
    from planners.plan import plan
    from sitl.emulator.process import EmulatorProcess

    plan_rng, fly_rng = rng.spawn(2)
    st = static_part(sc)
    r = plan(st, _planner(st), rng=plan_rng)
    built = build_mission(st, r.path)
    # the pre-flight gate with the in-flight gate's flyability check (ELQR only: a path
    # it flies passes the full gate too; the three controllers take 26 s on map1's route)
    chk = check_mission(built.mission, scenario=st, path=built.path, rng=np.random.default_rng(0),
                        controllers=GATE_CONTROLLERS)
    est = chk.estimate_s
    timeout = 3.0 * est / speedup + 60.0
    # the vehicle in its own process: planning in this one does not slow its clock or link
    # Link-loss timeouts of 10 s on both sides (PX4's COM_DL_LOSS_T) rather than the
    # ground station's 2 s and the emulator's 5 s: on two cores shared with other jobs a
    # niced process can go unscheduled for seconds, and the benchmark judges replanning,
    # not the link's failsafes.
    cfg = dataclasses.replace(ops.emulator_config(sc, built.mission, speedup=speedup),
                              gcs_timeout_s=BENCH_LINK_TIMEOUT_S)
    emu = EmulatorProcess(cfg, ["udpin:127.0.0.1:0"], scenario=sc)
    await asyncio.to_thread(emu.start)
    row: dict[str, Any] = {"mode": "replan" if replanning else "baseline"}
    t0 = time.monotonic()
    try:
        v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=30,
                                  config=LinkConfig(link_timeout_s=BENCH_LINK_TIMEOUT_S))
        recs: list[Any] = []  # kept when the flight ends in an error too
        try:
            if replanning:
                params = ReplanParams(horizon_s=horizon_s, margin_m=margin_m, traffic_margin=traffic_margin)
                rep, _ = await fly_replanning(v, chk, params=params, rng=fly_rng, timeout_s=timeout,
                                              on_record=recs.append)
            else:
                rep = await ops.fly(v, chk, timeout_s=timeout)
            row["outcome"] = rep.outcome
        except Exception as err:  # a failed flight is a row, not the end of the benchmark
            row["outcome"] = f"error: {err}"
        finally:
            await v.close()
    finally:
        final = await asyncio.to_thread(emu.stop)
    if final is None:
        raise RuntimeError("the emulator process died during the flight")
    st_, world = final
    e, n, _ = st_.position_enu
    done = [x for x in recs if x.outcome in ("replanned", "resumed")]
    row.update(
        wall_s=time.monotonic() - t0,
        completed=row["outcome"] == "landed" and math.hypot(e - sc.goal[0], n - sc.goal[1]) <= GOAL_TOLERANCE_M,
        collisions=world.collisions, violations=world.violations, odometer_m=world.odometer_m,
        min_clearance_m=world.min_clearance_m if math.isfinite(world.min_clearance_m) else None,
        incidents=[f"{i.kind} at t={i.world_s:.1f} s ({i.what})" for i in world.incidents],
        replans=len(done),
        holds=sum(1 for x in recs if x.outcome == "hold"),
        shortened=sum(1 for x in recs if x.outcome == "shortened"),
        latency_wall_s=[x.latency_wall_s for x in done],
        latency_sim_s=[x.latency_sim_s for x in done],
        plan_s=[x.plan_s for x in done], gate_s=[x.gate_s for x in done], upload_s=[x.upload_s for x in done],
        causes=[x.line() for x in recs])
    return row


@dataclass(frozen=True, kw_only=True)
class ReplanReport:
    settings: ReplanBenchSettings
    rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)  # "scenario/mode" -> trials
    errors: list[str] = field(default_factory=list)  # flights that raised (not counted in rows)

    def summary(self) -> list[dict[str, Any]]:
        out = []
        for key, trials in self.rows.items():
            name, mode = key.split("/")
            lw = [x for t in trials for x in t["latency_wall_s"]]
            ls = [x for t in trials for x in t["latency_sim_s"]]
            extra = [t["odometer_m"] / t["oracle_m"] - 1 for t in trials
                     if t["completed"] and t.get("oracle_m") is not None and t["oracle_m"] > 0]
            out.append({
                "scenario": name, "mode": mode, "trials": len(trials),
                "completed_pct": 100.0 * sum(t["completed"] for t in trials) / len(trials),
                "collisions": sum(t["collisions"] for t in trials),
                "violations": sum(t["violations"] for t in trials),
                "flights_with_incident": sum(1 for t in trials if t["collisions"] or t["violations"]),
                "replans_per_flight": float(np.mean([t["replans"] for t in trials])),
                "holds": sum(t["holds"] for t in trials),
                # shorter routes taken in flight (replanner.shorten; not replans); rows of
                # journals from before it have none
                "shortened_per_flight": float(np.mean([t.get("shortened", 0) for t in trials])),
                "latency_wall_median_s": _q(lw, 50), "latency_wall_p95_s": _q(lw, 95),
                "latency_sim_median_s": _q(ls, 50), "latency_sim_p95_s": _q(ls, 95),
                "extra_length_mean_pct": 100.0 * float(np.mean(extra)) if extra else math.nan,
            })
        return out

    def text(self) -> str:
        head = (f"{'scenario':<11} {'mode':<8} {'n':>3} {'done%':>6} {'coll':>4} {'viol':>4} {'repl/fl':>7} "
                f"{'short/fl':>8} {'holds':>5} {'lat wall med/p95 s':>18} {'lat sim med/p95 s':>17} {'extra%':>7}")
        st = self.settings
        lines = [f"bench replan: speedup {st.speedup:g}, seed {st.seed}, horizon {st.horizon_s:g} s, "
                 f"margin {st.margin_m:g} m, traffic margin {st.traffic_margin}", head]
        for s in self.summary():
            lines.append(
                f"{s['scenario']:<11} {s['mode']:<8} {s['trials']:>3} {s['completed_pct']:>6.1f} "
                f"{s['collisions']:>4} {s['violations']:>4} {s['replans_per_flight']:>7.2f} "
                f"{s['shortened_per_flight']:>8.2f} {s['holds']:>5} "
                f"{s['latency_wall_median_s']:>8.2f}/{s['latency_wall_p95_s']:<9.2f} "
                f"{s['latency_sim_median_s']:>7.2f}/{s['latency_sim_p95_s']:<9.2f} {s['extra_length_mean_pct']:>7.1f}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"settings": dataclasses.asdict(self.settings), "summary": self.summary(), "trials": self.rows,
                "errors": self.errors}


def _q(x: list[float], q: float) -> float:
    return float(np.percentile(x, q)) if x else math.nan


@dataclass(frozen=True)
class ReplanTask:
    """One flight of the benchmark (picklable, for :func:`groundstation.experiments.batch.run_tasks`).

    The trial's generator is child ``trial`` of child ``index`` (the scenario's place in
    ``--scenarios``) of ``default_rng(seed)``: it does not depend on the number of trials,
    the executor or the order of completion, so more trials extend a run (``--resume``).
    """

    key: str
    scenario: str
    index: int
    trial: int
    replanning: bool
    seed: int
    speedup: float
    horizon_s: float
    margin_m: float
    traffic_margin: str = "cylinder"


def trial_rngs(seed: int, index: int, trial: int) -> list[np.random.Generator]:
    """(events, oracle, flight) generators of one trial."""
    child = np.random.default_rng(seed).spawn(index + 1)[index]
    out: list[np.random.Generator] = child.spawn(trial + 1)[trial].spawn(3)
    return out


def run_replan_task(task: ReplanTask) -> dict[str, Any]:
    """Fly one task; its row (JSON-able)."""
    ev_rng, oracle_rng, fly_rng = trial_rngs(task.seed, task.index, task.trial)
    tsc = trial_scenario(load(task.scenario), ev_rng)
    # the oracle is the replanning row's yardstick; the baseline's length is not compared
    oracle = oracle_length(tsc, oracle_rng) if task.replanning else math.nan
    row = asyncio.run(fly_trial(tsc, replanning=task.replanning, speedup=task.speedup,
                                rng=fly_rng.spawn(2)[0 if task.replanning else 1], horizon_s=task.horizon_s,
                                margin_m=task.margin_m, traffic_margin=task.traffic_margin))
    row.update(oracle_m=oracle if math.isfinite(oracle) else None, trial=task.trial, scenario=task.scenario,
               speedup=task.speedup)
    return row


def replan_tasks(settings: ReplanBenchSettings) -> list[ReplanTask]:
    modes = tuple(m for m, on in ((True, settings.replanning), (False, settings.baseline)) if on)
    return [ReplanTask(key=f"{name}/{'replan' if r else 'baseline'}/{i}", scenario=name, index=k, trial=i,
                       replanning=r, seed=settings.seed, speedup=settings.speedup, horizon_s=settings.horizon_s,
                       margin_m=settings.margin_m, traffic_margin=settings.traffic_margin)
            for k, name in enumerate(settings.scenarios) for i in range(settings.trials) for r in modes]


def run_replan_bench(settings: ReplanBenchSettings,
                     on_trial: Callable[[str, str, int, dict[str, Any]], None] | None = None, *,
                     executor: str = "serial", workers: int | None = None, runs_file: Any = None,
                     resume: bool = False) -> ReplanReport:
    """Every scenario x trial x mode (replan, baseline), trials seeded by ``seed``.

    ``executor="local"`` flies ``workers`` trials at once (each trial's ground station and
    emulator are processes of their own; a flight at speed-up 1 is mostly waiting, so
    several share two cores; the latencies are measured under that load). ``runs_file``
    journals every finished flight (JSON lines); ``resume`` flies only the missing ones.
    """
    from groundstation.experiments.batch import TaskResult, run_tasks

    for n in settings.scenarios:
        load(n)  # a bad name is bad input before anything flies
    if resume and runs_file is None:
        raise ExperimentInputError("--resume needs --runs-file or --json OUT")
    tasks = replan_tasks(settings)

    def told(r: TaskResult) -> None:
        if on_trial is not None and r.ok:
            v = r.value
            on_trial(v["scenario"], v["mode"], int(v["trial"]), v)
        elif on_trial is not None:
            name, mode, i = r.key.split("/")
            on_trial(name, mode, int(i), {"outcome": f"error: {r.error}", "collisions": 0, "violations": 0,
                                          "replans": 0, "wall_s": r.runtime_s})

    try:
        results = run_tasks(tasks, run_replan_task, executor=executor, workers=workers, results_path=runs_file,
                            resume=resume, meta=settings.meta(), label="flights", on_result=told)
    except ValueError as e:
        raise ExperimentInputError(str(e)) from None
    report = ReplanReport(settings=settings)
    for t, r in zip(tasks, results, strict=True):
        if r.ok:
            report.rows.setdefault(f"{t.scenario}/{'replan' if t.replanning else 'baseline'}", []).append(r.value)
        else:
            report.errors.append(f"{t.key}: {r.error}")
    return report
