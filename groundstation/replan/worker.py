"""The replanner in a process of its own (``python -m groundstation.replan.worker``).

Planning and the gate's flyability simulation are CPU-bound Python: run in a thread of
the ground station's process they share one interpreter lock with the event loop that
parses every datagram of the link, and on a loaded machine each hand-over of the lock
costs a wake-up, so a 20 ms gate took 0.2-0.5 s in flight. :class:`ReplanWorker` keeps one
child interpreter (started and warmed up once per flight) that answers
:func:`groundstation.replan.replanner.replan` calls sent as pickles over its stdin and
stdout (``multiprocessing.connection``; the child's prints go to its stderr). A plain
subprocess rather than ``multiprocessing``: it starts inside daemonic workers (Dask's)
too and never re-imports the caller's ``__main__``. POSIX only (pipes as connections).
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from typing import Any

#: A fresh interpreter imports numpy, the planners and the gate: seconds on a busy machine.
START_TIMEOUT_S = 120.0


class ReplanWorkerError(RuntimeError):
    """The worker did not start, died or did not answer."""


class _Pipes:
    def __init__(self, rx: Connection, tx: Connection) -> None:
        self.rx, self.tx = rx, tx

    def close(self) -> None:
        self.rx.close()
        self.tx.close()


class ReplanWorker:
    """One replanning child process (thread-safe, one call at a time)."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[bytes] | None = None
        self._pipes: _Pipes | None = None
        self._lock = threading.Lock()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def start(self, warm: Any = None, timeout_s: float = START_TIMEOUT_S) -> ReplanWorker:
        """Start the child; with a scenario ``warm``, exercise the planner and the gate once
        (:func:`groundstation.replan.monitor.warm_up`) before returning."""
        if self._proc is not None:
            return self
        self._proc = subprocess.Popen([sys.executable, "-m", "groundstation.replan.worker"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, close_fds=True)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._pipes = _Pipes(Connection(os.dup(self._proc.stdout.fileno()), writable=False),
                             Connection(os.dup(self._proc.stdin.fileno()), readable=False))
        self._proc.stdin.close()
        self._proc.stdout.close()
        try:
            self._call(("warm", warm), timeout_s)
        except ReplanWorkerError:
            self.close()
            raise
        return self

    def replan(self, **kwargs: Any) -> Any:
        """:func:`~groundstation.replan.replanner.replan` in the child (blocking)."""
        return self._call(("replan", kwargs), None)

    def _call(self, request: tuple[str, Any], timeout_s: float | None) -> Any:
        with self._lock:
            p = self._pipes
            if p is None or not self.running:
                raise ReplanWorkerError("the replanning process is not running")
            try:
                p.tx.send(request)
                if timeout_s is not None and not p.rx.poll(timeout_s):
                    raise ReplanWorkerError(f"the replanning process did not answer within {timeout_s:g} s")
                kind, value = p.rx.recv()
            except (EOFError, OSError, ValueError) as e:
                raise ReplanWorkerError(f"the replanning process is gone ({e or 'closed'})") from None
        if kind == "error":
            raise ReplanWorkerError(f"the replanning process failed: {value}")
        return value

    def close(self) -> None:
        proc, self._proc = self._proc, None
        pipes, self._pipes = self._pipes, None
        if pipes is not None:
            pipes.close()  # the child reads EOF and ends
        if proc is not None:
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)

    def __enter__(self) -> ReplanWorker:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def slim(out: Any) -> Any:
    """The outcome without the flyability simulation's time series (``check.report``): the
    verdict is in ``check`` already and the monitor uses only the mission; on map1's
    2 km route the series are 2.7 MB of pickle to pass through the pipe."""
    from dataclasses import replace

    if getattr(out, "check", None) is None or out.check.report is None:
        return out
    return replace(out, check=replace(out.check, report=None))


def _child_main() -> None:
    out = os.dup(1)
    os.dup2(2, 1)  # a print must not corrupt the pipe
    rx, tx = Connection(os.dup(0), writable=False), Connection(out, readable=False)
    from groundstation.replan.monitor import warm_up
    from groundstation.replan.replanner import replan

    while True:
        try:
            kind, value = rx.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        try:
            if kind == "warm":
                if value is not None:
                    warm_up(value)
                tx.send(("ok", None))
            elif kind == "replan":
                tx.send(("ok", slim(replan(**value))))
            else:
                tx.send(("error", f"unknown request {kind!r}"))
        except Exception as e:  # handed to the caller, which holds the vehicle
            tx.send(("error", f"{type(e).__name__}: {e}"))


if __name__ == "__main__":
    # the module's own copy, not __main__'s: what it pickles must unpickle in the parent
    from groundstation.replan.worker import _child_main as main

    main()
