"""``uavplan verify PATH.json`` (executability verdict).

``verify`` flies the path file's waypoints with PID / LQR / ELQR in the simulator
(:mod:`sitl.verify`) and prints the tracking table and the verdict; exit 1 when no
chosen controller flies it within the limits. ``bench tracking`` (the paper's tracking
tables) is in :mod:`groundstation.cli.cmd_bench`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    check_output,
    emit_json,
    seed_or_drawn,
    write_png,
)
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording

CONTROLLER_CHOICES = ("pid", "lqr", "elqr", "all")


def controllers_for(choice: str) -> tuple[str, ...]:
    from groundstation.pipeline.checks import controllers_for as _c

    return _c(choice)


# ----------------------------------------------------------------------------- verify
@app.command("verify")
def verify_cmd(
    path_file: Annotated[Path, typer.Argument(help="path file (JSON, as written by 'uavplan plan --out')")],
    controller: Annotated[str, typer.Option("--controller", "-c", help="pid | lqr | elqr | all")] = "all",
    dt: Annotated[float, typer.Option("--dt", help="simulation step (s)")] = 0.02,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="disturbance seed (default: drawn from fresh entropy and printed)")] = None,
    scenario: Annotated[str | None, typer.Option("--scenario", help="scenario (default: the one named in the file)")] = None,
    at_speed: Annotated[bool, typer.Option("--at-speed", help="no corner slow-down: keep the leg speed through turns")] = False,
    speed: Annotated[float | None, typer.Option("--speed", help="target horizontal speed m/s (default: cruise)")] = None,
    calm: Annotated[bool, typer.Option("--calm", help="no gusts, nominal mass")] = False,
    json: Annotated[bool, typer.Option("--json", help="JSON report on stdout")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="write a PNG: reference vs flown, error over time")] = None,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
) -> None:
    """Fly the path with the controllers in simulation; exit 1 if it is not executable.
    A fleet plan flies every vehicle together and checks their separation too."""
    from groundstation.pipeline.fleet import is_fleet_plan_file

    if is_fleet_plan_file(path_file):
        from groundstation.cli.fleet_cli import verify_fleet

        return verify_fleet(path_file, controllers=controllers_for(controller), dt=dt, seed=seed, calm=calm,
                            json=json, scenario=scenario)
    check_path(rerun)
    check_output(plot, "--plot")
    from groundstation.pipeline import PipelineError, opening, run_verify
    from groundstation.plot3d import report_png
    from sitl.verify import format_report

    seed = seed_or_drawn(seed)
    try:
        op = opening.open_path_file(path_file, scenario=scenario)
        sc, waypoints = op.scenario, op.path
        assert waypoints is not None  # a path file always holds one
        ctrls = controllers_for(controller)
        report = run_verify(sc, waypoints, controllers=ctrls, dt=dt, seed=seed, calm=calm, speed_mps=speed,
                            corner_slowdown=not at_speed, source=str(path_file))
    except PipelineError as e:
        raise UserError(str(e)) from None
    if plot is not None:
        write_png(plot, report_png(sc, report), "--plot")
    with recording(rerun, rerun_spawn, name=f"verify {path_file.name} on {sc.name}") as rec:
        if rec is not None:
            rec.log_verify(sc, report, waypoints)
    if json:
        emit_json({**report.to_dict(), "seed": seed})
    else:
        typer.echo(format_report(report))
        typer.echo(f"seed {seed}")
    if not report.executable:
        # the controller that got furthest before breaking a limit says the most about the path
        far = max(((r.violation, r.controller) for r in report.results if r.violation is not None),
                  key=lambda vc: vc[0].time_s)
        raise JobFailed(f"path not executable on {sc.name} by {', '.join(c.upper() for c in ctrls)}; "
                        f"{far[1].upper()} got furthest: {far[0].message}")
