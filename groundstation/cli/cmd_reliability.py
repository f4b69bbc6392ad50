"""``uavplan bench reliability``: mission uploads against a hostile link and vehicle (issue 14).

Runs :mod:`groundstation.experiments.reliability`'s fault settings (loss 0-30 %, duplicates,
reordering, a vehicle that stops answering, one that reboots mid-flight, a second ground
station) for ``--trials`` trials each and prints the fault table: completion rate, clean
failures, time per upload and corrupted missions (a mission on the vehicle that is
neither the old one nor the complete new one). Exit 1 when any mission was corrupted.

``--hostile`` runs the hostile inputs of issue 25 instead (with ``--settings`` as well):
:mod:`groundstation.experiments.hostile`'s catalogue, one row per theme (special files,
exit codes/limits, memory/hangs, mission capacity, terminal injection, misleading
outcomes, battery, amplification) with the cases tried, handled and mishandled. Exit 1
when any case was mishandled.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import (
    bench_app,
    check_bench_outputs,
    fail,
    is_stdout,
    write_results,
)
from groundstation.cli.cmd_bench import progress_bar
from groundstation.experiments.errors import ExperimentFailed


@bench_app.command("reliability")
def bench_reliability_cmd(
    trials: Annotated[int, typer.Option("--trials", min=1, help="trials per setting")] = 100,
    settings: Annotated[str | None, typer.Option("--settings", help="comma-separated settings (default: all)")] = None,
    items: Annotated[int, typer.Option("--items", min=2, max=1000, help="mission items per upload")] = 16,
    scale: Annotated[float, typer.Option("--scale", min=0.05, max=10.0, help="protocol timeouts x this factor")] = 0.2,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    executor: Annotated[str, typer.Option("--executor", help="serial | local | dask")] = "serial",
    workers: Annotated[int | None, typer.Option("--workers", min=1)] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="tcp://host:port for --executor dask")] = None,
    json: Annotated[Path | None, typer.Option("--json", help="write the table and every trial as JSON to this file ('-': stdout)")] = None,
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="progress bar on stderr")] = True,
    hostile: Annotated[bool, typer.Option("--hostile", help="the hostile inputs of issue 25 instead (with "
                                          "--settings: as well), one row per theme")] = False,
    themes: Annotated[str | None, typer.Option("--themes", help="--hostile: comma-separated themes "
                                               "(default: all)")] = None,
    cases: Annotated[str | None, typer.Option("--cases", help="--hostile: only cases whose id holds one of "
                                              "these comma-separated fragments")] = None,
    sample: Annotated[bool, typer.Option("--sample", help="--hostile: the fast sample the default test run "
                                         "tries")] = False,
) -> None:
    """Fault table: uploads under loss, duplicates, reordering, stalls, reboots, two GCS."""
    from groundstation.experiments import reliability as rel

    names = None if settings is None else tuple(s.strip() for s in settings.split(",") if s.strip())
    if not hostile and (themes is not None or cases is not None or sample):
        fail("--themes, --cases and --sample go with --hostile")
    doc: dict[str, Any] = {}
    # fail() (echo, then exit) rather than UserError: the tests drive this through CliRunner
    try:
        check_bench_outputs(None, json)
        chosen = _hostile_cases(themes, cases, sample) if hostile else []
        if not hostile or names is not None:
            names = rel.check_settings(names)
            cfg = rel.TrialConfig(items=items, scale=scale)
            doc = rel.run_reliability(names, trials, seed, config=cfg, executor=executor, workers=workers,
                                      scheduler=scheduler, progress=progress_bar(progress))
            typer.echo(rel.format_table(doc["table"]), err=is_stdout(json))
        if hostile:
            from groundstation.experiments import hostile as hs

            doc["hostile"] = hs.run_hostile(chosen, executor=executor, workers=workers, scheduler=scheduler,
                                            progress=progress_bar(progress))
            typer.echo(hs.format_table(doc["hostile"]["table"]), err=is_stdout(json))
    except ExperimentFailed as e:
        fail(str(e), 1)
    except ValueError as e:  # ExperimentInputError, or TrialConfig refusing a value
        fail(str(e))
    write_results(json, doc)
    corrupted = sum(r["corrupted"] for r in doc.get("table", ()))
    if corrupted:
        fail(f"{corrupted} corrupted mission(s) on the vehicle", 1)
    mishandled = sum(r["mishandled"] for r in doc.get("hostile", {}).get("table", ()))
    if mishandled:
        fail(f"{mishandled} hostile input(s) mishandled", 1)


def _hostile_cases(themes: str | None, cases: str | None, sample: bool) -> list[Any]:
    from groundstation.experiments import hostile as hs

    def split(text: str | None) -> tuple[str, ...] | None:
        return None if text is None else tuple(s.strip() for s in text.split(",") if s.strip())

    return hs.select(split(themes), split(cases), fast_only=sample)
