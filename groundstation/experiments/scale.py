"""``bench scale``: planners on random cylinder fields of growing size (issue 22).

For every size ``n`` and seed ``i`` one field is drawn (``missions.random_field``, Env 3's
density: start and goal in opposite corners of a ``200 sqrt(n / 12)`` m square), and every
planner plans on it. Reported per size and planner:

* success: exact plans (goal reached, every leg segment-checked clear) / seeds;
* length: mean over successful runs; ``vs BIT*``: mean of the per-seed ratio to BIT*'s
  length on the same field, over seeds where both succeeded;
* time: mean planning time (``PlanResult.runtime_s``: planning plus the independent
  verification), and time per metre of route (time / length, successful runs);
* plan time without the verification (``plan s``): ``runtime_s`` less the time the same
  verification (``planners.obstacle_planners._rollout.finish``) takes when run again on
  the returned path right after (warm, so if anything shorter: the difference is an
  upper bound on the planning alone). BIT*'s first-solution time is taken before its
  verification, so the issue's time target is given both ways;
* BIT* first solution: the time BIT* took to its first exact solution (from its
  termination checks). A run that found none within its budget (twice FPAPF's time,
  tens of milliseconds once FPAPF's step was compiled) runs again on the same field
  with ``FIRST_SOLUTION_BUDGET_S`` (OMPL's default 1 s; its generator continued) for
  that time only (its length and success stay the short run's); one that finds none
  even then counts as that budget (a lower bound, marked ``>``);
* peak memory: the process's peak resident set (``ru_maxrss``) after the size's runs;
  sizes run smallest first, so it is the peak up to and including that size.

Terrain rows (``terrain_cells > 0``, ``--terrain SIDE``): one synthetic DEM of ``SIDE x
SIDE`` cells of 5 m (``missions.synthetic_dem``, seeded from ``seed``; 5,000 gives the
issue's 25 million cells on a 25 km square) written to a temporary directory, and a
straight-line route of ``terrain_route_m`` (20 km; shortened to what fits on a smaller
raster) along its diagonal, start and goal 150 m above the ground; with ``terrain_band``
(default) the same route again with the flight kept 100-300 m above the ground (the
issue's trial; ``planner, 100-300 m AGL`` rows). Every run loads the
scenario afresh (the raster memory-mapped, ``missions.dem``) and plans at the planner's
defaults (the paper's budget: pop 50, 300 iterations), so each run pays the one-off
whole-raster scans (slope bound, highest cell) in its plan time. Reported per terrain
planner: success (exact: every leg certified clear of the raster by the segment check),
mean length, mean and worst plan time, time per metre, the mean scenario load time and
the peak resident set. The peak counts the raster's pages that were read (file-backed
and shared, at most the file's 100 MB at 25 million cells) on top of the process's own
memory, and the obstacle sizes that ran before.

BIT*'s budget: twice FPAPF's planning time on the same field when ``fpapf`` runs first
(the issue's rule, "BIT* given twice FPAPF's time"), else OMPL's default 1 s. Runs are
serial on purpose: time is what is measured, and parallel workers on a shared machine
would charge each other's time.
"""

from __future__ import annotations

import math
import resource
import sys
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from groundstation.experiments.errors import ExperimentInputError

DEFAULT_SIZES = (100, 1000, 10000)
DEFAULT_PLANNERS = ("fpapf", "bitstar")
OMPL = ("rrt", "rrtstar", "informed-rrtstar", "bitstar")
#: An OMPL run that found no solution within its budget (twice FPAPF's time) runs again
#: with OMPL's default budget, for its time to a first solution only.
FIRST_SOLUTION_BUDGET_S = 1.0
#: The synthetic DEM's cell size (the bundled Christmas Island DEM's) and side limits:
#: 400 cells (2 km: a 0.8 km route) to 10,000 (100 million cells, a 400 MB file).
TERRAIN_CELL_M = 5.0
TERRAIN_MIN_CELLS, TERRAIN_MAX_CELLS = 400, 10_000
#: Margin of the route scenario around the route (``missions.synthetic_dem``).
TERRAIN_MARGIN_M = 1_000.0
#: The issue's terrain target: exact within this plan time over >= 25 million cells.
TERRAIN_TARGET_S = 5.0
#: The second terrain row's altitude band above the ground (the issue's trial: 100-300 m).
TERRAIN_BAND_M = (100.0, 300.0)


@dataclass(frozen=True, kw_only=True)
class ScaleSettings:
    """Sizes x seeds x planners (BIT* budget: twice FPAPF's time when FPAPF runs)."""

    sizes: tuple[int, ...] = DEFAULT_SIZES
    seeds: int = 20
    planners: tuple[str, ...] = DEFAULT_PLANNERS
    seed: int = 0
    bitstar_factor: float = 2.0
    terrain_cells: int = 0  # DEM side in cells; 0: no terrain rows
    terrain_planners: tuple[str, ...] = ()  # () -> the terrain default planner
    terrain_route_m: float = 20_000.0
    terrain_band: bool = True  # also the route with the flight kept TERRAIN_BAND_M above the ground

    def __post_init__(self) -> None:
        if any(n < 1 for n in self.sizes) or not (self.sizes or self.terrain_cells):
            raise ExperimentInputError("--sizes needs positive obstacle counts, e.g. 100,1000,10000")
        if self.seeds < 1:
            raise ExperimentInputError(f"--seeds must be >= 1, got {self.seeds}")
        if self.sizes and not self.planners:
            raise ExperimentInputError("--planners needs at least one name")
        if self.terrain_cells and not TERRAIN_MIN_CELLS <= self.terrain_cells <= TERRAIN_MAX_CELLS:
            raise ExperimentInputError(f"--terrain must be 0 (none) or a DEM side of {TERRAIN_MIN_CELLS:,}.."
                                       f"{TERRAIN_MAX_CELLS:,} cells, got {self.terrain_cells:,}")
        if not (math.isfinite(self.terrain_route_m) and self.terrain_route_m > 0):
            raise ExperimentInputError(f"terrain route must be > 0 m, got {self.terrain_route_m}")

    @property
    def terrain_planner_names(self) -> tuple[str, ...]:
        from groundstation.pipeline.planning import TERRAIN_DEFAULT

        return self.terrain_planners or (TERRAIN_DEFAULT,)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"sizes": list(self.sizes), "seeds": self.seeds, "planners": list(self.planners),
                             "seed": self.seed, "bitstar_budget": f"{self.bitstar_factor:g} x fpapf time"}
        if self.terrain_cells:
            d["terrain"] = {"dem_side_cells": self.terrain_cells, "cell_m": TERRAIN_CELL_M,
                            "planners": list(self.terrain_planner_names), "route_m": self.terrain_route_m,
                            "agl_band_m": list(TERRAIN_BAND_M) if self.terrain_band else None,
                            "budget": "planner defaults (the paper's: pop 50, 300 iterations)"}
        return d


def _peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux, bytes on macOS
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024


def _run(sc: Any, planner: str, rng: np.random.Generator, budget_s: float | None) -> dict[str, Any]:
    from planners import plan

    params = None
    if _is_ompl(planner):
        from planners.obstacle_planners import OMPLParams

        params = OMPLParams(time_limit_s=budget_s or 1.0,
                            objective="clearance" if planner.endswith("-clearance") else "length")
    r = plan(sc, planner, params=params, rng=rng)
    verify_s = _verify_time(sc, r)
    out = {"status": r.status, "reason": r.reason, "success": bool(r.success),
           "length": float(r.metrics["length"]), "runtime_s": float(r.runtime_s),
           "verify_s": verify_s, "plan_s": max(0.0, float(r.runtime_s) - verify_s),
           "min_clearance": float(r.metrics["min_clearance"]), "waypoints": int(r.path.shape[0])}
    if params is not None:
        out["budget_s"] = params.time_limit_s
        first = r.extra.get("first_solution_s")
        if first is None and params.time_limit_s < FIRST_SOLUTION_BUDGET_S:
            # none within twice FPAPF's time: the time to a first solution again, with OMPL's
            # default budget (else the time target would compare against a mere lower bound)
            again = plan(sc, planner, params=replace(params, time_limit_s=FIRST_SOLUTION_BUDGET_S), rng=rng)
            first = again.extra.get("first_solution_s")
            out["first_solution_budget_s"] = FIRST_SOLUTION_BUDGET_S
        out["first_solution_s"] = None if first is None else float(first)
    if "escapes" in r.extra:
        out["escapes"] = int(r.extra["escapes"])
    return out


def _verify_time(sc: Any, r: Any) -> float:
    """Time of the independent verification ``finish`` runs on ``r.path`` (again, untimed
    for the plan)."""
    from planners.obstacle_planners._rollout import finish

    t0 = time.perf_counter()
    finish(sc, r.planner, r.path, r.reason if r.status != "exact" else "", t0=t0)
    return time.perf_counter() - t0


def _is_ompl(planner: str) -> bool:
    return planner.removesuffix("-clearance") in OMPL


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else math.nan


def aggregate(runs: dict[str, list[dict[str, Any]]], peak_mb: float) -> dict[str, dict[str, Any]]:
    """Per planner of one size: the table's cells (see the module docstring)."""
    base = runs.get("bitstar")
    cells: dict[str, dict[str, Any]] = {}
    for p, rs in runs.items():
        ok = [r for r in rs if r["success"]]
        ratio = [r["length"] / b["length"] for r, b in zip(rs, base or [], strict=False)
                 if r["success"] and b["success"]] if base is not None else []
        cell: dict[str, Any] = {
            "runs": len(rs), "successes": len(ok), "success_rate": len(ok) / len(rs),
            "length": _mean([r["length"] for r in ok]),
            "length_vs_bitstar": _mean(ratio),
            "time_s": _mean([r["runtime_s"] for r in rs]),
            "plan_s": _mean([r.get("plan_s", r["runtime_s"]) for r in rs]),
            "time_per_m_ms": _mean([1e3 * r["runtime_s"] / r["length"] for r in ok]),
            "peak_rss_mb": peak_mb,
        }
        if any("budget_s" in r for r in rs):
            firsts = [r["first_solution_s"] if r["first_solution_s"] is not None
                      else r.get("first_solution_budget_s", r["budget_s"]) for r in rs]
            cell["first_solution_s"] = _mean(firsts)
            cell["first_solution_censored"] = sum(r["first_solution_s"] is None for r in rs)
            cell["budget_s"] = _mean([r["budget_s"] for r in rs])
        cells[p] = cell
    return cells


@dataclass(frozen=True)
class ScaleReport:
    settings: ScaleSettings
    table: dict[int, dict[str, dict[str, Any]]]
    runs: dict[int, dict[str, list[dict[str, Any]]]]
    wall_s: float
    terrain: dict[str, Any] | None = None  # {"dem": {...}, "table": {planner: cell}, "runs": {planner: [...]}}
    warm_up_s: float = 0.0  # the untimed warm-up plans (imports, FPAPF's compiled kernel: numba's JIT)

    def terrain_targets(self) -> list[str]:
        """The issue's terrain target per terrain planner, with its verdict."""
        if not self.terrain:
            return []
        dem = self.terrain["dem"]
        out = []
        for p, c in self.terrain["table"].items():
            ok = (c["success_rate"] >= 0.95 and c["time_max_s"] <= TERRAIN_TARGET_S
                  and dem["cells"] >= 25_000_000 and dem["route_m"] >= 20_000 - 1e-6)
            out.append(f"terrain: {p} exact {c['successes']}/{c['runs']}, plan time mean {c['time_s']:.2f} s, "
                       f"worst {c['time_max_s']:.2f} s over {dem['cells']:,} cells, {dem['route_m'] / 1000:g} km "
                       f"(target: exact in <= {TERRAIN_TARGET_S:g} s, >= 25 M cells, 20 km): "
                       + ("meets" if ok else "MISSES"))
        return out

    def targets(self) -> list[str]:
        """The issue's FPAPF targets, each with its verdict (when FPAPF and BIT* ran)."""
        t, out = self.table, []
        sizes = sorted(t)
        for n in sizes:
            f = t[n].get("fpapf")
            b = t[n].get("bitstar")
            if f is None:
                continue
            out.append(f"n={n}: FPAPF success {f['success_rate']:.0%} (target >= 95%): "
                       + ("meets" if f["success_rate"] >= 0.95 else "MISSES"))
            if b is not None:
                lr = f["length_vs_bitstar"]
                out.append(f"n={n}: FPAPF length / BIT* {lr:.3f} (target <= 1.05): "
                           + ("meets" if lr <= 1.05 else "MISSES"))
                ft, fp, bf = f["time_s"], f.get("plan_s", f["time_s"]), b.get("first_solution_s", math.nan)
                cens = " (BIT* first solution censored in "f"{b.get('first_solution_censored', 0)} runs)"
                out.append(f"n={n}: FPAPF time / BIT* first solution {ft / bf:.2f} (target <= 0.5): "
                           + ("meets" if ft <= 0.5 * bf else "MISSES") + cens)
                out.append(f"n={n}: FPAPF plan time without the verification / BIT* first solution "
                           f"{fp / bf:.2f} (target <= 0.5): " + ("meets" if fp <= 0.5 * bf else "MISSES"))
        if len(sizes) >= 2 and "fpapf" in t[sizes[0]]:
            a, z = t[sizes[0]]["fpapf"]["time_per_m_ms"], t[sizes[-1]]["fpapf"]["time_per_m_ms"]
            out.append(f"time per metre grows {z / a:.2f}x from n={sizes[0]} to n={sizes[-1]} (target <= 2): "
                       + ("meets" if z <= 2 * a else "MISSES"))
            peak = t[sizes[-1]]["fpapf"]["peak_rss_mb"]
            out.append(f"peak memory at n={sizes[-1]}: {peak:.0f} MB (target <= 1024): "
                       + ("meets" if peak <= 1024 else "MISSES"))
        return out

    def text(self) -> str:
        s = self.settings
        head = (f"bench scale: sizes {','.join(map(str, s.sizes)) or 'none'} x {s.seeds} seeds x "
                f"{','.join(s.planners)}, seed {s.seed}, BIT* budget {s.bitstar_factor:g} x FPAPF's time, "
                f"{self.wall_s:.0f} s wall (serial)"
                + (f", untimed warm-up {self.warm_up_s:.1f} s (imports, FPAPF's JIT compile)" if self.warm_up_s else ""))
        cols = (f"  {'n':>6} {'planner':<12} {'success':>8} {'length m':>9} {'vs BIT*':>8} {'time s':>8} "
                f"{'plan s':>7} {'ms/m':>7} {'BIT* 1st s':>10} {'peak MB':>8}")
        lines = [head, cols] if self.table else [head]
        for n, cells in self.table.items():
            for p, c in cells.items():
                first = c.get("first_solution_s")
                fs = "-" if first is None else (f">{first:.3f}" if c["first_solution_censored"] else f"{first:.3f}")
                lines.append(f"  {n:>6} {p:<12} {c['successes']:>4}/{c['runs']:<3} {_f(c['length'], '.0f'):>9} "
                             f"{_f(c['length_vs_bitstar'], '.3f'):>8} {_f(c['time_s'], '.3f'):>8} "
                             f"{_f(c.get('plan_s', math.nan), '.3f'):>7} {_f(c['time_per_m_ms'], '.2f'):>7} "
                             f"{fs:>10} {c['peak_rss_mb']:>8.0f}")
        return "\n".join(lines + self._terrain_lines() + ["", *self.targets(), *self.terrain_targets()])

    def _terrain_lines(self) -> list[str]:
        if not self.terrain:
            return []
        d = self.terrain["dem"]
        lines = ["", f"terrain: synthetic DEM {d['side']:,} x {d['side']:,} cells of {d['cell_m']:g} m "
                     f"({d['cells'] / 1e6:g} M cells, {d['file_mb']:.0f} MB, written in {d['write_s']:.1f} s), "
                     f"{d['route_m'] / 1000:g} km route, paper's budget",
                 f"  {'planner':<26} {'success':>8} {'length m':>9} {'time s':>8} {'worst s':>8} {'ms/m':>7} "
                 f"{'load s':>7} {'peak MB':>8}"]
        for p, c in self.terrain["table"].items():
            lines.append(f"  {p:<26} {c['successes']:>4}/{c['runs']:<3} {_f(c['length'], '.0f'):>9} "
                         f"{c['time_s']:>8.2f} {c['time_max_s']:>8.2f} {_f(c['time_per_m_ms'], '.3f'):>7} "
                         f"{c['load_s']:>7.2f} {c['peak_rss_mb']:>8.0f}")
        return lines

    def to_dict(self) -> dict[str, Any]:
        d = {"settings": self.settings.to_dict(), "wall_s": self.wall_s, "warm_up_s": self.warm_up_s,
             "table": {str(n): c for n, c in self.table.items()},
             "runs": {str(n): r for n, r in self.runs.items()}, "targets": self.targets()}
        if self.terrain:
            d["terrain"] = self.terrain | {"targets": self.terrain_targets()}
        return d


def _f(v: float, spec: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def run_scale(settings: ScaleSettings, *, progress: Any = None) -> ScaleReport:
    """Run the benchmark (see the module docstring); ``progress`` as the other experiments'."""
    from missions.random_field import random_field
    from planners import planner_names

    s = settings
    known = planner_names("obstacles")
    for p in s.planners if s.sizes else ():
        if p not in known:
            raise ExperimentInputError(f"--planners: unknown obstacle planner {p!r} (known: {', '.join(known)})")
    known_t = planner_names("terrain")
    for p in s.terrain_planner_names if s.terrain_cells else ():
        if p not in known_t:
            raise ExperimentInputError(f"--terrain-planners: unknown terrain planner {p!r} "
                                       f"(known: {', '.join(known_t)})")
    order = sorted(s.planners, key=lambda p: p != "fpapf")  # FPAPF first: BIT*'s budget is its time
    t_warm = time.perf_counter()
    if s.sizes:
        _warm_up(order)
    warm_up_s = time.perf_counter() - t_warm
    t0 = time.perf_counter()
    n_terrain = len(_terrain_variants(s)) * len(s.terrain_planner_names) * s.seeds if s.terrain_cells else 0
    if progress is not None:
        progress.start("bench scale", len(s.sizes) * s.seeds + n_terrain, 0)
    table: dict[int, dict[str, dict[str, Any]]] = {}
    all_runs: dict[int, dict[str, list[dict[str, Any]]]] = {}
    root = np.random.SeedSequence(s.seed)
    for n, size_seq in zip(sorted(s.sizes), root.spawn(len(s.sizes)), strict=True):
        runs: dict[str, list[dict[str, Any]]] = {p: [] for p in order}
        for seq in size_seq.spawn(s.seeds):
            field_seq, *planner_seqs = seq.spawn(1 + len(order))
            sc = random_field(n, rng=np.random.default_rng(field_seq))
            fpapf_s: float | None = None
            for p, ps in zip(order, planner_seqs, strict=True):
                budget: float | None = s.bitstar_factor * fpapf_s if (_is_ompl(p) and fpapf_s) else None
                r = _run(sc, p, np.random.default_rng(ps), budget)
                if p == "fpapf":
                    fpapf_s = r["runtime_s"]
                runs[p].append(r)
            if progress is not None:
                progress.advance(_Done(all(r[-1]["success"] for r in runs.values())))
        table[n] = aggregate({p: runs[p] for p in s.planners}, _peak_rss_mb())
        all_runs[n] = {p: runs[p] for p in s.planners}
    terrain = _run_terrain(s, progress) if s.terrain_cells else None
    if progress is not None:
        progress.close()
    return ScaleReport(s, table, all_runs, time.perf_counter() - t0, terrain, warm_up_s)


def terrain_route_m(s: ScaleSettings) -> float:
    """The route length: ``s.terrain_route_m``, or the longest diagonal route that fits
    (with its margin) on a smaller raster."""
    half = s.terrain_cells * TERRAIN_CELL_M / 2 - TERRAIN_MARGIN_M - TERRAIN_CELL_M
    return float(min(s.terrain_route_m, math.floor(2 * math.sqrt(2) * half)))


def _terrain_variants(s: ScaleSettings) -> list[tuple[str, tuple[float, float] | None]]:
    """(row suffix, AGL band) of the terrain scenarios: the route, and with the band."""
    out: list[tuple[str, tuple[float, float] | None]] = [("", None)]
    if s.terrain_band:
        out.append((f", {TERRAIN_BAND_M[0]:g}-{TERRAIN_BAND_M[1]:g} m AGL", TERRAIN_BAND_M))
    return out


def _run_terrain(s: ScaleSettings, progress: Any) -> dict[str, Any]:
    """The terrain rows (see the module docstring): one DEM, ``s.seeds`` runs per planner
    and scenario variant."""
    import tempfile
    from pathlib import Path

    from missions.scenarios import loads
    from missions.synthetic_dem import SyntheticDem, route_scenario_toml, write_synthetic_dem

    route = terrain_route_m(s)
    _warm_up_terrain(s.terrain_planner_names)
    runs: dict[str, list[dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory(prefix="uavplan-scale-dem-") as tmp:
        f = Path(tmp) / "dem.tif"
        t0 = time.perf_counter()
        write_synthetic_dem(f, SyntheticDem(side_cells=s.terrain_cells, cell_m=TERRAIN_CELL_M, seed=s.seed))
        dem = {"side": s.terrain_cells, "cells": s.terrain_cells**2, "cell_m": TERRAIN_CELL_M,
               "file_mb": f.stat().st_size / 1e6, "write_s": time.perf_counter() - t0, "route_m": route,
               "seed": s.seed}
        variants = _terrain_variants(s)
        seqs = np.random.SeedSequence([s.seed, 22]).spawn(len(variants) * len(s.terrain_planner_names))
        jobs = [(suffix, band, p) for suffix, band in variants for p in s.terrain_planner_names]
        for (suffix, band, p), pseq in zip(jobs, seqs, strict=True):
            text = route_scenario_toml(f, dem_ref=f.name, route_m=route, margin_m=TERRAIN_MARGIN_M, agl_band=band)
            rs = runs[p + suffix] = []
            for seq in pseq.spawn(s.seeds):
                t1 = time.perf_counter()
                sc = loads(text, source=str(Path(tmp) / "route.toml"), base_dir=Path(tmp))
                load_s = time.perf_counter() - t1
                r = _run(sc, p, np.random.default_rng(seq), None)
                rs.append(r | {"load_s": load_s})
                del sc
                if progress is not None:
                    progress.advance(_Done(r["success"]))
    table = {}
    for row, rs in runs.items():
        cell = aggregate({row: rs}, _peak_rss_mb())[row]
        cell |= {"time_max_s": max(r["runtime_s"] for r in rs), "load_s": _mean([r["load_s"] for r in rs])}
        table[row] = cell
    return {"dem": dem, "table": table, "runs": runs}


def _warm_up_terrain(planners: tuple[str, ...]) -> None:
    """One small untimed plan per terrain planner on a tiny DEM (imports, first calls)."""
    import tempfile
    from pathlib import Path

    from missions.scenarios import loads
    from missions.synthetic_dem import SyntheticDem, route_scenario_toml, write_synthetic_dem
    from planners import plan
    from planners.terrain_planner import TerrainPlannerParams

    with tempfile.TemporaryDirectory(prefix="uavplan-scale-warm-") as tmp:
        f = Path(tmp) / "warm.tif"
        write_synthetic_dem(f, SyntheticDem(side_cells=TERRAIN_MIN_CELLS, cell_m=TERRAIN_CELL_M))
        sc = loads(route_scenario_toml(f, dem_ref=f.name, route_m=500.0, margin_m=100.0),
                   source="warm.toml", base_dir=Path(tmp))
        for p in planners:
            plan(sc, p, params=TerrainPlannerParams(pop_size=8, max_iter=2), rng=np.random.default_rng(0))


def _warm_up(planners: list[str]) -> None:
    """Plan once on a small field, untimed: the first run would otherwise pay the imports
    (OMPL, scipy.spatial: seconds on a loaded machine) and FPAPF's kernel compile (numba:
    seconds without its cache, ``planners.obstacle_planners._kernel``) as planning time."""
    from missions.random_field import random_field
    from planners.spatial import INDEX_MIN_CYLINDERS

    sc = random_field(INDEX_MIN_CYLINDERS, rng=np.random.default_rng(0))
    for p in planners:
        _run(sc, p, np.random.default_rng(0), 0.1)


@dataclass(frozen=True)
class _Done:
    ok: bool


def time_vs_size_png(report: ScaleReport) -> bytes:
    """Plan time (and BIT*'s time to its first solution) against the number of obstacles."""
    from groundstation.experiments.plots import _figure, _png

    fig = _figure((6, 4))
    ax = fig.subplots()
    sizes = sorted(report.table)
    for p in report.settings.planners if sizes else ():  # terrain rows only: an empty plot
        ax.plot(sizes, [report.table[n][p]["time_s"] for n in sizes], "o-", label=f"{p} plan time")
        if "first_solution_s" in report.table[sizes[0]][p]:
            ax.plot(sizes, [report.table[n][p]["first_solution_s"] for n in sizes], "s--",
                    label=f"{p} first solution")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("cylinders (Env 3's density)")
    ax.set_ylabel("time (s, mean over seeds)")
    ax.set_title("bench scale: time against field size")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return _png(fig)


__all__ = ["ScaleReport", "ScaleSettings", "run_scale", "time_vs_size_png"]
