"""Battery pre-arm check of the emulator (issue 25): below ``arm_min_battery`` (15 %, PX4's
BAT_LOW_THR) arming is denied with a COMMAND_ACK DENIED and a STATUSTEXT saying why, as
PX4 and ArduPilot do. Driven over the real link (our Vehicle against the emulator on
loopback UDP), and through ``uavplan fly`` against ``uavplan sitl --battery 5`` (slow).
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from groundstation.link.errors import CommandDeniedError
from groundstation.link.vehicle import Vehicle
from sitl import emulator
from sitl.emulator.config import EmulatorConfig


async def wait_for(pred, timeout_s: float, what: str) -> None:
    t_end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < t_end, f"{what} not seen within {timeout_s:g} s"
        await asyncio.sleep(0.02)


async def pair(**cfg):
    emu = emulator.Emulator(EmulatorConfig(**cfg), ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=5.0)
    return emu, v


@pytest.mark.parametrize("charge", [0.0, 0.05, 0.149])
async def test_arming_below_the_threshold_is_denied_with_a_statustext(charge):
    emu, v = await pair(battery=charge)
    texts: list[str] = []

    async def collect() -> None:
        async for t in v.telemetry.status_text():
            texts.append(t)

    task = asyncio.create_task(collect())
    try:
        await asyncio.sleep(0)  # the collector is subscribed before the command goes out
        with pytest.raises(CommandDeniedError):
            await v.action.arm()
        await wait_for(lambda: any("Arming denied: battery" in t for t in texts), 5.0,
                       "the pre-arm STATUSTEXT")
        assert not emu.vehicle.armed
        assert any(f"battery {100 * charge:.0f}% < 15% minimum" in t for t in texts), texts
    finally:
        task.cancel()
        await v.close()
        await emu.stop()


async def test_arming_at_or_above_the_threshold_and_with_the_check_off_is_accepted():
    for cfg in ({"battery": 0.15}, {"battery": 0.9}, {"battery": 0.0, "arm_min_battery": 0.0},
                {"battery": 0.3, "arm_min_battery": 0.25}):
        emu, v = await pair(**cfg)
        try:
            await v.action.arm()
            await wait_for(lambda v=v: v.telemetry.status.armed, 5.0, f"armed with {cfg}")
            await v.action.disarm()
        finally:
            await v.close()
            await emu.stop()


async def test_configurable_threshold_refuses_above_the_default():
    emu, v = await pair(battery=0.4, arm_min_battery=0.5)
    try:
        with pytest.raises(CommandDeniedError):
            await v.action.arm()
        assert not emu.vehicle.armed
    finally:
        await v.close()
        await emu.stop()


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_threshold_and_charge_are_checked(bad):
    with pytest.raises(ValueError, match="fraction"):
        EmulatorConfig(arm_min_battery=bad)
    with pytest.raises(ValueError, match="fraction"):
        EmulatorConfig(battery=bad)


@pytest.mark.slow
def test_fly_cli_at_low_battery_the_gate_refuses_and_forced_the_vehicle_denies_arming(tmp_path):
    """``uavplan fly`` against ``uavplan sitl --battery 5``: the gate's battery check refuses
    (exit 1, the charge and what the flight needs); with ``--force`` the upload goes ahead
    and the emulator's pre-arm check denies arming (exit 1, still on the ground)."""
    import re
    import subprocess
    import sys

    from missions import wpl
    from missions.items import Cmd, Frame, MissionItem
    from missions.mission import Mission

    home = (47.397742, 8.545594, 488.0)
    f = tmp_path / "m.waypoints"
    f.write_text(wpl.dumps(Mission(home=home, items=tuple(
        MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                    x=home[0] + 1e-4 * i, y=home[1], z=20.0) for i in range(3)))))
    cli = [sys.executable, "-c", "from groundstation.console import main; main()"]
    sitl = subprocess.Popen([*cli, "sitl", "--battery", "5", "--listen", "udpin:127.0.0.1:0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert sitl.stdout is not None
        seen, port = [], None
        t_end = time.monotonic() + 60
        while port is None and time.monotonic() < t_end:
            line = sitl.stdout.readline()
            seen.append(line)
            m = re.search(r"udpin:127\.0\.0\.1:(\d+)", line)
            port = int(m.group(1)) if m and m.group(1) != "0" else None
        assert port, f"sitl announced no port within 60 s: {seen}"
        url = f"udpout:127.0.0.1:{port}"
        p = subprocess.run([*cli, "fly", str(f), "--connect", url, "--timeout", "30"],
                           capture_output=True, text=True, timeout=180)
        assert p.returncode == 1, p.stderr
        assert "battery 5% is not enough" in p.stderr and "Traceback" not in p.stderr
        p = subprocess.run([*cli, "fly", str(f), "--connect", url, "--timeout", "30", "--force"],
                           capture_output=True, text=True, timeout=180)
        assert p.returncode == 1, p.stderr
        assert "ARM_DISARM refused" in p.stderr and "DENIED" in p.stderr and "Traceback" not in p.stderr
        assert "landed" not in p.stdout
    finally:
        sitl.terminate()
        sitl.wait(timeout=30)
