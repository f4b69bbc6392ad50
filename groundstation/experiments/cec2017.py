"""``bench cec2017``: the paper's optimizer comparison on official CEC2017.

Every (method, function, run) is one batch task; run r of every method and function is
seeded with ``np.random.default_rng(seed).spawn(runs)[r]``, so a subset of methods or
functions, or another executor, reproduces the same numbers. Each method's ``max_iter``
comes from the settings' :class:`~planners.benchmarks.budget.Budget`: by default equal
evaluations, ``10,000 * D`` per run (the CEC convention); ``--max-nfev`` another budget;
``--iters`` alone the paper's equal-iteration setting (1000).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.experiments.batch import Progress, TaskResult, run_tasks, spawn_seeds
from groundstation.experiments.errors import ExperimentInputError
from planners.benchmarks import cec2017
from planners.benchmarks.budget import CEC_EVALS_PER_DIM, Budget
from planners.benchmarks.experiment import CecTask, parse_method, run_cec
from planners.benchmarks.stats import friedman_ranks, friedman_test, wtl

PAPER_METHODS = "ahapso,pso,gwo,dbo,ssa"


@dataclass(frozen=True, kw_only=True)
class CecSettings:
    """One experiment: the paper's D = 30, 30 runs, pop 30 and methods, at equal
    evaluations. Neither ``iters`` nor ``max_nfev``: ``max_nfev = 10,000 * dim`` (the CEC
    convention); ``iters`` alone: equal iterations (the paper: 1000); ``max_nfev`` wins
    over ``iters``."""

    methods: tuple[str, ...] = tuple(PAPER_METHODS.split(","))
    functions: tuple[int, ...] = cec2017.FUNCTIONS
    dim: int = 30
    runs: int = 30
    iters: int | None = None
    max_nfev: int | None = None
    pop: int = 30
    seed: int = 0

    def __post_init__(self) -> None:
        if self.iters is None and self.max_nfev is None:
            object.__setattr__(self, "max_nfev", CEC_EVALS_PER_DIM * self.dim)

    @property
    def budget(self) -> Budget:
        """Equal evaluations (``max_nfev``) or, with ``iters`` only, equal iterations."""
        return Budget(iters=self.iters, max_nfev=self.max_nfev)

    def meta(self) -> dict[str, Any]:
        """The settings a runs journal must match to be resumed."""
        return {"suite": "cec2017", "methods": list(self.methods), "functions": list(self.functions),
                "dim": self.dim, "runs": self.runs, "iters": self.iters, "max_nfev": self.max_nfev,
                "pop": self.pop, "seed": self.seed}


def parse_functions(text: str) -> tuple[int, ...]:
    """``"all"``, ``"1,3,5"``, ``"F1,F4"`` or ranges ``"3-10"`` (F2 does not exist)."""
    if text.strip().lower() == "all":
        return cec2017.FUNCTIONS
    out: list[int] = []
    for part in text.split(","):
        part = part.strip().upper().replace("F", "")
        try:
            a, _, b = part.partition("-")
            ks = range(int(a), int(b) + 1) if b else [int(a)]
        except ValueError:
            raise ExperimentInputError(f"--functions: cannot read {part!r} (e.g. 1,3-10 or all)") from None
        for k in ks:
            if k not in cec2017.FUNCTIONS:
                raise ExperimentInputError(f"--functions: F{k} is not a CEC2017 function (F1, F3-F30)")
            if k not in out:
                out.append(k)
    return tuple(out)


def cec_settings(methods: str, functions: str, dim: int, runs: int, iters: int | None, max_nfev: int | None,
                 pop: int, seed: int) -> CecSettings:
    """Settings from the command line's text, each checked (:class:`ExperimentInputError`).
    ``iters`` and ``max_nfev`` both None: the default equal-evaluation budget, 10,000 * dim."""
    ms = tuple(m.strip() for m in methods.split(",") if m.strip())
    if not ms:
        raise ExperimentInputError("--methods is empty")
    if len(set(ms)) != len(ms):
        raise ExperimentInputError("--methods lists a method twice")
    for m in ms:
        try:
            parse_method(m)
        except ValueError as e:
            raise ExperimentInputError(str(e).replace("unknown method", "--methods: unknown method")) from None
    if dim not in cec2017.DIMS:
        raise ExperimentInputError(f"--dim must be one of {', '.join(map(str, cec2017.DIMS))}")
    if runs < 1 or (iters is not None and iters < 1) or pop < 4:
        raise ExperimentInputError("need --runs >= 1, --iters >= 1, --pop >= 4")
    if (max_nfev if max_nfev is not None else CEC_EVALS_PER_DIM * dim) < pop:
        raise ExperimentInputError("--max-nfev must be at least --pop")
    return CecSettings(methods=ms, functions=parse_functions(functions), dim=dim, runs=runs,
                       iters=iters, max_nfev=max_nfev, pop=pop, seed=seed)


def make_tasks(s: CecSettings) -> list[CecTask]:
    seeds = spawn_seeds(s.seed, s.runs)
    tasks = []
    for m in s.methods:
        name, params = parse_method(m)
        T = s.budget.max_iter(name, s.pop, params)
        assert T is not None  # CecSettings always has iters
        for k in s.functions:
            for r, sd in enumerate(seeds):
                tasks.append(CecTask(m, k, s.dim, r, s.pop, T, s.max_nfev, sd.entropy, sd.spawn_key))
    return tasks


def summarize(s: CecSettings, results: list[TaskResult], reference: str | None = None,
              alpha: float = 0.05) -> dict[str, Any]:
    """The JSON report: per method and function the runs' errors and best x, plus statistics."""
    per: dict[str, dict[str, dict[str, list[Any]]]] = {m: {} for m in s.methods}
    curves: dict[str, dict[str, list[Any]]] = {m: {} for m in s.methods}
    for r in results:
        if not r.ok:
            continue
        m, f, _, _ = r.key.split("|")
        cell = per[m].setdefault(f, {"values": [], "x": [], "nfev": []})
        cell["values"].append(r.value["error"])
        cell["x"].append(r.value["x"])
        cell["nfev"].append(r.value["nfev"])
        curves[m].setdefault(f, []).append(r.value)
    fnames = [f"F{k}" for k in s.functions]
    complete = [f for f in fnames if all(len(per[m].get(f, {}).get("values", [])) == s.runs for m in s.methods)]
    summary = {f: {m: {"mean": float(np.mean(per[m][f]["values"])), "std": float(np.std(per[m][f]["values"])),
                       "nfev_mean": float(np.mean(per[m][f]["nfev"]))}
                   for m in s.methods if f in per[m]} for f in fnames}
    means = {m: [summary[f][m]["mean"] for f in complete] for m in s.methods}
    ref = reference or ("ahapso" if "ahapso" in s.methods else s.methods[0])
    vals = {m: {f: per[m][f]["values"] for f in complete} for m in s.methods}
    report: dict[str, Any] = {"_meta": {**s.meta(), "budget_rule": s.budget.to_dict(),
                                        "reference": ref, "alpha": alpha,
                                        "complete_functions": complete,
                                        "failed_runs": sum(not r.ok for r in results),
                                        "summary": summary,
                                        "friedman_mean_rank": friedman_ranks(means) if complete else {},
                                        "friedman_p": friedman_test(means) if complete else None,
                                        "wtl": {m: wtl(vals[ref], vals[m], alpha) for m in s.methods if m != ref}}}
    for m in s.methods:
        report[m] = per[m]
    report["_curves"] = curves  # removed before writing; used by the plots
    return report


def run_experiment(s: CecSettings, *, executor: str = "serial", workers: int | None = None,
                   scheduler: str | None = None, runs_file: Path | None = None, resume: bool = False,
                   progress: Progress | None = None, reference: str | None = None,
                   alpha: float = 0.05) -> dict[str, Any]:
    """Run the experiment with the batch engine and return the report (see :func:`summarize`).

    Bad input (reference, alpha, executor, a runs journal of other settings) is an
    :class:`ExperimentInputError`; an unwritable journal raises OSError.
    """
    from groundstation.experiments.common import resolve_executor

    executor = resolve_executor(executor, scheduler)
    if reference is not None and reference not in s.methods:
        raise ExperimentInputError(f"--reference {reference!r} is not among --methods")
    if not 0 < alpha < 1:
        raise ExperimentInputError(f"--alpha must be in (0, 1), got {alpha}")
    if resume and runs_file is None:
        raise ExperimentInputError("--resume needs --runs-file or --json OUT")
    tasks = make_tasks(s)
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, run_cec, executor=executor, workers=workers, scheduler=scheduler,
                            results_path=runs_file, resume=resume, meta=s.meta(), progress=progress,
                            label=f"cec2017 D{s.dim}")
    except ValueError as e:  # e.g. a runs file written with other settings
        raise ExperimentInputError(str(e)) from None
    elapsed = time.perf_counter() - t0
    report = summarize(s, results, reference, alpha)
    report["_meta"].update(executor=executor, workers=workers, elapsed_s=elapsed, tasks=len(tasks),
                           cpu_s=float(sum(r.runtime_s for r in results)),
                           errors=sorted({r.error for r in results if not r.ok})[:5])
    return report


def format_table(report: dict[str, Any]) -> str:
    """Plain-text table: mean (std) of the final error per function, Friedman ranks, W/T/L."""
    meta = report["_meta"]
    methods = meta["methods"]
    width = max(22, *(len(m) + 2 for m in methods))
    spend = (f"equal iterations: iters={meta['iters']}" if meta["max_nfev"] is None
             else f"equal evaluations: max_nfev={meta['max_nfev']}"
             + (" (10,000 x D)" if meta["max_nfev"] == CEC_EVALS_PER_DIM * meta["dim"] else ""))
    lines = [f"CEC2017 D={meta['dim']}  runs={meta['runs']}  pop={meta['pop']}  {spend}"
             f"  seed={meta['seed']}   (mean (std) of f - f*)",
             f"{'':<5}" + "".join(f"{m:>{width}}" for m in methods)]
    for f, row in meta["summary"].items():
        best = min((v["mean"] for v in row.values()), default=np.nan)
        cells = []
        for m in methods:
            v = row.get(m)
            txt = "-" if v is None else f"{v['mean']:.3e} ({v['std']:.1e})" + ("*" if v["mean"] == best else " ")
            cells.append(f"{txt:>{width}}")
        lines.append(f"{f:<5}" + "".join(cells))
    ranks = meta["friedman_mean_rank"]
    lines.append(f"{'rank':<5}" + "".join(f"{ranks.get(m, float('nan')):>{width}.2f}" for m in methods))
    p = meta["friedman_p"]
    lines.append(f"Friedman mean rank over {len(meta['complete_functions'])} functions"
                 + (f", Friedman test p = {p:.3g}" if p is not None else "") + "   (* best mean)")
    for m, d in meta["wtl"].items():
        lines.append(f"{meta['reference']} vs {m}: {d['win']} wins / {d['tie']} ties / {d['loss']} losses"
                     f" (Wilcoxon rank-sum, alpha = {meta['alpha']})")
    if "elapsed_s" in meta:
        lines.append(f"{meta['tasks']} runs in {meta['elapsed_s']:.1f} s wall ({meta['cpu_s']:.1f} s of run time)"
                     f" with executor {meta['executor']}" + (f", {meta['failed_runs']} failed" if meta["failed_runs"] else ""))
    return "\n".join(lines)


def cec_pngs(report: dict[str, Any]) -> dict[str, bytes]:
    """File name -> PNG, one per function: mean best-so-far error of every method against
    iterations (or evaluations, for equal-evaluation runs), log scale."""
    from groundstation.experiments.plots import convergence_by_method_png

    meta = report["_meta"]
    by_evals = meta["max_nfev"] is not None
    out = {}
    for f in meta["summary"]:
        series = {}
        for m in meta["methods"]:
            runs = report["_curves"].get(m, {}).get(f)
            if not runs:
                continue
            n = min(len(r["curve_error"]) for r in runs)
            y = np.mean([np.maximum(r["curve_error"][:n], 1e-8) for r in runs], axis=0)
            series[m] = (np.asarray(runs[0]["curve_nfev" if by_evals else "curve_iter"][:n]), y)
        out[f"cec2017_{f}_D{meta['dim']}.png"] = convergence_by_method_png(
            series, xlabel="function evaluations" if by_evals else "iteration",
            ylabel="mean best error f - f*", title=f"CEC2017 {f}, D = {meta['dim']}, {meta['runs']} runs")
    return out


__all__ = ["PAPER_METHODS", "CecSettings", "cec_pngs", "cec_settings", "format_table", "make_tasks",
           "parse_functions", "run_experiment", "summarize"]
