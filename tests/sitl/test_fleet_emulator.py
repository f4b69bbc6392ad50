"""The fleet emulator (sitl.emulator.fleet): several vehicles behind one endpoint, a
deconflicted fleet flown to completion over the link, MAVSDK on one vehicle's own port."""

from __future__ import annotations

import asyncio
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from groundstation.pipeline import fleet as fl
from planners.fleet import FleetVehicle
from sitl.emulator.config import config_for_scenario
from sitl.emulator.fleet import FleetEmulator, FleetEmulatorThread, fleet_configs

sys.path.insert(0, str(Path(__file__).parent))
from _clients import free_port, mavsdk_system, wait_for  # noqa: E402

sys.path.insert(0, str(Path(__file__).parents[1] / "groundstation"))
from _fleet import planned_fleet  # noqa: E402

SPEEDUP = 8.0

CORRIDOR = """name = "corridor"
kind = "obstacles"
bounds = { x = [0, 200], y = [0, 200], z = [0, 60] }
start = [10, 100, 10]
goal = [190, 100, 10]
home = { lat = 47.397742, lon = 8.545594, alt = 488.0 }
obstacles = [
""" + ",\n".join(f"  {{ center = [{x}, {y}], height = 30, radius = 4 }}"
                 for x in range(30, 180, 10) for y in (84, 116)) + "\n]\n"
SWAP = (FleetVehicle(name="a", sysid=1, start=(10, 100, 10), goal=(190, 100, 10)),
        FleetVehicle(name="b", sysid=2, start=(190, 100, 10), goal=(10, 100, 10)))


@pytest.fixture(scope="module")
def corridor_plan(tmp_path_factory):
    return planned_fleet(tmp_path_factory.mktemp("corridor"), SWAP, seed=4, scenario_text=CORRIDOR, name="corridor",
                         fleet_file=True)


@pytest.mark.slow  # two emulated flights over UDP: about a minute on two busy cores
def test_swapped_corridor_verified_and_flown_to_completion(corridor_plan):
    sc, out = corridor_plan
    op = fl.open_fleet_plan(out)
    rep = fl.run_fleet_verify(op, controllers=("lqr", "elqr"), dt=0.05, seed=2)
    assert rep.ok and rep.least_separation_m >= op.doc.min_separation_m, rep.to_dict()
    fc = fl.check_fleet(op, rng=np.random.default_rng(0), controllers=("lqr", "elqr"))
    base = config_for_scenario(sc, speedup=SPEEDUP)
    fe = FleetEmulator(fleet_configs(base, 2, launch_xy=[v.start[:2] for v in SWAP]), "udpin:127.0.0.1:0",
                       scenario=sc)
    with FleetEmulatorThread(fe) as t:
        url = f"udpout:127.0.0.1:{t.addresses[0][1]}"

        async def go():
            links = await fl.connect_fleet(url, (1, 2), timeout_s=30)
            try:
                return await fl.fly_fleet(links, fc, time_scale=1 / SPEEDUP, timeout_s=600)
            finally:
                for v in links.values():
                    await v.close()

        flight = asyncio.run(go())
        st = t.status()
    assert flight.completed == 2, {k: getattr(r, "message", r) for k, r in flight.reports.items()}
    assert st.separation_losses == 0 and st.collisions == 0
    assert st.least_separation_m >= op.doc.min_separation_m
    # both ended on their goals (the other's start)
    for s, v in zip(st.vehicles, SWAP, strict=True):
        assert math.dist(s.position_enu[:2], v.goal[:2]) < 3.0, s.line()


def test_separation_losses_are_counted():
    """Two vehicles flown at each other through the emulator's own API: one loss."""
    from sitl.emulator.config import EmulatorConfig

    fe = FleetEmulator(fleet_configs(EmulatorConfig(speedup=1.0), 2, spacing_m=20.0), "udpin:127.0.0.1:0",
                       separation_m=5.0)
    for v in fe.vehicles:
        v.vehicle.arm()
        v.vehicle.takeoff(10.0)

    def steps(n: int) -> None:  # the fleet's lockstep without the link's servicing
        for _ in range(n):
            fe.step(0.02)

    steps(400)
    assert fe.vehicles[0].vehicle.height_m > 5
    assert fe.separation_losses == 0 and fe.least_separation_m == pytest.approx(20.0, abs=0.5)
    fe.vehicles[1].vehicle.pos[0] = fe.vehicles[0].vehicle.pos[0] + 1.0  # step in
    steps(20)
    assert fe.separation_losses == 1  # counted once per entry, not per step
    assert fe.least_separation_m < 5.0


def test_one_world_clock_for_every_vehicle():
    """The fleet's world clock starts with the first vehicle armed and every vehicle's
    world runs on it: a vehicle armed later sees the same world time as the first."""
    from groundstation.pipeline.opening import load_scenario

    sc = load_scenario("env3")
    base = config_for_scenario(sc, speedup=1.0)
    fe = FleetEmulator(fleet_configs(base, 2, spacing_m=20.0), "udpin:127.0.0.1:0", scenario=sc)
    for _ in range(10):
        fe.step(0.02)
    assert fe.world_s == 0.0 and not fe.world_started  # nobody armed: the world stands
    first, second = fe.vehicles
    first.vehicle.arm()
    for _ in range(100):
        fe.step(0.02)
    second.vehicle.arm()
    for _ in range(50):
        fe.step(0.02)
    assert fe.world_s == pytest.approx(3.0)
    st = fe.status()
    assert st.world_s == pytest.approx(3.0)
    # without the shared clock the second vehicle's world would read 1.0 s (from its arming)
    assert [s.world_s for s in st.vehicles] == pytest.approx([3.0, 3.0])
    assert first.vehicle.t == second.vehicle.t  # one simulated time for the vehicles too


@pytest.mark.slow  # mavsdk_server and a flight
def test_mavsdk_uploads_to_sysid_2_while_sysid_1_flies(corridor_plan):
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.mission_raw import MissionItem as RawItem

    from groundstation.pipeline.build import build_mission

    sc, out = corridor_plan
    op = fl.open_fleet_plan(out)
    shared = free_port()
    base = config_for_scenario(sc, speedup=2.0)
    fe = FleetEmulator(fleet_configs(base, 2, launch_xy=[v.start[:2] for v in SWAP]),
                       f"udpout:127.0.0.1:{shared}", port_per_vehicle=True, scenario=sc)
    with FleetEmulatorThread(fe):
        one = fe.vehicle(1)
        items = build_mission(op.scenarios[0], op.doc.vehicles[0].waypoints).mission.items

        async def go():
            from groundstation.link import LinkConfig, Vehicle

            v1 = await Vehicle.connect(f"udpin:127.0.0.1:{shared}", config=LinkConfig(target_system=1),
                                       timeout_s=30)
            try:
                await v1.mission.upload(list(items))
                await v1.action.arm()
                await v1.action.start_mission(0, len(items) - 1)
                await asyncio.to_thread(wait_for, lambda: one.vehicle.height_m > 3, 30, "sysid 1 in the air")
                system = await mavsdk_system(shared + 2, timeout_s=30)
                lat, lon = int(round(sc.home.lat * 1e7)), int(round(sc.home.lon * 1e7))
                mine = [RawItem(0, 6, 22, 1, 1, 0.0, 0.0, 0.0, math.nan, lat, lon, 12.0, 0)] + [
                    RawItem(i, 6, 16, 0, 1, 0.0, 2.0, 0.0, math.nan, lat + 50 * i, lon, 12.0, 0) for i in range(1, 6)]
                await asyncio.wait_for(system.mission_raw.upload_mission(mine), 30)
                back = await asyncio.wait_for(system.mission_raw.download_mission(), 30)
                flying = one.vehicle.armed and one.vehicle.height_m > 1
                system._stop_mavsdk_server()
                return mine, back, flying
            finally:
                await v1.close()

        mine, back, flying = asyncio.run(go())
        assert flying, "sysid 1 stopped flying during sysid 2's upload"
        assert [(b.seq, b.command, b.x, b.y) for b in back] == [(m.seq, m.command, m.x, m.y) for m in mine]
        assert len(fe.vehicle(2).missions.items()) == len(mine)
        assert [int(i.command) for i in one.missions.items()] == [int(i.command) for i in items]
    del mavsdk


@pytest.mark.slow
def test_cli_upload_and_fly_a_fleet_plan_on_the_builtin_fleet(corridor_plan):
    from typer.testing import CliRunner

    import groundstation.cli  # noqa: F401
    from groundstation.cli.app import app

    _, out = corridor_plan
    r = CliRunner().invoke(app, ["fly", str(out), "--speedup", "4", "--timeout", "30"])
    assert r.exit_code == 0, r.output
    assert "fly: 2/2 missions completed" in r.output
