"""``uavplan bench obstacles``: the paper's Env 1-4 comparison (issue 6).

Every (scenario, planner, run) is one task of ``groundstation.batch.run_tasks`` with its
own spawned seed, so serial and parallel runs give the same numbers. The tables are
the paper's four (success, path length, average and minimum safety distance) plus the
mean planning time, the success rate over runs and the AHP composite score:

* success: successful runs / runs (``exact`` status: goal reached, every leg clear);
* length, avg / min safety distance: mean over the *successful* runs (``-`` if none),
  safety distances as ``planners.metrics`` defines them (densely sampled; time-aware
  on Env 4);
* time: mean planning time over all runs (s);
* AHP: the paper's score over the compared planners of one scenario, computed on
  each planner's mean metrics (planners with no success rank last, ``-``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from groundstation.cli.app import (
    UserError,
    bench_app,
    check_bench_outputs,
    is_stdout,
    write_results,
)
from groundstation.cli.cmd_scenario import load_or_fail
from groundstation.fileio import atomic_write_bytes, atomic_write_text
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording
from planners.scenario import Scenario

#: The paper's comparison plus OMPL's optimal planners (length and clearance objectives).
DEFAULT_PLANNERS = ("tapf", "iapf", "mapf", "gwoapf", "fpapf", "rrt", "rrtstar",
                    "informed-rrtstar", "bitstar", "bitstar-clearance")
DEFAULT_SCENARIOS = ("env1", "env2", "env3", "env4")


@dataclass(frozen=True)
class ObstacleTask:
    """One run: picklable plain data (the scenario by reference, the seed spawned)."""

    key: str
    scenario: str
    planner: str
    seed: Any  # groundstation.batch.Seed
    time_limit_s: float | None = None


@lru_cache(maxsize=16)
def _scenario(ref: str) -> Scenario:
    from missions.scenarios import load_scenario

    return load_scenario(ref)


def obstacle_run(task: ObstacleTask) -> dict[str, Any]:
    """Plan one run and return its JSON-able summary (runs on a worker)."""
    from planners import plan

    sc = _scenario(task.scenario)
    params = None
    if task.time_limit_s is not None and task.planner in _ompl_names():
        from planners.obstacle_planners import OMPLParams

        params = OMPLParams(time_limit_s=task.time_limit_s,
                            objective="clearance" if task.planner.endswith("-clearance") else "length")
    r = plan(sc, task.planner, params=params, rng=task.seed.rng())
    m = r.metrics
    return {"status": r.status, "reason": r.reason, "success": r.success,
            "length": float(m["length"]), "avg_clearance": float(m["avg_clearance"]),
            "min_clearance": float(m["min_clearance"]), "runtime_s": float(r.runtime_s),
            "waypoints": int(r.path.shape[0]), "path": r.path.tolist()}


def _ompl_names() -> set[str]:
    base = ("rrt", "rrtstar", "informed-rrtstar", "bitstar")
    return set(base) | {f"{b}-clearance" for b in base[1:]}


# ------------------------------------------------------------------------ aggregation
def aggregate(runs: list[dict[str, Any]]) -> dict[str, float]:
    """Table cells of one (scenario, planner): means over successful runs, rates over all."""
    ok = [r for r in runs if r.get("success")]
    nan = math.nan

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in ok])) if ok else nan

    def std(key: str) -> float:
        return float(np.std([r[key] for r in ok], ddof=1)) if len(ok) > 1 else nan

    return {"runs": len(runs), "successes": len(ok),
            "success_rate": len(ok) / len(runs) if runs else nan,
            "length": mean("length"), "length_std": std("length"),
            "avg_clearance": mean("avg_clearance"), "min_clearance": mean("min_clearance"),
            "worst_min_clearance": float(min(r["min_clearance"] for r in ok)) if ok else nan,
            "time_s": float(np.mean([r["runtime_s"] for r in runs])) if runs else nan}


def ahp_scores(cells: dict[str, dict[str, float]]) -> dict[str, float]:
    """AHP score of each planner's mean metrics among the planners of one scenario."""
    from planners.metrics import ahp_score

    names = list(cells)
    rows = [{"length": c["length"], "avg_clearance": c["avg_clearance"],
             "min_clearance": c["min_clearance"], "success": c["successes"] > 0} for c in cells.values()]
    return dict(zip(names, ahp_score(rows), strict=True))


def _fmt(v: float, spec: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


TABLES = (
    ("Success (runs)", lambda c: f"{c['successes']}/{c['runs']}"),
    ("Path length (m, mean of successful runs)", lambda c: _fmt(c["length"], ".1f")),
    ("Avg safety distance (m)", lambda c: _fmt(c["avg_clearance"], ".2f")),
    ("Min safety distance (m, mean over runs)", lambda c: _fmt(c["min_clearance"], ".2f")),
    ("Min safety distance (m, worst run)", lambda c: _fmt(c["worst_min_clearance"], ".2f")),
    ("Planning time (s, mean)", lambda c: _fmt(c["time_s"], ".3f")),
    ("Success rate", lambda c: _fmt(c["success_rate"], ".0%")),
    ("AHP score", lambda c: _fmt(c["ahp"], ".3f")),
)


def format_tables(table: dict[str, dict[str, dict[str, float]]], planners: list[str]) -> str:
    """One block per indicator: rows = planners, columns = scenarios."""
    scen = list(table)
    w = max(12, *(len(p) + 1 for p in planners))
    out = []
    for title, cell in TABLES:
        out.append(title)
        out.append(f"  {'Algorithm':<{w}}" + "".join(f"{s:>10}" for s in scen))
        for p in planners:
            out.append(f"  {p.upper():<{w}}" + "".join(f"{cell(table[s][p]):>10}" for s in scen))
        out.append("")
    return "\n".join(out).rstrip()


# ------------------------------------------------------------------------------ plots
def top_view_png(sc: Scenario, paths: dict[str, np.ndarray], title: str) -> bytes:
    """Top view: cylinders (shaded by height), moving obstacles' tracks, the paths."""
    from groundstation.plot3d import _png, plt

    fig, ax = plt.subplots(figsize=(7, 7))
    top = max([o.height for o in sc.obstacles] + [1.0])
    for o in sc.obstacles:
        ax.add_patch(plt.Circle(o.center, o.radius, color=plt.cm.Greys(0.3 + 0.6 * o.height / top),
                                alpha=0.8))
        ax.annotate(f"{o.height:.0f}", o.center, ha="center", va="center", fontsize=6, color="white")
    if sc.moving_obstacles:
        t = np.linspace(0, 120, 400)
        track = sc.moving_positions(t)
        for k, m in enumerate(sc.moving_obstacles):
            ax.plot(track[:, k, 0], track[:, k, 1], "--", color="tab:red", linewidth=0.8)
            ax.add_patch(plt.Circle(tuple(track[0, k, :2]), m.radius, color="tab:red", alpha=0.25))
    colors = plt.cm.tab20(np.arange(len(paths)) % 20) if len(paths) > 10 else [f"C{i}" for i in range(len(paths))]
    for (label, p), color in zip(paths.items(), colors, strict=True):
        p = np.asarray(p, dtype=float)
        ax.plot(p[:, 0], p[:, 1], "-", color=color, linewidth=1.4, label=label)
    ax.plot(*sc.start[:2], "k^", label="start")
    ax.plot(*sc.goal[:2], "k*", markersize=10, label="goal")
    ax.set(xlim=sc.bounds.x, ylim=sc.bounds.y, aspect="equal", xlabel="x east (m)",
           ylabel="y north (m)", title=title)
    ax.legend(fontsize=7, loc="upper left")
    return _png(fig)


def _write(path: Path, data: bytes | str) -> None:
    try:
        if isinstance(data, bytes):
            atomic_write_bytes(path, data)
        else:
            atomic_write_text(path, data)
    except OSError as e:
        raise UserError(f"{path}: {e.strerror or e}") from None


def write_plots(plot: Path, scs: dict[str, Scenario], by: dict[tuple[str, str], list[dict[str, Any]]],
                planners: list[str]) -> None:
    from groundstation.plot3d import path_png

    for s, sc in scs.items():
        best = {}
        for p in planners:
            ok = [r for r in by[s, p] if r["success"]]
            if ok:
                r = min(ok, key=lambda r: r["length"])
                best[f"{p} ({r['length']:.0f} m)"] = np.asarray(r["path"])
        _write(plot / f"obstacles_{s}_3d.png", path_png(sc, best, title=f"{s}: shortest successful path"))
        _write(plot / f"obstacles_{s}_top.png", top_view_png(sc, best, f"{s}: top view"))


def rerun_paths(by: dict[tuple[str, str], list[dict[str, Any]]], s: str,
                planners: list[str]) -> dict[str, tuple[Any, str]]:
    """Per planner: the shortest successful run's path, else its first run's (failed)."""
    out: dict[str, tuple[Any, str]] = {}
    for p in planners:
        runs = [r for r in by[s, p] if r.get("path") is not None]
        ok = [r for r in runs if r["success"]]
        if ok:
            r = min(ok, key=lambda r: r["length"])
            out[p] = (r["path"], f"({len(ok)}/{len(by[s, p])} ok, {r['length']:.0f} m)")
        elif runs:
            out[p] = (runs[0]["path"], f"(failed: {runs[0]['reason']})")
    return out


# -------------------------------------------------------------------------------- CLI
@bench_app.command("obstacles")
def bench_obstacles_cmd(
    scenarios: Annotated[str, typer.Option("--scenarios", help="comma-separated scenarios")] = ",".join(DEFAULT_SCENARIOS),
    planners: Annotated[str, typer.Option("--planners", help="comma-separated planners")] = ",".join(DEFAULT_PLANNERS),
    runs: Annotated[int, typer.Option("--runs", min=1, help="independent runs per planner per scenario")] = 10,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    time_limit: Annotated[float | None, typer.Option("--time-limit", min=0.01, help="OMPL planning time (s), default 1")] = None,
    executor: Annotated[str | None, typer.Option("--executor", help="serial | local | dask (default: local when more than one core)")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=1)] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="tcp://host:port for --executor dask")] = None,
    json: Annotated[Path | None, typer.Option("--json", help="write tables and runs as JSON to this file (- for stdout)")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="directory for 3D and top-view PNGs")] = None,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="progress bar on stderr")] = True,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
) -> None:
    """Env 1-4 comparison: success, length, avg/min safety distance, time, AHP score."""
    check_path(rerun)
    from groundstation.batch import run_tasks, spawn_seeds
    from planners import planner_names

    snames = [s for s in scenarios.split(",") if s]
    pnames = [p for p in planners.split(",") if p]
    if not snames or not pnames:
        raise UserError("--scenarios and --planners need at least one name each")
    known = planner_names("obstacles")
    for p in pnames:
        if p not in known:
            raise UserError(f"--planners: unknown obstacle planner {p!r}; choose from {', '.join(known)}")
    from groundstation.batch import default_executor

    backend = executor or default_executor()
    if backend not in ("serial", "local", "dask"):
        raise UserError(f"--executor: expected serial, local or dask, got {backend!r}")
    check_bench_outputs(plot, json)
    scs = {s: load_or_fail(s) for s in snames}
    for s, sc in scs.items():
        if sc.kind != "obstacles":
            raise UserError(f"--scenarios: {s} is a {sc.kind} scenario, not an obstacle field")
    keys = [(s, p, i) for s in snames for p in pnames for i in range(runs)]
    seeds = spawn_seeds(seed, len(keys))
    tasks = [ObstacleTask(f"{s}/{p}/{i}", s, p, g, time_limit)
             for (s, p, i), g in zip(keys, seeds, strict=True)]
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, obstacle_run, executor=backend, workers=workers,
                            scheduler=scheduler, progress=progress, label="plans")
    except ValueError as e:
        raise UserError(str(e)) from None
    wall = time.perf_counter() - t0
    errors = [r for r in results if not r.ok]
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for (s, p, _), r in zip(keys, results, strict=True):
        by.setdefault((s, p), []).append(r.value if r.ok else {"success": False, "runtime_s": r.runtime_s,
                                                                 "status": "error", "reason": r.error})
    table = {s: {p: aggregate(by[s, p]) for p in pnames} for s in snames}
    for s in snames:
        for p, score in ahp_scores(table[s]).items():
            table[s][p]["ahp"] = score
    to_err = is_stdout(json)  # --json -: the JSON owns stdout
    typer.echo(f"bench obstacles: {runs} runs x {len(pnames)} planners x {len(snames)} scenarios, "
               f"seed {seed}, OMPL time limit {time_limit or 1.0:g} s, {wall:.1f} s wall ({backend})", err=to_err)
    typer.echo(format_tables(table, pnames), err=to_err)
    if errors:
        typer.echo(f"{len(errors)} runs raised errors, e.g. {errors[0].key}: {errors[0].error}", err=True)
    if plot is not None:
        write_plots(plot, scs, by, pnames)
    with recording(rerun, rerun_spawn, name=f"bench obstacles {','.join(snames)}") as rec:
        if rec is not None:
            for s in snames:
                rec.log_comparison(scs[s], rerun_paths(by, s, pnames))
    if json is not None:
        doc = {"settings": {"scenarios": snames, "planners": pnames, "runs": runs, "seed": seed,
                            "time_limit_s": time_limit, "executor": backend},
               "table": table, "wall_s": wall,
               "runs": {f"{s}/{p}": by[s, p] for s in snames for p in pnames}}
        write_results(json, doc)
    if errors:
        raise typer.Exit(1)
