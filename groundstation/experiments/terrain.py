"""``bench terrain``: the paper's Map 1/2 table (worst/best/mean/std of final fitness per
planner per map), convergence curves and best paths, over seeded independent runs.

By default every planner gets the same evaluations, 15,050 per run
(:data:`~planners.benchmarks.budget.TERRAIN_MAX_NFEV`: PSO's spend in the paper's 300
iterations at pop 50); ``Budget(iters=300)`` is the paper's equal-iteration setting."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.experiments.batch import Progress
from groundstation.experiments.common import load, resolve_executor
from groundstation.experiments.errors import ExperimentInputError
from planners.benchmarks.budget import TERRAIN_MAX_NFEV, Budget
from planners.scenario import Scenario

#: The paper's Map 1/2 comparison (PSO, GWO, DBO, CLSPSO, SAPSO, AHAPSO).
PAPER_PLANNERS = ("pso", "gwo", "dbo", "clspso", "sapso", "ahapso")

#: ``(planner, *, pop, iters, waypoints, encoding, max_nfev) -> params`` (None = default).
ParamsBuilder = Callable[..., Any]


@dataclass(frozen=True, kw_only=True)
class TerrainSettings:
    """What to compare: scenarios x planners x runs, at one :class:`Budget`."""

    scenarios: tuple[str, ...] = ("map1", "map2")
    planners: tuple[str, ...] = PAPER_PLANNERS
    runs: int = 30
    pop: int = 50
    budget: Budget = field(default_factory=lambda: Budget(max_nfev=TERRAIN_MAX_NFEV))  # PSO's at the paper's T
    waypoints: int | None = None
    encoding: str | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.scenarios or not self.planners:
            raise ExperimentInputError("--scenarios and --planners need at least one name each")
        if self.runs < 1 or self.pop < 2:
            raise ExperimentInputError(f"need runs >= 1 and pop >= 2, got {self.runs} and {self.pop}")

    def to_dict(self, executor: str) -> dict[str, Any]:
        return {"scenarios": list(self.scenarios), "planners": list(self.planners), "runs": self.runs,
                "pop": self.pop, "iters": self.budget.iters, "waypoints": self.waypoints,
                "encoding": self.encoding, "budget": self.budget.max_nfev, "seed": self.seed,
                "executor": executor, "budget_rule": self.budget.to_dict()}


@dataclass(frozen=True)
class TerrainTask:
    """One independent run of the comparison: plain picklable data for ``run_tasks``."""

    key: str
    scenario: str  # bundled name or file path, loaded on the worker
    planner: str
    params: Any
    seed: Any  # groundstation.experiments.batch.Seed


_SCENARIOS: dict[str, Scenario] = {}  # per worker process: each map is parsed once


def terrain_task(task: TerrainTask) -> dict[str, Any]:
    """Run one task (module level, so Dask workers can import it); JSON-able result."""
    from planners import plan

    sc = _SCENARIOS.get(task.scenario)
    if sc is None:
        sc = _SCENARIOS[task.scenario] = load(task.scenario)
    r = plan(sc, task.planner, params=task.params, rng=task.seed.rng())
    return {"fitness": float(r.cost.get("total", math.inf)), "success": r.success, "reason": r.reason,
            "runtime_s": r.runtime_s, "nfev": r.nfev, "history": np.asarray(r.history, dtype=float).tolist(),
            "path": np.asarray(r.path, dtype=float).tolist()}


def fitness_stats(fitness: np.ndarray, success: np.ndarray, runtime: np.ndarray) -> dict[str, float]:
    """Worst, best, mean, std (sample, ddof=1) of final fitness; success rate; mean time.

    Over all runs, as the paper's table; an infinite fitness (a run that ended on an
    infeasible path) makes worst and mean infinite, which is reported as it is.
    """
    f = np.asarray(fitness, dtype=float)
    with np.errstate(invalid="ignore"):
        std = float(np.std(f, ddof=1)) if f.size > 1 else 0.0
    return {"worst": float(np.max(f)), "best": float(np.min(f)), "mean": float(np.mean(f)),
            "std": std, "success_rate": float(np.mean(success)), "mean_time_s": float(np.mean(runtime)),
            "runs": int(f.size)}


def median_curve(histories: list[np.ndarray]) -> np.ndarray:
    """Median best-so-far curve over runs (infinite values kept: a median of inf is inf)."""
    n = min(h.size for h in histories) if histories else 0
    if n == 0:
        return np.zeros(0)
    H = np.minimum.accumulate(np.stack([h[:n] for h in histories]), axis=1)
    return np.median(H, axis=0)


def mark_against_best(table: dict[str, dict[str, Any]], fitness: dict[str, np.ndarray], alpha: float = 0.05) -> None:
    """Per map, each planner's ``vs_best``: ``"best"`` for the planner of lowest mean final
    fitness, else ``"tie"``, ``"worse"`` or ``"better"`` against it (Wilcoxon rank-sum at
    ``alpha``, :func:`planners.benchmarks.stats.compare`; ``"better"`` when the medians
    disagree with the means). Fewer than 5 runs: ``"-"`` (the test cannot reach 0.05 with
    such samples in any useful way)."""
    from planners.benchmarks.stats import compare

    best = min(table, key=lambda p: (table[p]["mean"], p))
    for p, row in table.items():
        if p == best:
            row["vs_best"] = "best"
        elif min(fitness[p].size, fitness[best].size) < 5:
            row["vs_best"] = "-"
        else:
            row["vs_best"] = {"win": "better", "tie": "tie", "loss": "worse"}[compare(fitness[p].tolist(), fitness[best].tolist(), alpha)]


def format_table(table: dict[str, dict[str, Any]], planners: list[str]) -> str:
    rows = [("Worst", "worst", "{:.4g}"), ("Best", "best", "{:.4g}"), ("Mean", "mean", "{:.4g}"),
            ("STD", "std", "{:.4g}"), ("Success", "success_rate", "{:.0%}"), ("Time s", "mean_time_s", "{:.3f}"),
            ("vs best", "vs_best", "{}")]
    head = f"{'Map':<8} {'Indicator':<9} " + " ".join(f"{p.upper():>10}" for p in planners)
    out = [head]
    for sname, per in table.items():
        for i, (label, key, fmt) in enumerate(rows):
            cells = " ".join(f"{fmt.format(per[p].get(key, '-')):>10}" for p in planners)
            out.append(f"{sname if i == 0 else '':<8} {label:<9} {cells}")
    return "\n".join(out)


@dataclass(frozen=True)
class TerrainReport:
    """The comparison's outcome: per map per planner statistics, curves and every run."""

    settings: TerrainSettings
    executor: str
    scenarios: dict[str, Scenario]
    table: dict[str, dict[str, dict[str, float]]]
    curves: dict[str, dict[str, np.ndarray]]
    runs: dict[tuple[str, str], list[dict[str, Any]]]
    errors: list[str]
    wall_s: float

    def text(self) -> str:
        s = self.settings
        head = (f"bench terrain: {s.runs} runs x {len(s.planners)} planners x {len(s.scenarios)} maps, "
                f"pop {s.pop}, {s.budget.describe()}, seed {s.seed}, {self.wall_s:.1f} s wall ({self.executor})")
        return (head + "\n" + format_table(self.table, list(s.planners))
                + "\nvs best: Wilcoxon rank-sum (alpha 0.05) against the planner of lowest mean on that map")

    def best_runs(self, scenario: str) -> dict[str, dict[str, Any]]:
        """Per planner, its run of lowest final fitness on ``scenario``."""
        return {p: min(self.runs[scenario, p], key=lambda r: r["fitness"]) for p in self.settings.planners}

    def to_dict(self) -> dict[str, Any]:
        s = self.settings
        return {"settings": s.to_dict(self.executor), "table": self.table, "convergence": self.curves,
                "runs": {f"{m}/{p}": [{k: v for k, v in r.items() if k != "history"} for r in self.runs[m, p]]
                         for m in s.scenarios for p in s.planners},
                "errors": self.errors, "wall_s": self.wall_s}


def planner_params(settings: TerrainSettings, build: ParamsBuilder) -> dict[str, Any]:
    """Each planner's parameters, its ``max_iter`` from the settings' :class:`Budget`."""
    from planners import planner_names

    known = planner_names()
    out = {}
    for p in settings.planners:
        if p not in known:
            raise ExperimentInputError(f"--planners: unknown planner {p!r}; choose from {', '.join(known)}")
        try:
            T = settings.budget.max_iter(p, settings.pop)
        except ValueError as e:
            raise ExperimentInputError(f"--budget/--max-nfev: {e}") from None
        out[p] = build(p, pop=settings.pop, iters=T, waypoints=settings.waypoints, encoding=settings.encoding,
                       max_nfev=settings.budget.max_nfev)
    return out


def run_terrain(settings: TerrainSettings, build_params: ParamsBuilder, *, executor: str | None = None,
                workers: int | None = None, scheduler: str | None = None, progress: Progress | None = None,
                check_outputs: Callable[[], None] | None = None) -> TerrainReport:
    """Run the comparison; ``check_outputs`` is called once the input is known good,
    before the runs start (a front-end checks its output paths there)."""
    from groundstation.experiments.batch import run_tasks, spawn_seeds

    s = settings
    executor = resolve_executor(executor, scheduler)
    params = planner_params(s, build_params)
    scs = {m: load(m) for m in s.scenarios}
    if check_outputs is not None:
        check_outputs()
    keys = [(m, p, i) for m in s.scenarios for p in s.planners for i in range(s.runs)]
    seeds = spawn_seeds(s.seed, len(keys))
    tasks = [TerrainTask(f"{m}/{p}/{i}", m, p, params[p], sd) for (m, p, i), sd in zip(keys, seeds, strict=True)]
    t0 = time.perf_counter()
    out = run_tasks(tasks, terrain_task, executor=executor, workers=workers, scheduler=scheduler,
                    progress=progress, label="bench terrain")
    wall = time.perf_counter() - t0
    errors = [f"{r.key}: {r.error}" for r in out if not r.ok]
    results: list[dict[str, Any]] = [r.value if r.ok else {"fitness": math.inf, "success": False, "reason": r.error,
                                     "runtime_s": r.runtime_s, "nfev": 0, "history": [], "path": None}
               for r in out]
    for res in results:
        res["history"] = np.asarray(res["history"], dtype=float)
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for (m, p, _), res in zip(keys, results, strict=True):
        by.setdefault((m, p), []).append(res)
    table = {m: {p: fitness_stats(np.array([r["fitness"] for r in by[m, p]]),
                                  np.array([r["success"] for r in by[m, p]]),
                                  np.array([r["runtime_s"] for r in by[m, p]])) for p in s.planners}
             for m in s.scenarios}
    for m in s.scenarios:
        mark_against_best(table[m], {p: np.array([r["fitness"] for r in by[m, p]]) for p in s.planners})
    curves = {m: {p: median_curve([r["history"] for r in by[m, p]]) for p in s.planners} for m in s.scenarios}
    return TerrainReport(s, executor, scs, table, curves, by, errors, wall)


def terrain_pngs(report: TerrainReport) -> dict[str, bytes]:
    """File name -> PNG: per map the median convergence curves and the best path per planner."""
    from groundstation.plot3d import convergence_png, path_png

    s = report.settings
    out = {}
    for m in s.scenarios:
        out[f"convergence_{m}.png"] = convergence_png(report.curves[m],
                                                      title=f"{m}: median best fitness over {s.runs} runs")
        best = {f"{p} ({r['fitness']:.4g})": r["path"] for p, r in report.best_runs(m).items()
                if r["path"] is not None}
        out[f"paths_{m}.png"] = path_png(report.scenarios[m], best, title=f"{m}: best path per planner")
    return out


__all__ = ["PAPER_PLANNERS", "TerrainReport", "TerrainSettings", "TerrainTask", "fitness_stats",
           "format_table", "mark_against_best", "median_curve", "planner_params", "run_terrain", "terrain_pngs", "terrain_task"]
