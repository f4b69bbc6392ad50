"""MAVProxy (the ArduPilot ground station) loads, lists and saves a mission on the emulator."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl.emulator import EmulatorConfig, EmulatorThread

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.000000\t1
2\t0\t3\t16\t0\t0\t0\t0\t47.3980000\t8.5460000\t20.000000\t1
3\t0\t3\t178\t0\t3\t-1\t0\t0\t0\t0.000000\t1
4\t0\t3\t16\t0\t0\t0\t0\t47.3985000\t8.5465000\t25.000000\t1
5\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0.000000\t1
"""


def wait_for(predicate, timeout_s: float) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(0.1)
    return False


class Output:
    """MAVProxy's stdout, read line by line on a thread (it prints what it did)."""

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


def rows(text: str) -> list[list[str]]:
    return [line.split("\t") for line in text.strip().splitlines()[1:]]


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed")
def test_mavproxy_uploads_lists_and_saves_mission(tmp_path):
    src, out = tmp_path / "in.txt", tmp_path / "out.txt"
    src.write_text(WPL)
    with EmulatorThread(EmulatorConfig(autopilot="ardupilot"), ["udpin:127.0.0.1:0"]) as emu:
        port = emu.addresses[0][1]
        p = subprocess.Popen(
            [str(MAVPROXY), f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={tmp_path}",
             "--nowait", "--default-modules=wp,cmdlong,mode,arm"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=tmp_path, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        seen = Output(p.stdout)

        def cmd(line: str) -> None:
            p.stdin.write(line + "\n")
            p.stdin.flush()

        try:
            assert wait_for(lambda: emu.status().received > 0, 30), "MAVProxy never spoke"
            # it addresses the vehicle once it has taken its heartbeat
            assert wait_for(lambda: seen.count(r"online system 1") > 0, 30), seen.tail()
            cmd(f"wp load {src}")
            assert wait_for(lambda: emu.status().mission_count == 6, 20), seen.tail()
            cmd("wp list")  # prints one "CMD FRAME LAT LON ALT p1=... cur=C auto=A" per item
            assert wait_for(lambda: seen.count(r" cur=\d+ auto=\d+$") >= 6, 20), seen.tail()
            cmd(f"wp save {out}")
            assert wait_for(lambda: seen.count(r"^Saved 6 waypoints to ") > 0, 20), seen.tail()
            cmd("arm throttle")
            assert wait_for(lambda: emu.status().armed, 10), seen.tail()
            cmd("mode AUTO")
            assert wait_for(lambda: emu.status().mode == "mission", 10), seen.tail()
        finally:
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    got, want = rows(out.read_text()), rows(WPL)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g[3] == w[3]  # command
        assert [float(x) for x in g[4:11]] == pytest.approx([float(x) for x in w[4:11]], abs=1e-6)
