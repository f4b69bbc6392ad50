"""``bench tracking``: the paper's two tracking tables, PID / LQR / ELQR flying an FPAPF
path on Env 1-3 and an AHAPSO path on Map 1, averaged over disturbance draws."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from groundstation.experiments.common import load
from groundstation.experiments.errors import ExperimentFailed, ExperimentInputError
from planners.benchmarks.budget import Budget
from planners.scenario import Scenario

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
        raise ExperimentFailed(f"{why}; no fallback path for {sc.name}")
    start, goal = list(sc.start), list(sc.goal)
    return np.array([start] + fb[1:-1] + [goal], dtype=float), f"fallback polyline ({why})"


def check_dt(dt: float) -> None:
    if not (math.isfinite(dt) and 0 < dt <= 0.5):
        raise ExperimentInputError(f"--dt: expected a step in (0, 0.5] s, got {dt}")


def tracking_tables(seed: int, dt: float, scenarios: dict[str, tuple[str, ...]] | None = None, *,
                    runs: int = 1, at_speed: bool = False) -> dict[str, Any]:
    """The tracking tables: per planner, per scenario, per controller, metrics averaged
    over ``runs`` disturbance draws (every controller of one run sees the same draws).

    One path per scenario (planned once, by the planner's own defaults: this experiment
    compares controllers, not planners, so it has no evaluation budget); ``runs``
    independent disturbance sequences from ``rng.spawn``. Returns a JSON-ready dict (no
    time series).
    """
    from sitl.trajectory import TrajectoryParams
    from sitl.verify import verify

    check_dt(dt)
    if runs < 1:
        raise ExperimentInputError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise ExperimentInputError(f"--seed must be >= 0, got {seed}")
    sets = scenarios or dict(TRACKING_SETS)
    traj = TrajectoryParams(corner_slowdown=not at_speed)
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"seed": seed, "dt": dt, "runs": runs, "at_speed": at_speed,
                           "budget_rule": Budget().to_dict(),
                           "tables": {}}
    for planner, names in sets.items():
        table: dict[str, Any] = {}
        for name in names:
            sc = load(name)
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
           f"mean over {runs} disturbance draw{'s' if runs > 1 else ''}, paths by planner defaults"]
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


__all__ = ["FALLBACK_PATHS", "TRACKING_SETS", "check_dt", "format_tracking", "tracking_path",
           "tracking_tables"]
