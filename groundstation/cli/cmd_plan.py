"""``uavplan plan SCENARIO --planner NAME`` (``bench terrain`` is in :mod:`groundstation.cli.cmd_bench`).

Thin over :mod:`groundstation.pipeline.planning`: ``plan`` is generic over every
registered planner; ``--pop``, ``--iters``, ``--waypoints``, ``--encoding`` and
``--max-nfev`` map onto the fields of the planner's parameter dataclass when it has them.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    check_output,
    emit_json,
    make_rng,
    seed_or_drawn,
    write_png,
)
from groundstation.pipeline import PipelineError
from groundstation.pipeline import planning as pl
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording
from groundstation.textsafe import printable


def _progress_line(planner: str, params: Any) -> Any:
    """On a terminal, a live ``iteration k/N best ...`` line on stderr (None otherwise)."""
    import threading

    if not sys.stderr.isatty():
        return None
    total = pl.budget_of(planner, params)
    unit = pl.budget_unit(planner) or "call"

    def show(p: pl.Progress) -> None:
        of = f"/{p.total}" if p.total else ""
        sys.stderr.write(f"\r{unit} {p.done}{of}  best {p.best:.6g}\x1b[K")
        sys.stderr.flush()

    return pl.progress_callback(total, threading.Event(), show, min_interval_s=0.2)


def build_params(planner: str, **options: Any) -> Any:
    """The planner's parameters from CLI options (strict: an option it lacks is bad input)."""
    try:
        return pl.build_params(planner, strict=True, **options)
    except PipelineError as e:
        raise UserError(str(e)) from None


@app.command("plan")
def plan_cmd(
    scenario: Annotated[str, typer.Argument(help="bundled scenario name or TOML file")],
    planner: Annotated[str | None, typer.Option("--planner", "-p", help=f"a registered planner (default: {pl.TERRAIN_DEFAULT} on terrain, {pl.OBSTACLE_DEFAULT} on obstacle scenarios; an unknown name lists all)")] = None,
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
    fleet: Annotated[Path | None, typer.Option("--fleet", help="fleet file (TOML), or a scenario file with a [fleet] table: plan and deconflict every vehicle; --out writes the fleet plan")] = None,
    strategy: Annotated[str | None, typer.Option("--strategy", help="with --fleet: layers (default) | delay | earliest")] = None,
    min_separation: Annotated[float | None, typer.Option("--min-separation", help="with --fleet: minimum separation m (default 5)")] = None,
) -> None:
    """Plan a path; exit 1 when no collision-free path inside the altitude band is found."""
    from groundstation.pipeline import build, opening

    if fleet is not None:
        from groundstation.cli.fleet_cli import plan_fleet

        return plan_fleet(scenario, fleet, out=out, seed=seed, json=json, strategy=strategy,
                          min_separation=min_separation)
    check_path(rerun)
    check_output(plot, "--plot")
    try:
        if planner is not None:
            pl.check_planner(planner)
        if out is not None:
            build.output_target(out)
        sc = opening.load_scenario(scenario)
        planner = planner or pl.default_planner(sc)
        params = pl.build_params(planner, pop=pop, iters=iters, waypoints=waypoints, encoding=encoding,
                                 max_nfev=max_nfev)
        seed = seed_or_drawn(seed)
        with recording(rerun, rerun_spawn, name=f"plan {planner} on {sc.name}") as rec:
            log = None
            if rec is not None:
                rec.log_scene(sc)
                log = rec.plan_logger(sc, planner, planner_params=params)
            if not json:  # --json: stdout and stderr carry nothing but the JSON
                typer.echo(f"planning: {planner} on {printable(sc.name)}, seed {seed} ...", err=True)
            r = pl.run_plan(sc, planner, params, rng=make_rng(seed),
                            callback=pl.chain(log, _progress_line(planner, params)))
            if sys.stderr.isatty():
                sys.stderr.write("\n")
            if rec is not None and log is not None:
                log.close()
                rec.log_result(sc, r)
        if out is not None:
            pl.write_path_file(out, scenario, r, seed)
    except PipelineError as e:
        raise UserError(str(e)) from None
    if plot is not None:
        from groundstation.plot3d import path_png

        write_png(plot, path_png(sc, {f"{planner} ({r.status})": r.path},
                                 title=f"{sc.name}: {planner}, cost {r.cost.get('total', math.nan):.4g}"),
                  "--plot")
    if json:
        emit_json(pl.result_summary(sc, r, seed))
    else:
        typer.echo(printable(pl.summary_text(sc, r, seed), newlines=True))
    if not r.success:
        raise JobFailed(f"{planner} found no valid path on {sc.name}: {r.reason}")
