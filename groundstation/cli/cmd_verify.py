"""``uavplan verify PATH.json`` (executability verdict).

``verify`` flies the path file's waypoints with PID / LQR / ELQR in the simulator
(:mod:`sitl.verify`) and prints the tracking table and the verdict; exit 1 when no
chosen controller flies it within the limits. ``bench tracking`` (the paper's tracking
tables) is in :mod:`groundstation.cli.cmd_bench`.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    emit_json,
    make_rng,
    seed_or_drawn,
    write_png,
)
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording
from planners.scenario import Scenario

CONTROLLER_CHOICES = ("pid", "lqr", "elqr", "all")


# ----------------------------------------------------------------------------- path files
def read_path_file(text: str, source: str) -> tuple[str | None, np.ndarray]:
    """(scenario name or None, waypoints (n, 3)) from a path file (:mod:`missions.pathfile`)."""
    from missions import pathfile

    try:
        doc = pathfile.loads(text)
    except ValueError as e:
        raise UserError(f"{source}: {e}") from None
    return (doc.scenario or None), np.asarray(doc.waypoints, dtype=float)


def _controllers(choice: str) -> tuple[str, ...]:
    c = choice.lower()
    if c not in CONTROLLER_CHOICES:
        raise UserError(f"--controller: expected one of {', '.join(CONTROLLER_CHOICES)}, got {choice!r}")
    return ("pid", "lqr", "elqr") if c == "all" else (c,)


# ----------------------------------------------------------------------------- plot
def report_png(scenario: Scenario, report: Any, title: str = "") -> bytes:
    """PNG: top view and altitude of reference vs flown, and the error over time."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2), dpi=110)
    ax_xy, ax_z, ax_e = fig.subplots(1, 3)
    ref = report.reference
    for o in scenario.obstacles:
        ax_xy.add_patch(matplotlib.patches.Circle(o.center, o.radius, color="0.6", alpha=0.6))
    for r in scenario.radars:
        ax_xy.add_patch(matplotlib.patches.Circle(r.center[:2], r.radius, color="tab:red", alpha=0.15))
    ax_xy.plot(ref.pos[:, 0], ref.pos[:, 1], "k--", lw=1.2, label="reference")
    ax_xy.plot(ref.waypoints[:, 0], ref.waypoints[:, 1], "k.", ms=4)
    ax_z.plot(ref.t, ref.pos[:, 2], "k--", lw=1.2, label="reference")
    if scenario.terrain is not None:
        ax_z.plot(ref.t, scenario.terrain_height(ref.pos[:, 0], ref.pos[:, 1]), color="tab:brown",
                  lw=1, label="ground under reference")
    for v in report.results:
        f = v.flight
        lab = f"{v.controller.upper()} ({'ok' if v.executable else v.violation.limit})"
        ax_xy.plot(f.pos[:, 0], f.pos[:, 1], lw=1, label=lab)
        ax_z.plot(f.t, f.pos[:, 2], lw=1, label=lab)
        ax_e.plot(f.t, f.error, lw=1, label=lab)
        if v.violation is not None:
            ax_xy.plot(*v.violation.position[:2], "x", color="tab:red", ms=8)
            ax_e.axvline(v.violation.time_s, color="tab:red", lw=0.6, ls=":")
    ax_e.axhline(report.thresholds.max_error_m, color="0.3", lw=0.8, ls="--", label="error limit")
    ax_xy.set(xlabel="x east (m)", ylabel="y north (m)", title="top view", aspect="equal")
    ax_z.set(xlabel="t (s)", ylabel="z (m)", title="altitude")
    ax_e.set(xlabel="t (s)", ylabel="||p - p_ref|| (m)", title="tracking error", yscale="log")
    ax_xy.legend(fontsize=7)
    ax_e.legend(fontsize=7)
    verdict = "executable" if report.executable else "not executable"
    fig.suptitle(title or f"{scenario.name}: {verdict}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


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
    """Fly the path with the controllers in simulation; exit 1 if it is not executable."""
    check_path(rerun)
    from groundstation.cli.cmd_scenario import load_or_fail
    from sitl.dynamics import Disturbance
    from sitl.trajectory import TrajectoryParams
    from sitl.verify import format_report, verify

    ctrls = _controllers(controller)
    if not (math.isfinite(dt) and 0 < dt <= 0.5):
        raise UserError(f"--dt: expected a step in (0, 0.5] s, got {dt}")
    try:
        text = path_file.read_text()
    except OSError as e:
        raise UserError(f"{path_file}: {e.strerror or e}") from None
    name, waypoints = read_path_file(text, str(path_file))
    if scenario is None and name is None:
        raise UserError(f"{path_file}: names no scenario; give --scenario")
    sc = load_or_fail(scenario or name)  # type: ignore[arg-type]
    try:
        traj = TrajectoryParams(speed_mps=speed, corner_slowdown=not at_speed)
    except ValueError as e:
        raise UserError(f"--speed: {e}") from None
    seed = seed_or_drawn(seed)
    try:
        report = verify(sc, waypoints, controllers=ctrls, dt=dt, rng=make_rng(seed),
                        disturbance=Disturbance.calm() if calm else None, trajectory=traj)
    except ValueError as e:  # e.g. all waypoints identical
        raise UserError(f"{path_file}: {e}") from None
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
