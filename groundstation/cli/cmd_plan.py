"""``uavplan plan SCENARIO --planner NAME`` and ``uavplan bench terrain`` (the Map 1/2 table).

``plan`` is generic over every registered planner (``planners.planner_names()``): the
``--pop``, ``--iters`` and ``--waypoints`` options map onto the planner's parameter
dataclass fields ``pop_size``, ``max_iter`` and ``n_waypoints`` when it has them.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
import time
import typing
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    bench_app,
    check_bench_outputs,
    emit_json,
    is_stdout,
    make_rng,
    seed_or_drawn,
    write_png,
    write_results,
)
from groundstation.cli.cmd_scenario import load_or_fail
from groundstation.fileio import atomic_write_text
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording
from planners import plan as plan_fn
from planners import planner_names
from planners.result import PlanResult
from planners.scenario import Scenario

#: CLI option -> parameter dataclass field.
OPTION_FIELDS = {"pop": "pop_size", "iters": "max_iter", "waypoints": "n_waypoints", "encoding": "encoding",
                 "max_nfev": "max_nfev"}

#: The paper's Map 1/2 comparison (PSO, GWO, DBO, CLSPSO, SAPSO, AHAPSO).
PAPER_PLANNERS = ("pso", "gwo", "dbo", "clspso", "sapso", "ahapso")


# ----------------------------------------------------------------------------- params
def params_type(planner: str) -> type | None:
    """The parameter dataclass a registered planner takes (from its ``params`` hint)."""
    # ``planners.plan`` the name is the function; the registry lives in the module
    fn = importlib.import_module("planners.plan")._REGISTRY.get(planner)
    if fn is None:
        return None
    try:
        hint = typing.get_type_hints(fn).get("params")
    except Exception:  # unresolvable annotations: planner defaults only
        return None
    for t in typing.get_args(hint) or (hint,):
        if dataclasses.is_dataclass(t):
            return t  # type: ignore[return-value]
    return None


def build_params(planner: str, **options: Any) -> Any:
    """Parameters for ``planner`` with the given CLI options (``None`` = planner default).

    Raises :class:`UserError` for an option the planner has no field for, or a value its
    dataclass rejects.
    """
    given = {k: v for k, v in options.items() if v is not None}
    if not given:
        return None
    cls = params_type(planner)
    fields = {f.name for f in dataclasses.fields(cls)} if cls is not None else set()
    kw = {}
    for opt, value in given.items():
        name = OPTION_FIELDS[opt]
        if name not in fields:
            raise UserError(f"--{opt}: planner {planner!r} has no {name} parameter")
        kw[name] = value
    try:
        return cls(**kw)  # type: ignore[misc]
    except (TypeError, ValueError) as e:
        raise UserError(f"planner {planner!r}: {e}") from None


def iters_for_budget(planner: str, pop: int, budget: int) -> int:
    """Fewest iterations whose evaluations (initial swarm included) reach ``budget``.

    Methods spend different numbers of evaluations per iteration (AHAPSO 2-3 swarms, PSO
    one), so an equal-budget comparison gives each its own ``max_iter``; the schedule
    terms that depend on ``t / T`` (inertia, AHAPSO's chaotic phase) then run their
    whole course. Raises UserError for planners that are not optimizer methods.
    """
    from planners.optimize import evals_per_iteration, method_names

    if planner not in method_names():
        raise UserError(f"--budget: {planner!r} is not an optimizer method")

    def spent(T: int) -> float:
        return pop + sum(evals_per_iteration(planner, pop, t, T) for t in range(1, T + 1))

    lo, hi = 1, 1
    while spent(hi) < budget:
        lo, hi = hi, hi * 2
    while lo < hi:  # spent(T) grows with T
        mid = (lo + hi) // 2
        lo, hi = (mid + 1, hi) if spent(mid) < budget else (lo, mid)
    return lo


def check_planner(name: str) -> str:
    names = planner_names()
    if name not in names:
        raise UserError(f"--planner: unknown planner {name!r}; choose from {', '.join(names)}")
    return name


def run_plan(sc: Scenario, planner: str, params: Any, rng: np.random.Generator,
             callback: Any = None) -> PlanResult:
    """``planners.plan`` with bad input (a planner refusing the scenario) as a UserError."""
    try:
        return plan_fn(sc, planner, params=params, rng=rng, callback=callback)
    except (ValueError, TypeError) as e:
        raise UserError(f"{planner} on {sc.name}: {e}") from None


# ----------------------------------------------------------------------------- plan
def result_summary(sc: Scenario, r: PlanResult, seed: int | None = None) -> dict[str, Any]:
    return {
        "scenario": sc.name, "planner": r.planner, "status": r.status, "reason": r.reason,
        "cost": r.cost, "metrics": r.metrics, "waypoints": int(r.path.shape[0]),
        "nfev": r.nfev, "nit": r.nit, "runtime_s": r.runtime_s, "seed": seed, "path": r.path,
    }


def summary_text(sc: Scenario, r: PlanResult, seed: int | None = None) -> str:
    c, m = r.cost, r.metrics
    terms = "  ".join(f"{k}={c[k]:.4g}" for k in ("f1", "f2", "f3", "f4", "f5", "total") if k in c)
    lines = [
        f"{r.planner} on {sc.name}: {r.status}" + (f" ({r.reason})" if r.reason else ""),
        f"  cost     {terms}",
        f"  length   {m.get('length', float('nan')):.1f} m   min clearance "
        f"{m.get('min_clearance', float('nan')):.2f} m   waypoints {r.path.shape[0]}",
        f"  time     {r.runtime_s:.3f} s   ({r.nit} iterations, {r.nfev} evaluations)"
        + (f"   seed {seed}" if seed is not None else ""),
    ]
    return "\n".join(lines)


def scenario_ref(ref: str) -> str:
    """How a path file names its scenario: the bundled name, or the file's absolute path."""
    p = Path(ref)
    return str(p.resolve()) if p.is_file() else ref


def write_path_file(out: Path, ref: str, r: PlanResult, seed: int | None) -> None:
    from missions import pathfile

    doc = pathfile.path_document(r, scenario=scenario_ref(ref), seed=seed)
    try:
        atomic_write_text(out, pathfile.dumps(doc))
    except OSError as e:
        raise UserError(f"--out {out}: {e.strerror or e}") from None


@app.command("plan")
def plan_cmd(
    scenario: Annotated[str, typer.Argument(help="bundled scenario name or TOML file")],
    planner: Annotated[str, typer.Option("--planner", "-p", help="a registered planner (terrain: ahapso pso gwo dbo ssa clspso sapso; an unknown name lists all)")] = "ahapso",
    seed: Annotated[int | None, typer.Option(
        "--seed", help="random seed (default: drawn from fresh entropy, printed and recorded)")] = None,
    pop: Annotated[int | None, typer.Option("--pop", help="population size (default 50)")] = None,
    iters: Annotated[int | None, typer.Option("--iters", help="iterations (default 300)")] = None,
    waypoints: Annotated[int | None, typer.Option("--waypoints", help="intermediate waypoints")] = None,
    max_nfev: Annotated[int | None, typer.Option("--max-nfev", help="cap on objective evaluations")] = None,
    encoding: Annotated[str | None, typer.Option("--encoding", help="spherical-closed (default) | spherical | cartesian | cartesian-agl")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="write the path file (JSON)")] = None,
    json: Annotated[bool, typer.Option("--json", help="JSON summary on stdout")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="write a 3D PNG of the path")] = None,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
) -> None:
    """Plan a path; exit 1 when no collision-free path inside the altitude band is found."""
    check_planner(planner)
    check_path(rerun)
    sc = load_or_fail(scenario)
    params = build_params(planner, pop=pop, iters=iters, waypoints=waypoints, encoding=encoding,
                          max_nfev=max_nfev)
    seed = seed_or_drawn(seed)
    rng = make_rng(seed)
    with recording(rerun, rerun_spawn, name=f"plan {planner} on {sc.name}") as rec:
        log = None
        if rec is not None:
            rec.log_scene(sc)
            log = rec.plan_logger(sc, planner, planner_params=params)
        r = run_plan(sc, planner, params, rng, callback=log)
        if rec is not None and log is not None:
            log.close()
            rec.log_result(sc, r)
    if out is not None:
        write_path_file(out, scenario, r, seed)
    if plot is not None:
        from groundstation.plot3d import path_png

        write_png(plot, path_png(sc, {f"{planner} ({r.status})": r.path},
                                 title=f"{sc.name}: {planner}, cost {r.cost.get('total', math.nan):.4g}"),
                  "--plot")
    if json:
        emit_json(result_summary(sc, r, seed))
    else:
        typer.echo(summary_text(sc, r, seed))
    if not r.success:
        raise JobFailed(f"{planner} found no valid path on {sc.name}: {r.reason}")


# ----------------------------------------------------------------------------- bench terrain
@dataclasses.dataclass(frozen=True)
class TerrainTask:
    """One independent run of the comparison: plain picklable data for ``run_tasks``."""

    key: str
    scenario: str  # bundled name or file path, loaded on the worker
    planner: str
    params: Any
    seed: Any  # groundstation.batch.Seed


_SCENARIOS: dict[str, Scenario] = {}


def terrain_task(task: TerrainTask) -> dict[str, Any]:
    """Run one task (module level, so Dask workers can import it); JSON-able result."""
    sc = _SCENARIOS.get(task.scenario)
    if sc is None:
        sc = _SCENARIOS[task.scenario] = load_or_fail(task.scenario)
    r = plan_fn(sc, task.planner, params=task.params, rng=task.seed.rng())
    return {"fitness": float(r.cost.get("total", math.inf)), "success": r.success, "reason": r.reason,
            "runtime_s": r.runtime_s, "nfev": r.nfev, "history": np.asarray(r.history, dtype=float).tolist(),
            "path": np.asarray(r.path, dtype=float).tolist()}


def fitness_stats(fitness: np.ndarray, success: np.ndarray, runtime: np.ndarray) -> dict[str, float]:
    """Worst, best, mean, std (sample, ddof=1) of final fitness; success rate; mean time.

    Over all runs, as the paper's table; an infinite fitness (a run that ended on an
    infeasible path) makes worst and mean infinite, which is reported as it is.
    """
    f = np.asarray(fitness, dtype=float)
    with np.errstate(invalid="ignore"):
        std = float(np.std(f, ddof=1)) if f.size > 1 else 0.0
    return {"worst": float(np.max(f)), "best": float(np.min(f)), "mean": float(np.mean(f)),
            "std": std, "success_rate": float(np.mean(success)), "mean_time_s": float(np.mean(runtime)),
            "runs": int(f.size)}


def median_curve(histories: list[np.ndarray]) -> np.ndarray:
    """Median best-so-far curve over runs (infinite values kept: a median of inf is inf)."""
    n = min(h.size for h in histories) if histories else 0
    if n == 0:
        return np.zeros(0)
    H = np.minimum.accumulate(np.stack([h[:n] for h in histories]), axis=1)
    return np.median(H, axis=0)


def format_table(table: dict[str, dict[str, dict[str, float]]], planners: list[str]) -> str:
    rows = [("Worst", "worst", "{:.4g}"), ("Best", "best", "{:.4g}"), ("Mean", "mean", "{:.4g}"),
            ("STD", "std", "{:.4g}"), ("Success", "success_rate", "{:.0%}"), ("Time s", "mean_time_s", "{:.3f}")]
    head = f"{'Map':<8} {'Indicator':<9} " + " ".join(f"{p.upper():>10}" for p in planners)
    out = [head]
    for sname, per in table.items():
        for i, (label, key, fmt) in enumerate(rows):
            cells = " ".join(f"{fmt.format(per[p][key]):>10}" for p in planners)
            out.append(f"{sname if i == 0 else '':<8} {label:<9} {cells}")
    return "\n".join(out)


@bench_app.command("terrain")
def bench_terrain_cmd(
    scenarios: Annotated[str, typer.Option("--scenarios", help="comma-separated scenarios")] = "map1,map2",
    planners: Annotated[str, typer.Option("--planners", help="comma-separated planners")] = ",".join(PAPER_PLANNERS),
    runs: Annotated[int, typer.Option("--runs", min=1, help="independent runs per planner per map")] = 30,
    pop: Annotated[int, typer.Option("--pop", min=2)] = 50,
    iters: Annotated[int, typer.Option("--iters", min=1)] = 300,
    waypoints: Annotated[int | None, typer.Option("--waypoints", min=1)] = None,
    budget: Annotated[int | None, typer.Option("--budget", min=1, help="equal budget: evaluations per run "
                                               "(iterations set per method to spend it; overrides --iters)")] = None,
    encoding: Annotated[str | None, typer.Option("--encoding")] = None,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    executor: Annotated[str | None, typer.Option("--executor", help="serial | local | dask (default: local when more than one core)")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=1, help="local worker processes")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="tcp://HOST:PORT for --executor dask")] = None,
    json: Annotated[Path | None, typer.Option("--json", help="write the results as JSON to this file (- for stdout)")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="directory for convergence and path PNGs")] = None,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
) -> None:
    """The paper's Map 1/2 table: worst/best/mean/std of final fitness per planner per map."""
    check_path(rerun)
    snames = [s for s in scenarios.split(",") if s]
    pnames = [check_planner(p) for p in planners.split(",") if p]
    if not snames or not pnames:
        raise UserError("--scenarios and --planners need at least one name each")
    from groundstation.batch import default_executor

    executor = executor or default_executor()
    if executor not in ("serial", "local", "dask"):
        raise UserError(f"--executor: expected serial, local or dask, got {executor!r}")
    if executor == "dask" and not scheduler:
        raise UserError("--executor dask needs --scheduler tcp://HOST:PORT")
    check_bench_outputs(plot, json)
    from groundstation.batch import run_tasks, spawn_seeds

    scs = {s: load_or_fail(s) for s in snames}
    params = {p: build_params(p, pop=pop, iters=iters if budget is None else iters_for_budget(p, pop, budget),
                              waypoints=waypoints, encoding=encoding, max_nfev=budget) for p in pnames}
    keys = [(s, p, i) for s in snames for p in pnames for i in range(runs)]
    seeds = spawn_seeds(seed, len(keys))
    tasks = [TerrainTask(f"{s}/{p}/{i}", s, p, params[p], sd) for (s, p, i), sd in zip(keys, seeds, strict=True)]
    t0 = time.perf_counter()
    out = run_tasks(tasks, terrain_task, executor=executor, workers=workers, scheduler=scheduler,
                    progress=sys.stderr.isatty(), label="bench terrain")
    wall = time.perf_counter() - t0
    errors = [f"{r.key}: {r.error}" for r in out if not r.ok]
    results = [r.value if r.ok else {"fitness": math.inf, "success": False, "reason": r.error,
                                     "runtime_s": r.runtime_s, "nfev": 0, "history": [], "path": None}
               for r in out]
    for res in results:
        res["history"] = np.asarray(res["history"], dtype=float)
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for (s, p, _), res in zip(keys, results, strict=True):
        by.setdefault((s, p), []).append(res)
    table = {s: {p: fitness_stats(np.array([r["fitness"] for r in by[s, p]]),
                                  np.array([r["success"] for r in by[s, p]]),
                                  np.array([r["runtime_s"] for r in by[s, p]])) for p in pnames}
             for s in snames}
    curves = {s: {p: median_curve([r["history"] for r in by[s, p]]) for p in pnames} for s in snames}
    spend = f"{iters} iterations" if budget is None else f"{budget} evaluations per run"
    to_err = is_stdout(json)  # --json -: the JSON owns stdout
    typer.echo(f"bench terrain: {runs} runs x {len(pnames)} planners x {len(snames)} maps, pop {pop}, "
               f"{spend}, seed {seed}, {wall:.1f} s wall ({executor})", err=to_err)
    typer.echo(format_table(table, pnames), err=to_err)
    for err in errors:
        typer.echo(f"warning: run {err}", err=True)
    with recording(rerun, rerun_spawn, name=f"bench terrain {','.join(snames)}") as rec:
        if rec is not None:
            for s in snames:
                best_runs = {p: min(by[s, p], key=lambda r: r["fitness"]) for p in pnames}
                rec.log_comparison(scs[s], {p: (r["path"], f"(best of {runs}, fitness {r['fitness']:.4g})")
                                            for p, r in best_runs.items()}, curves[s])
    if plot is not None:
        from groundstation.plot3d import convergence_png, path_png

        for s in snames:
            write_png(plot / f"convergence_{s}.png",
                      convergence_png(curves[s], title=f"{s}: median best fitness over {runs} runs"), "--plot")
            best = {}
            for p in pnames:
                f = [r["fitness"] for r in by[s, p]]
                path = by[s, p][int(np.argmin(f))]["path"]
                if path is not None:
                    best[f"{p} ({min(f):.4g})"] = path
            write_png(plot / f"paths_{s}.png", path_png(scs[s], best, title=f"{s}: best path per planner"),
                      "--plot")
    if json is not None:
        doc = {"settings": {"scenarios": snames, "planners": pnames, "runs": runs, "pop": pop, "iters": iters,
                            "waypoints": waypoints, "encoding": encoding, "budget": budget, "seed": seed,
                            "executor": executor},
               "table": table, "convergence": curves,
               "runs": {f"{s}/{p}": [{k: v for k, v in r.items() if k != "history"} for r in by[s, p]]
                        for s in snames for p in pnames},
               "errors": errors, "wall_s": wall}
        write_results(json, doc)
