"""Plan: a planner's parameters from operator options, the run, its progress, the path file.

Parameters come from the planner registry's public contract (``planners.planner_info``):
the options ``pop``, ``iters``, ``waypoints``, ``encoding`` and ``max_nfev`` map onto the
fields ``pop_size``, ``max_iter`` (or a potential field's ``termination.max_steps``),
``n_waypoints``, ``encoding`` and ``max_nfev`` of the planner's parameter dataclass.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.pipeline.errors import PipelineError
from planners.result import PlanResult
from planners.scenario import Scenario

#: Operator option -> parameter dataclass field.
OPTION_FIELDS = {"pop": "pop_size", "iters": "max_iter", "waypoints": "n_waypoints", "encoding": "encoding",
                 "max_nfev": "max_nfev"}


def check_planner(name: str, scenario: Scenario | None = None) -> str:
    """``name`` if it is a registered planner (for ``scenario``'s kind, when given)."""
    from planners import planner_names

    names = planner_names(scenario.kind if scenario is not None else None)
    if name not in names:
        raise PipelineError(f"--planner: unknown planner {name!r}"
                            + (f" for {scenario.kind} scenarios" if scenario is not None else "")
                            + f"; choose from {', '.join(names)}")
    return name


def params_type(planner: str) -> type | None:
    """The parameter dataclass of a registered planner (None: it has none)."""
    from planners import planner_info

    try:
        return planner_info(planner).params_type
    except ValueError:
        return None


def planners_for(scenario: Scenario) -> list[str]:
    from planners import planner_names

    return planner_names(scenario.kind)


#: Terrain scenarios' default planner: the paper's AHAPSO. In 30 runs per map at equal
#: evaluations (15,050 per plan; docs/optimizer-study.md section 4, README "Default
#: planner") it succeeded on map1, map2 and spso every time, with the lowest mean cost of
#: the methods that did. pygmo's CMA-ES has the lowest mean on map1 and map2 but left
#: spso's altitude band in 4 of 30 runs.
TERRAIN_DEFAULT = "ahapso"
#: Obstacle scenarios' default planner: the paper's FPAPF.
OBSTACLE_DEFAULT = "fpapf"


def default_planner(scenario: Scenario) -> str:
    """The planner every front-end (CLI ``plan``, the app, the demo) uses unless told:
    :data:`TERRAIN_DEFAULT` on terrain scenarios, :data:`OBSTACLE_DEFAULT` on obstacle
    scenarios."""
    names = planners_for(scenario)
    for want in (TERRAIN_DEFAULT, OBSTACLE_DEFAULT):
        if want in names:
            return want
    return names[0]


def build_params(planner: str, *, strict: bool = True, iters_as_steps: bool = True, **options: Any) -> Any:
    """Parameters for ``planner`` with the given options (``None`` values: the default).

    ``strict``: an option the planner has no field for is an error (the CLI); otherwise
    it is left out (the app's population / iterations fields, the demo's small budget).
    ``iters`` sets ``max_iter``, or (``iters_as_steps``) the step budget of a potential
    field planner.
    """
    given = {k: v for k, v in options.items() if v is not None}
    if not given:
        return None
    cls = params_type(planner)
    names = {f.name for f in dataclasses.fields(cls)} if cls is not None else set()
    kw: dict[str, Any] = {}
    for opt, value in given.items():
        name = OPTION_FIELDS[opt]
        if name in names:
            kw[name] = value
        elif opt == "iters" and iters_as_steps and "termination" in names:
            kw["termination"] = replace(cls().termination, max_steps=value)  # type: ignore[misc]
        elif strict:
            raise PipelineError(f"--{opt.replace('_', '-')}: planner {planner!r} has no {name} parameter")
    if not kw:
        return None
    try:
        return cls(**kw)  # type: ignore[misc]
    except (TypeError, ValueError) as e:
        raise PipelineError(f"planner {planner!r}: {e}") from None


def budget_of(planner: str, params: Any) -> int:
    """Iterations (optimizers) or steps (potential fields) the run is allowed, 0 if unknown."""
    p = params
    if p is None:
        cls = params_type(planner)
        p = cls() if cls is not None else None
    if p is None:
        return 0
    if hasattr(p, "max_iter"):
        return int(p.max_iter)
    term = getattr(p, "termination", None)
    return int(term.max_steps) if term is not None else 0


def budget_unit(planner: str) -> str:
    """``iteration`` (optimizer planners), ``step`` (potential fields) or ``""`` (time-limited)."""
    from planners import planner_info

    try:
        return planner_info(planner).budget_unit
    except ValueError:
        return ""


@dataclass
class Progress:
    """What a planning run has reported so far (written by the worker, read by a display)."""

    done: int = 0
    total: int = 0
    best: float = math.nan
    history: list[float] = field(default_factory=list)


def progress_callback(total: int, cancel: threading.Event, report: Callable[[Progress], object],
                      min_interval_s: float = 0.05) -> Callable[[Any], bool]:
    """A ``planners.plan`` callback: folds each :class:`planners.PlanProgress` into a
    :class:`Progress`, reports it at most every ``min_interval_s`` (and at the end of the
    budget), and stops the run once ``cancel`` is set."""
    prog = Progress(total=total)
    last = [0.0]

    def cb(p: Any) -> bool:
        prog.done, prog.best = int(p.step), float(p.best)
        prog.history.append(prog.best)
        now = time.monotonic()
        if now - last[0] >= min_interval_s or (total and prog.done >= total):
            last[0] = now
            report(Progress(done=prog.done, total=prog.total, best=prog.best, history=list(prog.history)))
        return cancel.is_set()

    return cb


def chain(*callbacks: Callable[[Any], Any] | None) -> Callable[[Any], bool] | None:
    """One callback calling each given one; stops when any asks to."""
    cbs = [c for c in callbacks if c is not None]
    if not cbs:
        return None

    def cb(p: Any) -> bool:
        stop = False
        for c in cbs:
            stop = bool(c(p)) or stop
        return stop

    return cb


def run_plan(scenario: Scenario, planner: str, params: Any, *, rng: np.random.Generator,
             callback: Callable[[Any], Any] | None = None) -> PlanResult:
    """``planners.plan``; a planner refusing the scenario or its parameters is bad input.
    A planner that reports no progress (OMPL's) runs without the callback."""
    from planners import plan, planner_info

    check_planner(planner)
    if planner_info(planner).progress is None:
        callback = None
    try:
        return plan(scenario, planner, params=params, rng=rng, callback=callback)
    except (ValueError, TypeError) as e:
        raise PipelineError(f"{planner} on {scenario.name}: {e}") from None


# ----------------------------------------------------------------------------- results
def result_summary(sc: Scenario, r: PlanResult, seed: int | None = None) -> dict[str, Any]:
    return {
        "scenario": sc.name, "planner": r.planner, "status": r.status, "reason": r.reason,
        "cost": r.cost, "metrics": r.metrics, "waypoints": int(r.path.shape[0]),
        "nfev": r.nfev, "nit": r.nit, "runtime_s": r.runtime_s, "seed": seed, "path": r.path,
    }


def summary_text(sc: Scenario, r: PlanResult, seed: int | None = None) -> str:
    c, m = r.cost, r.metrics
    terms = "  ".join(f"{k}={c[k]:.4g}" for k in ("f1", "f2", "f3", "f4", "f5", "total") if k in c)
    lines = [
        f"{r.planner} on {sc.name}: {r.status}" + (f" ({r.reason})" if r.reason else ""),
        f"  cost     {terms}",
        f"  length   {m.get('length', float('nan')):.1f} m   min clearance "
        f"{m.get('min_clearance', float('nan')):.2f} m   waypoints {r.path.shape[0]}",
        f"  time     {r.runtime_s:.3f} s   ({r.nit} iterations, {r.nfev} evaluations)"
        + (f"   seed {seed}" if seed is not None else ""),
    ]
    return "\n".join(lines)


def write_path_file(out: str | Path, ref: str, r: PlanResult, seed: int | None) -> Path:
    """The path file of a plan (atomic; names the scenario as the planner saw it)."""
    from groundstation.pipeline.build import write_output
    from groundstation.pipeline.opening import scenario_ref
    from missions import pathfile

    doc = pathfile.path_document(r, scenario=scenario_ref(ref), seed=seed)
    return write_output(out, pathfile.dumps(doc))
