"""MAVProxy (the ArduPilot ground station) loads, lists and saves a mission on the emulator."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from sitl.emulator import EmulatorConfig, EmulatorThread

sys.path.insert(0, str(Path(__file__).parent))
from _clients import MAVPROXY, WPL, mavproxy, wait_for  # noqa: E402


def rows(text: str) -> list[list[str]]:
    return [line.split("\t") for line in text.strip().splitlines()[1:]]


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed")
def test_mavproxy_uploads_lists_and_saves_mission(tmp_path):
    src, out = tmp_path / "in.txt", tmp_path / "out.txt"
    src.write_text(WPL)
    with EmulatorThread(EmulatorConfig(autopilot="ardupilot"), ["udpin:127.0.0.1:0"]) as emu, \
            mavproxy(emu.addresses[0][1], tmp_path) as mp:
        seen, cmd = mp.seen, mp.send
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
    got, want = rows(out.read_text()), rows(WPL)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g[3] == w[3]  # command
        assert [float(x) for x in g[4:11]] == pytest.approx([float(x) for x in w[4:11]], abs=1e-6)
