"""DBO: dung beetle optimizer (Xue & Shen 2022), following the authors' code.

References
----------
J. Xue, B. Shen, "Dung beetle optimizer: a new meta-heuristic algorithm for global
optimization", The Journal of Supercomputing 79 (2023) 7305-7336 (online 2022).
Defaults from the paper's table: P_percent = 0.2, R = 1 - t/M, theta = k pi/180.

The population is split into ball-rolling beetles (``P_percent``), brood balls, small
beetles and thieves. The authors' code hard-codes 6 / 6 / 7 / 11 beetles for a population
of 30; here the group ends are ``round(P N)``, ``round(0.4 N)``, ``round(19/30 N)``, which
gives the same split at N = 30. Every beetle keeps a personal best (greedy), as the code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.optimize._core import Arr, Method, Objective, box, round_half_up, uniform


@dataclass(frozen=True, kw_only=True)
class DBOParams:
    """Parameters of DBO.

    p_percent
        Share of ball-rolling beetles: 0.2 (paper's table).
    b, k
        Eq. (1) deflection and light coefficients: 0.3 and 0.1 (authors' code).
    lam
        Probability of the obstacle-free rolling mode, Eq. (1) vs (2): 0.9 (authors' code).
    """

    p_percent: float = 0.2
    b: float = 0.3
    k: float = 0.1
    lam: float = 0.9

    def __post_init__(self) -> None:
        if not 0 < self.p_percent < 0.4:
            raise ValueError("p_percent must be in (0, 0.4)")
        if not (0 <= self.lam <= 1 and self.b >= 0 and self.k >= 0):
            raise ValueError("need 0 <= lam <= 1 and b, k >= 0")


@dataclass(frozen=True, eq=False)
class DBOState:
    x: Arr        # current positions
    fit: Arr
    px: Arr       # personal bests
    pfit: Arr
    xx: Arr       # personal bests of the previous iteration (x(t-1) in Eq. 1-2)

    @property
    def pop_x(self) -> Arr:
        return self.px

    @property
    def pop_f(self) -> Arr:
        return self.pfit

    def info(self) -> dict[str, float]:
        return {}


def groups(n: int, p: DBOParams) -> tuple[int, int, int]:
    """Ends of the rolling, brood and small-beetle groups (thieves take the rest)."""
    return round_half_up(p.p_percent * n), round_half_up(0.4 * n), round_half_up(19.0 / 30.0 * n)


def init(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator, p: DBOParams) -> DBOState:
    x = uniform(rng, lb, ub, n)
    f = obj(x)
    return DBOState(x, f, x.copy(), f.copy(), x.copy())


def step(s: DBOState, obj: Objective, t: int, T: int, rng: np.random.Generator, p: DBOParams,
         lb: Arr, ub: Arr) -> DBOState:
    n, d = s.x.shape
    e1, e2, e3 = groups(n, p)
    g = int(np.argmin(s.pfit))
    best_x = s.px[g]
    worse = s.x[int(np.argmax(s.fit))]
    x, fit = s.x.copy(), s.fit.copy()
    # Ball rolling, one mode for the whole group per iteration (as the authors' code).
    px, xx = s.px[:e1], s.xx[:e1]
    if rng.random() < p.lam:
        a = np.where(rng.random(e1) > 0.1, 1.0, -1.0)[:, None]
        x[:e1] = px + p.b * np.abs(px - worse) + a * p.k * xx          # Eq. (1)
    else:
        theta = rng.integers(1, 181, size=e1)[:, None] * np.pi / 180.0
        x[:e1] = px + np.tan(theta) * np.abs(px - xx)                  # Eq. (2)
    x[:e1] = box(x[:e1], lb, ub)
    fit[:e1] = obj(x[:e1])
    best_xx = x[int(np.argmin(fit))]                                   # local best X*
    R = 1.0 - t / T                                                    # R = 1 - t/M
    lo1, hi1 = box(best_xx * (1 - R), lb, ub), box(best_xx * (1 + R), lb, ub)   # Eq. (3)
    lo2, hi2 = box(best_x * (1 - R), lb, ub), box(best_x * (1 + R), lb, ub)     # Eq. (5)
    pb = s.px[e1:e2]
    x[e1:e2] = box(best_xx + rng.random(pb.shape) * (pb - lo1)
                    + rng.random(pb.shape) * (pb - hi1), lo1, hi1)       # Eq. (4) brood balls
    ps = s.px[e2:e3]
    x[e2:e3] = box(ps + rng.standard_normal((ps.shape[0], 1)) * (ps - lo2)
                    + rng.random(ps.shape) * (ps - hi2), lb, ub)         # Eq. (6) small beetles
    pt = s.px[e3:]
    x[e3:] = box(best_x + rng.standard_normal(pt.shape)
                  * (np.abs(pt - best_xx) + np.abs(pt - best_x)) / 2.0, lb, ub)  # Eq. (7) thieves
    fit[e1:] = obj(x[e1:])
    better = fit < s.pfit
    return DBOState(x, fit, np.where(better[:, None], x, s.px), np.where(better, fit, s.pfit), s.px)


METHOD = Method("dbo", DBOParams, init, step, lambda n, p, t, T: float(n))
