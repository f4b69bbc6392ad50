"""MAVProxy sees every vehicle of a fleet emulator behind one endpoint and loads a
mission into the one it is switched to (``vehicle N``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from sitl.emulator import EmulatorConfig
from sitl.emulator.fleet import FleetEmulator, FleetEmulatorThread, fleet_configs

sys.path.insert(0, str(Path(__file__).parent))
from _clients import MAVPROXY, WPL, mavproxy, wait_for  # noqa: E402


@pytest.mark.slow  # MAVProxy takes seconds to start and to list three vehicles
@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed")
def test_mavproxy_sees_every_vehicle_and_loads_into_the_chosen_one(tmp_path):
    src = tmp_path / "in.txt"
    src.write_text(WPL)
    fe = FleetEmulator(fleet_configs(EmulatorConfig(autopilot="ardupilot"), 3), "udpin:127.0.0.1:0")
    with FleetEmulatorThread(fe) as t, mavproxy(t.addresses[0][1], tmp_path) as mp:
        for sid in (1, 2, 3):
            assert wait_for(lambda sid=sid: mp.seen.count(rf"Detected vehicle {sid}:1 ") > 0, 60), mp.seen.tail()
        mp.send("vehicle 2")
        mp.send(f"wp load {src}")
        assert wait_for(lambda: len(fe.vehicle(2).missions.items()) == 6, 30), mp.seen.tail()
        assert not fe.vehicle(1).missions.items() and not fe.vehicle(3).missions.items()
