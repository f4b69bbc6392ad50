"""The paper's experiments as plain functions: settings in, results (and their text) out.

One module per experiment (``cec2017``, ``terrain``, ``obstacles``, ``tracking``,
``reliability``) plus what they share (the batch engine, statistics, plots). Nothing
here imports typer or :mod:`groundstation.cli` and nothing prints: progress goes through
callbacks, tables are returned as strings, files are written by the front-end. Bad input
raises :class:`ExperimentInputError`; a run that cannot reach its goal raises
:class:`ExperimentFailed`. The budget rule is :class:`planners.benchmarks.budget.Budget`.
"""

from groundstation.experiments.errors import ExperimentFailed, ExperimentInputError

__all__ = ["ExperimentFailed", "ExperimentInputError"]
