"""An :class:`~sitl.emulator.emulator.Emulator` in a child process of its own.

A real vehicle computes on its own processor: a ground station that plans for a second
does not slow the vehicle's clock or its link. :class:`EmulatorThread` shares the
interpreter (and its lock) with the caller; :class:`EmulatorProcess` does not: the child
(``python -m sitl.emulator.process``, a fresh interpreter, so nothing of the parent's
threads, event loop or ``__main__`` is inherited or re-run) runs the emulator on its own
event loop, and the parent reaches it only through the UDP endpoints (MAVLink, as any
ground station) and the child's stdin/stdout, which carry pickled requests and answers
(``multiprocessing.connection``) for the status and the world's record (collisions,
violations, what was published when): what the benchmark and the tests read. The child's
own prints go to its stderr. POSIX only (pipes as connections).

``time.monotonic()`` is the system's monotonic clock on Linux, macOS and Windows, shared
by both processes: the world's publication times compare with the ground station's
reception times.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any

from planners.scenario import Scenario
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.emulator import Emulator, EmulatorStatus
from sitl.emulator.world import Incident, Published, WorldParams

#: Start of the child: a fresh interpreter imports numpy, pymavlink and the emulator
#: (2-3 s on an idle machine; 60 s leaves room for two busy cores).
START_TIMEOUT_S = 60.0
#: A status request is answered between two ticks of the child's loop (50 Hz).
REPLY_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class WorldRecord:
    """What the child's world saw and published (empty without a scenario)."""

    collisions: int = 0
    violations: int = 0
    world_s: float = 0.0
    odometer_m: float = 0.0
    min_clearance_m: float = float("inf")
    incidents: tuple[Incident, ...] = field(default=())
    log: tuple[Published, ...] = field(default=())


class EmulatorProcessError(RuntimeError):
    """The child did not start, died, or did not answer."""


def _record(emu: Emulator) -> WorldRecord:
    w = emu.world
    if w is None:
        return WorldRecord()
    return WorldRecord(collisions=w.collisions, violations=w.violations, world_s=w.t, odometer_m=w.odometer_m,
                       min_clearance_m=w.min_clearance_m, incidents=tuple(w.incidents), log=tuple(w.log))


async def _serve_child(conn: _Duplex, config: EmulatorConfig, endpoints: Sequence[str],
                       scenario: Scenario | None, world: WorldParams | None) -> None:
    emu = Emulator(config, endpoints, scenario=scenario, world=world)
    try:
        await emu.start()
    except Exception as e:  # handed to the parent's start()
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", emu.addresses))
    loop = asyncio.get_running_loop()
    done = asyncio.Event()

    def answer() -> None:
        try:
            what = conn.recv()
        except (EOFError, OSError):  # the parent is gone: stop
            done.set()
            return
        if what == "status":
            conn.send(("status", emu.status()))
        elif what == "world":
            conn.send(("world", _record(emu)))
        elif what == "stop":
            conn.send(("stopped", (emu.status(), _record(emu))))
            done.set()

    loop.add_reader(conn.fileno(), answer)
    try:
        await done.wait()
    finally:
        loop.remove_reader(conn.fileno())
        await emu.stop()


class _Duplex:
    """Requests from one pipe, answers to another (the child's stdin and stdout)."""

    def __init__(self, rx: Connection, tx: Connection) -> None:
        self.rx, self.tx = rx, tx

    def recv(self) -> Any:
        return self.rx.recv()

    def send(self, obj: Any) -> None:
        self.tx.send(obj)

    def poll(self, timeout_s: float) -> bool:
        return self.rx.poll(timeout_s)

    def fileno(self) -> int:
        return self.rx.fileno()

    def close(self) -> None:
        self.rx.close()
        self.tx.close()


def _child_main() -> None:
    """``python -m sitl.emulator.process``: the answers on a copy of stdout, and stdout
    itself onto stderr (a print must not corrupt the pipe)."""
    out = os.dup(1)
    os.dup2(2, 1)
    conn = _Duplex(Connection(os.dup(0), writable=False), Connection(out, readable=False))
    try:
        config, endpoints, scenario, world = conn.recv()
        asyncio.run(_serve_child(conn, config, endpoints, scenario, world))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        conn.close()


class EmulatorProcess:
    """An emulator in a spawned child process (``start()`` / ``stop()`` or ``with``).

    Same arguments as :class:`~sitl.emulator.emulator.Emulator` (no custom flight model
    or generator: the child builds its own defaults). :attr:`addresses` are valid after
    ``start``; :meth:`status` and :meth:`world` ask the child (thread-safe; a round trip
    of a few milliseconds); :meth:`stop` returns the final status and world record and
    always ends the child.
    """

    def __init__(self, config: EmulatorConfig | None = None,
                 endpoints: Sequence[str] = ("udpin:127.0.0.1:0",), *, scenario: Scenario | None = None,
                 world: WorldParams | None = None) -> None:
        self.config = config or EmulatorConfig()
        self.endpoints = tuple(endpoints)
        self.scenario = scenario
        self.world_params = world
        self._proc: subprocess.Popen[bytes] | None = None
        self._conn: _Duplex | None = None
        self._lock = threading.Lock()
        self._addresses: list[tuple[str, int]] = []
        self.final: tuple[EmulatorStatus, WorldRecord] | None = None

    def start(self, timeout_s: float = START_TIMEOUT_S) -> EmulatorProcess:
        if self._proc is not None:
            return self
        self._proc = subprocess.Popen([sys.executable, "-m", "sitl.emulator.process"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, close_fds=True)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._conn = _Duplex(Connection(os.dup(self._proc.stdout.fileno()), writable=False),
                             Connection(os.dup(self._proc.stdin.fileno()), readable=False))
        self._proc.stdin.close()
        self._proc.stdout.close()
        try:
            self._conn.send((self.config, self.endpoints, self.scenario, self.world_params))
            kind, value = self._receive(timeout_s)
        except EmulatorProcessError:
            self._kill()
            raise
        if kind != "ready":
            self._kill()
            raise EmulatorProcessError(f"the emulator did not start: {value}")
        self._addresses = list(value)
        return self

    @property
    def addresses(self) -> list[tuple[str, int]]:
        return list(self._addresses)

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def status(self) -> EmulatorStatus:
        if self.final is not None:
            return self.final[0]
        value: EmulatorStatus = self._ask("status")
        return value

    def world(self) -> WorldRecord:
        if self.final is not None:
            return self.final[1]
        value: WorldRecord = self._ask("world")
        return value

    def stop(self, timeout_s: float = REPLY_TIMEOUT_S) -> tuple[EmulatorStatus, WorldRecord] | None:
        """Stop the child; the last status and world record (None if it had died)."""
        if self._proc is None:
            return self.final
        try:
            if self._proc.poll() is None:
                self.final = self._ask("stop", timeout_s)
        except EmulatorProcessError:
            pass
        finally:
            try:
                self._proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                pass
            self._kill()
        return self.final

    def __enter__(self) -> EmulatorProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- the pipe --------------------------------------------------------------------
    def _ask(self, what: str, timeout_s: float = REPLY_TIMEOUT_S) -> Any:
        with self._lock:
            if self._conn is None:
                raise EmulatorProcessError("the emulator process is not running")
            try:
                self._conn.send(what)
            except (OSError, ValueError) as e:
                raise EmulatorProcessError(f"the emulator process is gone ({e})") from None
            _, value = self._receive(timeout_s)
            return value

    def _receive(self, timeout_s: float) -> tuple[str, Any]:
        assert self._conn is not None
        try:
            if not self._conn.poll(timeout_s):
                raise EmulatorProcessError(f"the emulator process did not answer within {timeout_s:g} s")
            kind, value = self._conn.recv()
        except (EOFError, OSError) as e:
            raise EmulatorProcessError(f"the emulator process is gone ({e or 'closed'})") from None
        return str(kind), value

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)


if __name__ == "__main__":
    # the module's own copy, not __main__'s: what it pickles must unpickle in the parent
    from sitl.emulator.process import _child_main as main

    main()
