"""CLSPSO: PSO with chaotic local search around the global best (after Liu et al. 2005).

References
----------
B. Liu, L. Wang, Y.-H. Jin, F. Tang, D.-X. Huang, "Improved particle swarm optimization
combined with chaos", Chaos, Solitons & Fractals 25 (2005) 1261-1271 (their "CPSO": PSO
for global exploration, chaotic local search (CLS) with the logistic map for local
exploitation around the best particle, in a shrinking region).

This implementation: inertia PSO with linearly decreasing ``w`` (0.9 -> 0.4, as Liu et
al.), then each iteration a CLS of ``cls_steps`` logistic-map points around the global
best, ``g + r (ub - lb)(2 c_k - 1)`` with ``c_{k+1} = 4 c_k (1 - c_k)`` started from the
best's normalised position and a radius ``r`` shrinking linearly from ``cls_radius`` to
``cls_radius / 100``; the best CLS point replaces the global best's personal best if
better. The logistic sequence is computed in closed form (``c_k = sin^2(2^k theta)``,
exact for mu = 4), so the whole CLS is one vectorized batch. Liu et al.'s regeneration of
the worst 4/5 of the swarm in the shrunken box is not reproduced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, evolve
from planners.optimize._swarm import Boundary, Swarm, check_pso, init_swarm, move, velocity


@dataclass(frozen=True, kw_only=True)
class CLSPSOParams:
    """Parameters of CLSPSO.

    w_max, w_min
        Linearly decreasing inertia 0.9 -> 0.4 (Liu et al. 2005).
    c1, c2
        2.0 each (Liu et al. 2005).
    cls_steps
        Chaotic local search points per iteration: 10.
    cls_radius
        Initial CLS radius as a fraction of the bound width: 0.1.
    v_max_frac, boundary
        As :class:`planners.optimize.pso.PSOParams`.
    """

    w_max: float = 0.9
    w_min: float = 0.4
    c1: float = 2.0
    c2: float = 2.0
    cls_steps: int = 10
    cls_radius: float = 0.1
    v_max_frac: float = 0.2
    boundary: Boundary = "clip"

    def __post_init__(self) -> None:
        check_pso(self.w_max, self.c1, self.c2, self.v_max_frac, self.boundary)
        if not self.w_min <= self.w_max or self.cls_steps < 1 or not 0 < self.cls_radius <= 1:
            raise ValueError("need w_min <= w_max, cls_steps >= 1, 0 < cls_radius <= 1")


def init(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator, p: CLSPSOParams) -> Swarm:
    return init_swarm(obj, lb, ub, n, rng, p.v_max_frac)


def step(s: Swarm, obj: Objective, t: int, T: int, rng: np.random.Generator, p: CLSPSOParams,
         lb: Arr, ub: Arr) -> Swarm:
    w = p.w_max - (p.w_max - p.w_min) * t / T
    s = move(s, velocity(s, w, p.c1, p.c2, rng), obj, lb, ub, p.boundary)
    return chaotic_local_search(s, obj, lb, ub, p, radius=p.cls_radius * (1.0 - 0.99 * (t - 1) / T))


def chaotic_local_search(s: Swarm, obj: Objective, lb: Arr, ub: Arr, p: CLSPSOParams,
                         radius: float) -> Swarm:
    g = s.g
    c0 = np.clip((s.pbest[g] - lb) / (ub - lb), 1e-6, 1 - 1e-6)
    theta = np.arcsin(np.sqrt(c0))
    k = 2.0 ** np.arange(1, p.cls_steps + 1)[:, None]
    c = np.sin(k * theta) ** 2                            # c_k = 4 c_{k-1} (1 - c_{k-1})
    cand = box(s.pbest[g] + radius * (ub - lb) * (2.0 * c - 1.0), lb, ub)
    cand_f = obj(cand)
    i = int(np.argmin(cand_f))
    if not cand_f[i] < s.pbest_f[g]:
        return s
    pbest, pbest_f = s.pbest.copy(), s.pbest_f.copy()
    pbest[g], pbest_f[g] = cand[i], cand_f[i]
    return evolve(s, pbest=pbest, pbest_f=pbest_f)


METHOD = Method("clspso", CLSPSOParams, init, step, lambda n, p, t, T: float(n + p.cls_steps))
