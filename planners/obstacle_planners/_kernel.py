"""FPAPF's step in large static cylinder fields as compiled loops (numba).

Why a hand-written compiled kernel: performance, nothing else. The swarm of one FPAPF
step is 9 rounds (the initial cloud and ``pso_iter`` = 8 updates) over 40 candidates,
each round ~35 numpy operations on arrays of 40-80 elements with one to three cylinders
in range: a few hundred floating-point operations per array call, against numpy's
per-call overhead of 1-2.5 us on a loaded machine. About half of a 1,000-cylinder plan
was that overhead, and no batching can remove it: each round starts where the last one
left the swarm, each step where the last one ended. Here the same arithmetic is one loop
over candidates and cylinders, a few microseconds a step; and with it the rest of the
step given the field (:func:`fast_step`: the near set from a uniform grid, the
repulsion, the fusion, the guard, free runs), the escape swarm (:func:`escape_step`) and
the shortcut's leg test (:func:`legs_clear`), each the numpy code's formula.

What stays outside: the random numbers. The caller draws them with the plan's
``numpy.random.Generator`` exactly as the numpy path does (the initial cloud's standard
normals, then every update's ``r1, r2`` at once), so the compiled and the numpy swarm see
the same stream and give the same candidates, to the rounding of a sum's order
(``tests/planners/test_kernel.py``: the same steps, evaluations and path).

What numba costs: a compile on the first call in a process (10-12 s of CPU on two busy cores
for all of them; scalar loops and out parameters rather than array expressions and
tuple returns halved it), kept by ``cache=True`` in ``__pycache__`` so later processes
load the machine code in under a second; and the import of numba itself (a few tenths
of a second, done only when a large static field is planned). Without numba the numpy
path runs (``FPAPFParams.compiled``).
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
          c1: float, c2: float, out: FloatArray) -> None:  # pragma: no cover - compiled
    """``FPAPF._Stepper.fast_pso`` relative to q_t: the swarm from ``N(center, sigma^2 I)``
    (``normals`` (pop, 3), ``center`` itself first), kept in the reach ball and the
    bounds ``lo``, ``hi``, ``r12`` (iters, 2, pop) the updates' r1, r2; g_best - q_t into ``out``.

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
    pbest = np.empty((pop, 3))
    for i in range(pop):
        for j in range(3):
            pbest[i, j] = y[i, j]
    pbest_f = np.empty(pop)
    _fitness(y, pbest_f, g_rel, czr, czi, r, h_rel, qz, tzr, tzi, tabu_r, margin, per_m, inside)
    g = _argmin(pbest_f)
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
        g = _argmin(pbest_f)
    for j in range(3):
        out[j] = pbest[g, j]


# -- the whole large-field step, given the field's grid ---------------------------------------
#: Indices of ``fast_step``'s parameter vector (``step_params``).
K_ATT, K_REP, ZETA, SIGMA, MAX_STEP, REACH, MARGIN, PER_M, COLLISION, ALPHA, W, C1, C2, NEAR_R = range(14)


@njit(cache=True)
def near_set(start: NDArray[np.intp], items: NDArray[np.intp], grid: FloatArray, table: FloatArray,
             qx: float, qy: float, radius: float) -> NDArray[np.intp]:  # pragma: no cover - compiled
    """Sorted indices of the cylinders whose wall is within ``radius`` of (qx, qy)
    horizontally (``CylinderIndex.within``'s set: ``hypot(q - c) - r <= radius``), from the
    uniform grid ``grid = (x0, y0, cell, nx, ny, r_max)`` (:func:`cylinder_grid`)."""
    x0, y0, cell, nx, ny, r_max = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4]), grid[5]
    reach = radius + r_max + 1e-6
    i0, i1 = max(int(math.floor((qx - reach - x0) / cell)), 0), min(int(math.floor((qx + reach - x0) / cell)), nx - 1)
    j0, j1 = max(int(math.floor((qy - reach - y0) / cell)), 0), min(int(math.floor((qy + reach - y0) / cell)), ny - 1)
    n = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            n += start[i * ny + j + 1] - start[i * ny + j]
    out = np.empty(n, np.intp)
    k = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            for s in range(start[i * ny + j], start[i * ny + j + 1]):
                c = items[s]
                if math.hypot(qx - table[c, 0], qy - table[c, 1]) - table[c, 2] <= radius:
                    m = k  # insertion sort: a handful of cylinders
                    while m > 0 and out[m - 1] > c:
                        out[m] = out[m - 1]
                        m -= 1
                    out[m] = c
                    k += 1
    return out[:k]


@njit(cache=True)
def free_run(start: NDArray[np.intp], items: NDArray[np.intp], grid: FloatArray, table: FloatArray,
             q: FloatArray, step: FloatArray, radius: float, max_steps: int) -> int:  # pragma: no cover
    """``_near.free_run_steps`` on the grid: how many of ``q + j step`` (j = 1..max_steps) in
    a row have no cylinder wall within ``radius`` horizontally. The same ray cast (the
    first whole j inside a grown circle, over every cylinder the run can meet), walked in
    chunks of about a grid cell, stopping at the first chunk that ends past a hit."""
    if max_steps <= 0:
        return 0
    x0, y0, cell, nx, ny, r_max = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4]), grid[5]
    sx, sy = step[0], step[1]
    aa = sx * sx + sy * sy
    if aa == 0.0:
        return 0 if near_set(start, items, grid, table, q[0], q[1], radius).size else max_steps
    grow = radius + r_max + 1e-6
    chunk = max(1, int(cell / math.sqrt(aa)))
    best = math.inf
    ja = 0
    while ja < max_steps:
        jb = min(max_steps, ja + chunk)
        ax, ay, bx, by = q[0] + ja * sx, q[1] + ja * sy, q[0] + jb * sx, q[1] + jb * sy
        i0 = max(int(math.floor((min(ax, bx) - grow - x0) / cell)), 0)
        i1 = min(int(math.floor((max(ax, bx) + grow - x0) / cell)), nx - 1)
        j0 = max(int(math.floor((min(ay, by) - grow - y0) / cell)), 0)
        j1 = min(int(math.floor((max(ay, by) + grow - y0) / cell)), ny - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for s in range(start[i * ny + j], start[i * ny + j + 1]):
                    c = items[s]
                    ox, oy = q[0] - table[c, 0], q[1] - table[c, 1]
                    rr = table[c, 2] + radius
                    bb = ox * sx + oy * sy
                    disc = bb * bb - aa * (ox * ox + oy * oy - rr * rr)
                    if disc >= 0.0:
                        root = math.sqrt(disc)
                        first = max(math.ceil((-bb - root) / aa), 1.0)
                        if first <= (-bb + root) / aa and first < best:
                            best = first
        if best <= jb:
            return int(min(float(max_steps), best - 1.0))
        ja = jb
    return max_steps


@njit(cache=True)
def _scale(vx: float, vy: float, vz: float, limit: float) -> tuple[float, float, float]:  # pragma: no cover
    """``fpapf._scale3``: the vector scaled to at most ``limit`` long."""
    s = min(1.0, limit / max(math.sqrt(vx * vx + vy * vy + vz * vz), 1e-12))
    return vx * s, vy * s, vz * s


@njit(cache=True)
def _leg_hits(a: FloatArray, b: FloatArray, cx: FloatArray, cy: FloatArray, r: FloatArray,
              h: FloatArray) -> bool:  # pragma: no cover - compiled
    """``_field.segments_hit_cylinders`` of one leg a -> b against cylinders (k,): exact."""
    dz = b[2] - a[2]
    flat = abs(dz) < 1e-12
    safe = 1.0 if flat else dz
    d2x, d2y = b[0] - a[0], b[1] - a[1]
    dd = d2x * d2x + d2y * d2y
    den = dd if dd > 1e-18 else 1.0
    for k in range(r.size):
        if flat:
            inside = a[2] >= 0.0 and a[2] <= h[k]
            lo, hi = (0.0, 1.0) if inside else (1.0, 0.0)
        else:
            ua, ub = (0.0 - a[2]) / safe, (h[k] - a[2]) / safe
            lo, hi = max(min(ua, ub), 0.0), min(max(ua, ub), 1.0)
        u = ((cx[k] - a[0]) * d2x + (cy[k] - a[1]) * d2y) / den
        u = min(max(u, lo), max(lo, hi))
        px, py = a[0] + u * d2x - cx[k], a[1] + u * d2y - cy[k]
        if px * px + py * py <= r[k] * r[k] and lo <= hi:
            return True
    return False


@njit(cache=True)
def _argmin(a: FloatArray) -> int:  # pragma: no cover - compiled
    """``np.argmin``: the first smallest (no NaN here)."""
    g = 0
    for i in range(1, a.size):
        if a[i] < a[g]:
            g = i
    return g


@njit(cache=True)
def _free_step(q: FloatArray, goal: FloatArray, lo: FloatArray, hi: FloatArray, prm: FloatArray,
               start: NDArray[np.intp], items: NDArray[np.intp], grid: FloatArray, table: FloatArray,
               tabu: FloatArray, tabu_r: FloatArray, out: FloatArray) -> int:  # pragma: no cover - compiled
    """``fpapf._Stepper.free_step`` (nothing within reach): the fused step of q_apf and the
    reach ball's point nearest the goal, repeated along the line while the next steps
    would be free too (:func:`free_run`); into ``out``; returns the free steps it stands for."""
    ka, reach, max_step, a = prm[K_ATT], prm[REACH], prm[MAX_STEP], prm[ALPHA]
    gx, gy, gz = goal[0] - q[0], goal[1] - q[1], goal[2] - q[2]
    ax, ay, az = _scale(ka * gx, ka * gy, ka * gz, max_step)
    bx, by, bz = _scale(gx, gy, gz, reach)
    step, apf, ball = np.empty(3), np.empty(3), np.empty(3)
    apf[0], apf[1], apf[2], ball[0], ball[1], ball[2] = ax, ay, az, bx, by, bz
    for j in range(3):
        q_apf = min(max(q[j] + apf[j], lo[j]), hi[j])
        g_best = min(max(q[j] + ball[j], lo[j]), hi[j])
        step[j] = a * q_apf + (1.0 - a) * g_best - q[j]
    d_goal = math.sqrt(gx * gx + gy * gy + gz * gz)
    s_len = math.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
    if s_len == 0 or d_goal * ka < max_step or d_goal < reach:
        for j in range(3):
            out[j] = q[j] + step[j]
        return 0
    far = d_goal - max(max_step / ka, reach)  # keep the bounded lengths
    if tabu_r.size:
        near = math.inf
        for i in range(tabu_r.size):
            dx, dy = tabu[i, 0] - q[0], tabu[i, 1] - q[1]
            near = min(near, math.sqrt(dx * dx + dy * dy) - tabu_r[i])
        far = min(far, near - reach)
    extra = free_run(start, items, grid, table, q, step, prm[NEAR_R], int(max(0.0, far) // s_len))
    for j in range(3):
        out[j] = q[j] + (1 + extra) * step[j]
    return 1 + extra


@njit(cache=True)
def fast_step(q: FloatArray, goal: FloatArray, lo: FloatArray, hi: FloatArray, prm: FloatArray,
              closed_form: bool, start: NDArray[np.intp], items: NDArray[np.intp], grid: FloatArray,
              table: FloatArray, tabu: FloatArray, tabu_r: FloatArray, normals: FloatArray,
              r12: FloatArray, out: FloatArray, counts: NDArray[np.int64]) -> int:  # pragma: no cover
    """``fpapf._Stepper.fast_step`` in one call: the near set (:func:`near_set`), the
    repulsion, q_apf, the swarm's known optimum (or the swarm, :func:`swarm`, on the
    random numbers ``normals``, ``r12``), the fusion and the guard.

    Returns a code: 0, ``out`` (3,) is the step and ``counts`` (3,) the guarded steps,
    evaluations and free steps it added (a free step, nothing in range:
    ``_Stepper.free_step``, :func:`_free_step`); 1, the swarm is needed and no random
    numbers were given (``normals.shape[0] == 0``): call again with them, drawn as the
    numpy path draws them."""
    idx = near_set(start, items, grid, table, q[0], q[1], prm[NEAR_R])
    k, t = idx.size, tabu_r.size
    counts[0] = counts[1] = counts[2] = 0
    if closed_form and k == 0:
        free = True
        for i in range(t):
            dx, dy = tabu[i, 0] - q[0], tabu[i, 1] - q[1]
            if math.sqrt(dx * dx + dy * dy) < prm[REACH] + tabu_r[i]:
                free = False
        if free:
            counts[2] = _free_step(q, goal, lo, hi, prm, start, items, grid, table, tabu, tabu_r, out)
            return 0
    cx, cy, r, h = np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    for i in range(k):
        cx[i], cy[i], r[i], h[i] = table[idx[i], 0], table[idx[i], 1], table[idx[i], 2], table[idx[i], 3]
    # the paper's attraction and Gaussian repulsion (``NearCylinders.repulsion``)
    fx, fy, fz = prm[K_ATT] * (goal[0] - q[0]), prm[K_ATT] * (goal[1] - q[1]), prm[K_ATT] * (goal[2] - q[2])
    zeta, sigma = prm[ZETA], prm[SIGMA]
    rx = ry = 0.0
    for i in range(k):
        dx, dy = q[0] - cx[i], q[1] - cy[i]
        r_h = math.sqrt(dx * dx + dy * dy)
        rho = r_h - r[i]
        if q[2] <= h[i] and rho <= zeta:
            rc = max(rho, 1e-3)
            mag = (prm[K_REP] * math.exp(-((rc - zeta) * (rc - zeta)) / (2.0 * (sigma * sigma)))
                   * (1.0 / rc - 1.0 / zeta) / (rc * rc)) / max(r_h, 1e-9)
            rx += mag * dx
            ry += mag * dy
    if k:
        fx, fy = fx + rx, fy + ry
    sx, sy, sz = _scale(fx, fy, fz, prm[MAX_STEP])
    apf = np.empty(3)  # q_apf - q (after the bounds)
    gb = np.empty(3)  # g_best - q
    apf[0], apf[1], apf[2] = q[0] + sx, q[1] + sy, q[2] + sz
    for j in range(3):
        apf[j] = min(max(apf[j], lo[j]), hi[j]) - q[j]
    margin, per_m = prm[MARGIN], prm[PER_M]
    inside = per_m * margin + prm[COLLISION]
    known = False
    if closed_form:
        sx, sy, sz = _scale(goal[0] - q[0], goal[1] - q[1], goal[2] - q[2], prm[REACH])
        x0, x1, x2 = q[0] + sx, q[1] + sy, q[2] + sz
        if lo[0] <= x0 <= hi[0] and lo[1] <= x1 <= hi[1] and lo[2] <= x2 <= hi[2]:  # else the bounds cut the ball
            counts[1] += 1
            mx, my, mz = 0.5 * (x0 + q[0]), 0.5 * (x1 + q[1]), 0.5 * (x2 + q[2])
            wall = math.inf
            for i in range(k):
                wall = min(wall, math.sqrt((x0 - cx[i]) ** 2 + (x1 - cy[i]) ** 2) - r[i],
                           math.sqrt((mx - cx[i]) ** 2 + (my - cy[i]) ** 2) - r[i])
            if t == 0 and wall >= margin:
                known = True
            else:  # the penalty at x and its leg's middle (``NearCylinders.penalty``)
                pen = (_penalty(x0, x1, x2, cx, cy, r, h, 0.0, margin, per_m, inside)
                       + _penalty(mx, my, mz, cx, cy, r, h, 0.0, margin, per_m, inside))
                for i in range(t):
                    pen += per_m * (max(tabu_r[i] - math.hypot(x0 - tabu[i, 0], x1 - tabu[i, 1]), 0.0)
                                    + max(tabu_r[i] - math.hypot(mx - tabu[i, 0], my - tabu[i, 1]), 0.0))
                known = pen == 0.0
            if known:
                gb[0], gb[1], gb[2] = x0 - q[0], x1 - q[1], x2 - q[2]
    if not known:
        if normals.shape[0] == 0:
            return 1
        # the swarm relative to q_t: bounds, goal, cylinders (x, y, top), tabu columns (x, y)
        lo_r, hi_r, g_r = np.empty(3), np.empty(3), np.empty(3)
        for j in range(3):
            lo_r[j], hi_r[j], g_r[j] = lo[j] - q[j], hi[j] - q[j], goal[j] - q[j]
        czr, czi, h_r = np.empty(k), np.empty(k), np.empty(k)
        for i in range(k):
            czr[i], czi[i], h_r[i] = cx[i] - q[0], cy[i] - q[1], h[i] - q[2]
        tzr, tzi = np.empty(t), np.empty(t)
        for i in range(t):
            tzr[i], tzi[i] = tabu[i, 0] - q[0], tabu[i, 1] - q[1]
        swarm(apf, normals, r12, lo_r, hi_r, g_r, czr, czi, r, h_r, q[2], tzr, tzi, tabu_r, margin, per_m,
              inside, sigma, prm[REACH], prm[W], prm[C1], prm[C2], gb)
        counts[1] += normals.shape[0] * (r12.shape[0] + 1)
    a = prm[ALPHA]
    for j in range(3):  # q_next = alpha q_apf + (1 - alpha) g_best
        out[j] = a * (q[j] + apf[j]) + (1.0 - a) * (q[j] + gb[j])
    if k == 0:
        return 0
    d0, d1, d2 = out[0] - q[0], out[1] - q[1], out[2] - q[2]
    mx, my = q[0] + 0.5 * d0, q[1] + 0.5 * d1
    wall = math.inf
    for i in range(k):
        wall = min(wall, math.sqrt((mx - cx[i]) ** 2 + (my - cy[i]) ** 2) - r[i])
    if wall > 0.5 * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2):
        return 0
    # the guard: the fused leg, g_best, then shorter steps towards it (``first_clear``)
    cand = np.empty(3)
    for c in range(4):
        for j in range(3):
            g = q[j] + gb[j]
            cand[j] = out[j] if c == 0 else (g if c == 1 else q[j] + (0.5 if c == 2 else 0.25) * (g - q[j]))
        if not _leg_hits(q, cand, cx, cy, r, h):
            for j in range(3):
                out[j] = cand[j]
            counts[0] = int(c != 0)
            return 0
    for j in range(3):
        out[j] = q[j]
    counts[0] = 1
    return 0


@njit(cache=True)
def legs_clear(start: NDArray[np.intp], items: NDArray[np.intp], grid: FloatArray, table: FloatArray,
               a: FloatArray, b: FloatArray, floor: float, out: NDArray[np.bool_]) -> None:  # pragma: no cover
    """``ObstacleField.legs_clear(a, b, floor_m=floor)`` of legs a -> b (m, 3) in a static
    cylinder field, into ``out`` (m,): the exact test against the cylinders grown by
    ``floor`` (``segments_hit_cylinders``'s arithmetic), on the grid cells along each leg
    (chunks of about a cell, each grown by the largest radius and the floor)."""
    x0, y0, cell, nx, ny, r_max = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4]), grid[5]
    grow = r_max + floor + 1e-6
    seg_a, seg_b = np.empty(3), np.empty(3)
    cx, cy, r, h = np.empty(1), np.empty(1), np.empty(1), np.empty(1)
    for m in range(a.shape[0]):
        for j in range(3):
            seg_a[j], seg_b[j] = a[m, j], b[m, j]
        dx, dy = seg_b[0] - seg_a[0], seg_b[1] - seg_a[1]
        n = max(1, int(math.ceil(math.sqrt(dx * dx + dy * dy) / cell)))
        clear = True
        for c in range(n):
            u0, u1 = c / n, (c + 1) / n
            px, py, qx, qy = seg_a[0] + u0 * dx, seg_a[1] + u0 * dy, seg_a[0] + u1 * dx, seg_a[1] + u1 * dy
            i0 = max(int(math.floor((min(px, qx) - grow - x0) / cell)), 0)
            i1 = min(int(math.floor((max(px, qx) + grow - x0) / cell)), nx - 1)
            j0 = max(int(math.floor((min(py, qy) - grow - y0) / cell)), 0)
            j1 = min(int(math.floor((max(py, qy) + grow - y0) / cell)), ny - 1)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    for s in range(start[i * ny + j], start[i * ny + j + 1]):
                        k = items[s]
                        cx[0], cy[0] = table[k, 0], table[k, 1]
                        r[0], h[0] = table[k, 2] + floor, table[k, 3] + floor
                        if _leg_hits(seg_a, seg_b, cx, cy, r, h):
                            clear = False
                            break
                    if not clear:
                        break
                if not clear:
                    break
            if not clear:
                break
        out[m] = clear


@njit(cache=True)
def _escape_fitness(x: FloatArray, out: FloatArray, q: FloatArray, goal: FloatArray, cx: FloatArray,
                    cy: FloatArray, r: FloatArray, h: FloatArray, rf: FloatArray, hf: FloatArray,
                    tabu: FloatArray, tabu_r: FloatArray, margin: float, per_m: float,
                    collision: float) -> None:  # pragma: no cover - compiled
    """``fpapf._Stepper.escape``'s fitness at x (m, 3): the distance to the goal, the
    penalty at x and its leg's middle (``_Stepper.penalty``'s formula), the tabu columns,
    and the collision penalty for a leg q -> x not clear of the cylinders grown by the
    floor (radii ``rf``, tops ``hf``)."""
    leg = np.empty(3)
    for i in range(x.shape[0]):
        pen = 0.0
        for half in range(2):
            px = x[i, 0] if half == 0 else 0.5 * (x[i, 0] + q[0])
            py = x[i, 1] if half == 0 else 0.5 * (x[i, 1] + q[1])
            pz = x[i, 2] if half == 0 else 0.5 * (x[i, 2] + q[2])
            for k in range(r.size):
                dx, dy = px - cx[k], py - cy[k]
                dh = max(math.sqrt(dx * dx + dy * dy) - r[k], 0.0)
                dz = max(pz - h[k], 0.0) + max(-pz, 0.0)
                d = math.sqrt(dh * dh + dz * dz)
                pen += per_m * max(margin - d, 0.0) + (collision if d <= 0.0 else 0.0)
        if tabu_r.size:
            t = 0.0
            for half in range(2):
                px = x[i, 0] if half == 0 else 0.5 * (x[i, 0] + q[0])
                py = x[i, 1] if half == 0 else 0.5 * (x[i, 1] + q[1])
                for j in range(tabu_r.size):
                    dx, dy = px - tabu[j, 0], py - tabu[j, 1]
                    t += max(tabu_r[j] - math.sqrt(dx * dx + dy * dy), 0.0)
            pen = pen + per_m * t
        for j in range(3):
            leg[j] = x[i, j]
        gx, gy, gz = x[i, 0] - goal[0], x[i, 1] - goal[1], x[i, 2] - goal[2]
        out[i] = (math.sqrt(gx * gx + gy * gy + gz * gz) + pen
                  + (collision if _leg_hits(q, leg, cx, cy, rf, hf) else 0.0))


@njit(cache=True)
def _project(x: FloatArray, i: int, q: FloatArray, lo: FloatArray, hi: FloatArray,
             reach: float) -> None:  # pragma: no cover - compiled
    """``_Stepper.project`` of row i: within ``reach`` of q (``_bound_norm``), in the bounds."""
    d0, d1, d2 = x[i, 0] - q[0], x[i, 1] - q[1], x[i, 2] - q[2]
    s = min(1.0, reach / max(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), 1e-12))
    x[i, 0] = min(max(q[0] + d0 * s, lo[0]), hi[0])
    x[i, 1] = min(max(q[1] + d1 * s, lo[1]), hi[1])
    x[i, 2] = min(max(q[2] + d2 * s, lo[2]), hi[2])


@njit(cache=True)
def escape_step(q: FloatArray, goal: FloatArray, lo: FloatArray, hi: FloatArray, start: NDArray[np.intp],
                items: NDArray[np.intp], grid: FloatArray, table: FloatArray, tabu: FloatArray,
                tabu_r: FloatArray, x0: FloatArray, r12: FloatArray, prm: FloatArray, reach: float,
                floor: float, out: FloatArray, counts: NDArray[np.int64]) -> None:  # pragma: no cover
    """``fpapf._Stepper.escape``'s swarm and guard (after its tabu and reach bookkeeping),
    from the initial swarm ``x0`` (pop, 3) and the updates' ``r12`` (iters, 2, pop), drawn
    by the caller as the numpy path draws them; the step into ``out``, the guarded steps
    and evaluations it added into ``counts`` (2,)."""
    idx = near_set(start, items, grid, table, q[0], q[1], reach + prm[MARGIN] + floor)
    k = idx.size
    cx, cy, r, h, rf, hf = np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    for i in range(k):
        cx[i], cy[i], r[i], h[i] = table[idx[i], 0], table[idx[i], 1], table[idx[i], 2], table[idx[i], 3]
        rf[i], hf[i] = r[i] + floor, h[i] + floor
    margin, per_m, collision = prm[MARGIN], prm[PER_M], prm[COLLISION]
    w, c1, c2 = prm[W], prm[C1], prm[C2]
    vmax = prm[SIGMA] * reach / prm[REACH]
    pop = x0.shape[0]
    x = np.empty((pop, 3))
    pbest = np.empty((pop, 3))
    for i in range(pop):
        for j in range(3):
            x[i, j] = pbest[i, j] = x0[i, j]
    pbest_f = np.empty(pop)
    _escape_fitness(x, pbest_f, q, goal, cx, cy, r, h, rf, hf, tabu, tabu_r, margin, per_m, collision)
    g = _argmin(pbest_f)
    v = np.zeros((pop, 3))
    fx = np.empty(pop)
    gb = np.empty(3)
    for it in range(r12.shape[0]):
        for j in range(3):
            gb[j] = pbest[g, j]
        for i in range(pop):
            c1r1, c2r2 = c1 * r12[it, 0, i], c2 * r12[it, 1, i]
            # v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x);  x <- x + v
            for j in range(3):
                v[i, j] = w * v[i, j] + c1r1 * (pbest[i, j] - x[i, j]) + c2r2 * (gb[j] - x[i, j])
            s = min(1.0, vmax / max(math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2), 1e-12))
            for j in range(3):
                v[i, j] = v[i, j] * s
                x[i, j] = x[i, j] + v[i, j]
            _project(x, i, q, lo, hi, reach)
        _escape_fitness(x, fx, q, goal, cx, cy, r, h, rf, hf, tabu, tabu_r, margin, per_m, collision)
        for i in range(pop):
            if fx[i] < pbest_f[i]:
                pbest_f[i] = fx[i]
                for j in range(3):
                    pbest[i, j] = x[i, j]
        g = _argmin(pbest_f)
    counts[0], counts[1] = 0, pop * (r12.shape[0] + 1)
    # the guard (``_Stepper.guard(q, t, g_best, g_best)``): g_best, then shorter steps
    cand = np.empty(3)
    for c in range(3):
        for j in range(3):
            cand[j] = pbest[g, j] if c == 0 else q[j] + (0.5 if c == 1 else 0.25) * (pbest[g, j] - q[j])
        if not _leg_hits(q, cand, cx, cy, r, h):
            for j in range(3):
                out[j] = cand[j]
            counts[0] = int(c != 0)
            return
    for j in range(3):
        out[j] = q[j]
    counts[0] = 1


#: Cells of :func:`cylinder_grid` before it grows its cells (8 MB of ``start``).
GRID_MAX_CELLS = 1 << 20


def cylinder_grid(table: FloatArray, cell_m: float) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """A uniform grid over the cylinders' centres (``table`` (n, 4): x, y, radius, height)
    for :func:`near_set` and :func:`free_run`: ``(start, items, grid)``, the cylinders of
    cell ``(i, j)`` being ``items[start[i * ny + j]:start[i * ny + j + 1]]`` and ``grid``
    ``(x0, y0, cell, nx, ny, r_max)``. With cells about a query's radius each query reads
    nine cells, a few cylinders at the densities of issue 22 (the k-d tree of
    ``planners.spatial`` answers the same sets, at a Python call per query). A sparse
    field over a large area gets larger cells (at most ``GRID_MAX_CELLS`` or 16 per
    cylinder): the queries read more cylinders per cell, with the same answers."""
    x0, y0 = float(table[:, 0].min()), float(table[:, 1].min())
    span_x, span_y = float(table[:, 0].max()) - x0, float(table[:, 1].max()) - y0
    cap = max(GRID_MAX_CELLS, 16 * len(table))
    while (span_x / cell_m + 1) * (span_y / cell_m + 1) > cap:
        cell_m *= 2.0
    ix = np.floor((table[:, 0] - x0) / cell_m).astype(np.intp)
    iy = np.floor((table[:, 1] - y0) / cell_m).astype(np.intp)
    nx, ny = int(ix.max()) + 1, int(iy.max()) + 1
    cid = ix * ny + iy
    items = np.argsort(cid, kind="stable").astype(np.intp)
    start = np.zeros(nx * ny + 1, np.intp)
    np.cumsum(np.bincount(cid, minlength=nx * ny), out=start[1:])
    grid = np.array([x0, y0, cell_m, nx, ny, float(table[:, 2].max())])
    return start, items, grid


__all__ = ["cylinder_grid", "escape_step", "fast_step", "free_run", "legs_clear", "near_set", "swarm"]
