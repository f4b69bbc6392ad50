"""The two ways an experiment refuses: bad input, or a goal it cannot reach."""

from __future__ import annotations


class ExperimentInputError(ValueError):
    """Bad input (a setting, a scenario, a method name): one line, no traceback."""


class ExperimentFailed(RuntimeError):
    """The experiment ran but could not produce its result."""

