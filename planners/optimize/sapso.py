"""SAPSO: self-adaptive inertia weight PSO driven by the swarm's success rate.

References
----------
A. Nickabadi, M. M. Ebadzadeh, R. Safabakhsh, "A novel particle swarm optimization
algorithm with adaptive inertia weight", Applied Soft Computing 11 (2011) 3658-3670
(AIWPSO): ``w(t) = (w_max - w_min) P_s(t) + w_min``, where ``P_s`` is the share of
particles whose personal best improved in the last iteration. The paper's additional
mutation of the worst particle is included (``mutate_worst``): the worst particle takes
the global best with one random dimension perturbed by ``N(0, sigma (ub - lb))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, evolve
from planners.optimize._swarm import Boundary, Swarm, check_pso, init_swarm, move, velocity


@dataclass(frozen=True, kw_only=True)
class SAPSOParams:
    """Parameters of SAPSO.

    w_max, w_min
        Range of the adaptive inertia: 1.0 and 0.0 (Nickabadi et al. 2011).
    c1, c2
        2.0 each (Nickabadi et al. 2011).
    mutate_worst
        Replace the worst particle by a one-dimension mutation of the best: True.
    sigma
        Mutation step as a fraction of the bound width: 0.1.
    v_max_frac, boundary
        As :class:`planners.optimize.pso.PSOParams`.
    """

    w_max: float = 1.0
    w_min: float = 0.0
    c1: float = 2.0
    c2: float = 2.0
    mutate_worst: bool = True
    sigma: float = 0.1
    v_max_frac: float = 0.2
    boundary: Boundary = "clip"

    def __post_init__(self) -> None:
        check_pso(self.w_max, self.c1, self.c2, self.v_max_frac, self.boundary)
        if not self.w_min <= self.w_max or self.sigma <= 0:
            raise ValueError("need w_min <= w_max and sigma > 0")


@dataclass(frozen=True, eq=False)
class SAPSOState(Swarm):
    success: float = 1.0  # P_s of the last iteration (1 at start: explore first)

    def info(self) -> dict[str, float]:
        return {"success_rate": self.success}


def init(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator, p: SAPSOParams) -> SAPSOState:
    s = init_swarm(obj, lb, ub, n, rng, p.v_max_frac)
    return SAPSOState(**vars(s))


def step(s: SAPSOState, obj: Objective, t: int, T: int, rng: np.random.Generator, p: SAPSOParams,
         lb: Arr, ub: Arr) -> SAPSOState:
    w = (p.w_max - p.w_min) * s.success + p.w_min          # w(t) = (w_max - w_min) P_s + w_min
    before = s.pbest_f
    s = move(s, velocity(s, w, p.c1, p.c2, rng), obj, lb, ub, p.boundary)
    s = evolve(s, success=float(np.mean(s.pbest_f < before)))
    return mutate_worst(s, obj, lb, ub, rng, p) if p.mutate_worst else s


def mutate_worst(s: SAPSOState, obj: Objective, lb: Arr, ub: Arr, rng: np.random.Generator,
                 p: SAPSOParams) -> SAPSOState:
    g, worst = s.g, int(np.argmax(s.pbest_f))
    cand = s.pbest[g].copy()
    j = int(rng.integers(cand.size))
    cand[j] += rng.standard_normal() * p.sigma * (ub[j] - lb[j])
    cand = box(cand, lb, ub)
    f = obj(cand[None])[0]
    if not f < s.pbest_f[worst]:
        return s
    x, fx, pb, pbf = s.x.copy(), s.f.copy(), s.pbest.copy(), s.pbest_f.copy()
    x[worst], fx[worst], pb[worst], pbf[worst] = cand, f, cand, f
    return evolve(s, x=x, f=fx, pbest=pb, pbest_f=pbf)


METHOD = Method("sapso", SAPSOParams, init, step, lambda n, p, t, T: float(n + int(p.mutate_worst)))
