"""Outcomes that must say what the vehicle holds (issue 25): an upload whose read-back
differs leaves the vehicle with the new, differing list (its previous one is gone), and the
error says so. Driven over the real link: our Vehicle against the emulator on loopback UDP,
the emulator altering one stored item between the upload and the read-back."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from groundstation.link.errors import MissionVerifyError
from groundstation.link.vehicle import Vehicle
from missions.items import Cmd, Frame, MissionItem, MissionType
from sitl import emulator
from sitl.emulator.config import EmulatorConfig


def items(n: int = 4) -> list[MissionItem]:
    return [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                        x=47.3977 + 1e-4 * i, y=8.5456, z=20.0 + i) for i in range(n)]


async def test_a_differing_read_back_says_the_vehicle_now_holds_the_new_mission():
    emu = emulator.Emulator(EmulatorConfig(), ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    srv = emu.missions
    answer = srv._on_request_list

    def altered(msg, src, link, now):  # the vehicle stored item 2 with another altitude
        store = list(srv.stores[int(MissionType.MISSION)])
        if store:
            store[2] = replace(store[2], z=store[2].z + 7.0)
            srv.stores[int(MissionType.MISSION)] = tuple(store)
        return answer(msg, src, link, now)

    v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=20.0)
    try:
        first = items(3)
        await v.mission.upload(first)  # the previous mission, read back intact
        srv._on_request_list = altered
        with pytest.raises(MissionVerifyError) as e:
            await v.mission.upload(items(4))
        msg = str(e.value)
        assert "item 2 differs" in msg and "now holds that differing mission" in msg
        assert "not its previous one" in msg
        held = srv.items()
        assert len(held) == 4 and held[2].z == pytest.approx(29.0)  # the new list, as altered
    finally:
        await v.close()
        await emu.stop()
