"""The library adapters (pycma, SciPy, pygmo): seed, hard evaluation cap, bounds, stopping.

The registry-wide contract (``test_optimize_contract.py``) runs over these methods too;
here are the properties that are specific to wrapping someone else's loop.
"""

from __future__ import annotations

import numpy as np
import pytest

import planners.optimize as opt
from planners import planner_names
from planners.benchmarks import cec2017
from planners.benchmarks.budget import iters_for_budget
from planners.optimize import evals_per_iteration, method_names, minimize

ADAPTERS = [m for m in method_names() if opt.is_adapter(m)]
WIDE = np.array([[-100.0, 100.0]] * 6)            # CEC2017's box
NARROW = np.array([[0.0, 1e-3], [-2.0, 50.0], [1e3, 1e3 + 1.0]])  # very different widths


class Cap:
    """The wrapping counter: counts every point the library makes us evaluate, and fails
    the test at once if one more than the cap arrives (not trusting the result's nfev)."""

    def __init__(self, fun, cap=None, lb=None, ub=None):
        self.fun, self.cap, self.lb, self.ub = fun, cap, lb, ub
        self.n = 0
        self.calls = 0
        self.outside = 0

    def __call__(self, X):
        X = np.asarray(X)
        assert X.ndim == 2
        self.n += X.shape[0]
        self.calls += 1
        if self.cap is not None:
            assert self.n <= self.cap, f"{self.n} evaluations, cap {self.cap}"
        if self.lb is not None:
            self.outside += int(np.count_nonzero((X < self.lb) | (X > self.ub)))
        return self.fun(X)


def sphere_at(c):
    c = np.asarray(c, dtype=float)
    return lambda X: np.sum(((X - c) / (np.abs(c) + 1.0)) ** 2, axis=1)


def test_the_issue_peers_are_registered_and_are_terrain_planners():
    assert {"cmaes", "de"} <= set(ADAPTERS)
    assert {"sade", "de1220", "pygmo-cmaes"} <= set(ADAPTERS)  # pygmo installs here (Linux x86-64)
    assert set(ADAPTERS) <= set(planner_names("terrain"))


@pytest.mark.parametrize("method", ADAPTERS)
@pytest.mark.parametrize("cap", [5, 29, 100, 301])
def test_never_more_evaluations_than_the_cap(method, cap):
    """Caps below one population, between generations and mid-generation."""
    f = Cap(sphere_at([30.0] * 6), cap)
    r = minimize(f, WIDE, method=method, pop_size=12, max_iter=10_000, rng=np.random.default_rng(0),
                 max_nfev=cap, params=_runs_to_budget(method))
    assert r.nfev == f.n <= cap
    assert f.n >= min(cap, 12)                          # the cap, not something else, stopped it
    if cap >= 12:
        assert f.n > cap - 12 and "max_nfev" in r.message
    assert np.isfinite(r.fun)


def _runs_to_budget(method):
    """The adapters' parameters that switch off the library's own convergence stop."""
    if method == "de":
        return opt.DEParams(tol=0.0)
    if method == "cmaes":
        return opt.CMAESParams(honour_stop=False)
    return None


@pytest.mark.parametrize("method", ADAPTERS)
@pytest.mark.parametrize("bounds", [WIDE, NARROW], ids=["wide", "narrow"])
def test_bounds_respected_when_the_optimum_is_outside(method, bounds):
    lb, ub = bounds[:, 0], bounds[:, 1]
    corner = ub + (ub - lb)                              # the optimum lies beyond every upper bound
    f = Cap(lambda X: np.sum(((X - corner) / (ub - lb)) ** 2, axis=1), lb=lb, ub=ub)
    r = minimize(f, bounds, method=method, pop_size=10, max_iter=60, rng=np.random.default_rng(1),
                 params=_runs_to_budget(method))
    assert f.outside == 0
    assert np.all(r.x >= lb) and np.all(r.x <= ub)
    assert np.all(r.population >= lb) and np.all(r.population <= ub)
    # pressed against the walls: within 10% of the width of every upper bound
    assert np.all(r.x > ub - 0.1 * (ub - lb)), r.x


@pytest.mark.parametrize("method", ADAPTERS)
def test_same_seed_same_run_and_numpy_global_state_untouched(method):
    def go(seed):
        return minimize(sphere_at([3.0] * 6), WIDE, method=method, pop_size=10, max_iter=20,
                        rng=np.random.default_rng(seed))

    np.random.seed(123)  # noqa: NPY002 - the global state must not be read or changed
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    a, b, c = go(5), go(5), go(6)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert a.fun == b.fun and a.nfev == b.nfev
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.population, b.population)
    assert a.fun != c.fun


@pytest.mark.parametrize("method", ADAPTERS)
def test_result_and_budget_rule_agree(method):
    """``evals_per_iteration`` is what the budget rule plans with: a method given the
    iterations for a budget spends exactly the schedule, and the cap is never passed."""
    pop, budget = 10, 257
    T = iters_for_budget(method, pop, budget)
    assert pop + sum(evals_per_iteration(method, pop, t, T) for t in range(1, T + 1)) <= budget
    f = Cap(sphere_at([1.0] * 6), budget)
    r = minimize(f, WIDE, method=method, pop_size=pop, max_iter=T, rng=np.random.default_rng(2),
                 max_nfev=budget, params=_runs_to_budget(method))
    assert r.nit == T and r.nfev == f.n == pop * (T + 1)
    assert r.x.shape == (6,) and r.population.shape == (pop, 6) and r.population_fun.shape == (pop,)
    assert r.fun == pytest.approx(float(sphere_at([1.0] * 6)(r.x[None])[0]))
    assert r.fun == r.history[-1] and r.success


@pytest.mark.parametrize("method", ADAPTERS)
def test_callback_stop_is_honoured_mid_run(method):
    seen = []

    def cb(res):
        seen.append((res.nit, res.nfev, res.population.shape))
        return res.nfev >= 40

    f = Cap(sphere_at([1.0] * 6))
    r = minimize(f, WIDE, method=method, pop_size=10, max_iter=500, rng=np.random.default_rng(3), callback=cb)
    assert r.message == "stopped by callback" and r.nit == len(seen) == 3
    assert f.n == r.nfev == 40 and seen[-1] == (3, 40, (10, 6))


def test_scipy_convergence_ends_a_run_with_scipys_reason():
    f = Cap(lambda X: 1.0 + np.sum((X - 0.2) ** 2, axis=1))   # |mean f| ~ 1: tol=0.01 stops early
    r = minimize(f, NARROW * 0 + [-1.0, 1.0], method="de", pop_size=10, max_iter=2000,
                 rng=np.random.default_rng(4))
    assert r.message.startswith("scipy:") and r.nit < 2000 and r.success
    r0 = minimize(f, NARROW * 0 + [-1.0, 1.0], method="de", pop_size=10, max_iter=r.nit + 5,
                  rng=np.random.default_rng(4), params=opt.DEParams(tol=0.0))
    assert r0.nit == r.nit + 5 and "max_iter" in r0.message and r0.fun <= r.fun


def test_scipy_de_sees_our_layout_once_per_generation():
    shapes = []

    def f(X):
        shapes.append(X.shape)
        return np.sum(X ** 2, axis=1)

    minimize(f, WIDE, method="de", pop_size=9, max_iter=5, rng=np.random.default_rng(0),
             params=opt.DEParams(tol=0.0))
    assert shapes == [(9, 6)] * 6


def test_cmaes_step_size_follows_the_bounds():
    """sigma0 is a fraction of each bound's width: the first population spreads like the box."""
    f = Cap(sphere_at([0.0] * 3))
    r = minimize(f, NARROW, method="cmaes", pop_size=200, max_iter=1, rng=np.random.default_rng(0),
                 callback=lambda res: True)
    spread = r.population.std(axis=0) / (NARROW[:, 1] - NARROW[:, 0])
    assert np.all((spread > 0.05) & (spread < 0.5)), spread


def test_pygmo_problem_copies_share_one_counter():
    """pagmo copies its problem into every population it returns; the counts must not be
    lost in a copy (else nfev and the cap would silently break)."""
    f = Cap(sphere_at([1.0] * 6))
    r = minimize(f, WIDE, method="pygmo-cmaes", pop_size=8, max_iter=7, rng=np.random.default_rng(0))
    assert r.nfev == f.n == 8 * 8 and f.calls == 8  # batch evaluation: one call per generation


@pytest.mark.parametrize("method", ADAPTERS)
def test_adapter_params_are_checked(method):
    with pytest.raises(TypeError):
        opt.params_class(method)(no_such_option=1)


@pytest.mark.parametrize("method", [m for m in ADAPTERS if m != "cmaes"])  # pycma takes any pop >= 4
def test_a_population_below_the_librarys_minimum_is_bad_input(method):
    with pytest.raises(ValueError, match="pop_size"):
        minimize(sphere_at([0.0] * 6), WIDE, method=method, pop_size=4, max_iter=3,
                 rng=np.random.default_rng(0))


@pytest.mark.slow
@pytest.mark.parametrize("method", ADAPTERS)
def test_adapters_solve_a_rotated_ellipsoid_and_shifted_rastrigin(method):
    """They optimize, not only run: CEC2017 F1 (bent cigar) and F5 (Rastrigin), D=10, 20k evals."""
    for k, good in ((1, 1e3), (5, 80.0)):
        r = minimize(lambda X, k=k: cec2017.evaluate(k, X), cec2017.bounds(10), method=method, pop_size=30,
                     max_iter=10_000, rng=np.random.default_rng(0), max_nfev=20_000)
        assert r.fun - cec2017.optimum(k) < good, (method, k, r.fun - cec2017.optimum(k))
