"""Contract over every optimizer in the registry (scipy.optimize's habits, our result type)."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import Bounds

import planners.optimize as opt
from planners.optimize import (
    OptimizeResult,
    evals_per_iteration,
    method_names,
    minimize,
    params_class,
)

METHODS = method_names()
LB = np.array([-5.0, -1.0, 0.0, 2.0])
UB = np.array([5.0, 3.0, 1.0, 9.0])
BOUNDS = np.column_stack([LB, UB])
SHIFT = np.array([6.0, 0.5, 0.3, 1.0])  # partly outside the box: particles press on walls


class Counting:
    """A vectorized shifted sphere that records every point and call."""

    def __init__(self):
        self.points: list[np.ndarray] = []
        self.calls = 0

    def __call__(self, X):
        X = np.asarray(X)
        assert X.ndim == 2
        self.calls += 1
        self.points.append(X.copy())
        return np.sum((X - SHIFT) ** 2, axis=1)


def _run(method, fun=None, *, seed=3, pop=12, iters=25, **kw):
    return minimize(fun or Counting(), BOUNDS, method=method, pop_size=pop, max_iter=iters,
                    rng=np.random.default_rng(seed), **kw)


def test_registry_has_the_issue_methods():
    ours = {"pso", "ahapso", "ahapso-tuned", "gwo", "dbo", "ssa", "clspso", "sapso"}
    assert set(method_names(adapters=False)) == ours
    assert set(METHODS) - ours >= {"cmaes", "de"}          # pycma, SciPy (pygmo's where it installs)
    assert all(opt.is_adapter(m) != (m in ours) for m in METHODS)


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_result_bit_for_bit(method):
    a, b = _run(method), _run(method)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.population, b.population)
    c = _run(method, seed=4)
    assert not np.array_equal(a.population, c.population)


@pytest.mark.parametrize("method", METHODS)
def test_bounds_respected_and_nfev_honest(method):
    f = Counting()
    r = _run(method, f)
    pts = np.vstack(f.points)
    assert np.all(pts >= LB) and np.all(pts <= UB)
    assert np.all(r.population >= LB) and np.all(r.population <= UB)
    assert r.nfev == pts.shape[0]
    # documented cost per iteration matches what was spent
    expected = 12 + sum(evals_per_iteration(method, 12, t, 25) for t in range(1, 26))
    assert r.nfev == expected


@pytest.mark.parametrize("method", METHODS)
def test_max_nfev_is_a_hard_cap(method):
    f = Counting()
    r = _run(method, f, iters=1000, max_nfev=150)
    assert r.nfev == sum(p.shape[0] for p in f.points) <= 150
    assert r.nfev > 150 - 3 * 12  # stopped because of the cap, not earlier
    assert "max_nfev" in r.message and r.nit < 1000


@pytest.mark.parametrize("method", METHODS)
def test_vectorized_and_per_point_agree(method):
    a = _run(method)
    b = _run(method, lambda x: float(np.sum((np.asarray(x) - SHIFT) ** 2)), vectorized=False)
    assert a.fun == b.fun and a.nfev == b.nfev
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)


@pytest.mark.parametrize("method", METHODS)
def test_result_complete_and_consistent(method):
    r = _run(method, iters=40)
    assert isinstance(r, OptimizeResult)
    for fld in dataclasses.fields(OptimizeResult):
        assert getattr(r, fld.name) is not None, fld.name
    assert r.x.shape == (4,) and r.population.shape == (12, 4) and r.population_fun.shape == (12,)
    assert r.nit == r.history.size and r.success
    # all iterations run, or (a library's adapter) the library's own convergence test ended it
    assert (r.nit == 40 and "max_iter" in r.message) or (
        opt.is_adapter(method) and r.nit < 40 and r.message.startswith(("scipy:", "cma:")))
    assert np.all(np.diff(r.history) <= 0)                     # best so far never worsens
    assert r.fun == r.history[-1] == pytest.approx(float(np.sum((r.x - SHIFT) ** 2)))
    assert r.method == method
    # it optimizes: far better than the best of a random start
    start = _run(method, iters=1).history[0]
    assert r.fun < 0.5 * start


@pytest.mark.parametrize("method", METHODS)
def test_calls_per_iteration_do_not_grow_with_population(method):
    """No loop over particles: the objective sees whole groups, so the number of calls per
    iteration is the same for 8 and 80 particles. A method that says it is not batched
    (pagmo's DE variants ask point by point) makes one call per point after the first
    population, as documented."""
    small, big = Counting(), Counting()
    _run(method, small, pop=8, iters=10)
    _run(method, big, pop=80, iters=10)
    if opt.is_batched(method):
        assert small.calls == big.calls <= 1 + 10 * 4
    else:
        assert (small.calls, big.calls) == (1 + 10 * 8, 1 + 10 * 80)
        assert all(p.shape[0] == 1 for p in big.points[1:])


def _loops(tree: ast.AST) -> list[int]:
    kinds = (ast.For, ast.AsyncFor, ast.While, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)
    return [n.lineno for n in ast.walk(tree) if isinstance(n, kinds)]


def test_no_python_loops_in_method_modules():
    """Update steps are vectorized: the method modules contain no loop or comprehension at all.
    (The iteration loop is in ``__init__``; ``_core`` holds the per-point adapter.)"""
    folder = Path(opt.__file__).parent
    modules = [p for p in folder.glob("*.py") if p.name not in ("__init__.py", "_core.py")]
    assert {p.stem for p in modules} >= {m.removesuffix("-tuned") for m in method_names(adapters=False)}
    assert {p.stem for p in modules} >= {"cmaes", "scipy_de", "pygmo_adapters"}  # adapters too
    for p in modules:
        assert _loops(ast.parse(p.read_text())) == [], p.name


@pytest.mark.parametrize("method", METHODS)
def test_infinite_and_nan_costs(method):
    def walls(X):  # infeasible (inf) on half the box, NaN on a strip
        f = np.sum((X - SHIFT) ** 2, axis=1)
        f[X[:, 0] < 0] = np.inf
        f[(X[:, 1] > 2.5)] = np.nan
        return f

    r = _run(method, walls, iters=30)
    assert np.isfinite(r.fun) and r.x[0] >= 0 and r.x[1] <= 2.5
    assert not np.any(np.isnan(r.population)) and not np.any(np.isnan(r.population_fun))
    assert not np.any(np.isnan(r.history))

    dead = _run(method, lambda X: np.full(X.shape[0], np.inf), iters=10)
    assert dead.fun == np.inf and not dead.success
    assert np.all(np.isfinite(dead.population)) and np.all(dead.population >= LB)
    assert np.all(dead.population <= UB)


def test_the_objectives_own_array_is_not_changed():
    """NaN becomes inf in the optimizer's copy; an array the objective keeps stays as it was."""
    kept: list[np.ndarray] = []

    def keeps(X):
        f = np.where(X[:, 0] > 0, np.nan, np.sum(X ** 2, axis=1))
        kept.append(f)
        return f

    r = _run("ahapso", keeps, iters=5)
    assert np.isfinite(r.fun) and r.x[0] <= 0
    assert any(np.isnan(f).any() for f in kept)


@pytest.mark.parametrize("method", METHODS)
def test_callback_sees_progress_and_can_stop(method):
    seen: list[OptimizeResult] = []

    def cb(res):
        seen.append(res)
        return len(seen) == 3

    r = _run(method, callback=cb)
    assert r.nit == 3 and len(seen) == 3 and r.message == "stopped by callback"
    assert [s.nit for s in seen] == [1, 2, 3]
    assert seen[-1].fun == r.fun


@pytest.mark.parametrize("method", METHODS)
def test_params_are_typed_with_documented_defaults(method):
    cls = params_class(method)
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    p = cls()
    for fld in dataclasses.fields(cls):
        assert fld.name in (cls.__doc__ or ""), f"{cls.__name__}.{fld.name} undocumented"
        assert fld.default is not dataclasses.MISSING
    with pytest.raises(TypeError):
        cls(not_a_parameter=1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.__setattr__(dataclasses.fields(cls)[0].name, 0)
    other = [m for m in METHODS if m != method][0]
    with pytest.raises(TypeError):
        _run(method, params=params_class(other)())


def test_paper_defaults():
    assert (opt.PSOParams().w, opt.PSOParams().c1, opt.PSOParams().c2) == (0.8, 1.5, 1.5)
    a = opt.AHAPSOParams()
    assert (a.w1, a.c1, a.c2, a.p_m, a.mu, a.chaos_start) == (0.9, 1.5, 1.5, 0.1, 4.0, 0.75)
    assert opt.GWOParams().a0 == 2.0
    assert opt.DBOParams().p_percent == 0.2
    s = opt.SSAParams()
    assert (s.producers, s.st, s.n_scouts) == (0.2, 0.8, 20)


def test_bad_input():
    with pytest.raises(ValueError, match="unknown method"):
        _run("nope")
    with pytest.raises(TypeError, match="Generator"):
        minimize(Counting(), BOUNDS, method="pso", pop_size=10, max_iter=5, rng=0)
    with pytest.raises(ValueError):
        minimize(Counting(), [[1, 0]], method="pso", pop_size=10, max_iter=5, rng=np.random.default_rng())
    with pytest.raises(ValueError):
        _run("pso", pop=2)
    with pytest.raises(ValueError):
        opt.AHAPSOParams(p_m=1.5)
    with pytest.raises(ValueError, match="shape"):
        _run("pso", lambda X: np.zeros(3))


def test_scipy_bounds_accepted():
    a = _run("ahapso")
    b = minimize(Counting(), Bounds(LB, UB), method="ahapso", pop_size=12, max_iter=25,
                 rng=np.random.default_rng(3))
    assert a.fun == b.fun
