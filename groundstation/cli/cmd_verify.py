"""``uavplan verify PATH.json`` (executability verdict) and ``uavplan bench tracking``.

``verify`` flies the path file's waypoints with PID / LQR / ELQR in the simulator
(:mod:`sitl.verify`) and prints the tracking table and the verdict; exit 1 when no
chosen controller flies it within the limits. ``bench tracking`` reproduces the paper's
two tracking tables: an FPAPF path on Env 1-3 and an AHAPSO path on Map 1.
"""

from __future__ import annotations

import io
import math
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from groundstation.cli.app import (
    JobFailed,
    UserError,
    app,
    bench_app,
    check_bench_outputs,
    emit_json,
    is_stdout,
    make_rng,
    seed_or_drawn,
    write_png,
    write_results,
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


# ----------------------------------------------------------------------------- bench tracking
#: Fallback polylines for when the planner is not registered or fails: found once
#: offline by a grid search at 15 m (obstacle fields, >= 3 m from every cylinder) or
#: 450-520 m (Map 1, clear of terrain and radars), then shortened by line of sight.
#: The tests check that they are collision-free.
FALLBACK_PATHS: dict[str, list[list[float]]] = {
    "env1": [[8, 12, 10], [66, 28, 15], [96, 58, 15], [166, 106, 15], [185, 125, 15]],
    "env2": [[5, 15, 10], [138, 22, 15], [195, 75, 15]],
    "env3": [[10, 10, 10], [90, 108, 15], [92, 120, 15], [100, 126, 15], [122, 136, 15],
             [178, 188, 15], [190, 190, 15]],
    "map1": [[1, 1, 1], [200, 250, 450], [400, 500, 450], [800, 740, 520], [1000, 900, 600]],
}
TRACKING_SETS = (("fpapf", ("env1", "env2", "env3")), ("ahapso", ("map1",)))


def tracking_path(sc: Scenario, planner: str, rng: np.random.Generator) -> tuple[np.ndarray, str]:
    """A path on ``sc`` by ``planner`` if it is registered and succeeds, else the fallback."""
    try:
        from planners import plan

        r = plan(sc, planner, rng=rng)
        if r.status in ("exact", "approximate") and len(r.path) >= 2:
            return np.asarray(r.path, dtype=float), f"{planner} ({r.status})"
        why = f"{planner} {r.status}: {r.reason}"
    except Exception as e:  # planner missing or broken: the table still runs
        why = f"{planner} unavailable ({type(e).__name__}: {e})"
    fb = FALLBACK_PATHS.get(sc.name)
    if fb is None:
        raise JobFailed(f"{why}; no fallback path for {sc.name}")
    start, goal = list(sc.start), list(sc.goal)
    return np.array([start] + fb[1:-1] + [goal], dtype=float), f"fallback polyline ({why})"


def tracking_tables(seed: int, dt: float, scenarios: dict[str, tuple[str, ...]] | None = None, *,
                    runs: int = 1, at_speed: bool = False) -> dict[str, Any]:
    """The tracking tables: per planner, per scenario, per controller, metrics averaged
    over ``runs`` disturbance draws (every controller of one run sees the same draws).

    One path per scenario (planned once); ``runs`` independent disturbance sequences
    from ``rng.spawn``. Returns a JSON-ready dict (no time series).
    """
    from groundstation.cli.cmd_scenario import load_or_fail
    from sitl.trajectory import TrajectoryParams
    from sitl.verify import verify

    sets = scenarios or dict(TRACKING_SETS)
    traj = TrajectoryParams(corner_slowdown=not at_speed)
    rng = make_rng(seed)
    out: dict[str, Any] = {"seed": seed, "dt": dt, "runs": runs, "at_speed": at_speed, "tables": {}}
    for planner, names in sets.items():
        table: dict[str, Any] = {}
        for name in names:
            sc = load_or_fail(name)
            r_plan, r_sim = rng.spawn(2)  # the path does not depend on --runs
            r_sims = r_sim.spawn(runs)
            t0 = time.perf_counter()
            path, source = tracking_path(sc, planner, r_plan)
            t_plan = time.perf_counter() - t0
            t0 = time.perf_counter()
            reps = [verify(sc, path, dt=dt, rng=g, trajectory=traj).to_dict() for g in r_sims]
            t_sim = time.perf_counter() - t0
            ctrls: dict[str, Any] = {}
            for c in reps[0]["controllers"]:
                per = [r["controllers"][c] for r in reps]
                keys = per[0]["metrics"].keys()
                vals = {k: np.array([p["metrics"][k] for p in per], dtype=float) for k in keys}
                first = next((p["violation"] for p in per if p["violation"] is not None), None)
                ctrls[c] = {"metrics": {k: float(v.mean()) for k, v in vals.items()},
                            "std": {k: float(v.std(ddof=1)) if runs > 1 else 0.0 for k, v in vals.items()},
                            "executable_runs": sum(bool(p["executable"]) for p in per),
                            "first_violation": first}
            table[name] = {"path_source": source, "waypoints": len(path), "path": path.tolist(),
                           "plan_s": t_plan, "sim_s": t_sim, "flight_time_s": reps[0]["flight_time_s"],
                           "controllers": ctrls}
        out["tables"][planner] = table
    return out


def _mean_rows(table: dict[str, Any]) -> dict[str, dict[str, float]]:
    first = next(iter(table.values()))["controllers"]
    return {c: {k: float(np.mean([t["controllers"][c]["metrics"][k] for t in table.values()]))
                for k in first[c]["metrics"]} for c in first}


def format_tracking(result: dict[str, Any]) -> str:
    from sitl.verify import format_table

    cols = (("rmse_m", "RMSE", "{:.4g}"), ("max_error_m", "Max Error", "{:.4g}"),
            ("final_error_m", "Final Error", "{:.4g}"), ("mean_jerk_mps3", "Mean Jerk", "{:.4g}"),
            ("max_jerk_mps3", "Max Jerk", "{:.4g}"), ("peak_accel_mps2", "Peak a", "{:.3g}"),
            ("min_clearance_m", "Min clear", "{:.3g}"))
    runs = result["runs"]
    mode = "at speed (no corner slow-down)" if result["at_speed"] else "corner slow-down"
    out = [f"tracking tables: seed {result['seed']}, dt {result['dt']} s, {mode}, "
           f"mean over {runs} disturbance draw{'s' if runs > 1 else ''}"]
    for planner, table in result["tables"].items():
        out.append("")
        out.append(f"== {planner.upper()} path ==")
        for name, t in table.items():
            verdicts = ", ".join(f"{c.upper()} {v['executable_runs']}/{runs}" for c, v in t["controllers"].items())
            out.append(f"-- {name}: {t['path_source']}, {t['waypoints']} waypoints, flight "
                       f"{t['flight_time_s']:.1f} s; executable runs: {verdicts}")
            out.append(format_table([(c.upper(), v["metrics"]) for c, v in t["controllers"].items()], cols))
            for c, v in t["controllers"].items():
                if v["first_violation"] is not None and v["executable_runs"] < runs:
                    out.append(f"   {c.upper()}: {v['first_violation']['message']}")
        if len(table) > 1:
            out.append(f"-- mean over {', '.join(table)}")
            out.append(format_table([(c.upper(), m) for c, m in _mean_rows(table).items()], cols))
    return "\n".join(out)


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
    if not (math.isfinite(dt) and 0 < dt <= 0.5):
        raise UserError(f"--dt: expected a step in (0, 0.5] s, got {dt}")
    check_bench_outputs(None, json)  # a bad --json path fails before minutes of simulation
    result = tracking_tables(seed, dt, runs=runs, at_speed=at_speed)
    typer.echo(format_tracking(result), err=is_stdout(json))
    write_results(json, result)
