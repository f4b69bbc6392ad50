"""``uavplan bench obstacles``: options in, :mod:`groundstation.experiments.obstacles` run,
its tables printed, its files written (the paper's Env 1-4 comparison, issue 6)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import (
    bench_app,
    check_bench_outputs,
    is_stdout,
    write_png,
    write_results,
)
from groundstation.cli.cmd_bench import experiment_errors, progress_bar
from groundstation.experiments.obstacles import DEFAULT_PLANNERS, DEFAULT_SCENARIOS
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording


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
    from groundstation.experiments.common import names
    from groundstation.experiments.obstacles import (
        ObstacleSettings,
        obstacle_pngs,
        rerun_paths,
        run_obstacles,
    )

    check_path(rerun)
    with experiment_errors():
        settings = ObstacleSettings(scenarios=names(scenarios, "--scenarios"), planners=names(planners, "--planners"),
                                    runs=runs, seed=seed, time_limit_s=time_limit)
        report = run_obstacles(settings, executor=executor, workers=workers, scheduler=scheduler,
                               progress=progress_bar(progress), check_outputs=lambda: check_bench_outputs(plot, json))
    to_err = is_stdout(json)  # --json -: the JSON owns stdout
    typer.echo(report.text(), err=to_err)
    if report.errors:
        typer.echo(f"{len(report.errors)} runs raised errors, e.g. {report.errors[0]}", err=True)
    if plot is not None:
        for name, png in obstacle_pngs(report).items():
            write_png(plot / name, png, "--plot")
    with recording(rerun, rerun_spawn, name=f"bench obstacles {','.join(settings.scenarios)}") as rec:
        if rec is not None:
            for s in settings.scenarios:
                rec.log_comparison(report.scenarios[s], rerun_paths(report.runs, s, list(settings.planners)))
    write_results(json, report.to_dict())
    if report.errors:
        raise typer.Exit(1)
