"""Particle-swarm building blocks shared by PSO, AHAPSO, CLSPSO and SAPSO (vectorized)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np

from planners.optimize._core import Arr, Objective, box, evolve, uniform

Boundary = Literal["clip", "absorb"]
S = TypeVar("S", bound="Swarm")


@dataclass(frozen=True, eq=False)
class Swarm:
    """Positions, velocities, personal bests of a swarm; ``(pop, dim)`` arrays."""

    x: Arr
    v: Arr
    f: Arr
    pbest: Arr
    pbest_f: Arr
    vmax: Arr

    @property
    def pop_x(self) -> Arr:
        return self.x

    @property
    def pop_f(self) -> Arr:
        return self.f

    @property
    def g(self) -> int:
        """Index of the global best (best personal best)."""
        return int(np.argmin(self.pbest_f))

    def info(self) -> dict[str, float]:
        return {}


def init_swarm(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator,
               v_max_frac: float) -> Swarm:
    """Uniform positions, velocities uniform in ``[-v_max, v_max]``, ``v_max = frac (ub - lb)``."""
    x = uniform(rng, lb, ub, n)
    vmax = v_max_frac * (ub - lb)
    v = (2.0 * rng.random(x.shape) - 1.0) * vmax
    f = obj(x)
    return Swarm(x=x, v=v, f=f, pbest=x.copy(), pbest_f=f.copy(), vmax=vmax)


def velocity(s: Swarm, w: float, c1: float, c2: float, rng: np.random.Generator) -> Arr:
    """v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x), r1, r2 ~ U(0, 1) per element."""
    r1 = rng.random(s.x.shape)
    r2 = rng.random(s.x.shape)
    return w * s.v + c1 * r1 * (s.pbest - s.x) + c2 * r2 * (s.pbest[s.g] - s.x)


def move(s: S, v: Arr, obj: Objective, lb: Arr, ub: Arr, boundary: Boundary) -> S:
    """Clamp ``|v| <= v_max``, x <- x + v, keep x in the box, evaluate, update personal bests."""
    v = box(v, -s.vmax, s.vmax)
    x = s.x + v
    if boundary == "absorb":  # a coordinate that hits a wall stops there
        v = np.where((x < lb) | (x > ub), 0.0, v)
    x = box(x, lb, ub)
    f = obj(x)
    return improve(evolve(s, x=x, v=v, f=f))


def improve(s: S) -> S:
    """Personal bests take strictly better current positions (inf never wins)."""
    better = s.f < s.pbest_f
    return evolve(s, pbest=np.where(better[:, None], s.x, s.pbest),
                   pbest_f=np.where(better, s.f, s.pbest_f))


def check_pso(w: float, c1: float, c2: float, v_max_frac: float, boundary: str) -> None:
    if not (np.isfinite(w) and c1 >= 0 and c2 >= 0):
        raise ValueError("need finite w and c1, c2 >= 0")
    if not 0 < v_max_frac <= 1:
        raise ValueError("v_max_frac must be in (0, 1]")
    if boundary not in ("clip", "absorb"):
        raise ValueError("boundary must be 'clip' or 'absorb'")
