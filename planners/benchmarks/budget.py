"""One evaluation-budget rule for every experiment.

Methods spend different numbers of objective evaluations per iteration (AHAPSO two to
three swarms, PSO one), so a comparison is either at **equal iterations** (the paper's
tables: every method gets ``iters``) or at **equal evaluations** (every method gets
``max_nfev`` evaluations, initial swarm included, and its own ``max_iter``: the largest
whose whole schedule fits, so the terms that depend on ``t / T`` -- inertia, AHAPSO's
chaotic phase -- run their whole course). ``max_nfev`` is also handed to the optimizer
as a hard cap. Experiments that compare something else than optimizers (controllers,
potential fields, OMPL planners under a time limit) run each planner with its own
defaults, which is the third setting, ``planner-defaults``.

:class:`Budget` is the one place where the setting becomes a method's ``max_iter``; every
experiment reports :meth:`Budget.to_dict` with its results.

Experiments that compare optimizers (``bench cec2017``, ``bench terrain``) run at **equal
evaluations by default**; ``--iters`` asks for the paper's equal-iteration setting. The
default budgets:

* CEC2017: ``10,000 * D`` evaluations per run (:data:`CEC_EVALS_PER_DIM`), the
  competition's own rule (Awad et al., "Problem definitions and evaluation criteria for
  the CEC 2017 special session", 2016, section on the termination criterion);
* terrain: ``15,050`` (:data:`TERRAIN_MAX_NFEV`), what PSO spends in the paper's
  terrain setting, 300 iterations at population 50: ``50 + 300 * 50`` (initial swarm
  included, one swarm per iteration). AHAPSO, which spends two to three swarms per
  iteration, gets 133 iterations of that budget (its chaotic phase, the last quarter,
  included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from planners.optimize import evals_per_iteration, method_names

#: CEC convention: each run gets 10,000 x D evaluations (CEC 2017 technical report).
CEC_EVALS_PER_DIM = 10_000
#: The paper's terrain setting for PSO, 300 iterations at pop 50, in evaluations: 50 + 300 x 50.
TERRAIN_MAX_NFEV = 15_050

Setting = Literal["equal-iterations", "equal-evaluations", "planner-defaults"]


def iters_for_budget(method: str, pop: int, max_nfev: int, params: Any = None) -> int:
    """Largest ``T`` whose whole schedule (initial ``pop`` included) fits ``max_nfev``; at least 1.

    Raises
    ------
    ValueError
        ``method`` is not an optimizer method of :mod:`planners.optimize`.
    """
    if method not in method_names():
        raise ValueError(f"{method!r} is not an optimizer method; an evaluation budget needs one")

    def spent(T: int) -> float:
        return pop + sum(evals_per_iteration(method, pop, t, T, params) for t in range(1, T + 1))

    lo, hi = 1, max(1, max_nfev // pop)
    while lo < hi:  # spent(T) grows with T
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if spent(mid) <= max_nfev else (lo, mid - 1)
    return lo


@dataclass(frozen=True, kw_only=True)
class Budget:
    """Equal evaluations (``max_nfev`` given: every method gets that many; ``iters`` is
    unused), equal iterations (only ``iters``: every method runs that many), or neither
    (every planner runs its own defaults)."""

    iters: int | None = None
    max_nfev: int | None = None

    def __post_init__(self) -> None:
        if self.iters is not None and self.iters < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iters}")
        if self.max_nfev is not None and self.max_nfev < 1:
            raise ValueError(f"evaluation budget must be >= 1, got {self.max_nfev}")

    @property
    def setting(self) -> Setting:
        if self.max_nfev is not None:
            return "equal-evaluations"
        return "equal-iterations" if self.iters is not None else "planner-defaults"

    def max_iter(self, method: str, pop: int, params: Any = None) -> int | None:
        """The ``max_iter`` ``method`` with population ``pop`` gets (None: its default).

        Raises ValueError under equal evaluations when ``method`` is not an optimizer method.
        """
        if self.max_nfev is None:
            return self.iters
        return iters_for_budget(method, pop, self.max_nfev, params)

    def describe(self) -> str:
        if self.max_nfev is not None:
            return f"equal evaluations: {self.max_nfev} per run"
        if self.iters is not None:
            return f"equal iterations: {self.iters} per run"
        return "each planner's default budget"

    def to_dict(self) -> dict[str, Any]:
        """What the report says: ``{"setting", "iters", "max_nfev"}`` (unused ones None)."""
        return {"setting": self.setting, "iters": self.iters if self.max_nfev is None else None,
                "max_nfev": self.max_nfev}


__all__ = ["CEC_EVALS_PER_DIM", "TERRAIN_MAX_NFEV", "Budget", "Setting", "iters_for_budget"]
