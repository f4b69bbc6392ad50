"""``uavplan demo``: the headless end-to-end run (plan, verify, export, upload, fly)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import app, emit_json


@app.command("demo")
def demo_cmd(
    out: Annotated[Path, typer.Option("--out", help="directory for every file written")] = Path("out/demo"),
    seed: Annotated[int, typer.Option("--seed")] = 0,
    pop: Annotated[int | None, typer.Option("--pop", help="population (planner default: 50)")] = None,
    iters: Annotated[int | None, typer.Option("--iters", help="iterations (planner default: 300)")] = None,
    speedup: Annotated[float, typer.Option("--speedup", help="emulator: simulated s per s")] = 50.0,
    no_fly: Annotated[bool, typer.Option("--no-fly", help="stop after export")] = False,
    no_rerun: Annotated[bool, typer.Option("--no-rerun", help="no Rerun recording")] = False,
    json: Annotated[bool, typer.Option("--json", help="the report as JSON on stdout")] = False,
) -> None:
    """Plan map1 (AHAPSO) and env3 (FPAPF), verify (ELQR), export, upload and fly on the emulator."""
    from dataclasses import asdict

    from groundstation.cli.app import UserError
    from groundstation.demo import DEFAULT_CASES, format_summary, run_demo

    if not 0 < speedup <= 100:
        # beyond ~100 a short mission can start and end between two 1 Hz heartbeats
        raise UserError("--speedup must be in (0, 100]")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    budget = {k: v for k, v in (("pop", pop), ("iters", iters)) if v is not None}
    # the budget applies to the optimizer planner only; FPAPF keeps its defaults
    cases = DEFAULT_CASES
    log = (lambda s: None) if json else (lambda s: typer.echo(s, err=True))
    rep = run_demo(out, seed=seed, cases=cases, budget=budget, speedup=speedup, fly=not no_fly,
                   rerun=not no_rerun, log=log)
    if json:
        emit_json(asdict(rep))
    else:
        typer.echo(format_summary(rep))
    if not rep.ok:
        raise typer.Exit(1)
