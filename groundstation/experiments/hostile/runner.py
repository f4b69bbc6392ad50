"""Running one hostile case of issue 25 and judging its outcome.

A :class:`Case` runs ``uavplan`` in a subprocess under an address-space limit
(:data:`MEMORY_LIMIT_BYTES`, ``RLIMIT_AS``, as ``ulimit -v``) and a deadline, and is
*handled* when the exit code is the expected one (0, 1 or 2; never 3, never a signal),
stderr has no traceback and ends in one ``error: ...`` line holding the expected fragment,
no raw control byte reached stdout or stderr, and its ``check`` (files untouched, device
still a device) holds. A case with a ``probe`` runs in process instead (an emulator and a
link session on loopback, for outcomes no single command shows) and is handled when the
probe finds nothing wrong.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

#: Address space a case may use (``ulimit -v``): the CLI with numpy, scipy and the
#: planners maps about 1.2 GB of virtual memory before doing anything; every command
#: runs within 2 GiB.
MEMORY_LIMIT_BYTES = 2 * 2**30
#: Wall time a case may take (``HOSTILE_DEADLINE_S`` overrides it).
DEADLINE_S = float(os.environ.get("HOSTILE_DEADLINE_S", "90"))
#: Any C0 control but \t \n \r, DEL, C1 (as UTF-8: U+0080-U+009F) on the terminal
RAW_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\x80-\x9f\u202e]")


@dataclass(frozen=True)
class Outcome:
    code: int
    stdout: str
    stderr: str
    wall_s: float


@dataclass(frozen=True)
class Case:
    """One hostile input: ``make(tmp)`` writes what it needs and returns the argv.

    ``fragment`` is what the ``error:`` line must hold (one of them, for a tuple);
    ``theme`` is the issue's heading the case belongs to (a row of ``bench reliability
    --hostile``); ``probe(tmp)``, when given, replaces the command: it returns what went
    wrong (empty: handled).
    """

    id: str
    make: Callable[..., list[str]]  # (tmp: Path) -> argv; lambdas bind loop values as defaults
    code: int | tuple[int, ...] = 2
    fragment: str | tuple[str, ...] = ""
    check: Callable[[Path], None] | None = None
    fast: bool = False
    stdin: str | None = None
    env: dict[str, str] = field(default_factory=dict)
    theme: str = ""
    probe: Callable[[Path], list[str]] | None = None

    def codes(self) -> tuple[int, ...]:
        return self.code if isinstance(self.code, tuple) else (self.code,)

    def fragments(self) -> tuple[str, ...]:
        return self.fragment if isinstance(self.fragment, tuple) else (self.fragment,)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    os.setsid()


def run_uavplan(argv: list[str], *, cwd: Path, stdin: str | None = None,
                env: dict[str, str] | None = None, deadline_s: float = DEADLINE_S) -> Outcome:
    """``uavplan ARGV`` in a subprocess (its own session, ``RLIMIT_AS``); past the deadline
    its process group is killed and the outcome's code is -1000."""
    t0 = time.monotonic()
    e = {**os.environ, "UAVPLAN_EXECUTOR": "serial", "COLUMNS": "200", **(env or {})}
    p = subprocess.Popen([sys.executable, "-c", "from groundstation.console import main; main()", *argv],
                         cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                         preexec_fn=_limit, env=e)
    try:
        out, err = p.communicate(stdin.encode() if stdin is not None else None, timeout=deadline_s)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, 9)
        out, err = p.communicate()
        return Outcome(-1000, out.decode("utf-8", "replace"),
                       err.decode("utf-8", "replace") + f"\n[deadline {deadline_s:g} s passed]",
                       time.monotonic() - t0)
    return Outcome(p.returncode, out.decode("utf-8", "replace"), err.decode("utf-8", "replace"),
                   time.monotonic() - t0)


def judge(case: Case, o: Outcome, tmp: Path) -> list[str]:
    """What is wrong with the outcome (empty: handled as documented)."""
    bad = []
    if o.code not in case.codes():
        bad.append(f"exit {o.code}, expected {case.codes()}")
    if "Traceback" in o.stderr:
        bad.append("traceback on stderr")
    lines = o.stderr.strip().splitlines()
    if 2 in case.codes() and o.code == 2:
        if not lines or not lines[-1].startswith("error: "):
            bad.append(f"last stderr line is not 'error: ...': {lines[-1:]!r}")
        elif not any(f in lines[-1] for f in case.fragments()):
            bad.append(f"error line lacks {case.fragment!r}: {lines[-1]!r}")
    if RAW_CONTROL.search(o.stdout) or RAW_CONTROL.search(o.stderr) or "\x1b" in o.stdout + o.stderr:
        bad.append("raw control bytes reached the terminal")
    if case.check is not None:
        try:
            case.check(tmp)
        except AssertionError as e:
            bad.append(f"check: {e}")
    return bad


def run_case(case: Case, tmp: Path) -> tuple[Outcome, list[str]]:
    """Make the case's files in ``tmp``, run it, judge it."""
    tmp.mkdir(parents=True, exist_ok=True)
    if case.probe is not None:
        t0 = time.monotonic()
        try:
            bad = case.probe(tmp)
        except Exception as e:  # a probe that crashes found something wrong
            bad = [f"probe raised {type(e).__name__}: {e}"]
        return Outcome(1 if bad else 0, "", "\n".join(bad), time.monotonic() - t0), bad
    argv = case.make(tmp)
    o = run_uavplan(argv, cwd=tmp, stdin=case.stdin, env=case.env)
    return o, judge(case, o, tmp)


__all__ = ["DEADLINE_S", "MEMORY_LIMIT_BYTES", "RAW_CONTROL", "Case", "Outcome", "judge", "run_case",
           "run_uavplan"]
