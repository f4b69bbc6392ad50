"""The fleet branches of ``uavplan plan --fleet``, ``verify FLEETPLAN`` (thin over
:mod:`groundstation.pipeline.fleet`; the commands themselves stay in their modules and
call these when given a fleet)."""

from __future__ import annotations

from pathlib import Path

import typer

from groundstation.cli.app import JobFailed, UserError, emit_json, make_rng, seed_or_drawn
from groundstation.pipeline import PipelineError
from groundstation.textsafe import printable


def plan_fleet(scenario: str, fleet: Path, *, out: Path | None, seed: int | None, json: bool,
               strategy: str | None = None, min_separation: float | None = None) -> None:
    """``uavplan plan SCENARIO --fleet FLEET [--out FLEETPLAN.json]``; exit 1 when a
    vehicle cannot be planned or deconflicted."""
    from groundstation.pipeline import build, opening
    from groundstation.pipeline import fleet as fl

    try:
        if out is not None:
            build.output_target(out)
        spec = fl.load_fleet(fleet)
        sc = opening.load_scenario(scenario)
        params = fl.fleet_params(spec, strategy=strategy, min_separation_m=min_separation)
        seed = seed_or_drawn(seed)
        if not json:
            typer.echo(f"planning: fleet of {len(spec.vehicles)} on {printable(sc.name)}, seed {seed} ...", err=True)
        plan = fl.run_fleet_plan(sc, spec.vehicles, params, rng=make_rng(seed))
        if out is not None:
            fl.write_fleet_plan(out, fl.plan_document(plan, sc, scenario_ref=opening.scenario_ref(scenario),
                                                      seed=seed))
    except PipelineError as e:
        raise UserError(str(e)) from None
    if json:
        emit_json(fl.plan_summary(plan, sc, seed))
    else:
        typer.echo(printable(fl.summary_text(plan, sc, seed), newlines=True))
    if not plan.success:
        raise JobFailed(f"fleet not deconflicted on {sc.name}: {plan.reason}")


def verify_fleet(path: Path, *, controllers: tuple[str, ...], dt: float, seed: int | None, calm: bool,
                 json: bool, scenario: str | None = None) -> None:
    """``uavplan verify FLEETPLAN.json``: every vehicle flown together; exit 1 when one is
    not executable or two come closer than the minimum separation (or the recorded
    timing is not the paths')."""
    from groundstation.pipeline import fleet as fl
    from sitl.fleet import format_fleet_report

    seed = seed_or_drawn(seed)
    try:
        op = fl.open_fleet_plan(path, scenario=scenario)
        _, refs = fl.planned_tracks(op)
        timing = fl.timing_reason(op, refs)
        rep = fl.run_fleet_verify(op, controllers=controllers, dt=dt, seed=seed, calm=calm)
    except PipelineError as e:
        raise UserError(str(e)) from None
    if json:
        emit_json({**rep.to_dict(), "timing": timing or None, "seed": seed})
    else:
        typer.echo(printable(format_fleet_report(rep), newlines=True))
        if timing:
            typer.echo(printable(f"timing: {timing}"))
        typer.echo(f"seed {seed}")
    if timing:
        raise JobFailed(f"fleet plan {path.name} refused: {timing}")
    if rep.conflict is not None:
        raise JobFailed(f"fleet plan {path.name} refused: {rep.conflict.message(rep.min_separation_m)}")
    if not rep.ok:
        bad = [n for n, ok in zip(rep.names, rep.executable, strict=True) if not ok]
        raise JobFailed(f"fleet plan {path.name}: not executable by {', '.join(bad)}")
