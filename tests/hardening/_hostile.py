"""The hostile-case runner, now in the product (``bench reliability --hostile`` uses it):
:mod:`groundstation.experiments.hostile.runner`. Re-exported for the tests;
``python -m tests.hardening._hostile`` runs every case as before."""

from __future__ import annotations

import sys

from groundstation.experiments.hostile.runner import (
    DEADLINE_S,
    MEMORY_LIMIT_BYTES,
    RAW_CONTROL,
    Case,
    Outcome,
    judge,
    run_case,
    run_uavplan,
)

__all__ = ["DEADLINE_S", "MEMORY_LIMIT_BYTES", "RAW_CONTROL", "Case", "Outcome", "judge", "run_case", "run_uavplan"]

if __name__ == "__main__":
    from groundstation.experiments.hostile.__main__ import main

    sys.exit(main(sys.argv[1:]))
