"""FPAPF against OMPL's BIT* on random fields of 100 and 1,000 cylinders (issue 22).

A short form of ``uavplan bench scale`` (``groundstation.experiments.scale``) for
``make bench``: 3 seeds per size (the full benchmark: ``--sizes 100,1000,10000 --seeds
20``). BIT* gets twice FPAPF's time on the same field; both times are wall-clock
``PlanResult.runtime_s`` measured alternately in this process, so the ratios hold on a
busy machine. Also the k-d tree index against brute force on the same query (cylinder
clearance of a swarm's samples on the 1,000-cylinder field). And the terrain rows: a 20 km
route over a synthetic DEM of 25 million cells (``--terrain 5000``), 3 plans at the
paper's budget with the terrain default planner, against the issue's 5 s.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from bench import Row, best_time

if TYPE_CHECKING:
    from groundstation.experiments.scale import ScaleReport

SIZES = (100, 1000)
SEEDS = 3
TERRAIN_SIDE = 5000  # 25 million cells of 5 m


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

    rep = run_scale(ScaleSettings(sizes=SIZES, seeds=SEEDS, planners=("fpapf", "bitstar"),
                                  terrain_cells=TERRAIN_SIDE))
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
            Row(bench="scale", name=f"n={n} fpapf plan time without the verification", value=f["plan_s"], unit="s",
                baseline=b["first_solution_s"], baseline_name="BIT* first solution", target="ratio <= 0.5",
                note="runtime less the verification run again on the path (BIT*'s first solution precedes its own)"),
            Row(bench="scale", name=f"n={n} fpapf successes", value=float(f["successes"]), unit="runs",
                baseline=float(b["successes"]), baseline_name="BIT* successes", target=f"{SEEDS}/{SEEDS}"),
        ]
    rows.append(Row(bench="scale", name="untimed warm-up (imports, FPAPF's JIT compile or its cache's load)",
                    value=rep.warm_up_s, unit="s",
                    note="numba compiles FPAPF's large-field kernels once; cache=True keeps them for later runs"))
    a, z = rep.table[SIZES[0]]["fpapf"]["time_per_m_ms"], rep.table[SIZES[-1]]["fpapf"]["time_per_m_ms"]
    rows.append(Row(bench="scale", name=f"fpapf time per metre n={SIZES[-1]}", value=z, unit="ms/m", baseline=a,
                    baseline_name=f"n={SIZES[0]}", target="ratio <= 2"))
    return rows + _terrain_rows(rep) + _index_rows()


def _terrain_rows(rep: ScaleReport) -> list[Row]:
    from groundstation.experiments.scale import TERRAIN_TARGET_S

    assert rep.terrain is not None
    dem = rep.terrain["dem"]
    rows = []
    for p, c in rep.terrain["table"].items():
        what = f"{dem['route_m'] / 1000:g} km over {dem['cells'] / 1e6:g} M DEM cells"
        rows += [Row(bench="scale", name=f"terrain {p} plan time, {what}", value=c["time_s"], unit="s",
                     target=f"<= {TERRAIN_TARGET_S:g} s, exact",
                     note=f"{c['successes']}/{c['runs']} exact, worst {c['time_max_s']:.2f} s, "
                          f"{c['time_per_m_ms']:.3f} ms/m, peak RSS {c['peak_rss_mb']:.0f} MB (with the mapped raster)")]
    return rows
