"""AHAPSO planning speed on map1 at the paper's setting (pop 50, 300 iterations).

Figures (ratios against baselines measured in this run):

* plan time vs (a) the bare-numpy floor: the same swarm cost evaluations
  (``planners.cost.cost`` on the very ``(k, n + 2, 3)`` path batches the planner evaluated,
  recorded in an untimed run with the same seed and replayed, the same sampling), with no
  optimizer, no decoding, no final checks. Target: within 2x. (Until 2026-12 the floor
  used uniform random paths; those are ~10% cheaper to cost than an optimizer's paths,
  which stay near radars and crests.)
* (b) the same planner evaluating one particle at a time (``vectorized=False``, the way
  per-agent libraries such as mealpy call the objective) vs the swarm-vectorized one.
  Target: at least 20x.

Both at the planner's default sampling (``samples_per_leg``) and, for reference, at the
cost's own dense default (``samples_per_leg=None``), which shows where the time goes
when the cost is compute-bound.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from bench import Row
from missions.scenarios import load_scenario
from planners import plan
from planners.cost import cost
from planners.optimize import minimize
from planners.terrain_planner import (
    TerrainPlannerParams,
    decision_bounds,
    decode,
    leg_spacing,
    swarm_objective,
)

NAME = "terrain"


def _timed_plan(sc, params, seed: int = 0):
    t0 = time.perf_counter()
    r = plan(sc, "ahapso", params=params, rng=np.random.default_rng(seed))
    return time.perf_counter() - t0, r


def _recorded_batches(sc, params: TerrainPlannerParams, seed: int = 0) -> list[np.ndarray]:
    """The decoded path batches of every objective call of one plan (same seed, untimed)."""
    batches: list[np.ndarray] = []
    b = decision_bounds(sc, params.n_waypoints, params.encoding)
    f = swarm_objective(sc, params.encoding, params.samples_per_leg)

    def recording(X):
        batches.append(decode(sc, np.atleast_2d(X), params.encoding))
        return f(X)

    minimize(recording, b, method="ahapso", pop_size=params.pop_size, max_iter=params.max_iter,
             rng=np.random.default_rng(seed), params=params.method_params)
    return batches


def _floor(sc, batches: list[np.ndarray], spacing: float | None) -> float:
    t0 = time.perf_counter()
    for P in batches:
        cost(sc, P, spacing=spacing)
    return time.perf_counter() - t0


def _figures(sc, params: TerrainPlannerParams, label: str, *, repeat: int, targets: bool) -> list[Row]:
    spacing = leg_spacing(sc, params.samples_per_leg)
    batches = _recorded_batches(sc, params)
    # plan and floor alternate, best of each: the machine is shared and its load drifts
    t_plan, t_floor, r = np.inf, np.inf, None
    for _ in range(repeat):
        t, r = _timed_plan(sc, params)
        t_plan = min(t_plan, t)
        t_floor = min(t_floor, _floor(sc, batches, spacing))
    t_floor_calls = len(batches)
    assert r is not None and r.nfev == sum(len(P) for P in batches), "recording diverged from the plan"
    t_pp, r_pp = _timed_plan(sc, dataclasses.replace(params, vectorized=False))
    same = bool(np.array_equal(r.path, r_pp.path))
    return [
        Row(bench=NAME, name=f"ahapso map1 50x300 plan [{label}]", value=t_plan, unit="s",
            baseline=t_floor, baseline_name=f"numpy floor: the plan's {t_floor_calls} swarm cost calls",
            target="(a) ratio <= 2" if targets else "", note=f"{r.status}, cost {r.cost['total']:.1f}"
            + ("" if targets else "; reference, not a target")),
        Row(bench=NAME, name=f"per-particle / swarm [{label}]", value=t_pp, unit="s",
            baseline=t_plan, baseline_name="swarm-vectorized plan",
            target="(b) ratio >= 20" if targets else "", note=f"same path: {same}"
            + ("" if targets else "; reference, not a target")),
    ]


def run() -> list[Row]:
    sc = load_scenario("map1")
    default = TerrainPlannerParams()
    rows = [*_figures(sc, default, f"{default.samples_per_leg} samples/leg", repeat=3, targets=True)]
    # reference: the cost's dense sampling (memory-bound; its time swings with the heap's
    # state: glibc returns the freed temporaries to the system after a call and faults
    # them in again on the next, ~1.8 s, or keeps them, ~0.95 s)
    rows += _figures(sc, dataclasses.replace(default, samples_per_leg=None), "dense cost default", repeat=1,
                     targets=False)
    t_plan = rows[0].value
    rows.append(Row(bench=NAME, name="ahapso map1 50x300 plan time", value=t_plan, unit="s",
                    target="well under 1 s", note=f"{rows[0].note}"))
    # reference: the same ratio at twice the paper's swarm (the per-call overhead is the
    # same, the per-particle work doubles), to show where (b) is bounded
    big = dataclasses.replace(default, pop_size=100)
    t_big = min(_timed_plan(sc, big)[0] for _ in range(2))
    t_big_pp, _ = _timed_plan(sc, dataclasses.replace(big, vectorized=False))
    rows.append(Row(bench=NAME, name="per-particle / swarm at pop 100 (reference)", value=t_big_pp, unit="s",
                    baseline=t_big, baseline_name="swarm-vectorized plan, pop 100",
                    note="not a target: the paper's setting is pop 50"))
    return rows
