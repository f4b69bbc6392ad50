"""FPAPF against OMPL's BIT* on random fields of 100 and 1,000 cylinders (issue 22).

A short form of ``uavplan bench scale`` (``groundstation.experiments.scale``) for
``make bench``: 3 seeds per size (the full benchmark: ``--sizes 100,1000,10000 --seeds
20``). BIT* gets twice FPAPF's time on the same field; both times are wall-clock
``PlanResult.runtime_s`` measured alternately in this process, so the ratios hold on a
busy machine. Also the k-d tree index against brute force on the same query (cylinder
clearance of a swarm's samples on the 1,000-cylinder field).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bench import Row, best_time

SIZES = (100, 1000)
SEEDS = 3


def _index_rows() -> list[Row]:
    from missions.random_field import random_field
    from planners import geometry

    sc = random_field(1000, rng=np.random.default_rng(0))
    brute = dataclasses.replace(sc)
    brute.__dict__["_cylinder_index"] = None
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0, 0], [sc.bounds.x[1], sc.bounds.y[1], 100], (40, 12 * 64, 3))
    geometry.cylinder_clearance(sc, pts[:1])  # build the index (and import scipy.spatial)
    fast = best_time(lambda: geometry.cylinder_clearance(sc, pts), repeat=3)
    slow = best_time(lambda: geometry.cylinder_clearance(brute, pts), repeat=3)
    return [Row(bench="scale", name="cylinder clearance, 1000 cyl, 30k points", value=fast, unit="s",
                baseline=slow, baseline_name="brute force", target="ratio < 1")]


def run() -> list[Row]:
    from groundstation.experiments.scale import ScaleSettings, run_scale

    rep = run_scale(ScaleSettings(sizes=SIZES, seeds=SEEDS, planners=("fpapf", "bitstar")))
    rows: list[Row] = []
    for n in SIZES:
        f, b = rep.table[n]["fpapf"], rep.table[n]["bitstar"]
        rows += [
            Row(bench="scale", name=f"n={n} fpapf length", value=f["length"], unit="m", baseline=b["length"],
                baseline_name="BIT* 2x FPAPF time", target="ratio <= 1.05",
                note=f"{SEEDS} seeds; per-seed ratio {f['length_vs_bitstar']:.3f}"),
            Row(bench="scale", name=f"n={n} fpapf plan time", value=f["time_s"], unit="s",
                baseline=b["first_solution_s"], baseline_name="BIT* first solution", target="ratio <= 0.5",
                note=f"BIT* found none in {b['first_solution_censored']} runs (counted as its budget)"),
            Row(bench="scale", name=f"n={n} fpapf successes", value=float(f["successes"]), unit="runs",
                baseline=float(b["successes"]), baseline_name="BIT* successes", target=f"{SEEDS}/{SEEDS}"),
        ]
    a, z = rep.table[SIZES[0]]["fpapf"]["time_per_m_ms"], rep.table[SIZES[-1]]["fpapf"]["time_per_m_ms"]
    rows.append(Row(bench="scale", name=f"fpapf time per metre n={SIZES[-1]}", value=z, unit="ms/m", baseline=a,
                    baseline_name=f"n={SIZES[0]}", target="ratio <= 2"))
    return rows + _index_rows()
