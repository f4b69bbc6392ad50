"""``bench obstacles``: the paper's Env 1-4 comparison (issue 6).

Every (scenario, planner, run) is one task of
``groundstation.experiments.batch.run_tasks`` with its own spawned seed, so serial and parallel runs give the same numbers. The tables are
the paper's four (success, path length, average and minimum safety distance) plus the
mean planning time, the success rate over runs and the AHP composite score:

* success: successful runs / runs (``exact`` status: goal reached, every leg clear);
* length, avg / min safety distance: mean over the *successful* runs (``-`` if none),
  safety distances as ``planners.metrics`` defines them (densely sampled; time-aware
  on Env 4);
* time: mean planning time over all runs (s);
* AHP: the paper's score over the compared planners of one scenario, computed on
  each planner's mean metrics (planners with no success rank last, ``-``).

Planners run with their own defaults (potential fields their step limits, OMPL its
time limit, ``--time-limit``): the budget rule's ``planner-defaults`` setting.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from groundstation.experiments.batch import Progress
from groundstation.experiments.common import load, resolve_executor
from groundstation.experiments.errors import ExperimentInputError
from planners.benchmarks.budget import Budget
from planners.scenario import Scenario

#: The paper's comparison plus OMPL's optimal planners (length and clearance objectives).
DEFAULT_PLANNERS = ("tapf", "iapf", "mapf", "gwoapf", "fpapf", "rrt", "rrtstar",
                    "informed-rrtstar", "bitstar", "bitstar-clearance")
DEFAULT_SCENARIOS = ("env1", "env2", "env3", "env4")


@dataclass(frozen=True)
class ObstacleTask:
    """One run: picklable plain data (the scenario by reference, the seed spawned)."""

    key: str
    scenario: str
    planner: str
    seed: Any  # groundstation.experiments.batch.Seed
    time_limit_s: float | None = None


@lru_cache(maxsize=16)
def _scenario(ref: str) -> Scenario:
    return load(ref)


def obstacle_run(task: ObstacleTask) -> dict[str, Any]:
    """Plan one run and return its JSON-able summary (runs on a worker)."""
    from planners import plan

    sc = _scenario(task.scenario)
    params = None
    if task.time_limit_s is not None and task.planner in _ompl_names():
        from planners.obstacle_planners import OMPLParams

        params = OMPLParams(time_limit_s=task.time_limit_s,
                            objective="clearance" if task.planner.endswith("-clearance") else "length")
    r = plan(sc, task.planner, params=params, rng=task.seed.rng())
    m = r.metrics
    return {"status": r.status, "reason": r.reason, "success": r.success,
            "length": float(m["length"]), "avg_clearance": float(m["avg_clearance"]),
            "min_clearance": float(m["min_clearance"]), "runtime_s": float(r.runtime_s),
            "waypoints": int(r.path.shape[0]), "path": r.path.tolist()}


def _ompl_names() -> set[str]:
    base = ("rrt", "rrtstar", "informed-rrtstar", "bitstar")
    return set(base) | {f"{b}-clearance" for b in base[1:]}


# ------------------------------------------------------------------------ aggregation
def aggregate(runs: list[dict[str, Any]]) -> dict[str, float]:
    """Table cells of one (scenario, planner): means over successful runs, rates over all."""
    ok = [r for r in runs if r.get("success")]
    nan = math.nan

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in ok])) if ok else nan

    def std(key: str) -> float:
        return float(np.std([r[key] for r in ok], ddof=1)) if len(ok) > 1 else nan

    return {"runs": len(runs), "successes": len(ok),
            "success_rate": len(ok) / len(runs) if runs else nan,
            "length": mean("length"), "length_std": std("length"),
            "avg_clearance": mean("avg_clearance"), "min_clearance": mean("min_clearance"),
            "worst_min_clearance": float(min(r["min_clearance"] for r in ok)) if ok else nan,
            "time_s": float(np.mean([r["runtime_s"] for r in runs])) if runs else nan}


def ahp_scores(cells: dict[str, dict[str, float]]) -> dict[str, float]:
    """AHP score of each planner's mean metrics among the planners of one scenario."""
    from planners.metrics import ahp_score

    names = list(cells)
    rows = [{"length": c["length"], "avg_clearance": c["avg_clearance"],
             "min_clearance": c["min_clearance"], "success": c["successes"] > 0} for c in cells.values()]
    return dict(zip(names, ahp_score(rows), strict=True))


def _fmt(v: float, spec: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


TABLES = (
    ("Success (runs)", lambda c: f"{c['successes']}/{c['runs']}"),
    ("Path length (m, mean of successful runs)", lambda c: _fmt(c["length"], ".1f")),
    ("Avg safety distance (m)", lambda c: _fmt(c["avg_clearance"], ".2f")),
    ("Min safety distance (m, mean over runs)", lambda c: _fmt(c["min_clearance"], ".2f")),
    ("Min safety distance (m, worst run)", lambda c: _fmt(c["worst_min_clearance"], ".2f")),
    ("Planning time (s, mean)", lambda c: _fmt(c["time_s"], ".3f")),
    ("Success rate", lambda c: _fmt(c["success_rate"], ".0%")),
    ("AHP score", lambda c: _fmt(c["ahp"], ".3f")),
)


def format_tables(table: dict[str, dict[str, dict[str, float]]], planners: list[str]) -> str:
    """One block per indicator: rows = planners, columns = scenarios."""
    scen = list(table)
    w = max(12, *(len(p) + 1 for p in planners))
    out = []
    for title, cell in TABLES:
        out.append(title)
        out.append(f"  {'Algorithm':<{w}}" + "".join(f"{s:>10}" for s in scen))
        for p in planners:
            out.append(f"  {p.upper():<{w}}" + "".join(f"{cell(table[s][p]):>10}" for s in scen))
        out.append("")
    return "\n".join(out).rstrip()


# ------------------------------------------------------------------------ the experiment
@dataclass(frozen=True, kw_only=True)
class ObstacleSettings:
    """Scenarios x planners x runs; OMPL's planning time ``time_limit_s`` (None: 1 s)."""

    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    planners: tuple[str, ...] = DEFAULT_PLANNERS
    runs: int = 10
    seed: int = 0
    time_limit_s: float | None = None
    budget: Budget = field(default_factory=Budget)  # planner defaults: nothing else is meaningful here

    def __post_init__(self) -> None:
        if not self.scenarios or not self.planners:
            raise ExperimentInputError("--scenarios and --planners need at least one name each")
        if self.runs < 1:
            raise ExperimentInputError(f"--runs must be >= 1, got {self.runs}")
        if self.budget.setting != "planner-defaults":
            raise ExperimentInputError("bench obstacles runs every planner with its own defaults")

    def to_dict(self, executor: str) -> dict[str, Any]:
        return {"scenarios": list(self.scenarios), "planners": list(self.planners), "runs": self.runs,
                "seed": self.seed, "time_limit_s": self.time_limit_s, "executor": executor,
                "budget_rule": self.budget.to_dict()}


@dataclass(frozen=True)
class ObstacleReport:
    settings: ObstacleSettings
    executor: str
    scenarios: dict[str, Scenario]
    table: dict[str, dict[str, dict[str, float]]]
    runs: dict[tuple[str, str], list[dict[str, Any]]]
    errors: list[str]  # "key: error" of runs that raised
    wall_s: float

    def text(self) -> str:
        s = self.settings
        head = (f"bench obstacles: {s.runs} runs x {len(s.planners)} planners x {len(s.scenarios)} scenarios, "
                f"seed {s.seed}, OMPL time limit {s.time_limit_s or 1.0:g} s, {s.budget.describe()}, "
                f"{self.wall_s:.1f} s wall ({self.executor})")
        return head + "\n" + format_tables(self.table, list(s.planners))

    def to_dict(self) -> dict[str, Any]:
        s = self.settings
        return {"settings": s.to_dict(self.executor), "table": self.table, "wall_s": self.wall_s,
                "runs": {f"{m}/{p}": self.runs[m, p] for m in s.scenarios for p in s.planners}}


def run_obstacles(settings: ObstacleSettings, *, executor: str | None = None, workers: int | None = None,
                  scheduler: str | None = None, progress: Progress | None = None,
                  check_outputs: Any = None) -> ObstacleReport:
    """Run the comparison; ``check_outputs()`` is called once the input is known good."""
    from groundstation.experiments.batch import run_tasks, spawn_seeds
    from planners import planner_names

    s = settings
    known = planner_names("obstacles")
    for p in s.planners:
        if p not in known:
            raise ExperimentInputError(f"--planners: unknown obstacle planner {p!r}; choose from {', '.join(known)}")
    backend = resolve_executor(executor, scheduler)
    if check_outputs is not None:
        check_outputs()
    scs = {m: load(m) for m in s.scenarios}
    for m, sc in scs.items():
        if sc.kind != "obstacles":
            raise ExperimentInputError(f"--scenarios: {m} is a {sc.kind} scenario, not an obstacle field")
    keys = [(m, p, i) for m in s.scenarios for p in s.planners for i in range(s.runs)]
    seeds = spawn_seeds(s.seed, len(keys))
    tasks = [ObstacleTask(f"{m}/{p}/{i}", m, p, g, s.time_limit_s)
             for (m, p, i), g in zip(keys, seeds, strict=True)]
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, obstacle_run, executor=backend, workers=workers,
                            scheduler=scheduler, progress=progress, label="plans")
    except ValueError as e:
        raise ExperimentInputError(str(e)) from None
    wall = time.perf_counter() - t0
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for (m, p, _), r in zip(keys, results, strict=True):
        by.setdefault((m, p), []).append(r.value if r.ok else {"success": False, "runtime_s": r.runtime_s,
                                                                 "status": "error", "reason": r.error})
    table = {m: {p: aggregate(by[m, p]) for p in s.planners} for m in s.scenarios}
    for m in s.scenarios:
        for p, score in ahp_scores(table[m]).items():
            table[m][p]["ahp"] = score
    return ObstacleReport(s, backend, scs, table, by, [f"{r.key}: {r.error}" for r in results if not r.ok], wall)


# ------------------------------------------------------------------------------ plots
def shortest_paths(report: ObstacleReport, scenario: str) -> dict[str, np.ndarray]:
    """Per planner with a success: its shortest successful path, labelled with its length."""
    best = {}
    for p in report.settings.planners:
        ok = [r for r in report.runs[scenario, p] if r["success"]]
        if ok:
            r = min(ok, key=lambda r: r["length"])
            best[f"{p} ({r['length']:.0f} m)"] = np.asarray(r["path"])
    return best


def obstacle_pngs(report: ObstacleReport) -> dict[str, bytes]:
    """File name -> PNG: per scenario the shortest successful paths in 3D and from above."""
    from groundstation.experiments.plots import top_view_png
    from groundstation.plot3d import path_png

    out = {}
    for m, sc in report.scenarios.items():
        best = shortest_paths(report, m)
        out[f"obstacles_{m}_3d.png"] = path_png(sc, best, title=f"{m}: shortest successful path")
        out[f"obstacles_{m}_top.png"] = top_view_png(sc, best, f"{m}: top view")
    return out


def rerun_paths(by: dict[tuple[str, str], list[dict[str, Any]]], s: str,
                planners: list[str]) -> dict[str, tuple[Any, str]]:
    """Per planner: the shortest successful run's path, else its first run's (failed)."""
    out: dict[str, tuple[Any, str]] = {}
    for p in planners:
        runs = [r for r in by[s, p] if r.get("path") is not None]
        ok = [r for r in runs if r["success"]]
        if ok:
            r = min(ok, key=lambda r: r["length"])
            out[p] = (r["path"], f"({len(ok)}/{len(by[s, p])} ok, {r['length']:.0f} m)")
        elif runs:
            out[p] = (runs[0]["path"], f"(failed: {runs[0]['reason']})")
    return out


__all__ = ["DEFAULT_PLANNERS", "DEFAULT_SCENARIOS", "ObstacleReport", "ObstacleSettings", "ObstacleTask",
           "aggregate", "ahp_scores", "format_tables", "obstacle_pngs", "obstacle_run", "rerun_paths",
           "run_obstacles", "shortest_paths"]
