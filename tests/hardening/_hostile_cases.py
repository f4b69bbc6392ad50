"""The hostile-case catalogue, now in the product: :mod:`groundstation.experiments.hostile.cases`
(re-exported for the tests)."""

from __future__ import annotations

from groundstation.experiments.hostile.cases import CASES, THEMES, WRITERS, all_cases, case_by_id

__all__ = ["CASES", "THEMES", "WRITERS", "all_cases", "case_by_id"]
