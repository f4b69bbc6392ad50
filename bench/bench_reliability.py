"""Fault-trial cost: median upload (+ read-back) time under loss, against the clean link.

A few trials per setting of :mod:`groundstation.experiments.reliability` (the full fault table is
``uavplan bench reliability``); the ratio says what loss costs in time, and the note
carries completion and corrupted missions (which must stay 0).
"""

from __future__ import annotations

import asyncio
import statistics

import numpy as np

from bench import Row
from groundstation.experiments import reliability as rel

BENCH = "reliability"
TRIALS = 10
SETTINGS = ("loss-0", "loss-10", "loss-20", "dup-20", "reorder-20")


def run() -> list[Row]:
    rngs = np.random.default_rng(0).spawn(len(SETTINGS))
    tables = {}
    for name, rng in zip(SETTINGS, rngs, strict=True):
        trials = asyncio.run(rel.run_setting(rel.setting(name), TRIALS, rng))
        tables[name] = (statistics.median(t["time_s"] for t in trials), rel.summarize(trials)[0])
    base = tables["loss-0"][0]
    rows = []
    for name, (med, row) in tables.items():
        rows.append(Row(bench=BENCH, name=f"16-item upload+read-back, {name}", value=med, unit="s",
                        baseline=base if name != "loss-0" else None,
                        baseline_name="loss-0" if name != "loss-0" else "",
                        target="corrupted = 0",
                        note=f"completed {row['completed']}/{row['trials']}, corrupted {row['corrupted']}"))
    return rows
