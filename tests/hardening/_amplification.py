"""Telemetry amplification, measured: now :mod:`groundstation.experiments.hostile.amplification`
(re-exported for the tests). ``python -m tests.hardening._amplification [N] [WINDOW_S]``
prints the figures."""

from __future__ import annotations

import sys

from groundstation.experiments.hostile.amplification import (
    Amplification,
    heartbeat,
    measure,
    measure_async,
)

__all__ = ["Amplification", "heartbeat", "measure", "measure_async"]

if __name__ == "__main__":
    from groundstation.experiments.hostile.amplification import main

    main(sys.argv[1:])
