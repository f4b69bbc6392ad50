"""Planning on the ``iteration`` timeline: :class:`PlanLogger`, a planner ``callback``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import ArrayLike, NDArray

from groundstation.rerun_log import entities as E
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]

def finite_or_nan(a: ArrayLike) -> FloatArray:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, np.nan)


@dataclass(frozen=True, kw_only=True)
class PlanLogParams:
    """What the per-iteration planning logger keeps (defaults: "default sampling").

    swarm_sample
        Candidate paths logged per logged iteration: 10, spread evenly over the
        population ranked by fitness (best and worst included), 0 for none.
    swarm_every
        Log the swarm sample every this many iterations: 1.
    flush_every
        Send the buffered columns every this many callback calls: 50 (a viewer sees the
        run grow in steps; the optimizer pays no per-entity ``log`` call).
    cost_terms
        Log f1..f5 of the global best (recomputed when the best changes): True.
    """

    swarm_sample: int = 10
    swarm_every: int = 1
    flush_every: int = 50
    cost_terms: bool = True

    def __post_init__(self) -> None:
        for name in ("swarm_sample",):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be an integer >= 0")
        for name in ("swarm_every", "flush_every"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be an integer >= 1")


class PlanLogger:
    """A planner ``callback`` that logs the run on the ``iteration`` timeline.

    Understands ``planners.plan``'s ``callback(PlanProgress)`` and the two native forms
    it wraps: ``callback(OptimizeResult)``
    (optimizer planners: swarm sample, best path, best cost and terms) and
    ``callback(step, q)`` (potential-field rollouts: the position at each step). It
    never stops the run (returns None). Call :meth:`close` after the run to send what is
    still buffered.

    decode
        ``decode(X (k, dim)) -> paths (k, n, 3)`` for an optimizer whose decision vectors
        are paths (terrain planners); ``None`` when they are not (GWO-APF tunes field
        parameters): then only the best cost is logged.
    terms
        ``terms(paths (k, n, 3)) -> (k, 5)``: f1..f5 of best paths, or None.
    """

    def __init__(self, stream: rr.RecordingStream, scenario: str, planner: str, *,
                 decode: Callable[[FloatArray], FloatArray] | None = None,
                 terms: Callable[[FloatArray], FloatArray] | None = None,
                 params: PlanLogParams | None = None) -> None:
        self.stream = stream
        self.params = params or PlanLogParams()
        self.decode = decode
        self.terms = terms
        self.base = E.plan(scenario, planner)
        self.calls = 0  # callback calls seen (iterations or steps)
        self._rank_cache: dict[int, NDArray[np.int_]] = {}
        self.logged_iterations = 0
        self._reset()
        self._last_x: FloatArray | None = None
        self._last_terms: FloatArray | None = None

    def _reset(self) -> None:
        self._it: list[int] = []
        self._cost: list[float] = []
        self._swarm_it: list[int] = []
        self._swarm: list[FloatArray] = []  # decision vectors (k, dim) per iteration
        self._best_it: list[int] = []
        self._best: list[FloatArray] = []  # decision vector of each new best
        self._pos_it: list[int] = []
        self._pos: list[FloatArray] = []

    def __call__(self, *args: Any) -> None:
        self.calls += 1
        if len(args) == 1 and hasattr(args[0], "step") and hasattr(args[0], "result"):
            prog = args[0]  # planners.PlanProgress, what planners.plan's callback gets
            if prog.result is not None:
                self._optimizer(prog.result)
            elif prog.position is not None:
                self._step(int(prog.step) - 1, prog.position)
        elif len(args) == 1 and hasattr(args[0], "population"):
            self._optimizer(args[0])
        elif len(args) == 2:
            self._step(int(args[0]), args[1])
        if self.calls % self.params.flush_every == 0:
            self.flush()

    def _optimizer(self, res: Any) -> None:
        # Only copies here; decoding and costing wait for flush(), where they run once
        # over the whole buffer (vectorized), not once per iteration.
        it = int(res.nit)
        p = self.params
        self._it.append(it)
        self._cost.append(float(res.fun))
        self.logged_iterations += 1
        if self.decode is None:
            return
        x = np.asarray(res.x)
        if self._last_x is None or not np.array_equal(x, self._last_x):
            self._last_x = x.copy()
            self._best_it.append(it)
            self._best.append(self._last_x)
        if p.swarm_sample and (it - 1) % p.swarm_every == 0:
            order = np.argsort(np.asarray(res.population_fun), kind="stable")
            pick = order[self._ranks(order.size)]
            self._swarm_it.append(it)
            self._swarm.append(np.asarray(res.population)[pick])

    def _ranks(self, n: int) -> NDArray[np.int_]:
        """Evenly spaced ranks (best to worst) of the ``swarm_sample`` paths logged from a
        population of ``n``; the same every iteration, so computed once per size."""
        if n not in self._rank_cache:
            k = min(self.params.swarm_sample, n)
            self._rank_cache[n] = np.unique(np.linspace(0, n - 1, k).round().astype(int))
        return self._rank_cache[n]

    def _step(self, k: int, q: Any) -> None:
        self._pos_it.append(k)
        self._pos.append(np.array(q, dtype=float, copy=True).reshape(3))
        self.logged_iterations += 1

    def flush(self) -> None:
        """Send what is buffered (``send_columns``, one call per entity)."""
        s, base = self.stream, self.base
        best_paths = None
        if self._best:
            assert self.decode is not None
            best_paths = np.asarray(self.decode(np.asarray(self._best)))
            s.send_columns(E.join(base, "best"),
                           indexes=[rr.TimeColumn(E.ITERATION, sequence=np.asarray(self._best_it))],
                           columns=rr.LineStrips3D.columns(strips=best_paths.astype(np.float32)))
        if self._it:
            its = np.asarray(self._it)
            seq = [rr.TimeColumn(E.ITERATION, sequence=its)]
            s.send_columns(E.join(base, "cost", "total"), indexes=seq,
                           columns=rr.Scalars.columns(scalars=finite_or_nan(self._cost)))
            if self.terms is not None and self.params.cost_terms and self.decode is not None:
                self._send_terms(its, best_paths)
        if self._swarm:
            assert self.decode is not None
            counts = [len(a) for a in self._swarm]
            paths = np.asarray(self.decode(np.concatenate(self._swarm)), dtype=np.float32)
            s.send_columns(E.join(base, "swarm"),
                           indexes=[rr.TimeColumn(E.ITERATION, sequence=np.asarray(self._swarm_it))],
                           columns=rr.LineStrips3D.columns(strips=paths).partition(lengths=counts))
        if self._pos:
            s.send_columns(E.join(base, "position"),
                           indexes=[rr.TimeColumn(E.ITERATION, sequence=np.asarray(self._pos_it))],
                           columns=rr.Points3D.columns(positions=np.asarray(self._pos)))
        self._reset()

    def _send_terms(self, its: NDArray[np.int_], best_paths: FloatArray | None) -> None:
        """f1..f5 of the best path at every buffered iteration (carried forward)."""
        assert self.terms is not None
        rows = np.full((its.size, 5), np.nan)
        if self._last_terms is not None:
            rows[:] = self._last_terms
        if best_paths is not None:
            t = self.terms(best_paths)  # (k, 5) in one vectorized call
            at = np.searchsorted(its, np.asarray(self._best_it))
            for j in range(len(at)):
                rows[at[j]:] = t[j]
            self._last_terms = t[-1]
        if np.all(np.isnan(rows)):
            return
        seq = [rr.TimeColumn(E.ITERATION, sequence=its)]
        for j, name in enumerate(E.COST_SERIES[1:]):
            self.stream.send_columns(E.join(self.base, "cost", name), indexes=seq,
                                     columns=rr.Scalars.columns(scalars=finite_or_nan(rows[:, j])))

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> PlanLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def path_decoder(scenario: Scenario, planner: str, planner_params: Any = None
                 ) -> tuple[Callable[[FloatArray], FloatArray] | None,
                            Callable[[FloatArray], FloatArray] | None]:
    """``(decode, terms)`` for a terrain planner (its encoding and cost sampling), else
    ``(None, None)``: other planners' callbacks do not carry paths."""
    from planners import terrain_planner as tp
    from planners.cost import TERM_NAMES, cost

    if planner not in tp.METHODS:
        return None, None
    p = planner_params if isinstance(planner_params, tp.TerrainPlannerParams) else tp.TerrainPlannerParams()
    spacing = tp.leg_spacing(scenario, p.samples_per_leg)

    def decode(X: FloatArray) -> FloatArray:
        return np.asarray(tp.decode(scenario, X, p.encoding))

    def terms(paths: FloatArray) -> FloatArray:
        # the cost the optimizer sees (its sampling), so the terms add up to the logged total
        c = cost(scenario, paths, spacing=spacing)
        return np.stack([np.asarray(getattr(c, k), dtype=float) for k in TERM_NAMES], axis=-1)

    return decode, terms


__all__ = ["PlanLogParams", "PlanLogger", "path_decoder"]
