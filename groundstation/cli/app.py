"""The ``uavplan`` command tree (Typer) and the conventions every command keeps.

Exit codes: 0 success; 1 the job ran but failed its goal (no path, not executable,
upload failed); 2 bad input, with one line ``error: ...`` on stderr and no traceback.
Commands that produce data take ``--json`` and print machine-readable JSON on stdout.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import typer

from groundstation.textsafe import printable

app = typer.Typer(
    name="uavplan",
    help="MAVLink ground-station mission planner: plan, verify, export, upload, fly.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
scenario_app = typer.Typer(help="List, show and check scenario files.", no_args_is_help=True)
bench_app = typer.Typer(help="Experiments and benchmarks (the paper's tables).", no_args_is_help=True)
app.add_typer(scenario_app, name="scenario")
app.add_typer(bench_app, name="bench")


class UserError(Exception):
    """Bad input: reported as ``error: <message>`` with exit code 2."""


class JobFailed(Exception):
    """The job ran but did not reach its goal: ``error: <message>``, exit code 1."""


def fail(message: str, code: int = 2) -> NoReturn:
    """Print a one-line error and exit (2 = bad input, 1 = job failed)."""
    typer.echo(f"error: {printable(message)}", err=True)
    raise typer.Exit(code)


def is_stdout(path: Path | str | None) -> bool:
    """``--json -``: the results go to stdout (and the human-readable table to stderr)."""
    return path is not None and str(path) == "-"


def write_results(json: Path | str | None, doc: Any) -> None:
    """An experiment's ``--json OUT``: ``-`` prints the JSON on stdout, a path is written
    atomically (an unwritable one is bad input, one line), nothing without the option."""
    from groundstation.fileio import atomic_write_text

    if json is None:
        return
    if is_stdout(json):
        emit_json(doc)
        return
    try:
        atomic_write_text(json, to_json(doc) + "\n")
    except OSError as e:
        raise UserError(f"--json {json}: cannot write: {e.strerror or e}") from None


def check_output(path: Path | str | None, what: str) -> None:
    """Before any work: an output ``path`` (option ``what``) that exists and is not a regular
    file (device, FIFO, socket, directory) is bad input, never replaced."""
    from groundstation.fileio import check_replaceable

    if path is None or is_stdout(path):
        return
    try:
        check_replaceable(path)
    except OSError as e:
        raise UserError(f"{what} {path}: {e.strerror}") from None


def check_population(pop: int | None) -> None:
    """``--pop`` of an experiment against the named limit, before any run starts."""
    from missions.limits import MAX_POPULATION

    if pop is not None and pop > MAX_POPULATION:
        raise UserError(f"--pop {pop:,}: more than the {MAX_POPULATION:,} particles allowed")


def check_bench_outputs(plot: Path | None, json: Path | None) -> None:
    """Before an experiment runs: ``--plot DIR`` is created (not a file), ``--json OUT``
    names a file in an existing directory (or is ``-``, stdout). Bad paths are bad input,
    not a late failure."""
    if plot is not None:
        if plot.exists() and not plot.is_dir():
            raise UserError(f"--plot {plot}: exists and is not a directory")
        try:
            plot.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"--plot {plot}: {e.strerror or e}") from None
    if json is not None and not is_stdout(json):
        if not json.parent.is_dir():
            raise UserError(f"--json {json}: directory {json.parent} does not exist")
        if json.is_dir():
            raise UserError(f"--json {json}: is a directory")
        check_output(json, "--json")


def write_png(out: Path, data: bytes, what: str) -> None:
    """Write an image atomically; a bad path is bad input naming the option ``what``."""
    from groundstation.fileio import atomic_write_bytes

    try:
        atomic_write_bytes(out, data)
    except OSError as e:
        raise UserError(f"{what} {out}: {e.strerror or e}") from None


def seed_or_drawn(seed: int | None) -> int:
    """``--seed`` as given, or for a run without one a seed drawn from fresh entropy, which
    the command then uses, prints and records: every result can be repeated (``--seed N``)."""
    if seed is None:
        import secrets

        return secrets.randbits(32)
    if seed < 0:
        raise UserError(f"--seed must be >= 0, got {seed}")
    return seed


def make_rng(seed: int | None) -> np.random.Generator:
    """The only place a seed becomes a Generator (library code takes ``rng``)."""
    if seed is not None and seed < 0:
        raise UserError(f"--seed must be >= 0, got {seed}")
    return np.random.default_rng(seed)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj: Any) -> str:
    """JSON text with numpy values converted and non-finite floats as null."""
    return json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False)


def _finite(o: Any) -> Any:
    if isinstance(o, float) or isinstance(o, np.floating):
        return float(o) if np.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    return o


def emit_json(obj: Any) -> None:
    sys.stdout.write(to_json(obj) + "\n")


def main() -> None:
    """Console entry point: run the app, turning expected errors into one line."""
    try:
        import groundstation.cli  # noqa: F401  (registers every command module)
    except KeyboardInterrupt:  # Ctrl-C while the command modules load: the same line as later
        typer.echo("interrupted", err=True)
        sys.exit(130)
    from groundstation.console import quiet_float_warnings

    quiet_float_warnings()

    try:
        from typer._click import exceptions as cx  # typer 0.29 vendors its click
    except ImportError:  # pragma: no cover - older typer on the real click
        from click import exceptions as cx  # type: ignore[no-redef]

    try:
        rc = app(standalone_mode=False)
    except cx.NoArgsIsHelpError as e:
        e.show()  # the help text itself, as standalone click prints it
        sys.exit(2)
    except cx.ClickException as e:  # bad arguments: one line naming the option
        ctx = getattr(e, "ctx", None)
        where = ctx.command_path if ctx is not None else "uavplan"
        message = " ".join(e.format_message().split())
        typer.echo(f"error: {printable(where)}: {printable(message)}", err=True)
        sys.exit(e.exit_code)
    except typer.Abort:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except UserError as e:  # messages quote files and vehicles: control bytes escaped
        typer.echo(f"error: {printable(e)}", err=True)
        sys.exit(2)
    except JobFailed as e:
        typer.echo(f"error: {printable(e)}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as e:  # a bug: one line unless asked for the traceback
        if os.environ.get("UAVPLAN_DEBUG"):
            raise
        typer.echo(f"error: internal error: {type(e).__name__}: {printable(e)} "
                   "(set UAVPLAN_DEBUG=1 for the traceback)", err=True)
        sys.exit(3)
    if rc == 130:  # typer returns Ctrl-C (its Abort) as exit code 130 rather than raising
        typer.echo("interrupted", err=True)
    sys.exit(rc if isinstance(rc, int) else 0)
