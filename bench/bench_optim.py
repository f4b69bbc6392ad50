"""Optimizer speed: evaluations per second against the raw vectorized CEC2017 cost, the batch
engine's local executor against serial, and the paper-setting wall time (extrapolated)."""

from __future__ import annotations

import os
import time

import numpy as np

from bench import Row, best_time
from groundstation.experiments.batch import run_tasks, spawn_seeds
from planners.benchmarks import cec2017
from planners.benchmarks.experiment import CecTask, run_cec
from planners.optimize import minimize


def _throughput(method: str, iters: int = 200, pop: int = 30, dim: int = 30) -> tuple[float, float, int]:
    """(optimizer evals/s, raw evals/s of the same batches, nfev) on F5."""
    f = lambda X: cec2017.evaluate(5, X)  # noqa: E731
    cec2017.evaluate(5, np.zeros((1, dim)))  # load the data outside the timing
    res = None

    def run() -> None:
        nonlocal res
        res = minimize(f, cec2017.bounds(dim), method=method, pop_size=pop, max_iter=iters,
                       rng=np.random.default_rng(0))

    t_opt = best_time(run, repeat=3)
    assert res is not None
    calls = res.nfev // pop
    X = np.random.default_rng(1).uniform(-100, 100, (pop, dim))
    t_raw = best_time(lambda: [f(X) for _ in range(calls)], repeat=3)
    return res.nfev / t_opt, calls * pop / t_raw, res.nfev


def run() -> list[Row]:
    rows = []
    for m in ("ahapso", "pso"):
        opt, raw, nfev = _throughput(m)
        rows.append(Row(bench="optim", name=f"{m} F5 D30 pop30 evals/s", value=opt, unit="evals/s",
                        baseline=raw, baseline_name="raw vectorized F5 evals/s",
                        note=f"ratio = share of time in the objective; {nfev} evals per run"))

    # Batch engine: local Dask cluster against serial, same 24 D=10 runs (cluster start included).
    seeds = spawn_seeds(0, 4)
    tasks = [CecTask(m, k, 10, r, 30, 1000, None, s.entropy, s.spawn_key)
             for m in ("ahapso", "gwo", "ssa") for k in (5, 22) for r, s in enumerate(seeds)]
    t0 = time.perf_counter()
    a = run_tasks(tasks, run_cec, executor="serial")
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = run_tasks(tasks, run_cec, executor="local", workers=2)
    t_local = time.perf_counter() - t0
    same = all(x.value["error"] == y.value["error"] for x, y in zip(a, b, strict=True))
    rows.append(Row(bench="optim", name="batch local(2) vs serial, 24 runs", value=t_local, unit="s",
                    baseline=t_serial, baseline_name="serial", target="< 1 on 2 free cores",
                    note=f"identical results: {same}; cores {os.cpu_count()}"))

    # Paper setting (D=30, 30 runs, 1000 iterations, 29 functions, 5 methods = 4350 runs),
    # extrapolated from one run per method on 7 functions spread over the suite's families.
    sample = [CecTask(m, k, 30, 0, 30, 1000, None, seeds[0].entropy, seeds[0].spawn_key)
              for m in ("ahapso", "pso", "gwo", "dbo", "ssa") for k in (1, 5, 12, 17, 22, 26, 30)]
    t0 = time.perf_counter()
    run_tasks(sample, run_cec, executor="serial")
    per_run = (time.perf_counter() - t0) / len(sample)
    rows.append(Row(bench="optim", name="paper setting cec2017 D30 (est., 1 core)", value=per_run * 4350 / 60,
                    unit="min", note=f"{per_run:.2f} s/run x 4350 runs; /2 with --executor local on 2 free cores"))
    return rows
