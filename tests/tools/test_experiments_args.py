"""``make experiments`` runs ``tools/experiments.py``: every command line it builds must be one
the CLI accepts (``bench tracking --json OUT`` once was not, and failed only at the end of an
hour of experiments). Parsed as the CLI parses, with the commands' bodies replaced by no-ops."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import typer

import groundstation.cli  # noqa: F401  (registers the commands)
from groundstation.cli.app import app

try:
    from typer._click import exceptions as cx  # typer 0.29 vendors its click (as app.main does)
except ImportError:  # pragma: no cover - older typer on the real click
    from click import exceptions as cx  # type: ignore[no-redef]

_spec = importlib.util.spec_from_file_location(
    "experiments", Path(__file__).resolve().parents[2] / "tools" / "experiments.py")
assert _spec is not None and _spec.loader is not None
experiments = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(experiments)


def parse(argv: list[str]) -> str:
    """Parse ``uavplan ARGV`` with the leaf command's body a no-op; its name, or UsageError."""
    root = typer.main.get_command(app)  # fresh command objects: the patch below stays local
    leaf, path = root, []
    for word in argv:
        if not hasattr(leaf, "commands") or word.startswith("-"):
            break
        leaf = leaf.commands[word]
        path.append(word)
    assert leaf is not root and not hasattr(leaf, "commands"), argv
    leaf.callback = lambda **kw: None
    root.main(list(argv), prog_name="uavplan", standalone_mode=False)
    return " ".join(path)


@pytest.mark.parametrize("quick", [True, False])
def test_every_experiment_command_line_parses(quick):
    names = [parse(argv) for _, argv in experiments.steps(quick)]
    assert "bench tracking" in names and "bench cec2017" in names


def test_a_bad_command_line_is_refused():
    with pytest.raises(cx.UsageError, match="extra argument"):
        parse(["bench", "tracking", "--runs", "2", "out.json"])
