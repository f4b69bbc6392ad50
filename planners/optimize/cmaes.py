"""``cmaes``: pycma's CMA-ES behind our interface (a thin adapter of its ask/tell loop).

One iteration is one ``ask`` of ``pop_size`` candidates, one vectorized call of our counted
objective on all of them, one ``tell``. What the adapter decides, and nothing more:

* seeding: pycma draws its normal samples through the ``randn`` option, which is set to
  our Generator's ``standard_normal`` (and ``seed`` to NaN, so pycma never reseeds or
  reads NumPy's global generator); the start point ``x0`` is uniform in the box from the
  same Generator. Same generator state, same run;
* scale: ``sigma0 = sigma0_frac`` with ``CMA_stds = ub - lb``, i.e. the initial step is
  ``sigma0_frac`` of each bound's width (pycma's advice: about a quarter to a third of
  the search interval);
* bounds: pycma's own ``BoundTransform`` (the default handler for the ``bounds``
  option), which maps every candidate into the box before ``ask`` returns it; the
  adapter clips what it evaluates besides, a no-op for these candidates;
* the evaluation cap: pycma's ``maxfevals`` is checked between iterations only, so the
  counted objective enforces the cap itself (rows past it are not evaluated and get
  ``inf``) and :func:`planners.optimize.minimize` stops at the iteration that reached it;
* pycma's own termination criteria (``tolx``, ``tolfun``, ``tolstagnation``, ...) end a
  run early with pycma's reason when ``honour_stop`` (its behaviour out of the box).

References
----------
N. Hansen, "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772, 2016.
N. Hansen, Y. Akimoto, P. Baudis, pycma (``cma`` on PyPI).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, evolve, uniform


@dataclass(frozen=True, kw_only=True)
class CMAESParams:
    """Parameters of the pycma adapter (everything else is pycma's default).

    sigma0_frac
        Initial step size as a fraction of each bound's width: 0.25 (pycma's documentation:
        sigma0 about 1/4 to 1/3 of the search interval).
    honour_stop
        End the run when pycma's termination criteria fire (True, pycma's behaviour);
        False keeps asking until the iteration or evaluation budget is spent.
    """

    sigma0_frac: float = 0.25
    honour_stop: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.sigma0_frac <= 1:
            raise ValueError("sigma0_frac must be in (0, 1]")


@dataclass(frozen=True, eq=False)
class CMAState:
    """pycma's strategy object, the last population and its values, a stop reason."""

    es: Any
    pop_x: Arr
    pop_f: Arr
    stop: str = ""

    def info(self) -> dict[str, float]:
        return {"sigma": float(self.es.sigma)}


def init(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator, p: CMAESParams) -> CMAState:
    opts = {"popsize": n, "bounds": [lb.tolist(), ub.tolist()], "CMA_stds": (ub - lb).tolist(),
            "seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape), "verbose": -9,
            "verb_log": 0, "verb_disp": 0}
    import cma  # on first use: it loads scipy.stats, seconds that `import planners` must not pay

    es = cma.CMAEvolutionStrategy(uniform(rng, lb, ub, 1)[0], p.sigma0_frac, opts)
    # The first generation is the initial population: asked, evaluated, told.
    return step(CMAState(es=es, pop_x=np.empty((0, lb.size)), pop_f=np.empty(0)), obj, 0, 0, rng, p, lb, ub)


def step(s: CMAState, obj: Objective, t: int, T: int, rng: np.random.Generator, p: CMAESParams,
         lb: Arr, ub: Arr) -> CMAState:
    x = np.asarray(s.es.ask(), dtype=np.float64)
    f = obj(box(x, lb, ub))
    s.es.tell(list(x), f.tolist())
    stop = s.es.stop() if p.honour_stop else {}
    why = f"cma: {dict(stop)}" if stop else ""
    return evolve(s, pop_x=box(x, lb, ub), pop_f=f, stop=why)


METHOD = Method("cmaes", CMAESParams, init, step, lambda n, p, t, T: float(n), adapter=True)
