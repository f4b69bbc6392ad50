"""``uavplan bench reliability``: mission uploads against a hostile link and vehicle (issue 14).

Runs :mod:`groundstation.reliability`'s fault settings (loss 0-30 %, duplicates,
reordering, a vehicle that stops answering, one that reboots mid-flight, a second ground
station) for ``--trials`` trials each and prints the fault table: completion rate, clean
failures, time per upload and corrupted missions (a mission on the vehicle that is
neither the old one nor the complete new one). Exit 1 when any mission was corrupted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import bench_app, check_bench_outputs, fail, is_stdout, write_results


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
) -> None:
    """Fault table: uploads under loss, duplicates, reordering, stalls, reboots, two GCS."""
    from groundstation import reliability as rel
    from groundstation.batch import run_tasks

    names = rel.SETTING_NAMES if settings is None else tuple(s.strip() for s in settings.split(",") if s.strip())
    if not names:
        fail("--settings: give at least one setting")
    for n in names:
        if n not in rel.SETTING_NAMES:
            fail(f"--settings: unknown setting {n!r}; choose from {', '.join(rel.SETTING_NAMES)}")
    if executor not in ("serial", "local", "dask"):
        fail(f"--executor: expected serial, local or dask, got {executor!r}")
    check_bench_outputs(None, json)
    cfg = rel.TrialConfig(items=items, scale=scale)
    tasks = rel.make_tasks(list(names), trials, seed, config=cfg)
    try:
        results = run_tasks(tasks, rel.run_task, executor=executor, workers=workers,
                            scheduler=scheduler, progress=progress, label="trial chunks")
    except ValueError as e:
        fail(str(e))
    failed = [r for r in results if not r.ok]
    if failed:
        fail(f"{len(failed)} of {len(results)} trial chunks crashed; first: "
             f"{failed[0].key}: {failed[0].error}", 1)
    trials_out = [t for r in results for t in r.value]
    rows = rel.summarize(trials_out, list(names))
    doc = {"settings": list(names), "trials_per_setting": trials, "items": items,
           "scale": scale, "seed": seed, "table": rows, "trials": trials_out}
    typer.echo(rel.format_table(rows), err=is_stdout(json))
    write_results(json, doc)
    corrupted = sum(r["corrupted"] for r in rows)
    if corrupted:
        fail(f"{corrupted} corrupted mission(s) on the vehicle", 1)
