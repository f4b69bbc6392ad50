"""The headless end-to-end demo: plan -> verify -> export -> upload -> fly, with files.

``run_demo`` plans map1 and env3 with their default planners
(``groundstation.pipeline.planning.default_planner``: AHAPSO on map1, FPAPF on env3), verifies both paths with
ELQR, exports ``.waypoints``, ``.plan`` and ``.kml`` (FPAPF's trace simplified first),
starts the built-in emulator, uploads each mission (verified by reading it back), flies
it at speed-up until the vehicle has landed, writes PNG plots (and a Rerun recording
when the recorder is available) and returns every figure and file in a report. Every
file goes through :mod:`groundstation.fileio` (atomic). This module is orchestration
only: each step is one library call.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True, kw_only=True)
class DemoCase:
    """One scenario of the demo and how it is planned."""

    scenario: str
    #: ``None``: the scenario's default planner (the one the CLI and the app use).
    planner: str | None = None
    simplify_m: float | None = None


#: The demo: map1 and env3 (FPAPF's trace simplified), each with its default planner.
DEFAULT_CASES = (DemoCase(scenario="map1"), DemoCase(scenario="env3", simplify_m=1.0))


@dataclass(kw_only=True)
class DemoReport:
    """Figures per case (``cases[name][key]``), files written, and whether all went well."""

    cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    ok: bool = True
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0


Log = Callable[[str], None]


def _planner_params(planner: str, budget: dict[str, int]) -> Any:
    """Small-budget parameters where the planner takes population/iterations (others keep
    their defaults)."""
    from groundstation.pipeline.planning import build_params

    return build_params(planner, strict=False, iters_as_steps=False, **budget)


def run_demo(out: Path, *, seed: int = 0, cases: tuple[DemoCase, ...] = DEFAULT_CASES,
             budget: dict[str, int] | None = None, speedup: float = 50.0, fly: bool = True,
             rerun: bool = True, log: Log = lambda s: None) -> DemoReport:
    """Run the whole pipeline for each case; files go to ``out`` (created if missing).

    With ``rerun`` the whole run is recorded to ``out/demo.rrd`` (scene, planning per
    iteration, final paths, ELQR flights, link telemetry; see README "Rerun recordings").
    """
    out.mkdir(parents=True, exist_ok=True)
    if not rerun:
        return _run(out, seed=seed, cases=cases, budget=budget, speedup=speedup, fly=fly,
                    recorder=None, log=log)
    from groundstation.rerun_log.cli import recording

    path = out / "demo.rrd"
    with recording(path, name="uavplan demo") as recorder:
        rep = _run(out, seed=seed, cases=cases, budget=budget, speedup=speedup, fly=fly,
                   recorder=recorder, log=log)
    rep.files.append(str(path))
    return rep


def _run(out: Path, *, seed: int, cases: tuple[DemoCase, ...], budget: dict[str, int] | None,
         speedup: float, fly: bool, recorder: Any, log: Log) -> DemoReport:
    from groundstation.pipeline import build, check_mission, gate, opening, planning
    from groundstation.plot3d import path_png, report_png

    t_all = time.perf_counter()
    rep = DemoReport()
    rngs = np.random.default_rng(seed).spawn(len(cases))
    checked: list[tuple[str, Any]] = []

    def write(name: str, data: str | bytes) -> Path:
        p = build.write_output(out / name, data)
        rep.files.append(str(p))
        return p

    for case, rng in zip(cases, rngs, strict=True):
        sc = opening.load_scenario(case.scenario)
        planner = case.planner or planning.default_planner(sc)
        name = f"{case.scenario}-{planner}"
        row: dict[str, Any] = {"scenario": case.scenario, "planner": planner}
        rep.cases[name] = row
        if recorder is not None:
            recorder.log_scene(sc)
        log(f"plan    {name}: planning ...")
        plan_rng, verify_rng = rng.spawn(2)
        params = _planner_params(planner, budget or {})
        cb = (recorder.plan_logger(sc, planner, planner_params=params)
              if recorder is not None else None)
        res = planning.run_plan(sc, planner, params, rng=plan_rng, callback=cb)
        row.update(status=res.status, reason=res.reason, cost=res.cost.get("total"),
                   length_m=res.metrics.get("length"), min_clearance_m=res.metrics.get("min_clearance"),
                   plan_s=res.runtime_s, nfev=res.nfev, waypoints=int(res.path.shape[0]))
        log(f"plan    {name}: {res.status} length {row['length_m']:.1f} m, "
            f"min clearance {row['min_clearance_m']:.2f} m, {res.runtime_s:.2f} s")
        rep.files.append(str(planning.write_path_file(out / f"{name}.json", case.scenario, res, seed)))
        write(f"{name}-path.png", path_png(sc, {planner: res.path}, title=f"{name}: {res.status}"))
        if recorder is not None:
            recorder.log_result(sc, res, label=planner)
        if res.status != "exact":
            rep.ok = False
            rep.failures.append(f"{name}: planning {res.status} ({res.reason})")
            continue

        built = build.build_mission(sc, res.path, build.BuildOptions(simplify_m=case.simplify_m))
        if built.summary.get("simplify"):
            row.update(simplified_from=built.summary["simplify"]["waypoints_before"],
                       simplified_to=built.summary["simplify"]["waypoints_after"])
        # the pipeline's check, with ELQR as the demo's controller
        chk = check_mission(built.mission, scenario=sc, path=built.path, rng=verify_rng,
                            controllers=("elqr",), source=name)
        vr = chk.report
        if vr is not None:
            elqr = vr.results[0]
            row.update(executable=elqr.executable, rmse_m=elqr.metrics["rmse_m"],
                       max_error_m=elqr.metrics["max_error_m"], flight_time_s=vr.reference.t[-1],
                       estimate_s=chk.estimate_s)
            log(f"verify  {name}: ELQR {'executable' if elqr.executable else 'NOT executable'}, "
                f"RMSE {elqr.metrics['rmse_m']:.3f} m, max error {elqr.metrics['max_error_m']:.3f} m")
            write(f"{name}-tracking.png", report_png(sc, vr, title=f"{name} (ELQR)"))
            if recorder is not None:
                recorder.log_verify(sc, vr, waypoints=built.path)
        verdict = gate(chk, stage="upload")
        if not verdict.ok:
            rep.ok = False
            rep.failures.append(f"{name}: {verdict.refusal()}")
            continue

        row["mission_items"] = len(built.mission.items)
        for fmt, ext in (("wpl", "waypoints"), ("plan", "plan"), ("kml", "kml")):
            write(f"{name}.{ext}", build.export_text(built, fmt, sc))
        log(f"export  {name}: {len(built.mission.items)} mission items -> .waypoints .plan .kml")
        checked.append((name, chk))

    if fly:
        for name, chk in checked:
            row = rep.cases[name]
            log(f"fly     {name}: built-in emulator, speedup {speedup:g} ...")
            # A flight that takes 4x its estimated time (takeoff and landing included) plus
            # a minute on the vehicle's own clock has gone wrong; judged on that clock, a
            # loaded machine that slows the emulator does not make it a failure. The wall
            # limit only bounds a pathological crawl (a stopped emulator is a lost link).
            estimate = float(row.get("estimate_s") or 600.0)
            try:
                fr = asyncio.run(_fly(chk, speedup=speedup, seed=seed, recorder=recorder,
                                      vehicle_timeout_s=60.0 + 4.0 * estimate,
                                      timeout_s=600.0 + 50.0 * estimate / speedup))
            except Exception as e:  # a refusal or a link failure: one line in the report
                rep.ok = False
                msg = e.verdict.refusal() if hasattr(e, "verdict") else f"{type(e).__name__}: {e}"
                rep.failures.append(f"{name}: flight {msg}")
                log(f"fly     {name}: {msg}")
                continue
            row.update(upload_s=fr.upload.upload_s if fr.upload else None,
                       upload_verified=bool(fr.upload and fr.upload.verified),
                       flight=fr.outcome, flight_wall_s=fr.duration_s, max_item=fr.max_item)
            log(f"fly     {name}: {fr.message}")
            if fr.outcome != "landed":
                rep.ok = False
                rep.failures.append(f"{name}: flight {fr.outcome} ({fr.message})")
    rep.seconds = time.perf_counter() - t_all
    return rep


async def _fly(chk: Any, *, speedup: float, seed: int, recorder: Any, timeout_s: float,
               vehicle_timeout_s: float) -> Any:
    """Upload and fly ``chk`` on a built-in emulator, through the pipeline's gate."""
    from groundstation.link.vehicle import Vehicle
    from groundstation.pipeline import vehicle as ops

    async with ops.builtin_emulator(chk.scenario, chk.mission, speedup=speedup, seed=seed) as url:
        v = await Vehicle.connect(url, timeout_s=5.0)
        try:
            on_status = None
            if recorder is not None:
                recorder.log_mission(chk.mission, scenario=chk.scenario)
                on_status = recorder.link_listener(scenario=chk.scenario)
            return await ops.fly(v, chk, on_status=on_status, timeout_s=timeout_s,
                                 vehicle_timeout_s=vehicle_timeout_s)
        finally:
            await v.close()


def format_summary(rep: DemoReport) -> str:
    """The summary table: one row per case, then the files."""
    cols = [("status", "{}"), ("length_m", "{:.1f}"), ("min_clearance_m", "{:.2f}"),
            ("plan_s", "{:.2f}"), ("executable", "{}"), ("rmse_m", "{:.3f}"),
            ("mission_items", "{}"), ("flight", "{}"), ("flight_wall_s", "{:.1f}")]
    head = f"{'case':<14}" + "".join(f"{c:>16}" for c, _ in cols)
    lines = [head]
    for name, row in rep.cases.items():
        cells = []
        for c, fmt in cols:
            v = row.get(c)
            cells.append(f"{(fmt.format(v) if v is not None else '-'):>16}")
        lines.append(f"{name:<14}" + "".join(cells))
    lines.append("")
    lines.append(f"files ({len(rep.files)}):")
    lines += [f"  {f}" for f in rep.files]
    lines.append(f"total {rep.seconds:.1f} s: " + ("all steps succeeded" if rep.ok else
                                                    "FAILED: " + "; ".join(rep.failures)))
    return "\n".join(lines)
