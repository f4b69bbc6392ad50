"""A mission the vehicle has no room for (issue 25): the emulator answers MISSION_COUNT
above its capacity with MISSION_ACK NO_SPACE and a STATUSTEXT naming the capacity; our
link's error names the count it tried, and the vehicle keeps its previous mission."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from groundstation.link.errors import MissionNoSpaceError
from groundstation.link.vehicle import Vehicle
from missions.items import Cmd, MissionItem
from sitl import emulator


def items(n: int) -> list[MissionItem]:
    h = emulator.DEFAULT_HOME
    return [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, x=h.lat + 1e-5 * i, y=h.lon, z=20.0) for i in range(n)]


async def test_no_space_names_count_and_capacity_and_keeps_the_old_mission():
    emu = emulator.Emulator(emulator.EmulatorConfig(max_items=5), ["udpin:127.0.0.1:0"],
                            rng=np.random.default_rng(0))
    await emu.start()
    v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=5.0)
    texts: list[str] = []

    async def collect() -> None:
        async for t in v.telemetry.status_text():
            texts.append(t)

    task = asyncio.create_task(collect())
    try:
        await v.mission.upload(items(3))
        await asyncio.sleep(0)
        with pytest.raises(MissionNoSpaceError, match=r"MISSION_COUNT 10 \(the vehicle has room for fewer than 10"):
            await v.mission.upload(items(10))
        t_end = time.monotonic() + 5.0
        while not any("capacity 5" in t for t in texts):
            assert time.monotonic() < t_end, f"no capacity STATUSTEXT; saw {texts}"
            await asyncio.sleep(0.02)
        assert any(t == "Mission rejected: 10 items > capacity 5" for t in texts), texts
        assert len(emu.missions.items()) == 3
    finally:
        task.cancel()
        await v.close()
        await emu.stop()
