"""The one evaluation-budget rule (planners/benchmarks/budget.py)."""

from __future__ import annotations

import pytest

from planners.benchmarks.budget import Budget, iters_for_budget
from planners.optimize import evals_per_iteration


def spent(method: str, pop: int, T: int) -> float:
    return pop + sum(evals_per_iteration(method, pop, t, T) for t in range(1, T + 1))


def test_three_settings_and_what_the_report_says():
    assert Budget(iters=300).setting == "equal-iterations"
    assert Budget(iters=300, max_nfev=15050).setting == "equal-evaluations"
    assert Budget().setting == "planner-defaults"
    assert Budget(iters=300).to_dict() == {"setting": "equal-iterations", "iters": 300, "max_nfev": None}
    # under equal evaluations the iterations are each method's own, so the report leaves them out
    assert Budget(iters=300, max_nfev=9).to_dict() == {"setting": "equal-evaluations", "iters": None,
                                                       "max_nfev": 9}
    assert "15050" in Budget(iters=1, max_nfev=15050).describe()


def test_equal_iterations_give_every_method_the_same_max_iter():
    b = Budget(iters=123)
    assert {m: b.max_iter(m, 30) for m in ("pso", "ahapso", "gwo")} == {"pso": 123, "ahapso": 123, "gwo": 123}
    assert Budget().max_iter("pso", 30) is None  # planner defaults


@pytest.mark.parametrize("method", ["pso", "ahapso", "gwo", "dbo", "ssa"])
@pytest.mark.parametrize("pop,budget", [(50, 15050), (10, 400), (30, 30030)])
def test_equal_evaluations_is_the_largest_whole_schedule_that_fits(method, pop, budget):
    T = Budget(max_nfev=budget).max_iter(method, pop)
    assert T >= 1
    assert spent(method, pop, T) <= budget < spent(method, pop, T + 1)


def test_paper_figures():
    assert iters_for_budget("pso", 50, 15050) == 300  # 50 + 300 x 50
    assert iters_for_budget("ahapso", 50, 15050) < 150  # two to three swarms per iteration


def test_refusals():
    with pytest.raises(ValueError, match="not an optimizer method"):
        Budget(max_nfev=100).max_iter("fpapf", 10)
    with pytest.raises(ValueError, match="iterations"):
        Budget(iters=0)
    with pytest.raises(ValueError, match="evaluation budget"):
        Budget(max_nfev=0)


def test_default_budgets_are_the_documented_conventions():
    from planners.benchmarks.budget import CEC_EVALS_PER_DIM, TERRAIN_MAX_NFEV

    assert CEC_EVALS_PER_DIM == 10_000  # CEC 2017: 10,000 x D per run
    assert TERRAIN_MAX_NFEV == spent("pso", 50, 300)  # PSO in the paper's 300 iterations at pop 50
    assert iters_for_budget("pso", 50, TERRAIN_MAX_NFEV) == 300
    T = iters_for_budget("ahapso", 50, TERRAIN_MAX_NFEV)
    assert spent("ahapso", 50, T) <= TERRAIN_MAX_NFEV < spent("ahapso", 50, T + 1)
