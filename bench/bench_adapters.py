"""Overhead of the optimizer adapters (pycma, SciPy, pygmo) per evaluation, against the bare
vectorized objective.

For each method one run is timed; the points it evaluated are recorded and then evaluated
again by the bare objective in population-sized batches (the vectorized call an ideal
optimizer would make). ``value`` is the run's wall time per evaluation, ``baseline`` the
bare objective's, both in microseconds; ratio 1 means no overhead. Our own PSO and AHAPSO
are measured the same way, as the reference.

Two objectives: a sphere (nearly free: the figure is the optimizer's own cost per point)
and CEC2017 F5 at D=30 (a real benchmark cost). pagmo's ``sade`` and ``de1220`` ask for
one point per call (no batch evaluator in pagmo for them), which the ratio shows.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bench import Row
from planners.benchmarks import cec2017
from planners.optimize import is_batched, method_names, minimize

POP, DIM, NFEV = 30, 30, 6000


def _overhead(method: str, f: Callable[[np.ndarray], np.ndarray], bounds: np.ndarray) -> tuple[float, float, int]:
    """(run seconds per evaluation, bare seconds per evaluation, nfev), best of 3."""
    best_run, pts = np.inf, np.empty((0, DIM))
    for _ in range(3):
        seen: list[np.ndarray] = []

        def rec(X: np.ndarray, seen: list[np.ndarray] = seen) -> np.ndarray:
            seen.append(X)
            return f(X)

        t0 = time.perf_counter()
        r = minimize(rec, bounds, method=method, pop_size=POP, max_iter=NFEV, rng=np.random.default_rng(0),
                     max_nfev=NFEV)
        best_run = min(best_run, (time.perf_counter() - t0) / r.nfev)
        pts = np.vstack(seen)
    chunks = [pts[i:i + POP] for i in range(0, pts.shape[0], POP)]
    best_bare = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for c in chunks:
            f(c)
        best_bare = min(best_bare, (time.perf_counter() - t0) / pts.shape[0])
    return best_run, best_bare, pts.shape[0]


def run() -> list[Row]:
    def sphere(X: np.ndarray) -> np.ndarray:
        return np.sum(X * X, axis=1)

    def f5(X: np.ndarray) -> np.ndarray:
        return np.asarray(cec2017.evaluate(5, X))

    f5(np.zeros((1, DIM)))  # load the CEC data outside the timing
    bounds = cec2017.bounds(DIM)
    rows = []
    methods = ["pso", "ahapso", *[m for m in method_names() if m not in method_names(adapters=False)]]
    for fname, f in (("sphere", sphere), ("F5", f5)):
        for m in methods:
            t_run, t_bare, n = _overhead(m, f, bounds)
            rows.append(Row(bench="adapters", name=f"{m} {fname} D{DIM} pop{POP} us/eval", value=t_run * 1e6,
                            unit="us/eval", baseline=t_bare * 1e6, baseline_name=f"bare vectorized {fname}",
                            note=f"{n} evals{'' if is_batched(m) else ', one point per call'}"))
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row.name:<40} {row.value:10.2f} {row.baseline:10.3f} {row.ratio:10.1f}  {row.note}")
