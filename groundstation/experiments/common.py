"""What every experiment does the same way: load its scenarios, choose its executor."""

from __future__ import annotations

from pathlib import Path

from groundstation.experiments.errors import ExperimentInputError
from planners.scenario import Scenario


def load(ref: str | Path) -> Scenario:
    """A bundled scenario or a scenario file; a bad one is an :class:`ExperimentInputError`."""
    from missions.scenarios import ScenarioError, load_scenario

    try:
        return load_scenario(ref)
    except ScenarioError as e:
        raise ExperimentInputError(str(e)) from None


def resolve_executor(executor: str | None, scheduler: str | None) -> str:
    """``executor`` checked (default: local when there is more than one core)."""
    from groundstation.experiments.batch import default_executor

    executor = executor or default_executor()
    if executor not in ("serial", "local", "dask"):
        raise ExperimentInputError(f"--executor: expected serial, local or dask, got {executor!r}")
    if executor == "dask" and not scheduler:
        raise ExperimentInputError("--executor dask needs --scheduler tcp://HOST:PORT")
    return executor


def names(csv: str, what: str) -> tuple[str, ...]:
    """``"a,b"`` -> ``("a", "b")``; at least one name."""
    out = tuple(s for s in csv.split(",") if s)
    if not out:
        raise ExperimentInputError(f"{what} needs at least one name")
    return out
