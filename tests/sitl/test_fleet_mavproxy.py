"""MAVProxy sees every vehicle of a fleet emulator behind one endpoint and loads a
mission into the one it is switched to (``vehicle N``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.emulator import EmulatorConfig
from sitl.emulator.fleet import FleetEmulator, FleetEmulatorThread, fleet_configs

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
sys.path.insert(0, str(Path(__file__).parent))
from test_emulator_mavproxy import WPL, Output, wait_for  # noqa: E402


@pytest.mark.slow  # MAVProxy takes seconds to start and to list three vehicles
@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed")
def test_mavproxy_sees_every_vehicle_and_loads_into_the_chosen_one(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text(WPL)
    fe = FleetEmulator(fleet_configs(EmulatorConfig(autopilot="ardupilot"), 3), "udpin:127.0.0.1:0")
    with FleetEmulatorThread(fe) as t:
        port = t.addresses[0][1]
        p = subprocess.Popen(
            [str(MAVPROXY), f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={tmp_path}",
             "--nowait", "--default-modules=wp,cmdlong,mode,arm"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=tmp_path, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        seen = Output(p.stdout)

        def cmd(line: str) -> None:
            assert p.stdin is not None
            p.stdin.write(line + "\n")
            p.stdin.flush()

        try:
            for sid in (1, 2, 3):
                assert wait_for(lambda sid=sid: seen.count(rf"Detected vehicle {sid}:1 ") > 0, 60), seen.tail()
            cmd("vehicle 2")
            cmd(f"wp load {src}")
            assert wait_for(lambda: len(fe.vehicle(2).missions.items()) == 6, 30), seen.tail()
            assert not fe.vehicle(1).missions.items() and not fe.vehicle(3).missions.items()
        finally:
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
