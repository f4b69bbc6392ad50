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


def link_fleet(path: Path, *, connect: str | None, fly: bool, force: bool, no_verify: bool, seed: int,
               limits: object, speedup: float, timeout: float, max_flight: float | None, json: bool,
               signing_key: object = None) -> None:
    """``uavplan upload|fly FLEETPLAN.json [--connect URL]``: every mission to its vehicle
    (by sysid, read back) through the fleet gate; ``fly`` then starts each at its launch
    time (the plan's seconds divided by ``speedup``) and follows all until landed. Without
    ``--connect`` a built-in fleet emulator holds the vehicles on their launch points."""
    import contextlib

    import numpy as np

    from groundstation.cli.vehicle_link import _run
    from groundstation.pipeline import fleet as fl

    if not speedup > 0:
        raise UserError("--speedup must be > 0")
    try:
        op = fl.open_fleet_plan(path)
        fc = fl.check_fleet(op, rng=np.random.default_rng(seed))
    except PipelineError as e:
        raise UserError(str(e)) from None
    sysids = tuple(v.sysid for v in op.doc.vehicles)

    async def go():
        async with contextlib.AsyncExitStack() as stack:
            url = connect
            if url is None:
                url = await stack.enter_async_context(_builtin_fleet(op, speedup))
                if not json:
                    typer.echo(f"{'fly' if fly else 'upload'}: built-in fleet emulator on {url} "
                               f"(speedup {speedup:g})", err=True)
            links = await fl.connect_fleet(url, sysids, timeout_s=timeout, signing_key=signing_key)
            for v in links.values():
                stack.push_async_callback(v.close)
            if not json:
                typer.echo(f"{'fly' if fly else 'upload'}: vehicles {', '.join(map(str, sysids))} found", err=True)
            if not fly:
                return await fl.upload_fleet(links, fc, force=force, limits=limits, verify=not no_verify)  # type: ignore[arg-type]
            return await fl.fly_fleet(links, fc, time_scale=1 / speedup, force=force, limits=limits,  # type: ignore[arg-type]
                                      verify=not no_verify, timeout_s=max_flight)

    result = _run(path, go)
    if not fly:
        if json:
            emit_json({"file": str(path), "vehicles": list(sysids), "uploaded": True})
        else:
            typer.echo(f"upload: {len(sysids)} missions uploaded and verified")
        return
    rows = {sid: (r.outcome if hasattr(r, "outcome") else f"failed: {r}") for sid, r in result.reports.items()}
    if json:
        emit_json({"file": str(path), "completed": result.completed, "vehicles": rows})
    else:
        for v in op.doc.vehicles:
            typer.echo(printable(f"fly: {v.name} (sysid {v.sysid}): {rows[v.sysid]}"))
        typer.echo(f"fly: {result.completed}/{len(sysids)} missions completed")
    if result.completed != len(sysids):
        raise typer.Exit(1)


def _builtin_fleet(op, speedup: float):
    """A fleet emulator on a free port in a thread of its own
    (:func:`groundstation.pipeline.fleet.start_builtin_fleet`), vehicles on the plan's
    launch points; yields its URL."""
    import contextlib

    from groundstation.pipeline.fleet import start_builtin_fleet

    @contextlib.asynccontextmanager
    async def run():
        th, url = start_builtin_fleet(op, speedup=speedup)
        try:
            yield url
        finally:
            th.stop()

    return run()
