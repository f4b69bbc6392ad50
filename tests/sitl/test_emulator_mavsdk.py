"""MAVSDK-Python (pinned mavsdk==3.10.2, gRPC + bundled mavsdk_server) against the emulator.

One mavsdk_server per autopilot flavour (it takes about a second to start); every port is
picked free so this runs beside other tests. The emulator sends to MAVSDK's udpin port (udpout),
as it would to 14540.
"""

from __future__ import annotations

import asyncio
import importlib.metadata
import math
import socket
import sys
from pathlib import Path

import pytest
import pytest_asyncio

mavsdk = pytest.importorskip("mavsdk")
if importlib.metadata.version("mavsdk") != "3.10.2":  # pinned in pyproject's test extra
    pytest.skip("tested against mavsdk 3.10.2", allow_module_level=True)
from mavsdk.mission_raw import MissionItem as RawItem  # noqa: E402
from mavsdk.telemetry import FlightMode as SdkMode  # noqa: E402

from sitl.emulator import DEFAULT_HOME, EmulatorConfig, EmulatorThread  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from _clients import free_port, mavsdk_system  # noqa: E402

pytestmark = pytest.mark.asyncio(loop_scope="module")


def mission(n: int) -> list[RawItem]:
    items = [RawItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, math.nan, int(round(DEFAULT_HOME.lat * 1e7)),
                     int(round(DEFAULT_HOME.lon * 1e7)), 12.0, 0)]
    for i in range(1, n):
        items.append(RawItem(i, 6, 16, 0, 1, 0.0, 2.0, 0.0, math.nan,
                             int(round((DEFAULT_HOME.lat + 2e-4 + 1e-5 * i) * 1e7)),
                             int(round((DEFAULT_HOME.lon + 1e-5 * (i % 7)) * 1e7)),
                             12.0 + 0.5 * (i % 3), 0))
    return items


def same(a: RawItem, b: RawItem) -> bool:
    fields = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4",
              "x", "y", "z", "mission_type")
    return all(getattr(a, f) == getattr(b, f) or
               (isinstance(getattr(a, f), float) and math.isnan(getattr(a, f))
                and math.isnan(getattr(b, f))) for f in fields)


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def emulator(request):
    port = free_port(socket.SOCK_DGRAM)
    cfg = EmulatorConfig(speedup=4.0, autopilot=request.param)
    with EmulatorThread(cfg, [f"udpout:127.0.0.1:{port}"]) as emu:
        yield emu, port


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def drone(emulator):
    _, port = emulator
    system = await mavsdk_system(port, timeout_s=15)
    yield system
    process = system._server_process
    system._stop_mavsdk_server()
    if process is not None:
        process.wait(5)
        assert process.poll() is not None


async def first(stream, predicate=lambda x: True, timeout=10.0):
    async def find():
        async for x in stream:
            if predicate(x):
                return x
    return await asyncio.wait_for(find(), timeout)


async def test_mavsdk_upload_and_download_50_items_identical(drone, emulator):
    items = mission(50)
    await asyncio.wait_for(drone.mission_raw.upload_mission(items), 10)
    assert emulator[0].status().mission_count == 50
    back = await asyncio.wait_for(drone.mission_raw.download_mission(), 10)
    assert len(back) == 50
    if emulator[0].emulator.config.autopilot == "ardupilot":  # seq 0 is home there, whatever was sent
        home, want = back[0], emulator[0].emulator._home_item()
        assert home.command == 16 and home.frame == 0 and home.z == pytest.approx(want.z, abs=1e-3)
        assert (home.x, home.y) == (round(want.x * 1e7), round(want.y * 1e7))
        items, back = items[1:], back[1:]
    assert all(same(a, b) for a, b in zip(items, back, strict=True))


async def test_mavsdk_sees_autopilot_and_home(drone):
    info = await asyncio.wait_for(drone.info.get_identification(), 10)
    assert info.hardware_uid  # from AUTOPILOT_VERSION
    home = await first(drone.telemetry.home())
    assert home.latitude_deg == pytest.approx(DEFAULT_HOME.lat, abs=1e-6)


async def test_mavsdk_arms_starts_mission_and_moves_toward_first_waypoint(drone, emulator):
    if emulator[0].status().mission_count != 50:  # run on its own
        await asyncio.wait_for(drone.mission_raw.upload_mission(mission(50)), 10)
    await drone.action.arm()
    assert await first(drone.telemetry.armed(), bool)
    await drone.mission_raw.start_mission()
    assert await first(drone.telemetry.flight_mode(), lambda m: m == SdkMode.MISSION)
    start = await first(drone.telemetry.position())
    target_lat = mission(2)[1].x / 1e7
    pos = await first(drone.telemetry.position(),
                      lambda p: p.latitude_deg > start.latitude_deg + 2e-5, timeout=20)
    assert pos.relative_altitude_m > 5.0  # took off first
    assert abs(pos.latitude_deg - target_lat) < abs(start.latitude_deg - target_lat)
    progress = await first(drone.mission_raw.mission_progress(), lambda p: p.current >= 1, timeout=20)
    assert progress.total == 50
