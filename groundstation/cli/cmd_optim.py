"""``uavplan bench cec2017``: options in, :mod:`groundstation.experiments.cec2017` run, its
table printed, its report, curves and runs journal written."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    bench_app,
    check_output,
    check_population,
    is_stdout,
    write_png,
    write_results,
)
from groundstation.cli.cmd_bench import experiment_errors, progress_bar
from groundstation.experiments.batch import default_executor
from groundstation.experiments.cec2017 import PAPER_METHODS


@bench_app.command("cec2017")
def cec2017_cmd(
    methods: Annotated[str, typer.Option(help="comma-separated; parameter overrides as "
                                              "ahapso:bee_dims=one:chaos=off")] = PAPER_METHODS,
    functions: Annotated[str, typer.Option(help="e.g. 1,3-10 or all (F2 does not exist)")] = "all",
    dim: Annotated[int, typer.Option(help="10, 30, 50 or 100")] = 30,
    runs: Annotated[int, typer.Option(help="independent runs per method and function")] = 30,
    iters: Annotated[int | None, typer.Option(
        help="equal iterations instead: iterations per run (the paper: 1000)")] = None,
    max_nfev: Annotated[int | None, typer.Option(
        "--max-nfev", "--budget",
        help="equal evaluations (the default, 10000 x dim): each method gets the iterations "
             "whose full schedule fits it and never evaluates more; overrides --iters")] = None,
    pop: Annotated[int, typer.Option(help="population size")] = 30,
    seed: Annotated[int, typer.Option(help="root seed; run r uses default_rng(seed).spawn(runs)[r]")] = 0,
    json: Annotated[str | None, typer.Option("--json", help="write the JSON report to OUT ('-': stdout)")] = None,
    plot: Annotated[Path | None, typer.Option(help="write convergence curves (PNG) to this folder")] = None,
    executor: Annotated[str, typer.Option(help="serial, local (Dask LocalCluster) or dask")] = default_executor(),
    workers: Annotated[int | None, typer.Option(help="local worker processes (default: cores, max 4)")] = None,
    scheduler: Annotated[str | None, typer.Option(help="tcp://HOST:PORT for --executor dask")] = None,
    runs_file: Annotated[Path | None, typer.Option(
        help="incremental results (JSON lines); default OUT.runs.jsonl with --json OUT")] = None,
    resume: Annotated[bool, typer.Option(help="skip the runs already in the runs file")] = False,
    reference: Annotated[str | None, typer.Option(help="method the W/T/L compares (default ahapso)")] = None,
    alpha: Annotated[float, typer.Option(help="significance level of the rank-sum test")] = 0.05,
    progress: Annotated[bool, typer.Option(help="progress bar on stderr")] = True,
) -> None:
    """Compare optimizers on official CEC2017: mean/std error, Friedman ranks, W/T/L.

    At equal evaluations (10,000 x dim per run, the CEC convention) unless --iters asks for
    the paper's equal-iteration setting; the table's header and the JSON's budget_rule say which.
    """
    from groundstation.experiments.cec2017 import (
        cec_pngs,
        cec_settings,
        format_table,
        run_experiment,
    )

    check_population(pop)
    with experiment_errors():
        s = cec_settings(methods, functions, dim, runs, iters, max_nfev, pop, seed)
    if runs_file is None and json not in (None, "-"):
        runs_file = Path(f"{json}.runs.jsonl")
    for p in (runs_file, Path(json) if json not in (None, "-") else None):
        if p is not None and not p.parent.is_dir():
            raise UserError(f"{p}: directory {p.parent} does not exist")
        if p is not None and p.is_dir():
            raise UserError(f"{p}: is a directory")
        check_output(p, "--runs-file" if p == runs_file else "--json")
    if plot is not None and plot.exists() and not plot.is_dir():
        raise UserError(f"--plot {plot}: exists and is not a directory")
    with experiment_errors():
        try:
            report = run_experiment(s, executor=executor, workers=workers, scheduler=scheduler,
                                    runs_file=runs_file, resume=resume, progress=progress_bar(progress),
                                    reference=reference, alpha=alpha)
        except OSError as e:  # the runs file cannot be written (read-only place, full disk)
            raise UserError(f"{e.filename or runs_file}: cannot write: {e.strerror or e}") from None
    table = format_table(report)
    if plot is not None:
        try:
            plot.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"--plot {plot}: {e.strerror or e}") from None
        for name, png in cec_pngs(report).items():
            write_png(plot / name, png, "--plot")
    del report["_curves"]
    typer.echo(table, err=is_stdout(json))
    write_results(json, report)
    failed = report["_meta"]["failed_runs"]
    if failed:
        raise JobFailed(f"{failed} of {report['_meta']['tasks']} runs failed: "
                        + "; ".join(report["_meta"]["errors"]))
