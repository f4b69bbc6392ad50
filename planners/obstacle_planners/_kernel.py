"""FPAPF's swarm in large static cylinder fields as one compiled loop (numba).

Why a hand-written compiled kernel: performance, nothing else. The swarm of one FPAPF
step is 9 rounds (the initial cloud and ``pso_iter`` = 8 updates) over 40 candidates,
each round ~35 numpy operations on arrays of 40-80 elements with one to three cylinders
in range: a few hundred floating-point operations per array call, against numpy's
per-call overhead of 1-2.5 us on a loaded machine. About half of a 1,000-cylinder plan
was that overhead, and no batching can remove it: each round starts where the last one
left the swarm, each step where the last one ended. Here the same arithmetic is one loop
over candidates and cylinders, a few microseconds a step.

What stays outside: the random numbers. The caller draws them with the plan's
``numpy.random.Generator`` exactly as the numpy path does (the initial cloud's standard
normals, then every update's ``r1, r2`` at once), so the compiled and the numpy swarm see
the same stream and give the same candidates, to the rounding of a sum's order
(``tests/planners/test_kernel.py``: the same steps, evaluations and path).

What numba costs: a compile on the first call in a process (about 2-5 s; ``cache=True``
keeps the machine code in ``__pycache__`` so later processes load it in well under a
second), and the import of numba itself (a few tenths of a second, done only when a
large static field is planned). Without numba the numpy path runs
(``FPAPFParams.compiled``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit  # type: ignore[import-untyped]
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@njit(cache=True)
def _penalty(px: float, py: float, pz: float, czr: FloatArray, czi: FloatArray, r: FloatArray,
             h_rel: FloatArray, qz: float, margin: float, per_m: float,
             inside: float) -> float:  # pragma: no cover - compiled
    """``sum_k P_k`` of one point relative to q_t (``NearCylinders.relative_penalty``; the
    3-D distance wherever the point is above a top or below the ground, which is that
    method's per-batch choice point by point: ``sqrt(d * d) == d`` in IEEE arithmetic)."""
    s = 0.0
    for k in range(r.size):
        d = math.hypot(px - czr[k], py - czi[k]) - r[k]
        dz = max(pz - h_rel[k], 0.0) + max(-qz - pz, 0.0)
        if dz > 0.0:  # above the top (or below the ground): the 3-D distance
            dd = max(d, 0.0)
            d = math.sqrt(dd * dd + dz * dz)
        s += inside if d <= 0.0 else per_m * max(margin - d, 0.0)
    return s


@njit(cache=True)
def _fitness(y: FloatArray, out: FloatArray, g_rel: FloatArray, czr: FloatArray, czi: FloatArray,
             r: FloatArray, h_rel: FloatArray, qz: float, tzr: FloatArray, tzi: FloatArray,
             tabu_r: FloatArray, margin: float, per_m: float, inside: float) -> None:  # pragma: no cover
    """The paper's ``f(x) = ||x - q_goal|| + sum_k P_k`` at candidates y (m, 3) relative to
    q_t, the penalty at each candidate and at the middle of its leg; into ``out`` (m,)."""
    for i in range(y.shape[0]):
        a, b, c = y[i, 0], y[i, 1], y[i, 2]
        s = _penalty(a, b, c, czr, czi, r, h_rel, qz, margin, per_m, inside)
        s += _penalty(0.5 * a, 0.5 * b, 0.5 * c, czr, czi, r, h_rel, qz, margin, per_m, inside)
        if tzr.size:
            t = 0.0
            for j in range(tzr.size):
                t += max(tabu_r[j] - math.hypot(a - tzr[j], b - tzi[j]), 0.0)
                t += max(tabu_r[j] - math.hypot(0.5 * a - tzr[j], 0.5 * b - tzi[j]), 0.0)
            s = s + per_m * t
        da, db, dc = a - g_rel[0], b - g_rel[1], c - g_rel[2]
        out[i] = math.sqrt(da * da + db * db + dc * dc) + s


@njit(cache=True)
def _bound_row(v: FloatArray, i: int, limit: float) -> None:  # pragma: no cover - compiled
    """Row i of v scaled to at most ``limit`` long (``fpapf._bound_rows``'s formula)."""
    n = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    s = limit / max(n, limit)
    for j in range(3):
        v[i, j] = v[i, j] * s


@njit(cache=True)
def swarm(center: FloatArray, normals: FloatArray, r12: FloatArray, lo: FloatArray, hi: FloatArray,
          g_rel: FloatArray, czr: FloatArray, czi: FloatArray, r: FloatArray, h_rel: FloatArray,
          qz: float, tzr: FloatArray, tzi: FloatArray, tabu_r: FloatArray,
          margin: float, per_m: float, inside: float, sigma: float, reach: float, w: float,
          c1: float, c2: float) -> FloatArray:  # pragma: no cover - compiled
    """``FPAPF._Stepper.fast_pso`` relative to q_t: the swarm from ``N(center, sigma^2 I)``
    (``normals`` (pop, 3), ``center`` itself first), kept in the reach ball and the
    bounds ``lo``, ``hi``, ``r12`` (iters, 2, pop) the updates' r1, r2; returns g_best - q_t.

    Cylinders near q_t relative to it: centres ``czr + i czi``, radii ``r``, tops ``h_rel``
    (``qz``: q_t's altitude, so the ground is at ``-qz``); tabu columns
    at ``tzr + i tzi`` with radii ``tabu_r``."""
    pop, iters = normals.shape[0], r12.shape[0]
    y = np.empty((pop, 3))
    for i in range(pop):
        for j in range(3):
            y[i, j] = center[j] + sigma * normals[i, j]
        _bound_row(y, i, reach)
        for j in range(3):
            y[i, j] = min(max(y[i, j], lo[j]), hi[j])
    for j in range(3):
        y[0, j] = center[j]
    pbest = y.copy()
    pbest_f = np.empty(pop)
    _fitness(y, pbest_f, g_rel, czr, czi, r, h_rel, qz, tzr, tzi, tabu_r, margin, per_m, inside)
    g = int(np.argmin(pbest_f))
    v = np.zeros((pop, 3))
    fy = np.empty(pop)
    gb = np.empty(3)
    for it in range(iters):
        for j in range(3):
            gb[j] = pbest[g, j]
        for i in range(pop):
            c1r1, c2r2 = c1 * r12[it, 0, i], c2 * r12[it, 1, i]
            # v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x);  x <- x + v
            for j in range(3):
                v[i, j] = w * v[i, j] + c1r1 * (pbest[i, j] - y[i, j]) + c2r2 * (gb[j] - y[i, j])
            _bound_row(v, i, sigma)
            for j in range(3):
                y[i, j] = y[i, j] + v[i, j]
            _bound_row(y, i, reach)
            for j in range(3):
                y[i, j] = min(max(y[i, j], lo[j]), hi[j])
        _fitness(y, fy, g_rel, czr, czi, r, h_rel, qz, tzr, tzi, tabu_r, margin, per_m, inside)
        for i in range(pop):
            if fy[i] < pbest_f[i]:
                pbest_f[i] = fy[i]
                for j in range(3):
                    pbest[i, j] = y[i, j]
        g = int(np.argmin(pbest_f))
    return pbest[g].copy()


__all__ = ["swarm"]
