"""Hostile inputs of issue 25, as data: each case is a command line (with files made for
it) and the outcome the contract promises.

A case runs ``uavplan`` in a subprocess under an address-space limit
(:data:`MEMORY_LIMIT_BYTES`, ``RLIMIT_AS``) and a deadline, and passes when the exit code
is the expected one (0, 1 or 2; never 3, never a signal), stderr has no traceback and
ends in one ``error: ...`` line holding the expected fragment, no raw control byte
reached stdout or stderr, and a ``check`` (files untouched, device still a device) holds.

``python -m tests.hardening._hostile`` runs every case and prints the count of cases
tried and mishandled (the figure the issue asks for).
"""

from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: Address space a case may use (``ulimit -v``): the CLI with numpy, scipy and the
#: planners maps about 1.2 GB of virtual memory before doing anything; every command
#: runs within 2 GiB.
MEMORY_LIMIT_BYTES = 2 * 2**30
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
    """One hostile input: ``make(tmp)`` writes what it needs and returns the argv."""

    id: str
    make: Callable[[Path], list[str]]
    code: int | tuple[int, ...] = 2
    fragment: str = ""
    check: Callable[[Path], None] | None = None
    fast: bool = False
    stdin: str | None = None
    env: dict[str, str] = field(default_factory=dict)

    def codes(self) -> tuple[int, ...]:
        return self.code if isinstance(self.code, tuple) else (self.code,)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    os.setsid()


def run_uavplan(argv: list[str], *, cwd: Path, stdin: str | None = None,
                env: dict[str, str] | None = None, deadline_s: float = DEADLINE_S) -> Outcome:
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
        elif case.fragment and case.fragment not in lines[-1]:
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
    tmp.mkdir(parents=True, exist_ok=True)
    argv = case.make(tmp)
    o = run_uavplan(argv, cwd=tmp, stdin=case.stdin, env=case.env)
    return o, judge(case, o, tmp)


def main() -> int:
    import tempfile

    from tests.hardening._hostile_cases import CASES

    only = sys.argv[1:]
    tried = mishandled = 0
    report = []
    with tempfile.TemporaryDirectory() as d:
        for i, case in enumerate(CASES):
            if only and not any(s in case.id for s in only):
                continue
            o, bad = run_case(case, Path(d) / f"c{i}")
            tried += 1
            mishandled += bool(bad)
            last = (o.stderr.strip().splitlines() or [""])[-1][:160]
            print(f"{'BAD ' if bad else 'ok  '} {case.id:<60} exit {o.code:>5} {o.wall_s:6.1f}s  "
                  f"{'; '.join(bad) if bad else last}", flush=True)
            report.append({"id": case.id, "exit": o.code, "wall_s": round(o.wall_s, 2), "bad": bad})
    print(f"tried {tried}, mishandled {mishandled}")
    if os.environ.get("HOSTILE_REPORT"):
        Path(os.environ["HOSTILE_REPORT"]).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
