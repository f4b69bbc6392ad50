"""The potential-field baselines of the paper's comparison: TAPF, IAPF and MAPF.

All three step along the normalised total force, ``q_{t+1} = q_t + step F / |F|`` (the
usual discrete gradient descent on the potential), and stop through the shared
:func:`~planners.obstacle_planners._rollout.rollout` (arrival, local minimum,
oscillation, step budget, or a collision: these planners do not guard their steps).

TAPF, Khatib (1986), "Real-time obstacle avoidance for manipulators and mobile
robots", IJRR 5(1):90-98. Attraction: the quadratic well near the goal and the conic
one beyond ``d_star`` (Choset et al., *Principles of Robot Motion*, 2005, sec. 4.2),
``F_att = k_att (q_goal - q)`` for ``d <= d*``, ``k_att d* (q_goal - q) / d`` beyond.
Repulsion of every obstacle within ``rho0``::

    F_rep = k_rep (1/rho - 1/rho0) (1/rho^2) d

``rho`` the distance to the obstacle's surface, ``d`` the unit vector away from it
(cylinders: horizontal, and only below their tops; moving spheres: 3-D, at the time the
vehicle is there).

IAPF, Ge & Cui (2000), "New potential functions for mobile robot path planning",
IEEE Trans. Robotics and Automation 16(5):615-620: the repulsive potential is multiplied
by ``rho_g^n`` (distance to the goal), which removes the "goal non-reachable with
obstacles nearby" problem. Its force has two parts::

    F_rep1 = k_rep (1/rho - 1/rho0) (rho_g^n / rho^2) d           (away from the obstacle)
    F_rep2 = (n/2) k_rep (1/rho - 1/rho0)^2 rho_g^(n-1) g         (towards the goal)

We measure ``rho_g`` in units of ``rho0`` and cap it at 1 (``min(rho_g / rho0, 1)``):
IAPF is TAPF except within ``rho0`` of the goal, where the repulsion fades to zero so
that a goal next to an obstacle is reachable (Ge & Cui use n = 2).

MAPF, the virtual-obstacle escape of Park & Lee (2003), "A new technique to escape
local minimum in artificial potential field based path planning", KSME International
Journal 17(12):1876-1885: TAPF's field, and whenever the vehicle stops making
progress (over ``trap_window`` steps) a virtual obstacle (a sphere of
``virtual_radius_m``) is placed where it is trapped; its repulsion fills the local
minimum and pushes the vehicle out. At most ``max_virtual`` are placed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planners import prisms
from planners.obstacle_planners._field import ObstacleField
from planners.obstacle_planners._rollout import Termination, default_termination, finish, rollout
from planners.plan import register_planner
from planners.result import PlanResult
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class APFParams:
    """Parameters of TAPF, IAPF and MAPF (ours; the paper gives none for its baselines).

    k_att, d_star_m
        Attraction gain (1 per m) and the distance beyond which it is conic (20 m): the
        attraction is at most 20 "units" of force.
    k_rep
        Repulsion gain (m^3): 300. With ``rho0`` = 10 m one wall's repulsion equals the
        largest attraction (20) at 2.2 m from it (300 (1/2.2 - 1/10) / 2.2^2 = 22) and
        is 7.8 at 3 m, so a vehicle heading straight at a wall stops about 2 m short.
    influence_m
        Influence range rho0 (m): 10, about the largest obstacle radius of Env 1-3.
    step_m
        Step length (m): 1.
    goal_power
        IAPF's exponent n (Ge & Cui: n = 2).
    trap_window, trap_progress_m
        MAPF: a virtual obstacle is placed when the best distance to the goal shrank by
        less than ``trap_progress_m`` (1 m) over ``trap_window`` (15) steps.
    virtual_radius_m, max_virtual
        MAPF's virtual obstacles: spheres of 2 m, at most 50.
    termination
        Shared stop rules (:class:`Termination`); MAPF's own trap test is shorter than
        the stall window so that it gets to act first.
    """

    k_att: float = 1.0
    d_star_m: float = 20.0
    k_rep: float = 300.0
    influence_m: float = 10.0
    step_m: float = 1.0
    goal_power: float = 2.0
    trap_window: int = 15
    trap_progress_m: float = 1.0
    virtual_radius_m: float = 2.0
    max_virtual: int = 50
    termination: Termination = field(default_factory=default_termination)

    def __post_init__(self) -> None:
        for name in ("k_att", "d_star_m", "influence_m", "step_m", "virtual_radius_m",
                     "trap_progress_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if not self.k_rep >= 0 or not self.goal_power > 0:
            raise ValueError("k_rep must be >= 0 and goal_power > 0")
        if self.trap_window < 2 or self.max_virtual < 0:
            raise ValueError("trap_window must be >= 2 and max_virtual >= 0")


def attraction(q: FloatArray, goal: FloatArray, k_att: float, d_star: float | FloatArray) -> FloatArray:
    """Quadratic-then-conic attraction (..., 3)."""
    d = goal - q
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return k_att * d * np.minimum(1.0, d_star / np.maximum(n, 1e-12))


def obstacle_terms(fld: ObstacleField, q: FloatArray, t: FloatArray | float,
                   extra_centers: FloatArray | None = None,
                   extra_radius: float = 0.0) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Surface distance (..., m), unit vector away (..., m, 3) and "acts" mask (..., m)
    of every obstacle: cylinders (horizontal, below their top), moving spheres at time
    ``t``, and optional extra static spheres (MAPF's virtual obstacles)."""
    rhos, aways, acts = [], [], []
    if fld.radii.size:
        rho, away, below = fld.cylinder_horizontal(q)
        rhos.append(rho)
        aways.append(away)
        acts.append(below)
    if fld.moving:
        rho_m, away_m = fld.moving_vectors(q, np.asarray(t, dtype=float))
        rhos.append(rho_m)
        aways.append(away_m)
        acts.append(np.ones_like(rho_m, dtype=bool))
    ps = prisms.prism_set(fld.scenario)
    if ps is not None and q.ndim == 1:  # prism and zone footprints, within their band
        rho_p, away_p, band = prisms.horizontal_vectors(ps, q)
        rhos.append(rho_p)
        aways.append(away_p)
        acts.append(band)
    if extra_centers is not None and len(extra_centers):
        d = q[..., None, :] - extra_centers
        dist = np.linalg.norm(d, axis=-1)
        rhos.append(dist - extra_radius)
        aways.append(d / np.maximum(dist, 1e-9)[..., None])
        acts.append(np.ones_like(dist, dtype=bool))
    if not rhos:
        z = np.zeros(q.shape[:-1] + (0,))
        return z, np.zeros(q.shape[:-1] + (0, 3)), z.astype(bool)
    return (np.concatenate(rhos, axis=-1), np.concatenate(aways, axis=-2),
            np.concatenate(acts, axis=-1))


def khatib_repulsion(rho: FloatArray, away: FloatArray, acts: NDArray[np.bool_], k_rep: FloatArray | float,
                     rho0: FloatArray | float) -> FloatArray:
    """Khatib: sum_k k_rep (1/rho - 1/rho0) / rho^2 d_k over obstacles within rho0 (..., 3).

    ``k_rep`` and ``rho0`` may be arrays broadcasting against ``rho[..., 0]`` (one gain
    per candidate of a GWO population).
    """
    k = np.asarray(k_rep, dtype=float)[..., None]
    r0 = np.asarray(rho0, dtype=float)[..., None]
    rc = np.maximum(rho, 1e-3)
    mag = np.where(acts & (rho <= r0), k * (1.0 / rc - 1.0 / r0) / rc**2, 0.0)
    return np.sum(mag[..., None] * away, axis=-2)


def _unit(v: FloatArray) -> FloatArray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


class _APFStep:
    """Step function of TAPF / IAPF / MAPF (``variant``)."""

    def __init__(self, fld: ObstacleField, p: APFParams, variant: str):
        self.f, self.p, self.variant = fld, p, variant
        self.goal = fld.scenario.goal_array
        self.virtual: list[FloatArray] = []
        self.best: list[float] = []

    def force(self, q: FloatArray, t: float) -> FloatArray:
        p = self.p
        centers = np.array(self.virtual) if self.virtual else None
        # large fields: only the cylinders within rho0 act (the others add exactly 0)
        fld = self.f.near(q, p.influence_m) if self.f.index is not None else self.f
        rho, away, acts = obstacle_terms(fld, q, t, centers, p.virtual_radius_m)
        f_att = attraction(q, self.goal, p.k_att, p.d_star_m)
        if self.variant != "iapf":
            return f_att + khatib_repulsion(rho, away, acts, p.k_rep, p.influence_m)
        # Ge & Cui (2000): U_rep = k/2 (1/rho - 1/rho0)^2 rg^n, rg = min(rho_g / rho0, 1)
        r0, n = p.influence_m, p.goal_power
        rho_g = float(np.linalg.norm(self.goal - q))
        rg = min(rho_g / r0, 1.0)
        rc = np.maximum(rho, 1e-3)
        a = np.where(acts & (rho <= r0), 1.0 / rc - 1.0 / r0, 0.0)
        f1 = np.sum((p.k_rep * a * rg**n / rc**2)[..., None] * away, axis=-2)
        # -dU/d rho_g (towards the goal); zero where rg is capped
        f2 = (0.5 * n * p.k_rep * float(np.sum(a**2)) * rg ** (n - 1) / r0 * _unit(self.goal - q)
              if rho_g < r0 else 0.0)
        return f_att + f1 + f2

    def __call__(self, q: FloatArray, t: float, k: int) -> FloatArray:
        p = self.p
        if self.variant == "mapf":
            self.best.append(min(self.best[-1], self._dist(q)) if self.best else self._dist(q))
            w = p.trap_window
            if (len(self.best) > w and self.best[-w - 1] - self.best[-1] < p.trap_progress_m
                    and len(self.virtual) < p.max_virtual):
                self.virtual.append(q.copy())  # Park & Lee: fill the trap
                self.best = self.best[-1:]
        return q + p.step_m * _unit(self.force(q, t))

    def _dist(self, q: FloatArray) -> float:
        return float(np.linalg.norm(self.goal - q))


def plan_apf(scenario: Scenario, variant: str, *, params: APFParams | None = None,
             rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
    """Run one APF baseline (deterministic: ``rng`` is accepted and not used)."""
    t0 = time.perf_counter()
    p = params or APFParams()
    if not isinstance(p, APFParams):
        raise TypeError(f"params must be APFParams, got {type(p).__name__}")
    fld = ObstacleField.from_scenario(scenario)
    step = _APFStep(fld, p, variant)
    run = rollout(fld, step, p.termination, callback=callback)
    extra: dict[str, Any] = {"steps": run.steps}
    if variant == "mapf":
        extra["virtual_obstacles"] = len(step.virtual)
    return finish(scenario, variant, run.path, run.reason, t0=t0, nit=run.steps,
                  history=run.history, extra=extra)


def _register(variant: str) -> None:
    @register_planner(variant, kinds=("obstacles",), progress="step")
    def _plan(scenario: Scenario, *, params: APFParams | None = None,
              rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
        return plan_apf(scenario, variant, params=params, rng=rng, callback=callback)

    _plan.__name__ = f"plan_{variant}"
    _plan.__doc__ = f"{variant.upper()} baseline (see :mod:`planners.obstacle_planners.apf`)."


for _v in ("tapf", "iapf", "mapf"):
    _register(_v)
