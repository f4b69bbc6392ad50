"""``uavplan plan SCENARIO --planner NAME`` (``bench terrain`` is in :mod:`groundstation.cli.cmd_bench`).

``plan`` is generic over every registered planner (``planners.planner_names()``): the
``--pop``, ``--iters`` and ``--waypoints`` options map onto the planner's parameter
dataclass fields ``pop_size``, ``max_iter`` and ``n_waypoints`` when it has them.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    emit_json,
    make_rng,
    seed_or_drawn,
    write_png,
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


# ----------------------------------------------------------------------------- params
def params_type(planner: str) -> type | None:
    """The parameter dataclass a registered planner takes (``planners.planner_info``)."""
    from planners import planner_info

    try:
        return planner_info(planner).params_type
    except ValueError:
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
