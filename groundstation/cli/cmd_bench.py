"""``uavplan bench terrain`` and ``uavplan bench tracking``: options in, the experiment run
(:mod:`groundstation.experiments`), its table printed and its files written.

:func:`experiment_errors` is how every ``bench`` command turns the experiments' errors
into the CLI's: bad input exit 2, a goal not reached exit 1.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    bench_app,
    check_bench_outputs,
    check_population,
    is_stdout,
    write_png,
    write_results,
)
from groundstation.experiments.errors import ExperimentFailed, ExperimentInputError
from groundstation.experiments.terrain import PAPER_PLANNERS
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording


@contextmanager
def experiment_errors() -> Iterator[None]:
    """ExperimentInputError -> UserError (exit 2), ExperimentFailed -> JobFailed (exit 1)."""
    try:
        yield
    except ExperimentInputError as e:
        raise UserError(str(e)) from None
    except ExperimentFailed as e:
        raise JobFailed(str(e)) from None


class RichProgress:
    """The experiments' :class:`~groundstation.experiments.batch.Progress` as a rich bar on
    stderr: done / total, failures, elapsed, ETA."""

    def __init__(self) -> None:
        self.bar: Any = None
        self.failed = 0

    def start(self, label: str, total: int, done: int) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("failed {task.fields[failed]}"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(),
                            console=Console(stderr=True), transient=False)
        self.bar.start()
        self.task = self.bar.add_task(label, total=total, completed=done, failed=0)

    def advance(self, result: Any) -> None:
        self.failed += not result.ok
        if self.bar is not None:
            self.bar.update(self.task, advance=1, failed=self.failed)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def progress_bar(enabled: bool) -> RichProgress | None:
    return RichProgress() if enabled else None


def budget_of(iters: int | None, max_nfev: int | None):  # -> planners.benchmarks.budget.Budget
    """``--iters`` / ``--max-nfev`` (or ``--budget``) as the one budget rule; neither: equal
    evaluations at :data:`~planners.benchmarks.budget.TERRAIN_MAX_NFEV` (15,050)."""
    from planners.benchmarks.budget import TERRAIN_MAX_NFEV, Budget

    if iters is None and max_nfev is None:
        max_nfev = TERRAIN_MAX_NFEV
    try:
        return Budget(iters=iters, max_nfev=max_nfev)
    except ValueError as e:
        raise UserError(str(e)) from None


# ----------------------------------------------------------------------------- bench terrain
@bench_app.command("terrain")
def bench_terrain_cmd(
    scenarios: Annotated[str, typer.Option("--scenarios", help="comma-separated scenarios")] = "map1,map2",
    planners: Annotated[str, typer.Option("--planners", help="comma-separated planners")] = ",".join(PAPER_PLANNERS),
    runs: Annotated[int, typer.Option("--runs", min=1, help="independent runs per planner per map")] = 30,
    pop: Annotated[int, typer.Option("--pop", min=2)] = 50,
    iters: Annotated[int | None, typer.Option("--iters", min=1, help="equal iterations instead: iterations "
                                              "per run (the paper: 300)")] = None,
    waypoints: Annotated[int | None, typer.Option("--waypoints", min=1)] = None,
    budget: Annotated[int | None, typer.Option("--budget", "--max-nfev", min=1, help="equal evaluations (the default: "
                                               "15050, PSO's in 300 iterations at pop 50): evaluations per run "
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
    """The paper's Map 1/2 table: worst/best/mean/std of final fitness per planner per map.

    At equal evaluations (15050 per run) unless --iters asks for the paper's equal-iteration
    setting; the table's header and the JSON's settings.budget_rule say which.
    """
    from groundstation.cli.cmd_plan import build_params
    from groundstation.experiments.common import names
    from groundstation.experiments.terrain import TerrainSettings, run_terrain, terrain_pngs

    check_path(rerun)
    check_population(pop)
    with experiment_errors():
        settings = TerrainSettings(scenarios=names(scenarios, "--scenarios"), planners=names(planners, "--planners"),
                                   runs=runs, pop=pop, budget=budget_of(iters, budget), waypoints=waypoints,
                                   encoding=encoding, seed=seed)
        report = run_terrain(settings, build_params, executor=executor, workers=workers, scheduler=scheduler,
                             progress=progress_bar(sys.stderr.isatty()), check_outputs=lambda: check_bench_outputs(plot, json))
    to_err = is_stdout(json)  # --json -: the JSON owns stdout
    typer.echo(report.text(), err=to_err)
    for err in report.errors:
        typer.echo(f"warning: run {err}", err=True)
    with recording(rerun, rerun_spawn, name=f"bench terrain {','.join(settings.scenarios)}") as rec:
        if rec is not None:
            for s in settings.scenarios:
                rec.log_comparison(report.scenarios[s],
                                   {p: (r["path"], f"(best of {runs}, fitness {r['fitness']:.4g})")
                                    for p, r in report.best_runs(s).items()}, report.curves[s])
    if plot is not None:
        for name, png in terrain_pngs(report).items():
            write_png(plot / name, png, "--plot")
    write_results(json, report.to_dict())


# ----------------------------------------------------------------------------- bench tracking
@bench_app.command("tracking")
def bench_tracking_cmd(
    seed: Annotated[int, typer.Option("--seed", help="seed for planners and disturbances")] = 0,
    dt: Annotated[float, typer.Option("--dt", help="simulation step (s)")] = 0.01,
    runs: Annotated[int, typer.Option("--runs", min=1, help="disturbance draws averaged per path")] = 10,
    at_speed: Annotated[bool, typer.Option("--at-speed", help="no corner slow-down in the reference")] = False,
    json: Annotated[Path | None, typer.Option(
        "--json", help="write the tables as JSON to this file (- for stdout)")] = None,
) -> None:
    """The paper's tracking tables: PID / LQR / ELQR on an FPAPF path (Env 1-3) and an AHAPSO path (Map 1).

    ``--json OUT`` as for the other experiments: a file written atomically, or ``-`` for
    the JSON on stdout and the tables on stderr.
    """
    from groundstation.experiments.tracking import check_dt, format_tracking, tracking_tables

    with experiment_errors():
        check_dt(dt)
        check_bench_outputs(None, json)  # a bad --json path fails before minutes of simulation
        result = tracking_tables(seed, dt, runs=runs, at_speed=at_speed)
    typer.echo(format_tracking(result), err=is_stdout(json))
    write_results(json, result)


# ----------------------------------------------------------------------------- bench scale
@bench_app.command("scale")
def bench_scale_cmd(
    sizes: Annotated[str, typer.Option("--sizes", help="comma-separated obstacle counts")] = "100,1000,10000",
    seeds: Annotated[int, typer.Option("--seeds", min=1, help="random fields per size")] = 20,
    planners: Annotated[str, typer.Option("--planners", help="comma-separated obstacle planners")] = "fpapf,bitstar",
    seed: Annotated[int, typer.Option("--seed")] = 0,
    json: Annotated[Path | None, typer.Option("--json", help="write the table and runs as JSON (- for stdout)")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="directory for the time-against-size PNG")] = None,
    terrain: Annotated[int, typer.Option("--terrain", help="also terrain rows: synthetic DEM of SIDE x SIDE 5 m "
                                         "cells (5000: 25 M cells, 20 km route); 0 none")] = 0,
    terrain_planners: Annotated[str, typer.Option("--terrain-planners", help="comma-separated terrain planners "
                                                  "(default: the terrain default)")] = "",
) -> None:
    """Random cylinder fields at Env 3's density: success, length vs BIT*, time, time per metre, peak memory.
    With --terrain, routes over a synthetic kilometre-scale DEM too (--sizes none: those alone)."""
    from groundstation.experiments.common import names
    from groundstation.experiments.scale import ScaleSettings, run_scale, time_vs_size_png

    with experiment_errors():
        try:
            size_list = () if sizes == "none" else tuple(int(s) for s in names(sizes, "--sizes"))
        except ValueError:
            raise ExperimentInputError(f"--sizes: expected comma-separated integers, got {sizes!r}") from None
        settings = ScaleSettings(sizes=size_list, seeds=seeds, planners=names(planners, "--planners"), seed=seed,
                                 terrain_cells=terrain,
                                 terrain_planners=names(terrain_planners, "--terrain-planners") if terrain_planners else ())
        check_bench_outputs(plot, json)
        report = run_scale(settings, progress=progress_bar(sys.stderr.isatty()))
    typer.echo(report.text(), err=is_stdout(json))
    if plot is not None:
        write_png(plot / "scale_time_vs_size.png", time_vs_size_png(report), "--plot")
    write_results(json, report.to_dict())


# ----------------------------------------------------------------------------- bench fleet
@bench_app.command("fleet")
def bench_fleet_cmd(
    vehicles: Annotated[str, typer.Option("--vehicles", help="comma-separated fleet sizes")] = "2,5,10,20",
    scenarios: Annotated[str, typer.Option("--scenarios", help="comma-separated scenarios")] = "map1,env3",
    runs: Annotated[int, typer.Option("--runs", min=1, help="plans per scenario and size")] = 10,
    fly_runs: Annotated[int | None, typer.Option("--fly-runs", min=0, help="of which flown on the emulator (default: all)")] = None,
    strategy: Annotated[str, typer.Option("--strategy", help="layers | delay | earliest")] = "layers",
    seed: Annotated[int, typer.Option("--seed")] = 0,
    json: Annotated[Path | None, typer.Option("--json", help="write the table and runs as JSON (- for stdout)")] = None,
) -> None:
    """Crossing fleets: plan time, extra length vs solo, separation planned and flown, missions completed."""
    from groundstation.experiments.common import names
    from groundstation.experiments.fleet import FleetBenchSettings, run_fleet_bench

    def show(name: str, n: int, i: int, row: dict[str, Any]) -> None:
        typer.echo(f"{name} n={n} run {i + 1}: {row['status']} in {row['plan_s']:.2f} s"
                   + (f", flown: {row['completed']}/{row['flown']} completed, {row['separation_losses']} losses, "
                      f"timing offset {_offset_text(row.get('time_offset_s'))}"
                      if "flown" in row else ""), err=True)

    with experiment_errors():
        try:
            sizes = tuple(int(s) for s in names(vehicles, "--vehicles"))
        except ValueError:
            raise ExperimentInputError(f"--vehicles: expected comma-separated integers, got {vehicles!r}") from None
        settings = FleetBenchSettings(vehicles=sizes, scenarios=names(scenarios, "--scenarios"), runs=runs,
                                      fly_runs=fly_runs, seed=seed, strategy=strategy)
        check_bench_outputs(None, json)
        report = run_fleet_bench(settings, on_run=show)
    typer.echo(report.text(), err=is_stdout(json))
    write_results(json, report.to_dict())


def _offset_text(v: Any) -> str:
    """A run's largest timing offset (s, the largest |flown - planned| at a waypoint) for its progress line."""
    return f"{v:.1f} s" if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"


# ----------------------------------------------------------------------------- bench replan
@bench_app.command("replan")
def bench_replan_cmd(
    scenarios: Annotated[str, typer.Option("--scenarios", help="comma-separated scenarios")] = "env4,env3-popup,map1-popup",
    trials: Annotated[int, typer.Option("--trials", min=1, help="trials per scenario")] = 100,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    speedup: Annotated[float, typer.Option("--speedup", min=0.01, max=50, help="emulator speed-up")] = 4.0,
    baseline: Annotated[bool, typer.Option("--baseline/--no-baseline", help="also fly without replanning")] = True,
    horizon: Annotated[float, typer.Option("--horizon", min=0.1, help="seconds ahead traffic conflicts are "
                                           "acted on")] = 12.0,
    margin: Annotated[float, typer.Option("--margin", min=0.0, help="metres kept from known zones and traffic")] = 3.0,
    traffic_margin: Annotated[str, typer.Option("--traffic-margin", help="shape of a track's grown margin: "
                                                "cylinder (horizontal and vertical apart) | sphere")] = "cylinder",
    replan: Annotated[bool, typer.Option("--replan/--no-replan", help="fly with replanning (--no-replan: the "
                                         "baseline row only, e.g. at another speed-up)")] = True,
    executor: Annotated[str, typer.Option("--executor", help="serial | local (flights at once: --workers)")] = "serial",
    workers: Annotated[int | None, typer.Option("--workers", min=1, help="flights at once with --executor local")] = None,
    runs_file: Annotated[Path | None, typer.Option("--runs-file", help="journal of finished flights (JSON lines); "
                                                   "default OUT.runs.jsonl with --json OUT")] = None,
    resume: Annotated[bool, typer.Option(help="fly only the flights missing from the runs file")] = False,
    json: Annotated[Path | None, typer.Option("--json", help="write the table and trials as JSON (- for stdout)")] = None,
) -> None:
    """In-flight replanning: completed, collisions, replans, latency, extra length vs an oracle; baseline row."""
    from groundstation.experiments.common import names
    from groundstation.experiments.replan import ReplanBenchSettings, run_replan_bench

    def show(name: str, mode: str, i: int, row: dict[str, Any]) -> None:
        typer.echo(f"{name} {mode} trial {i + 1}: {row['outcome']}, {row['collisions']} collisions, "
                   f"{row['violations']} violations, {row['replans']} replans, {row['wall_s']:.0f} s", err=True)

    if executor not in ("serial", "local"):
        raise UserError(f"--executor: expected serial or local, got {executor!r}")
    if runs_file is None and json is not None and not is_stdout(json):
        runs_file = Path(f"{json}.runs.jsonl")
    with experiment_errors():
        settings = ReplanBenchSettings(scenarios=names(scenarios, "--scenarios"), trials=trials, seed=seed,
                                       speedup=speedup, baseline=baseline, replanning=replan, horizon_s=horizon,
                                       margin_m=margin, traffic_margin=traffic_margin)
        check_bench_outputs(None, json)
        report = run_replan_bench(settings, on_trial=show, executor=executor, workers=workers, runs_file=runs_file,
                                  resume=resume)
    typer.echo(report.text(), err=is_stdout(json))
    for err in report.errors:
        typer.echo(f"warning: flight {err}", err=True)
    write_results(json, report.to_dict())
