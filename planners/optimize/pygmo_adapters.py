"""pygmo's (pagmo's C++) adaptive DE and CMA-ES behind our interface (thin adapters).

Methods: ``sade`` (self-adaptive DE, jDE or iDE adaptation), ``de1220`` (pagmo's
self-adaptive DE that also adapts the mutation variant) and ``pygmo-cmaes`` (pagmo's
classic CMA-ES, Hansen 2006). One iteration is one pagmo generation: the algorithm is
built with ``gen=1, memory=True`` and evolved once per iteration, so its adapted state
(F and CR per individual, the covariance and step size) carries over exactly as in one
long ``evolve``. What the adapters decide, and nothing more:

* seeding: the population's and the algorithm's pagmo seeds are drawn from our Generator;
  same generator state, same run;
* batch evaluation: the problem exposes ``batch_fitness``, so the initial population is
  evaluated in one vectorized call, and so is every generation of ``pygmo-cmaes`` (pagmo's
  ``cmaes`` accepts a batch evaluator, ``set_bfe``). pagmo's ``sade`` and ``de1220`` have no
  batch evaluator: they call the fitness one point at a time, so under these two the
  objective sees ``(1, dim)`` arrays, ``pop_size`` calls per generation
  (``Method.batched`` is False; ``bench/bench_adapters.py`` measures the cost);
* bounds: pagmo's own handling: its DE variants redraw a component that leaves the box
  uniformly inside it, its CMA-ES runs with ``force_bounds=True`` (clip to the box);
  the adapter also clips what it evaluates;
* pagmo's own stopping test (``ftol``, ``xtol``) ends a run early with pagmo's reason;
* the evaluation cap: pagmo has no evaluation budget of its own, so the counted objective
  enforces it (rows past the cap are not evaluated and get ``inf``) and
  :func:`planners.optimize.minimize` stops at the generation that reached it.

References
----------
J. Brest et al., "Self-adapting control parameters in differential evolution", IEEE TEVC
10(6), 2006 (jDE); S. Elsayed et al., "Differential evolution with multiple strategies
for solving CEC2011 real-world numerical optimization problems", CEC 2011 (iDE);
N. Hansen, "The CMA evolution strategy: a comparing review", 2006;
F. Biscani, D. Izzo, "A parallel global multiobjective framework for optimization:
pagmo", JOSS 5(53), 2020.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, evolve


def _pg() -> Any:
    """pygmo, imported on first use (it takes seconds to load; ``import planners`` must not)."""
    import pygmo

    return pygmo


@dataclass(frozen=True, kw_only=True)
class SADEParams:
    """Parameters of pagmo's ``sade`` (pagmo's defaults).

    variant
        Mutation variant 1-18 of pagmo's list: 2, ``rand/1/exp`` (pagmo's default).
    variant_adptv
        1: jDE adaptation of F and CR (Brest et al. 2006, pagmo's default); 2: iDE
        (Elsayed et al. 2011).
    ftol, xtol
        pagmo's stopping test on the spread of the population's values and positions:
        1e-6 each (pagmo's defaults); when it holds the run ends with pagmo's reason.
    """

    variant: int = 2
    variant_adptv: int = 1
    ftol: float = 1e-6
    xtol: float = 1e-6

    def __post_init__(self) -> None:
        if self.variant not in range(1, 19) or self.variant_adptv not in (1, 2):
            raise ValueError("variant must be 1..18, variant_adptv 1 (jDE) or 2 (iDE)")
        _check_tol(self.ftol, self.xtol)


@dataclass(frozen=True, kw_only=True)
class DE1220Params:
    """Parameters of pagmo's ``de1220`` (pagmo's defaults).

    allowed_variants
        Mutation variants the algorithm chooses among, self-adaptively: pagmo's default
        ``(2, 3, 7, 10, 13, 14, 15, 16)``.
    variant_adptv
        1: jDE adaptation of F and CR (pagmo's default); 2: iDE.
    ftol, xtol
        pagmo's stopping test on the spread of the population's values and positions:
        1e-6 each (pagmo's defaults); when it holds the run ends with pagmo's reason.
    """

    allowed_variants: tuple[int, ...] = (2, 3, 7, 10, 13, 14, 15, 16)
    variant_adptv: int = 1
    ftol: float = 1e-6
    xtol: float = 1e-6

    def __post_init__(self) -> None:
        _check_tol(self.ftol, self.xtol)
        if not self.allowed_variants or not set(self.allowed_variants) <= set(range(1, 19)):
            raise ValueError("allowed_variants must be a non-empty subset of 1..18")
        if self.variant_adptv not in (1, 2):
            raise ValueError("variant_adptv must be 1 (jDE) or 2 (iDE)")


@dataclass(frozen=True, kw_only=True)
class PygmoCMAESParams:
    """Parameters of pagmo's ``cmaes`` (pagmo's defaults).

    sigma0
        Initial step size: 0.5 (pagmo's default; pagmo samples in the box scaled to unit
        width, so this is half of each bound's width).
    cc, cs, c1, cmu
        Learning rates of the cumulation paths and covariance updates; -1 lets pagmo set
        Hansen's defaults from the dimension.
    ftol, xtol
        pagmo's stopping test on the spread of the population's values and positions:
        1e-6 each (pagmo's defaults); when it holds the run ends with pagmo's reason.
    """

    sigma0: float = 0.5
    cc: float = -1.0
    cs: float = -1.0
    c1: float = -1.0
    cmu: float = -1.0
    ftol: float = 1e-6
    xtol: float = 1e-6

    def __post_init__(self) -> None:
        if not self.sigma0 > 0:
            raise ValueError("sigma0 must be > 0")
        _check_tol(self.ftol, self.xtol)


def _check_tol(ftol: float, xtol: float) -> None:
    if not (ftol >= 0 and xtol >= 0):
        raise ValueError("ftol and xtol must be >= 0")


class _Problem:
    """pagmo's user-defined problem around our counted objective.

    pagmo copies its problem (``copy.deepcopy`` of this object) into every population it
    hands back; ``__deepcopy__`` returns the same object so that every copy counts into the
    one :class:`~planners.optimize._core.Objective` of the run.
    """

    def __init__(self, obj: Objective, lb: Arr, ub: Arr):
        self.obj, self.lb, self.ub = obj, lb, ub

    def fitness(self, x: Arr) -> Arr:
        return self.obj(box(np.asarray(x, dtype=np.float64)[None], self.lb, self.ub))

    def batch_fitness(self, dvs: Arr) -> Arr:
        return self.obj(box(np.asarray(dvs, dtype=np.float64).reshape(-1, self.lb.size), self.lb, self.ub))

    def get_bounds(self) -> tuple[Arr, Arr]:
        return self.lb, self.ub

    def get_name(self) -> str:
        return "uavplan objective"

    def __deepcopy__(self, memo: dict[int, Any]) -> _Problem:
        return self


@dataclass(frozen=True, eq=False)
class PygmoState:
    """pagmo's algorithm (with its memory) and population."""

    algo: Any
    pop: Any
    pop_x: Arr
    pop_f: Arr
    stop: str = ""

    def info(self) -> dict[str, float]:
        return {}


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**32 - 1))


def _init(uda: Any, batch: bool, min_pop: int, name: str, obj: Objective, lb: Arr, ub: Arr, n: int,
          rng: np.random.Generator) -> PygmoState:
    if n < min_pop:
        raise ValueError(f"{name} needs pop_size >= {min_pop} (pagmo's minimum)")
    bfe = _pg().bfe(_pg().member_bfe())
    if batch:
        uda.set_bfe(bfe)
    prob = _pg().problem(_Problem(obj, lb, ub))
    pop = _pg().population(prob, size=n, b=bfe, seed=_seed(rng))
    return _state(_pg().algorithm(uda), pop)


def _state(algo: Any, pop: Any) -> PygmoState:
    return PygmoState(algo=algo, pop=pop, pop_x=np.array(pop.get_x()), pop_f=np.array(pop.get_f())[:, 0])


def step(s: PygmoState, obj: Objective, t: int, T: int, rng: np.random.Generator, p: Any,
         lb: Arr, ub: Arr) -> PygmoState:
    before = obj.nfev
    pop = s.algo.evolve(s.pop)
    # pagmo's own stopping test (ftol/xtol) makes evolve return without evaluating; with
    # memory it would do so on every later call, so it ends the run, with pagmo's reason.
    stop = "" if obj.nfev > before or obj.exhausted else f"pygmo: {s.algo.get_name()} met its ftol/xtol stopping criteria"
    return evolve(_state(s.algo, pop), stop=stop)


def init_sade(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator, p: SADEParams) -> PygmoState:
    uda = _pg().sade(gen=1, variant=p.variant, variant_adptv=p.variant_adptv, ftol=p.ftol, xtol=p.xtol,
                  memory=True, seed=_seed(rng))
    return _init(uda, False, 7, "sade", obj, lb, ub, n, rng)


def init_de1220(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator,
                p: DE1220Params) -> PygmoState:
    uda = _pg().de1220(gen=1, allowed_variants=list(p.allowed_variants), variant_adptv=p.variant_adptv,
                    ftol=p.ftol, xtol=p.xtol, memory=True, seed=_seed(rng))
    return _init(uda, False, 7, "de1220", obj, lb, ub, n, rng)


def init_cmaes(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator,
               p: PygmoCMAESParams) -> PygmoState:
    uda = _pg().cmaes(gen=1, cc=p.cc, cs=p.cs, c1=p.c1, cmu=p.cmu, sigma0=p.sigma0, ftol=p.ftol, xtol=p.xtol,
                   memory=True, force_bounds=True, seed=_seed(rng))
    return _init(uda, True, 5, "pygmo-cmaes", obj, lb, ub, n, rng)


def _per_gen(n: int, p: Any, t: int, T: int) -> float:
    return float(n)


METHODS = (
    Method("sade", SADEParams, init_sade, step, _per_gen, adapter=True, batched=False),
    Method("de1220", DE1220Params, init_de1220, step, _per_gen, adapter=True, batched=False),
    Method("pygmo-cmaes", PygmoCMAESParams, init_cmaes, step, _per_gen, adapter=True),
)
