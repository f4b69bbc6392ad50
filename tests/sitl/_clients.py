"""Helpers the tests against real clients share (MAVProxy, MAVSDK-Python): free ports,
waiting for a condition with a deadline, MAVProxy as a child process with its output read
on a thread, and a MAVSDK ``System`` connected to an emulator's port."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"

#: A six-item ArduPilot mission (home, takeoff, waypoint, speed, waypoint, RTL).
WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.000000\t1
2\t0\t3\t16\t0\t0\t0\t0\t47.3980000\t8.5460000\t20.000000\t1
3\t0\t3\t178\t0\t3\t-1\t0\t0\t0\t0.000000\t1
4\t0\t3\t16\t0\t0\t0\t0\t47.3985000\t8.5465000\t25.000000\t1
5\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0.000000\t1
"""


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A loopback port free now (UDP by default; ``socket.SOCK_STREAM`` for gRPC)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], Any], timeout_s: float, what: str | None = None) -> Any:
    """Poll ``predicate`` until it is truthy and return its value. At the deadline: False,
    or (``what`` given) an AssertionError naming what was awaited."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        v = predicate()
        if v:
            return v
        time.sleep(0.05)
    if what is not None:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
    return False


class Output:
    """A child's stdout, read line by line on a thread (MAVProxy prints what it did)."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._lock = threading.Lock()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def count(self, pattern: str) -> int:
        with self._lock:
            return sum(1 for line in self.lines if re.search(pattern, line))

    def tail(self) -> str:
        with self._lock:
            return "\n".join(self.lines[-20:])


class MavProxy:
    """A running ``mavproxy.py`` (``send`` a command line; ``seen`` is its output)."""

    def __init__(self, p: subprocess.Popen[str]) -> None:
        self.p = p
        self.seen = Output(p.stdout)

    def send(self, line: str) -> None:
        assert self.p.stdin is not None
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()


@contextlib.contextmanager
def mavproxy(port: int, state_dir: Path, modules: str = "wp,cmdlong,mode,arm") -> Iterator[MavProxy]:
    """MAVProxy talking to ``udpout:127.0.0.1:<port>`` (an emulator's udpin endpoint),
    terminated (killed after 10 s) on exit."""
    p = subprocess.Popen(
        [str(MAVPROXY), f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={state_dir}",
         "--nowait", f"--default-modules={modules}"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=state_dir, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        yield MavProxy(p)
    finally:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


async def mavsdk_system(udp_port: int, timeout_s: float = 15.0) -> Any:
    """A MAVSDK ``System`` (its own mavsdk_server on a free gRPC port) listening on
    ``udpin://127.0.0.1:<udp_port>``, returned once it reports a connected vehicle."""
    from mavsdk import System

    system = System(port=free_port(socket.SOCK_STREAM))
    await system.connect(system_address=f"udpin://127.0.0.1:{udp_port}")

    async def connected() -> None:
        async for state in system.core.connection_state():
            if state.is_connected:
                return

    await asyncio.wait_for(connected(), timeout_s)
    return system
