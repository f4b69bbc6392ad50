"""One CEC2017 run as plain data in, plain data out (what the batch engine distributes).

A method is named by a spec string: ``"ahapso"`` or ``"ahapso:bee_dims=one:chaos=off"``
(parameter overrides of the method's dataclass, values parsed as int, float, bool or str).
A task's ``max_iter`` comes from :class:`planners.benchmarks.budget.Budget`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.benchmarks import cec2017
from planners.optimize import evals_per_iteration, minimize, params_class


def parse_method(spec: str) -> tuple[str, Any]:
    """``"name:key=value:..."`` -> ``(name, params)``; unknown keys raise ValueError."""
    name, *pairs = spec.split(":")
    cls = params_class(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kw: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"method {spec!r}: unknown parameter {key!r} "
                             f"(known: {', '.join(fields)})")
        kw[key] = _value(raw)
    try:
        return name, cls(**kw)
    except (TypeError, ValueError) as e:
        raise ValueError(f"method {spec!r}: {e}") from None


def _value(raw: str) -> Any:
    low = raw.lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(raw)
        except ValueError:
            pass
    return raw


@dataclass(frozen=True)
class CecTask:
    """One (method, function, run): everything a worker needs, seed included."""

    method: str          # spec string
    function: int
    dim: int
    run: int
    pop: int
    max_iter: int
    max_nfev: int | None
    seed_entropy: int
    seed_spawn_key: tuple[int, ...]
    samples: int = 101   # points of the convergence curve kept

    @property
    def key(self) -> str:
        return f"{self.method}|F{self.function}|D{self.dim}|r{self.run}"


def run_cec(task: CecTask) -> dict[str, Any]:
    """Run one task; returns the final error, best x, evaluations and a sampled curve."""
    name, params = parse_method(task.method)
    rng = np.random.default_rng(np.random.SeedSequence(task.seed_entropy, spawn_key=task.seed_spawn_key))
    k = task.function
    res = minimize(lambda X: cec2017.evaluate(k, X), cec2017.bounds(task.dim), method=name,
                   pop_size=task.pop, max_iter=task.max_iter, rng=rng, params=params,
                   max_nfev=task.max_nfev)
    n = res.history.size
    idx = np.unique(np.linspace(0, n - 1, min(n, task.samples)).round().astype(int))
    evals = task.pop + np.cumsum([evals_per_iteration(name, task.pop, t, task.max_iter, params)
                                  for t in range(1, n + 1)])
    evals = np.minimum(evals, res.nfev)
    opt = cec2017.optimum(k)
    return {"error": float(res.fun - opt), "x": res.x.tolist(), "nfev": res.nfev, "nit": res.nit,
            "curve_iter": (idx + 1).tolist(), "curve_nfev": evals[idx].astype(int).tolist(),
            "curve_error": (res.history[idx] - opt).tolist(), "info": res.info}
