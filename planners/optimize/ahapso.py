"""AHAPSO: adaptive hybrid artificial-bee particle swarm optimization (the paper's method).

One iteration ``t`` of ``T``:

1. adaptive inertia ``w(t) = w1 exp(-t / T)``;
2. PSO velocity update; with probability ``p_m`` per particle the velocity is replaced by
   ``v_mut = rand (v_max - v_min) + v_min`` (``v_min = -v_max``); move, evaluate;
3. employed-bee step ``x_ij + phi_ij (x_ij - x_kj)``, ``phi ~ U[-1, 1]``, ``k != i`` random,
   on all dimensions (paper as written) or on one random ``j`` (classic ABC), greedy
   acceptance; evaluate (``pop`` more evaluations);
4. after ``chaos_start T`` iterations the logistic chaotic perturbation
   ``c_v = mu r (1 - r)``, ``p_n = p_s + c_v (b_max - b_min)`` of every particle,
   greedy acceptance (``pop`` more evaluations).

Where the paper is silent the choice is a parameter (see :class:`AHAPSOParams`).
Evaluations per iteration: ``2 pop`` before ``chaos_start T``, ``3 pop`` after; so 1000
iterations of AHAPSO cost about 2.25x the evaluations of 1000 PSO iterations.

Tuning study (``docs/optimizer-study.md``; equal evaluations, 10,000 D, reduced to 2 runs):
on the odd CEC2017 functions at D = 10 the bee step on one dimension ranked first of the
six bee x chaos variants and the paper's form last (Friedman 2.67 vs 4.77, p = 0.008);
that choice is registered as ``ahapso-tuned`` (:class:`AHAPSOTunedParams`). On the even
functions it tied the paper's form (Friedman 1.93 each among AHAPSO/PSO), and on the
terrain maps neither differs significantly: the gain did not carry over. The paper's
form is ``ahapso`` with the defaults of :class:`AHAPSOParams`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from planners.optimize._core import Arr, Method, Objective, box, evolve
from planners.optimize._swarm import Boundary, Swarm, check_pso, init_swarm, move, velocity


@dataclass(frozen=True, kw_only=True)
class AHAPSOParams:
    """Parameters of AHAPSO.

    w1
        Initial inertia of ``w(t) = w1 exp(-t/T)``: 0.9 (paper's table).
    inertia
        ``"exp"``: ``w(t) = w1 exp(-t/T)`` (the paper, 0.9 -> 0.33); ``"linear"``:
        ``w(t) = w1 - (w1 - w2) t/T`` (Shi and Eberhart 1998, 0.9 -> 0.4).
    w2
        Final inertia of the ``"linear"`` schedule: 0.4 (Shi and Eberhart 1998).
    c1, c2
        1.5 each (paper's table).
    p_m
        Velocity mutation probability per particle and iteration: 0.1 (paper's table).
    mu
        Logistic map control parameter: 4 (paper's table).
    v_max_frac
        Velocity clamp, fraction of the bound width: 0.2 (not in the paper).
    boundary
        ``"clip"`` or ``"absorb"`` (see :class:`planners.optimize.pso.PSOParams`).
    bee_dims
        ``"all"``: phi on every dimension (the paper's formula); ``"one"``: one random
        dimension per particle (classic ABC, Karaboga 2005).
    bee_greedy
        Keep a bee candidate only if it is better (classic ABC); ``False`` always moves.
    bee_target
        ``"position"``: the bee step works on current positions (the paper's ``x``);
        ``"pbest"``: on personal bests.
    chaos
        ``"paper"``: ``c_v = mu r (1 - r) >= 0`` as written (pushes every coordinate
        upwards); ``"symmetric"``: ``c_v - mu/8``, centred on zero with the same spread;
        ``"off"``: no chaotic phase.
    chaos_start
        Fraction of the iterations after which the chaotic phase runs: 0.75 (paper).
    chaos_radius
        Scale of the perturbation relative to ``b_max - b_min``: 1.0 (paper).
    chaos_greedy
        Keep a perturbed position only if it is better (the paper does not say).
    """

    w1: float = 0.9
    inertia: Literal["exp", "linear"] = "exp"
    w2: float = 0.4
    c1: float = 1.5
    c2: float = 1.5
    p_m: float = 0.1
    mu: float = 4.0
    v_max_frac: float = 0.2
    boundary: Boundary = "clip"
    bee_dims: Literal["all", "one"] = "all"
    bee_greedy: bool = True
    bee_target: Literal["position", "pbest"] = "position"
    chaos: Literal["paper", "symmetric", "off"] = "paper"
    chaos_start: float = 0.75
    chaos_radius: float = 1.0
    chaos_greedy: bool = True

    def __post_init__(self) -> None:
        check_pso(self.w1, self.c1, self.c2, self.v_max_frac, self.boundary)
        if not 0 <= self.p_m <= 1:
            raise ValueError("p_m must be in [0, 1]")
        if not 0 < self.mu <= 4:
            raise ValueError("mu must be in (0, 4] (logistic map)")
        if self.bee_dims not in ("all", "one") or self.bee_target not in ("position", "pbest"):
            raise ValueError("bee_dims must be 'all'|'one', bee_target 'position'|'pbest'")
        if self.inertia not in ("exp", "linear") or not np.isfinite(self.w2):
            raise ValueError("inertia must be 'exp' or 'linear', w2 finite")
        if self.chaos not in ("paper", "symmetric", "off"):
            raise ValueError("chaos must be 'paper', 'symmetric' or 'off'")
        if not 0 <= self.chaos_start <= 1 or self.chaos_radius <= 0:
            raise ValueError("chaos_start must be in [0, 1], chaos_radius > 0")


@dataclass(frozen=True, eq=False)
class AHAPSOState(Swarm):
    bee_accepted: int = 0
    chaos_candidates: int = 0
    chaos_improved_pbest: int = 0
    chaos_improved_gbest: int = 0

    def info(self) -> dict[str, float]:
        return {"bee_accepted": self.bee_accepted, "chaos_candidates": self.chaos_candidates,
                "chaos_improved_pbest": self.chaos_improved_pbest,
                "chaos_improved_gbest": self.chaos_improved_gbest}


def init(obj: Objective, lb: Arr, ub: Arr, n: int, rng: np.random.Generator,
         p: AHAPSOParams) -> AHAPSOState:
    s = init_swarm(obj, lb, ub, n, rng, p.v_max_frac)
    return AHAPSOState(**vars(s))


def step(s: AHAPSOState, obj: Objective, t: int, T: int, rng: np.random.Generator,
         p: AHAPSOParams, lb: Arr, ub: Arr) -> AHAPSOState:
    w = inertia(p, t, T)
    v = mutate_velocity(velocity(s, w, p.c1, p.c2, rng), s.vmax, p.p_m, rng)
    s = move(s, v, obj, lb, ub, p.boundary)
    s = bee_step(s, obj, lb, ub, rng, p)
    if p.chaos != "off" and t > p.chaos_start * T:
        s = chaos_step(s, obj, lb, ub, rng, p)
    return s


def inertia(p: AHAPSOParams, t: int, T: int) -> float:
    """w(t) = w1 exp(-t/T) (paper) or w1 - (w1 - w2) t/T (linear)."""
    if p.inertia == "linear":
        return p.w1 - (p.w1 - p.w2) * t / T
    return float(p.w1 * np.exp(-t / T))


def mutate_velocity(v: Arr, vmax: Arr, p_m: float, rng: np.random.Generator) -> Arr:
    """With probability p_m a particle's velocity becomes v_mut = rand (v_max - v_min) + v_min."""
    hit = np.less(rng.random(v.shape[0]), p_m)
    v_mut = rng.random(v.shape) * (2.0 * vmax) - vmax
    return np.where(hit[:, None], v_mut, v)


def bee_step(s: AHAPSOState, obj: Objective, lb: Arr, ub: Arr, rng: np.random.Generator,
             p: AHAPSOParams) -> AHAPSOState:
    """Employed bees: x_ij^new = x_ij + phi_ij (x_ij - x_kj), phi ~ U[-1, 1], k != i."""
    src, src_f = (s.x, s.f) if p.bee_target == "position" else (s.pbest, s.pbest_f)
    n, d = src.shape
    k: NDArray[np.int64] = (np.arange(n) + rng.integers(1, n, size=n)) % n    # a random partner k != i
    phi = 2.0 * rng.random((n, d)) - 1.0                 # U[-1, 1)
    if p.bee_dims == "one":                                # classic ABC: one dimension j
        phi = np.where(np.arange(d) == np.asarray(rng.integers(0, d, size=n))[:, None], phi, 0.0)
    cand = box(src + phi * (src - src[k]), lb, ub)
    cand_f = obj(cand)
    take: NDArray[np.bool_] = cand_f < src_f if p.bee_greedy else np.ones(n, dtype=bool)
    new = np.where(take[:, None], cand, src)
    new_f = np.where(take, cand_f, src_f)
    if p.bee_target == "position":
        s = evolve(s, x=new, f=new_f)
        better = s.f < s.pbest_f
        s = evolve(s, pbest=np.where(better[:, None], s.x, s.pbest),
                    pbest_f=np.where(better, s.f, s.pbest_f))
    else:
        s = evolve(s, pbest=new, pbest_f=new_f)
    return evolve(s, bee_accepted=s.bee_accepted + int(np.count_nonzero(take & (cand_f < src_f))))


def chaos_step(s: AHAPSOState, obj: Objective, lb: Arr, ub: Arr, rng: np.random.Generator,
               p: AHAPSOParams) -> AHAPSOState:
    """Logistic perturbation: c_v = mu r (1 - r); p_n = p_s + c_v (b_max - b_min)."""
    r = rng.random(s.x.shape)
    c_v = p.mu * r * (1.0 - r)
    if p.chaos == "symmetric":
        c_v = c_v - p.mu / 8.0
    cand = box(s.x + p.chaos_radius * c_v * (ub - lb), lb, ub)
    cand_f = obj(cand)
    gbest_before = float(np.min(s.pbest_f))
    take: NDArray[np.bool_] = cand_f < s.f if p.chaos_greedy else np.ones(s.f.shape, dtype=bool)
    x = np.where(take[:, None], cand, s.x)
    f = np.where(take, cand_f, s.f)
    better = f < s.pbest_f
    chaos_better = better & take
    s = evolve(s, x=x, f=f, pbest=np.where(better[:, None], x, s.pbest),
                pbest_f=np.where(better, f, s.pbest_f))
    return evolve(s, chaos_candidates=s.chaos_candidates + cand.shape[0],
                   chaos_improved_pbest=s.chaos_improved_pbest + int(np.count_nonzero(chaos_better)),
                   chaos_improved_gbest=s.chaos_improved_gbest + int(np.min(cand_f) < gbest_before))


def _evals(n: int, p: AHAPSOParams, t: int, T: int) -> float:
    return float(n * (3 if p.chaos != "off" and t > p.chaos_start * T else 2))


@dataclass(frozen=True, kw_only=True)
class AHAPSOTunedParams(AHAPSOParams):
    """AHAPSO as the tuning study selected it (``docs/optimizer-study.md``): the paper's
    parameters except

    bee_dims
        ``"one"``: the employed-bee step on one random dimension (classic ABC,
        Karaboga 2005) instead of all of them.

    Selected by Friedman mean rank over the odd-numbered CEC2017 functions at D = 10,
    10,000 D evaluations, pop 30, 2 runs (a reduced protocol): among bee step one/all x
    chaos paper/symmetric/off it ranked first (2.67; one + chaos off 3.00, the paper's
    form last, 4.77, Friedman p = 0.008). A second stage on top of it changed nothing:
    ``p_m`` 0 (rank 3.33) or 0.3 (4.07), ``inertia="linear"`` (2.67) and pop 50 (2.47)
    did not beat the paper's ``p_m`` 0.1, exponential inertia and pop 30 (2.47; ties go
    to the paper's value), so those stay as the paper has them.

    Out of sample it is **not** better than the paper's form: on the even-numbered
    functions (same protocol) both rank 1.93 among AHAPSO/PSO (PSO 2.14), and on map1,
    map2 and spso (15,050 evaluations, 5 runs) the differences are not significant
    (rank-sum p 0.75, 0.75, 0.47). It is kept by name so the study can be repeated.
    Every other field is as in :class:`AHAPSOParams` (the paper's): w1, inertia, w2, c1,
    c2, p_m, mu, v_max_frac, boundary, chaos, bee_greedy, bee_target, chaos_start,
    chaos_radius, chaos_greedy.
    """

    bee_dims: Literal["all", "one"] = "one"


METHOD = Method("ahapso", AHAPSOParams, init, step, _evals)
TUNED = Method("ahapso-tuned", AHAPSOTunedParams, init, step, _evals)
