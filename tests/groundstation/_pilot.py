"""Helpers of the app's Pilot tests: wait for a condition (never a fixed pause), read the
notifications."""

from __future__ import annotations

import time


async def wait_until(pilot, pred, timeout_s: float = 60.0, what="condition") -> None:
    """Poll ``pred``; ``what`` (a string, or a callable giving one at failure time) names it."""
    t_end = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() >= t_end:
            raise AssertionError(f"{what() if callable(what) else what} not reached within {timeout_s} s")
        await pilot.pause(0.05)


def messages(app) -> list[str]:
    return [n.message for n in app._notifications]


def errors(app) -> list[str]:
    return [n.message for n in app._notifications if n.severity == "error"]
