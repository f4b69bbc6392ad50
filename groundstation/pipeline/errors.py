"""The pipeline's one input-error type.

Every function of :mod:`groundstation.pipeline` raises :class:`PipelineError` for bad
input (a file that cannot be read or parsed, an unknown scenario or planner, a path of
another scenario, an option out of range) with a one-line message; the CLI prints it as
``error: ...`` with exit code 2, the app shows it as an error notification. A mission the
gate refuses is not an error but a :class:`~groundstation.pipeline.checks.Verdict`;
:class:`Refused` carries one out of a coroutine that had to stop.
"""

from __future__ import annotations

from typing import Any


class PipelineError(ValueError):
    """Bad input, with a one-line message naming the file or option."""


class Refused(Exception):
    """The gate refused an upload or a start; ``verdict`` says why (first reason first)."""

    def __init__(self, verdict: Any) -> None:
        super().__init__(verdict.reason)
        self.verdict = verdict
