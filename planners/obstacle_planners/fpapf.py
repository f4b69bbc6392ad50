"""FPAPF: fusion of particle swarm optimization and an improved artificial potential field.

Paper (``paper.txt``, "Fusion of Particle Swarm Optimization and Artificial Potential
Field for Dense Obstacle Environments"). From the start, one step at a time:

1. attraction ``F_att = K_att (q_goal - q_t)``;
2. Gaussian repulsion of every obstacle within its influence range ``zeta`` (for a
   cylinder: only while the vehicle is not above its top, ``z <= h``)::

       F_rep = K_rep exp(-(rho - zeta)^2 / (2 sigma^2)) (1/rho - 1/zeta) (1/rho^2) d

3. ``q_apf = q_t + F_total`` (the step bounded by ``max_step_m``);
4. a small PSO (population 40) initialised from ``N(q_apf, sigma^2 I)`` minimises
   ``f(x) = ||x - q_goal|| + sum_k P_k(x)``;
5. ``q_{t+1} = alpha q_apf + (1 - alpha) g_best``.

Choices the paper leaves open (all parameters of :class:`FPAPFParams`):

* ``rho`` is the distance to the obstacle's *surface* (cylinder wall, moving sphere),
  not to its centre: with the paper's K_rep = 0.1 a centre distance would make the
  force vanish at the wall of any cylinder wider than a metre.
* With the paper's constants in metres the Gaussian repulsion is weak (about 0.1 m of
  displacement at 0.5 m from a wall, negligible beyond a metre); keeping the vehicle
  away from obstacles is mostly the PSO penalty's job, the repulsion only stops the
  last metre. We keep the paper's numbers.
* The penalty ``P_k`` is linear in the intrusion into a safety margin around
  obstacle ``k`` plus a large constant inside it, evaluated at the candidate and at the
  middle of the leg to it, so the PSO also rejects legs that cut a corner.
* Moving obstacles (Env 4) are seen where they are when the vehicle gets there
  (vehicle time = arc length / cruise speed).
* A guard: if the fused leg is not clear (rare), the step falls back to ``g_best``,
  then to shorter steps towards it; the number of such steps is ``extra["guarded_steps"]``.
* The inner PSO is a few lines of its own (vectorized over the swarm) rather than
  ``planners.optimize.minimize``: it must start from ``N(q_apf, sigma^2 I)`` with q_apf
  itself in the swarm, keep candidates within ``reach_m`` of q_t (a ball, not a box) and
  run 40 x 8 evaluations a few hundred times per plan, where the library's per-call
  set-up would dominate. Its update is the paper's PSO row (w = 0.8, c1 = c2 = 1.5).
* Post-processing (``shortcut=True``): greedy line-of-sight shortcutting that keeps
  clearance >= ``shortcut_clearance_m`` (and never below the raw path's own minimum);
  the raw path's length and waypoint count are kept in ``extra``.

Large fields (issue 22). On a random field of 1,000 cylinders at Env 3's density the
paper's step stopped as a local minimum after 365 m of a 2,560 m route (seed 0): two
cylinders 6 m apart across the goal direction, whose 4 m margins overlap in the gap, and
a swarm that only sees 6 m around q_t, where every candidate is farther from the goal or
inside the margins. What we changed, and why:

* Escape through the PSO fusion. After ``escape_window`` steps without 1 m of progress
  the step becomes an *escape swarm*: the same PSO update over a ball of
  ``escape_reach_m`` (24 m, 4x the reach) around q_t, the same fitness plus a collision
  penalty for a candidate whose straight leg from q_t is not clear by
  ``shortcut_clearance_m``, so g_best is a point the vehicle can fly to in one leg that
  is nearer the goal than the trap (around the pair, not through the gap). The trapped
  position becomes a tabu zone, a vertical column of ``tabu_radius_m`` (the gap is a
  trap at every height below the lower top: a sphere let the swarm fall back in above
  or below it), penalised in every later fitness like a margin, so the greedy swarm
  does not fall back into it; an escape from inside an earlier column doubles that
  column (up to ``tabu_max_radius_m``), and one that makes no progress doubles the ball
  (up to ``escape_max_reach_m``) for the next one. This is
  MAPF's virtual obstacle (Park & Lee 2003) used by the swarm rather than by the
  field, with the swarm's wider view as the way out. It never triggers on Env 1-4
  (``extra["escapes"] == 0``; their paths are unchanged).
* Cost per step follows the obstacles nearby: the repulsion, the swarm's penalty and
  the guard see only the cylinders within ``max(reach + margin, zeta)`` of q_t, found by
  the k-d tree of ``planners.spatial`` (the others contribute exactly 0 to each);
  shortcutting and the final verification use the same index.
* Free space in closed form (``free_space_closed_form``, large fields only): with no
  obstacle in that radius the swarm's fitness is ``||x - q_goal||`` on the reach ball,
  minimised by ``q_t + reach_m (q_goal - q_t) / |q_goal - q_t|``; sampling it with 360
  evaluations was 80% of the plan time at Env 3's density, where ~80% of the steps see
  no obstacle. Every free step then points at the goal with the same length (far from
  it, where both parts of the step are at their bounds), so the run of free steps up
  to the point where a wall comes within that radius (one ray cast against the
  cylinders grown by it, ``_near.free_run_steps``) is taken as one leg: the same
  positions, without the intermediate waypoints
  (``extra["free_steps"]`` counts the steps it stands for). The same argument holds
  with obstacles in range when that point and the middle of its leg are outside every
  margin and tabu column (penalty 0): the fitness is at least the distance to the goal,
  which the point minimises, so it is the swarm's optimum and is taken without sampling
  (the APF part still feels the repulsion).
* The rollout's step budget grows with the route (``Termination.max_steps_per_m``): at
  10,000 cylinders the route is 8 km, over 2,000 steps of 2.85 m.
* Shortcut candidates within ``shortcut_horizon_m`` of arc length (linear, not
  quadratic, in the path's length).
* The step's queries on flat arrays (``_Stepper.fast_step``, static cylinder fields
  with the index): with one to three cylinders in range, numpy's per-call overhead
  (about a microsecond per ufunc, more for ``np.sum`` or ``dataclasses.replace``) was
  most of a step's time, so the step makes as few calls as it can: one ball query and
  one gather of the nearby cylinders, the penalty of all 40 candidates and their legs'
  middles in one ``(2, 40, k)`` pass (``_near.NearCylinders.penalty``), the swarm's
  random numbers for all its iterations in one draw (the same stream as one draw per
  iteration), the guard's legs in one batch, and two certificates that skip exact
  tests whose answer they imply (a point at least a margin from every wall
  horizontally carries no penalty; a leg whose middle is more than half its length
  from every wall meets none); the swarm in coordinates relative to q_t, its
  penalty's constants once per step. Same evaluations (``nfev``) and the same paths to
  rounding (tested against the reference step); on ``bench scale`` (10 seeds) FPAPF's
  time went from 3.3-7.8x BIT*'s first solution to 1.5-3.3x.
* The step compiled (``FPAPFParams.compiled``, default when numba imports): after the
  above, half of a 1,000-cylinder plan was still numpy's per-call overhead: ~80 swarm
  steps per route, each 9 rounds of ~35 array operations on 40-80 elements (1-2.5 us a
  call for a few hundred flops), and 25-90 us of other calls per step. No batching
  removes it (each step starts where the last one ended, each round where the last one
  left the swarm), so the whole step given the field is one hand-written loop compiled
  by numba (``planners.obstacle_planners._kernel.fast_step``): the near set from a
  uniform grid (the k-d tree's set, in its order), the repulsion, the known optimum, the
  swarm, the fusion and the exact guard; free steps and their runs by the same ray cast
  on the grid; the escape swarm (``escape_step``) and the shortcut's fan test
  (``legs_clear``) likewise. The random numbers are drawn outside, from the plan's
  Generator in the numpy path's order, so a seed gives the same steps, evaluations and
  path either way (tested). The numpy step stays the reference, and runs small fields,
  prisms and moving obstacles. On ``bench scale`` (10 seeds, two runs) FPAPF's plan time
  without the verification went to 5-6 / 8 / 27-34 ms at 100 / 1,000 / 10,000 cylinders
  (0.16-0.21 / 0.27-0.28 / 0.16-0.19 of BIT*'s first solution; with the verification,
  now half of FPAPF's time or more, 0.32-0.34 / 0.58-0.59 / 0.36-0.39), lengths 0.95x
  BIT*'s at twice FPAPF's time and 0.98x BIT*'s at 1 s. What numba costs: a compile on
  the first large-field plan of a process (~10-12 s of CPU for all the kernels on two
  busy cores), kept by ``cache=True`` in ``__pycache__`` for later processes (under a
  second to load), and the dependency.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planners import prisms
from planners.obstacle_planners._field import ObstacleField, path_clearance
from planners.obstacle_planners._near import (
    NearCylinders,
    cylinder_table,
    free_run_steps,
    near_cylinders,
)
from planners.obstacle_planners._rollout import Termination, default_termination, finish, rollout
from planners.obstacle_planners._shortcut import shortcut
from planners.plan import register_planner
from planners.result import PlanResult
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class FPAPFParams:
    """FPAPF parameters; the first five are the paper's, the rest ours.

    k_att, k_rep, sigma, alpha, pop_size
        Paper: K_att = 0.04, K_rep = 0.10, sigma = 5 (Gaussian width of the repulsion,
        and the standard deviation of the PSO's initial cloud), alpha = 0.7, 40 particles.
    influence_m
        Influence range zeta of the repulsion (m): 10, about the largest obstacle
        radius of Env 1-3 (9).
    max_step_m
        Bound on ``|q_apf - q_t|`` (m): 1.5, well under the smallest obstacle radius (4),
        so a leg cannot jump across an obstacle's edge.
    pso_iter
        PSO iterations per step ("a few"): 8.
    pso_w, pso_c1, pso_c2
        PSO inertia and acceleration: the paper's PSO row, w = 0.8, c1 = c2 = 1.5.
    reach_m
        PSO candidates are kept within this distance of q_t (m): 6. The swarm must be
        able to pull the fused step out of an obstacle's margin against the APF part:
        (1 - alpha) * reach = 1.8 m outward beats alpha * max_step = 1.05 m inward. A
        fused step is at most 0.7 * 1.5 + 0.3 * 6 = 2.85 m.
    safety_margin_m
        Penalty margin around every obstacle (m): 4, half the 8 m gaps Env 3's route
        threads (between obstacles 6 and 9: centres 20 m apart, radii 6): a wider margin
        closes them (4.5 m stalls in a local minimum on 8 of 10 seeds). Raw paths then
        keep 2.5-3 m from every obstacle (10 seeds on each of Env 1-4).
    penalty_per_m
        Penalty per metre of intrusion into the margin: 10 (a metre of intrusion costs
        as much as 10 m of distance to the goal).
    collision_penalty
        Added for a candidate (or leg midpoint) inside an obstacle: 1e6.
    shortcut, shortcut_clearance_m
        Post-process the step path by line-of-sight shortcutting keeping 2 m clearance.
    shortcut_horizon_m
        Shortcut candidates are the later waypoints within this arc length (m) of the
        current one: 400, longer than any raw path on Env 1-4 (so the paper's worlds
        are shortcut as before) and twice the mean free path of a line through Env 3's
        density (a 16 m wide corridor meets a cylinder every ~210 m), so longer
        shortcuts are rare; it keeps the shortcut linear in the path's length.
    free_space_closed_form
        When no obstacle is within the swarm's reach (plus margin), the PSO minimises
        ``||x - q_goal||`` over the reach ball, whose minimiser is known: take it instead of
        sampling (``None``: in large fields only, from ``planners.spatial.INDEX_MIN_CYLINDERS``
        cylinders without moving obstacles, so the paper's worlds run the paper's swarm
        step for step).
    compiled
        The large static field's swarm (``_Stepper.fast_pso``) as one compiled loop
        (``planners.obstacle_planners._kernel``, numba) rather than numpy operations: the
        same random numbers and candidates (to the rounding of a sum's order), ~20x faster.
        ``None``: compiled when numba is importable; ``True`` requires it; ``False``: numpy.
        Small fields, prisms and moving obstacles always run the numpy step.
    escape_window, escape_reach_m, escape_max_reach_m, escape_iter
        Local-minimum escape (see the module docstring): after ``escape_window`` (10)
        steps without 1 m of progress, an escape swarm searches the ball of radius 24 m
        (4 x reach; doubled after every escape that made no progress, up to 192 m) for
        16 iterations.
    tabu_radius_m, tabu_max_radius_m, max_escapes
        Every escape leaves a tabu column of 6 m (the reach) around the trapped position;
        an escape from inside an earlier column (the swarm fell back into the same trap)
        doubles that column instead, up to 24 m (the first escape ball). The columns are
        penalised like an obstacle margin; at most 100 escapes per plan.
    termination
        Arrival radius, stall window and step budget (:class:`Termination`).
    """

    k_att: float = 0.04
    k_rep: float = 0.10
    sigma: float = 5.0
    alpha: float = 0.7
    pop_size: int = 40
    influence_m: float = 10.0
    max_step_m: float = 1.5
    pso_iter: int = 8
    pso_w: float = 0.8
    pso_c1: float = 1.5
    pso_c2: float = 1.5
    reach_m: float = 6.0
    safety_margin_m: float = 4.0
    penalty_per_m: float = 10.0
    collision_penalty: float = 1e6
    shortcut: bool = True
    shortcut_clearance_m: float = 2.0
    shortcut_horizon_m: float = 400.0
    free_space_closed_form: bool | None = None
    compiled: bool | None = None
    escape_window: int = 10
    escape_reach_m: float = 24.0
    escape_max_reach_m: float = 192.0
    escape_iter: int = 16
    tabu_radius_m: float = 6.0
    tabu_max_radius_m: float = 24.0
    max_escapes: int = 100
    termination: Termination = field(default_factory=default_termination)

    def __post_init__(self) -> None:
        for name in ("k_att", "sigma", "influence_m", "max_step_m", "reach_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        for name in ("k_rep", "safety_margin_m", "penalty_per_m", "collision_penalty",
                     "shortcut_clearance_m", "pso_w", "pso_c1", "pso_c2"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError("alpha must be in [0, 1]")
        if self.pop_size < 2 or self.pso_iter < 0:
            raise ValueError("pop_size must be >= 2 and pso_iter >= 0")
        for name in ("shortcut_horizon_m", "escape_reach_m", "tabu_radius_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.tabu_max_radius_m < self.tabu_radius_m:
            raise ValueError("tabu_max_radius_m must be >= tabu_radius_m")
        if self.escape_max_reach_m < self.escape_reach_m:
            raise ValueError("escape_max_reach_m must be >= escape_reach_m")
        if self.escape_window < 2 or self.escape_iter < 0 or self.max_escapes < 0:
            raise ValueError("escape_window must be >= 2, escape_iter and max_escapes >= 0")


def gaussian_repulsion(rho: FloatArray, away: FloatArray, active: NDArray[np.bool_], *,
                       k_rep: float, zeta: float, sigma: float) -> FloatArray:
    """Paper's Gaussian repulsion summed over obstacles.

    rho (..., n) surface distances, away (..., n, 3) unit vectors from the obstacle to
    the point, active (..., n) mask of obstacles that act (e.g. ``z <= h``).
    """
    rho_c = np.maximum(rho, 1e-3)  # inside or on the wall: the strongest push, finite
    mag = (k_rep * np.exp(-((rho_c - zeta) ** 2) / (2.0 * sigma**2))
           * (1.0 / rho_c - 1.0 / zeta) / rho_c**2)
    mag = np.where(active & (rho <= zeta), mag, 0.0)
    return np.sum(mag[..., None] * away, axis=-2)


def _scale3(v: FloatArray, limit: float) -> FloatArray:
    """``_bound_norm`` of one vector (3,), without the array machinery."""
    return v * min(1.0, limit / max(math.sqrt(float(v @ v)), 1e-12))


def _bound_rows(v: FloatArray, limit: float) -> FloatArray:
    """``_bound_norm`` of rows (m, 3) in five array operations (the swarm's inner loop):
    ``limit / max(limit, |v|)`` is ``min(1, limit / |v|)``, with no division by zero."""
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v * (limit / np.maximum(n, limit))[:, None]


_EMPTY, _EMPTY3, _NO_R12 = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 2, 0))


def _compiled(compiled: bool | None) -> ModuleType | None:
    """The compiled kernels (``planners.obstacle_planners._kernel``) if asked and numba imports."""
    if compiled is False:
        return None
    try:
        from planners.obstacle_planners import _kernel
    except ImportError:
        if compiled:
            raise ValueError("FPAPFParams(compiled=True) needs numba (pip install numba)") from None
        return None
    return _kernel


def _bound_norm(v: FloatArray, limit: float) -> FloatArray:
    """Scale vectors (..., 3) down to at most ``limit`` long."""
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    return v * np.minimum(1.0, limit / np.maximum(n, 1e-12))


class _Stepper:
    """One FPAPF step with its swarm; counts objective evaluations and escapes."""

    def __init__(self, field_: ObstacleField, p: FPAPFParams, rng: np.random.Generator):
        self.f, self.p, self.rng = field_, p, rng
        self.goal = field_.scenario.goal_array
        self.nfev = 0
        self.guarded = 0
        self.near = field_
        closed = p.free_space_closed_form
        if closed is None:  # prisms: a free step would not see them
            closed = (field_.index is not None and not field_.moving
                      and prisms.prism_set(field_.scenario) is None)
        self.closed_form = bool(closed)
        # cylinders further than this from q_t cannot act on one step: candidates stay
        # within reach_m, P_k vanishes beyond the margin, the repulsion beyond zeta
        self.near_radius = max(p.reach_m + p.safety_margin_m, p.influence_m)
        self.tabu: list[FloatArray] = []  # trapped positions (escape memory)
        self.tabu_r: list[float] = []  # their radii (a trap escaped again grows)
        self.escapes = 0
        self.free_steps = 0
        self.best = math.inf
        self.best_at = 0  # step of the last 1 m of progress
        self.escape_reach = p.escape_reach_m
        # large static cylinder fields: the step's queries on flat arrays of the nearby
        # cylinders (planners.obstacle_planners._near), the same answers at less overhead
        self.fast = (field_.index is not None and not field_.moving
                     and prisms.prism_set(field_.scenario) is None)
        self.table = cylinder_table(field_.index) if self.fast and field_.index is not None else None
        self.centres = None if self.table is None else self.table[:, 0] + 1j * self.table[:, 1]
        self.kernel = _compiled(p.compiled) if self.fast else None
        if self.kernel is not None and self.table is not None and field_.index is not None:
            self.table = np.ascontiguousarray(self.table, dtype=float)
            self.grid = self.kernel.cylinder_grid(self.table, self.near_radius + field_.index.r_max)
            # float64 always: a scenario with integer bounds would compile every kernel again
            self.lo, self.hi = np.asarray(field_.lo, dtype=float), np.asarray(field_.hi, dtype=float)
            self.prm = np.array([p.k_att, p.k_rep, p.influence_m, p.sigma, p.max_step_m, p.reach_m,
                                 p.safety_margin_m, p.penalty_per_m, p.collision_penalty, p.alpha, p.pso_w,
                                 p.pso_c1, p.pso_c2, self.near_radius])

    def penalty(self, x: FloatArray, q: FloatArray, t: float, near: ObstacleField | None = None) -> FloatArray:
        """sum_k P_k at candidates x (m, 3) and at the middle of the legs q -> x."""
        p, f = self.p, (self.near if near is None else near)
        pts = np.stack([x, 0.5 * (x + q)])  # (2, m, 3)
        dists = [f.cylinder_distance(pts)] if f.radii.size else []
        if f.moving:
            tt = t + np.linalg.norm(pts - q, axis=-1) / f.speed_mps
            dists.append(f.moving_distance(pts, tt))
        ps = prisms.prism_set(f.scenario)
        if ps is not None:  # prisms and zones within reach of the swarm (issue 22)
            near_ps = prisms.solids_near(ps, q, p.reach_m + p.safety_margin_m)
            dists.append(prisms.solid_distances(ps, pts, near_ps))
        pen = np.zeros(len(x))
        if dists:
            d = np.concatenate(dists, axis=-1)  # (2, m, n_obs)
            per = p.penalty_per_m * np.maximum(p.safety_margin_m - d, 0.0)
            per = per + np.where(d <= 0.0, p.collision_penalty, 0.0)
            pen = per.sum(axis=(0, 2))
        if self.tabu:  # escape memory: a trapped position is penalised like a margin
            tabu = np.asarray(self.tabu)
            dt = np.sqrt(np.sum((pts[..., None, :2] - tabu[:, :2]) ** 2, axis=-1))  # (2, m, n_tabu)
            pen = pen + p.penalty_per_m * np.maximum(np.asarray(self.tabu_r) - dt, 0.0).sum(axis=(0, 2))
        return pen

    def fitness(self, x: FloatArray, q: FloatArray, t: float) -> FloatArray:
        """Paper: f(x) = ||x - q_goal|| + sum_k P_k(x), for the whole swarm at once."""
        self.nfev += len(x)
        d = x - self.goal
        return np.sqrt(np.einsum("ij,ij->i", d, d)) + self.penalty(x, q, t)

    def project(self, x: FloatArray, q: FloatArray, reach: float | None = None) -> FloatArray:
        """Keep candidates within ``reach`` (default ``reach_m``) of q_t and inside the bounds."""
        return self.f.clip(q + _bound_norm(x - q, self.p.reach_m if reach is None else reach))

    def apf_point(self, q: FloatArray, t: float) -> FloatArray:
        """q_apf = q_t + F_att + F_rep (bounded step)."""
        p, f = self.p, self.near
        force = p.k_att * (self.goal - q)
        kw = dict(k_rep=p.k_rep, zeta=p.influence_m, sigma=p.sigma)
        if f.radii.size:
            rho, away, below = f.cylinder_horizontal(q)
            force = force + gaussian_repulsion(rho, away, below, **kw)
        if f.moving:
            rho_m, away_m = f.moving_vectors(q, t)
            force = force + gaussian_repulsion(rho_m, away_m, np.ones_like(rho_m, bool), **kw)
        ps = prisms.prism_set(f.scenario)
        if ps is not None:  # footprints repel like cylinder walls, within their band
            near_ps = prisms.solids_near(ps, q, p.reach_m + p.safety_margin_m)
            rho_p, away_p, band = prisms.horizontal_vectors(ps, q, near_ps)
            force = force + gaussian_repulsion(rho_p, away_p, band, **kw)
        return f.clip(q + _bound_norm(force, p.max_step_m))

    def pso(self, center: FloatArray, q: FloatArray, t: float) -> FloatArray:
        """Small PSO around q_apf: x_0 ~ N(q_apf, sigma^2 I); returns g_best."""
        p, rng = self.p, self.rng
        x = self.project(center + p.sigma * rng.standard_normal((p.pop_size, 3)), q)
        x[0] = center  # q_apf itself is a candidate: the swarm can only improve on it
        return self._swarm(x, q, p.pso_iter, lambda y: self.fitness(y, q, t), p.reach_m)

    def _swarm(self, x: FloatArray, q: FloatArray, iters: int, fit: Callable[[FloatArray], FloatArray],
               reach: float) -> FloatArray:
        """The paper's PSO row from the swarm x, candidates kept within ``reach`` of q."""
        p, rng = self.p, self.rng
        v = np.zeros_like(x)
        fx = fit(x)
        pbest, pbest_f = x.copy(), fx.copy()
        g = int(np.argmin(pbest_f))
        vmax = p.sigma * reach / p.reach_m
        for _ in range(iters):
            r1, r2 = rng.random((2, p.pop_size, 1))
            # v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x);  x <- x + v
            v = p.pso_w * v + p.pso_c1 * r1 * (pbest - x) + p.pso_c2 * r2 * (pbest[g] - x)
            v = _bound_norm(v, vmax)
            x = self.project(x + v, q, reach)
            fx = fit(x)
            better = fx < pbest_f
            pbest[better], pbest_f[better] = x[better], fx[better]
            g = int(np.argmin(pbest_f))
        return pbest[g]

    def __call__(self, q: FloatArray, t: float, k: int) -> FloatArray:
        d_goal = math.sqrt(float((self.goal - q) @ (self.goal - q)))
        if d_goal < self.best - 1.0:
            self.best, self.best_at = d_goal, k
            self.escape_reach = self.p.escape_reach_m
        elif k - self.best_at >= self.p.escape_window and self.escapes < self.p.max_escapes:
            return self.escape(q, t, k)
        if self.fast:
            return self.fast_step(q)
        self.near = self.f.near(q, self.near_radius)
        if self.closed_form and not self.near.radii.size and not self.tabu_near(q):
            return self.free_step(q)
        q_apf = self.apf_point(q, t)
        g_best = self.known_optimum(q, t) if self.closed_form else None
        if g_best is None:
            g_best = self.pso(q_apf, q, t)
        q_next = self.p.alpha * q_apf + (1.0 - self.p.alpha) * g_best
        return self.guard(q, t, q_next, g_best)

    # -- large static cylinder fields: the same step on the nearby cylinders' arrays ---------
    def fast_step(self, q: FloatArray) -> FloatArray:
        """``__call__``'s step with the queries of ``planners.obstacle_planners._near``.

        Two certificates skip exact tests whose answer they imply: a candidate and its
        leg's middle at least ``safety_margin_m`` from every wall horizontally carry no
        penalty (the 3-D distance is at least the horizontal one), and a leg whose middle
        is more than half its length from every wall horizontally meets no cylinder."""
        p, f = self.p, self.f
        if self.kernel is not None:
            return self.compiled_step(q)
        assert f.index is not None and self.table is not None and self.centres is not None
        near = near_cylinders(f.index, self.table, self.centres, q, self.near_radius)
        if self.closed_form and not near.size and not self.tabu_near(q):
            return self.free_step(q)
        force = p.k_att * (self.goal - q)
        if near.size:
            force = force + near.repulsion(q, k_rep=p.k_rep, zeta=p.influence_m, sigma=p.sigma)
        q_apf = f.clip(q + _scale3(force, p.max_step_m))
        g_best = None
        if self.closed_form:
            x = q + _scale3(self.goal - q, p.reach_m)
            if np.array_equal(f.clip(x), x):  # else the bounds cut the ball
                self.nfev += 1
                if not self.tabu and (not near.size or near.wall_distance(
                        np.stack([x, 0.5 * (x + q)])).min() >= p.safety_margin_m):
                    g_best = x
                elif float(self.fast_penalty(x[None], q, near)[0]) == 0.0:
                    g_best = x
        if g_best is None:
            g_best = self.fast_pso(q_apf, q, near)
        q_next = p.alpha * q_apf + (1.0 - p.alpha) * g_best
        d = q_next - q
        if not near.size or near.wall_distance((q + 0.5 * d)[None]).min() > 0.5 * math.sqrt(float(d @ d)):
            return q_next
        cands = np.stack([q_next, g_best, q + 0.5 * (g_best - q), q + 0.25 * (g_best - q)])
        i = near.first_clear(q, cands)
        self.guarded += i != 0
        return q if i < 0 else cands[i]

    def compiled_step(self, q: FloatArray) -> FloatArray:
        """``fast_step`` as one compiled call (``_kernel.fast_step``); called again with the
        swarm's random numbers when it needs them, drawn as ``fast_pso`` draws them."""
        p, kn = self.p, self.kernel
        assert kn is not None
        tabu = np.asarray(self.tabu, dtype=float) if self.tabu else _EMPTY3
        tabu_r = np.asarray(self.tabu_r, dtype=float) if self.tabu else _EMPTY
        out, counts = np.empty(3), np.zeros(3, np.int64)
        args = (q, self.goal, self.lo, self.hi, self.prm, self.closed_form, *self.grid, self.table, tabu, tabu_r)
        code = kn.fast_step(*args, _EMPTY3, _NO_R12, out, counts)
        if code == 1:
            normals = self.rng.standard_normal((p.pop_size, 3))
            r12 = self.rng.random((p.pso_iter, 2, p.pop_size))  # fast_pso's (iters, 2, pop, 1) stream
            code = kn.fast_step(*args, normals, r12, out, counts)
        self.guarded += int(counts[0])
        self.nfev += int(counts[1])
        self.free_steps += int(counts[2])
        return out

    def legs_clear(self, a: FloatArray, b: FloatArray, floor_m: float) -> NDArray[np.bool_]:
        """``ObstacleField.legs_clear(a, b, floor_m=floor_m)`` of static legs a -> b (m, 3),
        on the grid (``_kernel.legs_clear``) with the kernel; a (3,) is a fan from one point."""
        if self.kernel is None:
            return self.f.legs_clear(a, b, floor_m=floor_m)
        b = np.ascontiguousarray(b, dtype=float)
        a = np.repeat(a[None], len(b), axis=0) if a.ndim == 1 else np.ascontiguousarray(a, dtype=float)
        out = np.empty(len(b), dtype=bool)
        self.kernel.legs_clear(*self.grid, self.table, a, b, float(floor_m), out)
        return out

    def fan_test(self) -> Callable[[FloatArray, FloatArray, float], NDArray[np.bool_]] | None:
        """The shortcut's fan test on the grid (``_kernel.legs_clear``), with the kernel."""
        return None if self.kernel is None else self.legs_clear

    def fast_penalty(self, x: FloatArray, q: FloatArray, near: NearCylinders) -> FloatArray:
        p = self.p
        tabu = np.asarray(self.tabu) if self.tabu else None
        return near.penalty(x, q, margin_m=p.safety_margin_m, per_m=p.penalty_per_m,
                            collision=p.collision_penalty, tabu=tabu, tabu_m=np.asarray(self.tabu_r))

    def fast_pso(self, center: FloatArray, q: FloatArray, near: NearCylinders) -> FloatArray:
        """``pso`` on the nearby cylinders: the same swarm, the same random numbers (drawn
        for every iteration at once), the paper's update, in coordinates relative to q_t
        (``y = x - q_t``: the ball projection needs no shift, and the penalty's constants
        are computed once per step, ``NearCylinders.relative_penalty``)."""
        p, rng, f = self.p, self.rng, self.f
        pop, reach = p.pop_size, p.reach_m
        lo, hi, g_rel = f.lo - q, f.hi - q, self.goal - q
        y = np.minimum(np.maximum(_bound_rows(center - q + p.sigma * rng.standard_normal((pop, 3)), reach),
                                  lo), hi)
        y[0] = center - q
        r12 = rng.random((p.pso_iter, 2, pop, 1))
        pen = near.relative_penalty(q, pop, margin_m=p.safety_margin_m, per_m=p.penalty_per_m,
                                    collision=p.collision_penalty, tabu=np.asarray(self.tabu) if self.tabu else None,
                                    tabu_m=np.asarray(self.tabu_r), z_lo=float(f.lo[2]))

        def fit(y: FloatArray) -> FloatArray:
            d = y - g_rel
            return np.sqrt(np.einsum("ij,ij->i", d, d)) + pen(y)

        v = np.zeros_like(y)
        pbest, pbest_f = y, fit(y)
        g = int(pbest_f.argmin())
        w, vmax = p.pso_w, p.sigma
        c1r1, c2r2 = p.pso_c1 * r12[:, 0], p.pso_c2 * r12[:, 1]
        for i in range(p.pso_iter):
            # v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x);  x <- x + v
            v = _bound_rows(w * v + c1r1[i] * (pbest - y) + c2r2[i] * (pbest[g] - y), vmax)
            y = np.minimum(np.maximum(_bound_rows(y + v, reach), lo), hi)
            fy = fit(y)
            better = fy < pbest_f
            pbest = np.where(better[:, None], y, pbest)
            pbest_f = np.minimum(fy, pbest_f)  # = where(better, fy, pbest_f): no NaN here
            g = int(pbest_f.argmin())
        self.nfev += pop * (p.pso_iter + 1)
        return q + pbest[g]

    def known_optimum(self, q: FloatArray, t: float) -> FloatArray | None:
        """The swarm's optimum when it is known: the reach ball's point nearest the goal,
        if no penalty applies there (nor at the middle of its leg). Every candidate's
        fitness is at least its distance to the goal, which that point minimises."""
        x = q + _bound_norm(self.goal - q, self.p.reach_m)
        if not np.array_equal(self.f.clip(x), x):
            return None  # the bounds cut the ball: the minimiser may be elsewhere
        self.nfev += 1
        return x if float(self.penalty(x[None], q, t)[0]) == 0.0 else None

    def tabu_near(self, q: FloatArray) -> bool:
        """Whether a tabu column can act on the step at q (within reach plus its radius)."""
        if not self.tabu:
            return False
        d = np.linalg.norm(np.asarray(self.tabu)[:, :2] - q[:2], axis=-1)
        return bool((d < self.p.reach_m + np.asarray(self.tabu_r)).any())

    def free_step(self, q: FloatArray) -> FloatArray:
        """The fused step when nothing is within reach: q_apf (attraction only) and the
        swarm's known optimum, the point of the reach ball nearest the goal; repeated
        along the line to the goal while the next steps would be free steps too."""
        p = self.p
        q_apf = self.f.clip(q + _bound_norm(p.k_att * (self.goal - q), p.max_step_m))
        g_best = self.f.clip(q + _bound_norm(self.goal - q, p.reach_m))
        step = p.alpha * q_apf + (1.0 - p.alpha) * g_best - q
        index = self.f.index
        d_goal = float(np.linalg.norm(self.goal - q))
        s_len = float(np.linalg.norm(step))
        # far from the goal both terms have their bounded length, so every free step on
        # the line is this step; it stays free while no wall is within near_radius
        if index is None or s_len == 0 or d_goal * p.k_att < p.max_step_m or d_goal < p.reach_m:
            return q + step
        far = d_goal - max(p.max_step_m / p.k_att, p.reach_m)  # keep the bounded lengths
        if self.tabu:
            tabu_d = np.linalg.norm(np.asarray(self.tabu)[:, :2] - q[:2], axis=-1) - np.asarray(self.tabu_r)
            far = min(far, float(tabu_d.min()) - p.reach_m)
        # the steps whose points have no wall within near_radius: one ray cast (compiled
        # steps take theirs in the kernel, ``_kernel._free_step``)
        extra = free_run_steps(index, q, step, self.near_radius, int(max(0.0, far) // s_len))
        self.free_steps += 1 + extra
        return q + (1 + extra) * step

    def escape(self, q: FloatArray, t: float, k: int) -> FloatArray:
        """Leave a local minimum: an escape swarm over a ball of ``escape_reach`` around q_t
        for the fitness plus the tabu columns, legs q_t -> x required clear."""
        p, rng = self.p, self.rng
        self.escapes += 1
        self.best_at = k  # give the escape a window to make progress
        # a trap escaped again (q inside its column: the swarm came back) grows, so that it
        # fills the pocket it sits in rather than a reach-sized dent at its bottom
        again = [i for i, z in enumerate(self.tabu) if math.dist(q[:2], z[:2]) < self.tabu_r[i]]
        if again:
            self.tabu_r[again[-1]] = min(2 * self.tabu_r[again[-1]], p.tabu_max_radius_m)
        else:
            self.tabu.append(q.copy())
            self.tabu_r.append(p.tabu_radius_m)
        reach = self.escape_reach
        self.escape_reach = min(2 * reach, p.escape_max_reach_m)
        floor = p.shortcut_clearance_m
        u = rng.standard_normal((p.pop_size, 3))
        u *= (reach * rng.random((p.pop_size, 1)) ** (1 / 3)) / np.linalg.norm(u, axis=-1, keepdims=True)
        x = self.project(q + u, q, reach)
        if self.kernel is not None:  # the same swarm compiled, on the same draws
            r12 = rng.random((p.escape_iter, 2, p.pop_size))  # _swarm's one (2, pop, 1) per iteration
            out, counts = np.empty(3), np.zeros(2, np.int64)
            self.kernel.escape_step(q, self.goal, self.lo, self.hi, *self.grid, self.table,
                                    np.asarray(self.tabu, dtype=float), np.asarray(self.tabu_r, dtype=float),
                                    np.ascontiguousarray(x, dtype=float), r12, self.prm, float(reach),
                                    float(floor), out, counts)
            self.guarded += int(counts[0])
            self.nfev += int(counts[1])
            return out
        near = self.f.near(q, reach + p.safety_margin_m + floor)

        def fit(y: FloatArray) -> FloatArray:
            self.nfev += len(y)
            ty = t + np.linalg.norm(y - q, axis=-1) / self.f.speed_mps
            clear = near.legs_clear(q, y, t, ty, floor_m=floor)
            return (np.linalg.norm(y - self.goal, axis=-1) + self.penalty(y, q, t, near)
                    + np.where(clear, 0.0, p.collision_penalty))

        g_best = self._swarm(x, q, p.escape_iter, fit, reach)
        self.near = near
        return self.guard(q, t, g_best, g_best)

    def guard(self, q: FloatArray, t: float, q_next: FloatArray, g_best: FloatArray) -> FloatArray:
        """Return q_next if its leg is clear, else g_best, else a shorter step towards it."""
        f = self.near
        for cand in (q_next, g_best, q + 0.5 * (g_best - q), q + 0.25 * (g_best - q)):
            tc = t + float(np.linalg.norm(cand - q)) / f.speed_mps
            if f.legs_clear(q, cand, t, tc):
                if cand is not q_next:
                    self.guarded += 1
                return cand
        self.guarded += 1
        return q  # no clear move: the stall test will report it


@register_planner("fpapf", kinds=("obstacles",), progress="step")
def plan_fpapf(scenario: Scenario, *, params: FPAPFParams | None = None,
               rng: np.random.Generator, callback: Callable[..., Any] | None = None,
               name: str = "fpapf") -> PlanResult:
    """Plan with FPAPF (paper). ``callback(step, q)`` after every step; ``True`` stops."""
    t0 = time.perf_counter()
    p = params or FPAPFParams()
    if not isinstance(p, FPAPFParams):
        raise TypeError(f"params must be FPAPFParams, got {type(p).__name__}")
    fld = ObstacleField.from_scenario(scenario)
    stepper = _Stepper(fld, p, rng)
    run = rollout(fld, stepper, p.termination, callback=callback, guard=False)  # it guards itself
    raw = run.path
    path = raw
    if p.shortcut and not run.reason:
        floor = p.shortcut_clearance_m
        # exact and cheap: legs clear of the cylinders grown by the floor keep it (the
        # sampled clearance is needed only on the legs that do not: sampling all of them
        # at the longest leg's count cost seconds on 8 km routes with long free legs)
        if fld.moving:
            floor = min(floor, path_clearance(fld, raw))
        else:
            low = ~stepper.legs_clear(raw[:-1], raw[1:], floor)
            if low.any():
                floor = min(floor, float(fld.leg_clearance(raw[:-1][low], raw[1:][low]).min()))
        path = shortcut(fld, raw, floor, horizon_m=p.shortcut_horizon_m, fan_test=stepper.fan_test())
    raw_len = float(np.linalg.norm(np.diff(raw, axis=0), axis=1).sum())
    extra = {"raw_length": raw_len, "raw_waypoints": len(raw), "steps": run.steps,
             "guarded_steps": stepper.guarded, "escapes": stepper.escapes,
             "free_steps": stepper.free_steps}
    return finish(scenario, name, path, run.reason, t0=t0, nfev=stepper.nfev, nit=run.steps,
                  history=run.history, extra=extra)


@register_planner("fpapf-raw", kinds=("obstacles",), progress="step")
def plan_fpapf_raw(scenario: Scenario, *, params: FPAPFParams | None = None,
                   rng: np.random.Generator, callback: Callable[..., Any] | None = None) -> PlanResult:
    """FPAPF's step path as the paper's method leaves it: no shortcutting."""
    p = replace(params or FPAPFParams(), shortcut=False)
    return plan_fpapf(scenario, params=p, rng=rng, callback=callback, name="fpapf-raw")
