"""AHAPSO's operators one by one, and the behaviour of the baselines' special parts."""

from __future__ import annotations

import numpy as np
import pytest

from planners.optimize import AHAPSOParams, minimize
from planners.optimize._core import Objective
from planners.optimize.ahapso import bee_step, chaos_step, init, mutate_velocity
from planners.optimize.dbo import DBOParams, groups

LB, UB = np.full(6, -10.0), np.full(6, 10.0)


def _state(p, seed=0, n=20):
    obj = Objective(lambda X: np.sum(X**2, axis=1), 6, vectorized=True, max_nfev=None)
    return obj, init(obj, LB, UB, n, np.random.default_rng(seed), p)


@pytest.mark.parametrize("dims,changed", [("one", 1), ("all", 6)])
def test_bee_step_changes_one_or_all_dimensions(dims, changed):
    p = AHAPSOParams(bee_dims=dims, bee_greedy=False)
    obj, s = _state(p)
    s2 = bee_step(s, obj, LB, UB, np.random.default_rng(1), p)
    diff = np.count_nonzero(s2.x != s.x, axis=1)
    assert np.all(diff == changed)
    assert obj.nfev == 40  # init + one bee candidate per particle


def test_bee_step_greedy_never_worsens():
    p = AHAPSOParams()
    obj, s = _state(p)
    s2 = bee_step(s, obj, LB, UB, np.random.default_rng(2), p)
    assert np.all(s2.f <= s.f) and np.all(s2.pbest_f <= s.pbest_f)
    assert 0 < s2.bee_accepted < 20


def test_velocity_mutation_rate_and_range():
    rng = np.random.default_rng(0)
    v = np.zeros((20000, 3))
    vmax = np.array([1.0, 2.0, 3.0])
    m = mutate_velocity(v, vmax, 0.1, rng)
    hit = np.any(m != 0, axis=1)
    assert abs(hit.mean() - 0.1) < 0.01
    assert np.all(np.abs(m) <= vmax)


def test_paper_chaos_only_moves_upwards_and_symmetric_both_ways():
    p = AHAPSOParams(chaos_greedy=False)
    obj, s = _state(p)
    up = chaos_step(s, obj, LB, UB, np.random.default_rng(3), p)
    assert np.all(up.x >= s.x)  # c_v = mu r (1 - r) >= 0: never downwards
    q = AHAPSOParams(chaos="symmetric", chaos_greedy=False)
    both = chaos_step(s, obj, LB, UB, np.random.default_rng(3), q)
    assert np.any(both.x < s.x) and np.any(both.x > s.x)
    assert up.chaos_candidates == 20


def test_chaos_phase_costs_evaluations_only_after_75_percent():
    f = lambda X: np.sum(X**2, axis=1)  # noqa: E731
    on = minimize(f, np.column_stack([LB, UB]), method="ahapso", pop_size=10, max_iter=40,
                  rng=np.random.default_rng(0))
    off = minimize(f, np.column_stack([LB, UB]), method="ahapso", pop_size=10, max_iter=40,
                   rng=np.random.default_rng(0), params=AHAPSOParams(chaos="off"))
    assert off.nfev == 10 + 40 * 20
    assert on.nfev == off.nfev + 10 * 10  # iterations 31..40
    assert on.info["chaos_candidates"] == 100


def test_dbo_groups_match_authors_split_at_30():
    assert groups(30, DBOParams()) == (6, 12, 19)


@pytest.mark.slow
def test_paper_chaotic_phase_as_written_never_improves():
    """The issue's question: c_v = mu r (1 - r) >= 0 with the full-range step pushes every
    coordinate to the upper wall, so its candidates should (almost) never beat a particle's
    best; a symmetric, small-radius variant does improve personal bests."""
    from planners.benchmarks import cec2017

    paper = {"chaos_improved_pbest": 0, "chaos_candidates": 0}
    small = {"chaos_improved_pbest": 0}
    for k in (5, 10, 16):
        for seed in range(4):
            for params, acc in ((AHAPSOParams(), paper),
                                (AHAPSOParams(chaos="symmetric", chaos_radius=0.01), small)):
                r = minimize(lambda X, k=k: cec2017.evaluate(k, X), cec2017.bounds(10), method="ahapso",
                             pop_size=30, max_iter=1000, rng=np.random.default_rng(seed), params=params)
                for key in acc:
                    acc[key] += r.info[key]
    print(f"\npaper chaos: {paper}; symmetric r=0.01: {small}")
    assert paper["chaos_candidates"] == 3 * 4 * 250 * 30
    assert paper["chaos_improved_pbest"] <= 1
    assert small["chaos_improved_pbest"] > 10


def test_inertia_schedules_exp_as_the_paper_linear_as_shi_eberhart():
    from planners.optimize.ahapso import inertia

    paper, lin = AHAPSOParams(), AHAPSOParams(inertia="linear")
    assert inertia(paper, 0, 100) == pytest.approx(0.9) and inertia(paper, 100, 100) == pytest.approx(0.9 / np.e)
    assert inertia(lin, 0, 100) == pytest.approx(0.9) and inertia(lin, 100, 100) == pytest.approx(0.4)
    assert inertia(lin, 50, 100) == pytest.approx(0.65)
    with pytest.raises(ValueError, match="inertia"):
        AHAPSOParams(inertia="cosine")  # type: ignore[arg-type]
    # the schedule changes the run (same seed), the default repeats the paper's form exactly
    f = lambda X: np.sum(X**2, axis=1)  # noqa: E731
    a, b, c = (minimize(f, [(-5, 5)] * 4, method="ahapso", pop_size=10, max_iter=20, rng=np.random.default_rng(3),
                        params=p) for p in (paper, lin, AHAPSOParams(inertia="exp")))
    assert a.fun == c.fun and a.fun != b.fun


def test_ahapso_tuned_is_ahapso_with_the_study_choices():
    from planners.optimize import AHAPSOTunedParams, method_names
    from planners.plan import planner_names

    assert "ahapso-tuned" in method_names() and "ahapso-tuned" in planner_names("terrain")
    p = AHAPSOTunedParams()
    assert (p.bee_dims, p.chaos) == ("one", "paper")
    assert (p.w1, p.c1, p.c2, p.p_m, p.inertia) == (0.9, 1.5, 1.5, 0.1, "exp")  # the paper's otherwise
    f = lambda X: np.sum((X - 1.0) ** 2, axis=1)  # noqa: E731
    run = dict(pop_size=10, max_iter=30, max_nfev=500)
    a = minimize(f, [(-5, 5)] * 4, method="ahapso-tuned", rng=np.random.default_rng(4), **run)
    b = minimize(f, [(-5, 5)] * 4, method="ahapso", rng=np.random.default_rng(4),
                 params=AHAPSOParams(bee_dims="one"), **run)
    assert a.fun == b.fun and a.nfev == b.nfev <= 500 and a.method == "ahapso-tuned"
