"""The link against the real emulator over loopback UDP (same event loop, free ports).

Lossy runs use protocol timeouts scaled down by the same factor on both sides (the
emulator's re-request timer and ours), so 200-item transfers at 20 % loss take seconds.
"""

from __future__ import annotations

import asyncio
import contextlib
import time

import numpy as np
import pytest

from groundstation.link import (
    LinkConfig,
    MissionTimeouts,
    SigningError,
    SigningKey,
    Vehicle,
)
from groundstation.link.errors import (
    CommandDeniedError,
    LinkLostError,
    MissionCancelledError,
    MissionDeniedError,
    MissionInvalidError,
    MissionTimeoutError,
    NoVehicleError,
)
from groundstation.link.flight import fly, format_status
from groundstation.link.mission import compare_missions
from missions.items import Cmd, MissionItem, MissionType

emulator = pytest.importorskip("sitl.emulator")

SCALE = 0.2  # protocol timers x0.2: 50 ms per item, 300 ms per step
FAST = MissionTimeouts().scaled(SCALE)


def make_items(n: int, *, seed: int = 0, takeoff: bool = True) -> list[MissionItem]:
    rng = np.random.default_rng(seed)
    home = emulator.DEFAULT_HOME
    lat = home.lat + rng.uniform(-0.002, 0.002, n)
    lon = home.lon + rng.uniform(-0.002, 0.002, n)
    alt = rng.uniform(20, 60, n)
    out = [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, x=float(lat[i]), y=float(lon[i]),
                       z=float(alt[i])) for i in range(n)]
    if takeoff:
        out[0] = MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=home.lat, y=home.lon, z=20.0)
    return out


#: Waits for state changes get slack on a loaded machine (a spec'd limit, such as link
#: loss within 3 s, is asserted separately, never through this helper).
WAIT_SLACK = 4.0


async def wait_for(pred, timeout_s: float) -> None:
    t_end = time.monotonic() + timeout_s * WAIT_SLACK
    while not pred():
        assert time.monotonic() < t_end, "condition not reached in time"
        await asyncio.sleep(0.05)


@contextlib.asynccontextmanager
async def vehicle_pair(*, seed: int = 0, key: SigningKey | None = None,
                       timeouts: MissionTimeouts = FAST, link_timeout_s: float = 2.0,
                       connect_timeout_s: float = 5.0, **cfg):
    """An emulator listening on a free port and our Vehicle connected to it."""
    if "item_timeout_s" not in cfg:
        cfg["item_timeout_s"] = timeouts.item_s
    config = emulator.EmulatorConfig(**cfg)
    emu = emulator.Emulator(config, ["udpin:127.0.0.1:0"], rng=np.random.default_rng(seed))
    await emu.start()
    try:
        port = emu.addresses[0][1]
        v = await Vehicle.connect(f"udpout:127.0.0.1:{port}", signing_key=key,
                                  timeout_s=connect_timeout_s, mission_timeouts=timeouts,
                                  config=LinkConfig(link_timeout_s=link_timeout_s))
        try:
            yield emu, v
        finally:
            await v.close()
    finally:
        await emu.stop()


async def test_discovery_heartbeat_and_identity():
    async with vehicle_pair() as (emu, v):
        info = v.conn.vehicle
        assert info is not None and info.system_id == 1 and info.component_id == 1
        assert not info.armed
        await wait_for(lambda: emu.status().gcs_seen, 10.0)
        assert emu.status().gcs_seen, "our 1 Hz heartbeat reached the vehicle"
        assert v.conn.link_ok


@pytest.mark.parametrize("loss", [0.0, 0.1, 0.2])
async def test_200_items_upload_verified_download_under_loss(loss):
    items = make_items(200, seed=1)
    async with vehicle_pair(seed=11, drop=loss, duplicate=loss / 2, reorder=loss / 2) as (emu, v):
        rep = await v.mission.upload(items)
        assert rep.verified and rep.count == 200
        assert compare_missions(items, list(emu.missions.items())) is None
        got = await v.mission.download()
        assert compare_missions(items, got) is None
        if loss:
            assert rep.retries > 0


async def test_50_percent_loss_fails_clearly_and_keeps_previous_mission():
    old = make_items(10, seed=2)
    new = make_items(200, seed=3)
    async with vehicle_pair(seed=5) as (emu, v):
        await v.mission.upload(old)
        # make the link lossy in both directions now that the old mission is on board
        for ep in emu.endpoints:
            for shim in (ep.incoming, ep.outgoing):
                shim.drop, shim.duplicate, shim.reorder = 0.5, 0.1, 0.1
        t0 = time.monotonic()
        # timed out, cancelled, or (when our cancel of the stalled first attempt was lost
        # too) the restart refused because the vehicle still serves that attempt
        with pytest.raises((MissionTimeoutError, MissionCancelledError, MissionDeniedError)) as ei:
            await v.mission.upload(new)
        msg = str(ei.value)
        assert "upload" in msg and "keeps its previous mission" in msg, msg
        assert time.monotonic() - t0 < 30
        assert compare_missions(old, list(emu.missions.items())) is None


async def test_item_rejected_by_vehicle_stops_with_its_code():
    async with vehicle_pair(reject_item=(4, 12)) as (emu, v):
        with pytest.raises(MissionInvalidError) as ei:
            await v.mission.upload(make_items(10))
        assert ei.value.code == 12
        assert "MAV_MISSION_INVALID_PARAM7" in str(ei.value) and "item 4" in str(ei.value)
        assert len(emu.missions.items()) == 0


async def test_fence_rally_mission_are_kept_apart_and_cleared():
    fence = [MissionItem(seq=i, command=Cmd.NAV_FENCE_CIRCLE_INCLUSION, param1=500.0,
                         x=47.3977, y=8.5456, mission_type=MissionType.FENCE) for i in range(1)]
    rally = [MissionItem(seq=0, command=Cmd.NAV_RALLY_POINT, x=47.398, y=8.546, z=30.0)]
    mission = make_items(6)
    async with vehicle_pair() as (emu, v):
        reps = await v.mission.upload_all(mission=mission, fence=fence, rally=rally)
        assert [r.mission_type for r in reps] == [1, 2, 0]
        assert compare_missions(fence, await v.mission.download(mission_type=MissionType.FENCE),
                                mission_type=MissionType.FENCE) is None
        assert compare_missions(rally, await v.mission.download(mission_type=MissionType.RALLY),
                                mission_type=MissionType.RALLY) is None
        await v.mission.clear(mission_type=MissionType.RALLY)
        assert await v.mission.download(mission_type=MissionType.RALLY) == []
        assert len(await v.mission.download()) == 6


async def test_signing_matching_key_works_and_wrong_key_is_refused():
    key = SigningKey(bytes(range(32)))
    async with vehicle_pair(key=key, signing_key=key.secret) as (emu, v):
        rep = await v.mission.upload(make_items(5))
        assert rep.verified
        assert v.conn.mav.signing.goodsig_count > 0
    wrong = SigningKey(bytes(range(1, 33)))
    with pytest.raises(SigningError) as ei:
        async with vehicle_pair(key=wrong, signing_key=key.secret, connect_timeout_s=1.2):
            pass
    assert "signing key does not match" in str(ei.value)
    assert key.secret.hex() not in str(ei.value) and wrong.secret.hex() not in str(ei.value)
    with pytest.raises(SigningError):
        async with vehicle_pair(key=key, connect_timeout_s=1.2):  # vehicle does not sign
            pass


async def test_no_vehicle_is_a_clear_error():
    from groundstation.link import connect

    with pytest.raises(NoVehicleError, match="no vehicle heartbeat"):
        await connect("udpin:127.0.0.1:0", timeout_s=0.5)


async def test_commands_ack_and_typed_refusal():
    async with vehicle_pair() as (emu, v):
        with pytest.raises(CommandDeniedError, match="MAV_CMD_NAV_RETURN_TO_LAUNCH refused"):
            await v.action.return_to_launch()  # denied on the ground
        await v.mission.upload(make_items(3))
        assert v.telemetry.status.mode == "READY" or v.telemetry.status.mode
        await v.action.arm()
        await wait_for(lambda: v.telemetry.status.armed, 2.0)
        await v.action.set_mode("hold")
        await v.action.disarm()
        await wait_for(lambda: not v.telemetry.status.armed, 2.0)


async def test_fly_carries_a_mission_from_takeoff_to_landing():
    home = emulator.DEFAULT_HOME
    d = 0.0003  # ~30 m legs
    items = [MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=home.lat, y=home.lon, z=15.0),
             MissionItem(seq=1, command=Cmd.NAV_WAYPOINT, x=home.lat + d, y=home.lon, z=15.0),
             MissionItem(seq=2, command=Cmd.NAV_WAYPOINT, x=home.lat + d, y=home.lon + d, z=15.0),
             MissionItem(seq=3, command=Cmd.NAV_LAND, x=home.lat + d, y=home.lon + d, z=0.0)]
    lines = []
    async with vehicle_pair(speedup=20.0, timeouts=MissionTimeouts()) as (emu, v):
        rep = await fly(v, items, on_status=lambda s: lines.append(format_status(s, len(items))),
                        timeout_s=60)
        assert rep.outcome == "landed", rep.message
        assert rep.max_item == 3
        st = emu.status()
        assert not st.armed and st.position_enu[2] < 0.5
        assert abs(st.position_enu[1] - 33) < 5, "landed at the last waypoint, ~33 m north"
    assert any("armed" in ln and "item" in ln for ln in lines)


async def test_fly_vehicle_timeout_is_judged_on_the_vehicles_clock():
    """``vehicle_timeout_s`` counts the vehicle's time_boot_ms since arming, not ours: the
    flight is given up once the emulator's simulated clock has run that long."""
    items = make_items(5)  # legs of ~200 m: far longer than 4 s of flight
    async with vehicle_pair(speedup=4.0, timeouts=MissionTimeouts()) as (emu, v):
        rep = await fly(v, items, vehicle_timeout_s=4.0, timeout_s=120)
        t_sim = emu.status().sim_time_s
        assert rep.outcome == "timeout", rep.message
        assert "4 s of the vehicle's clock" in rep.message
        assert emu.status().armed, "the vehicle flies on: only the watching stopped"
        # armed at the start of the flight: the vehicle's clock ran at least the limit
        assert t_sim >= 4.0, t_sim


async def test_fly_stop_leaves_vehicle_in_rtl_and_says_so():
    items = make_items(5)
    stop = asyncio.Event()
    async with vehicle_pair(speedup=5.0, timeouts=MissionTimeouts()) as (emu, v):
        def watch(s):
            if s.position is not None and s.position.rel_alt_m > 5:
                stop.set()
        rep = await fly(v, items, on_status=watch, stop=stop, timeout_s=60)
        assert rep.outcome == "stopped" and "RTL" in rep.message
        await asyncio.sleep(0.3)
        assert emu.status().mode == "rtl"


async def test_link_loss_mid_flight_is_detected_within_3_s():
    items = make_items(5)
    async with vehicle_pair(speedup=5.0, timeouts=MissionTimeouts(), gcs_timeout_s=60) as (emu, v):
        cut_at = []

        def watch(s):
            if not cut_at and s.position is not None and s.position.rel_alt_m > 3:
                for ep in emu.endpoints:  # the radio goes silent both ways
                    ep.incoming.drop = ep.outgoing.drop = 0.999
                cut_at.append(time.monotonic())
        with pytest.raises(LinkLostError) as ei:
            await fly(v, items, on_status=watch, timeout_s=60)
        detected = time.monotonic() - cut_at[0]
        assert detected < 3.0, detected
        assert "lost mid-flight" in str(ei.value)
        assert v.conn.stats.link_lost == 1
        for ep in emu.endpoints:
            ep.incoming.drop = ep.outgoing.drop = 0.0
        await wait_for(lambda: v.conn.link_ok and v.conn.stats.link_restored == 1, 15.0)
        assert v.conn.link_ok and v.conn.stats.link_restored == 1, "reconnect detected"


async def test_telemetry_iterators_and_takeoff():
    async with vehicle_pair(speedup=10.0) as (emu, v):
        async def first(it):
            async for x in it:
                return x
        pos = await asyncio.wait_for(first(v.telemetry.position()), 3)
        assert pos.lat_deg == pytest.approx(emulator.DEFAULT_HOME.lat, abs=1e-5)
        bat = await asyncio.wait_for(first(v.telemetry.battery()), 3)
        assert 0 < bat.remaining_pct <= 100
        assert await asyncio.wait_for(first(v.telemetry.landed_state()), 3) == "on_ground"
        await v.action.arm()
        await v.action.takeoff(8.0, home_amsl_m=emulator.DEFAULT_HOME.alt)

        async def climbed():
            async for p in v.telemetry.position():
                if p.rel_alt_m > 7.0:
                    return p
        p = await asyncio.wait_for(climbed(), 10)
        assert p.rel_alt_m < 9.5, "took off to the commanded 8 m, not another height"
        await v.action.land()


@pytest.mark.parametrize("autopilot", ["ardupilot", "generic"])
async def test_set_mode_in_each_autopilot_convention(autopilot):
    async with vehicle_pair(autopilot=autopilot, speedup=10.0) as (emu, v):
        await v.mission.upload(make_items(3))
        await v.action.arm()
        await v.action.start_mission()
        # deadlines, not pauses: generous, since a loaded machine delays the 1 Hz heartbeat
        await wait_for(lambda: emu.status().mode == "mission", 10.0)
        # airborne first (10 m of the 20 m takeoff): the modes under test are the in-flight
        # ones. Held on the ground, RTL touches down and disarms at once and "rtl" is never
        # seen (the old intermittent failure: hold was sent as soon as the mode read "mission",
        # sometimes before the climb began; ArduPilot's seq 1 is the takeoff, so no seq test)
        await wait_for(lambda: emu.status().position_enu[2] > 10.0, 10.0)
        await v.action.hold()
        await wait_for(lambda: emu.status().mode == "hold", 10.0)
        await wait_for(lambda: v.telemetry.status.mode in ("LOITER", "HOLD"), 10.0)
        await v.action.return_to_launch()
        seen: list[tuple[str, bool, float]] = []  # the vehicle's mode changes, for the failure message

        def in_rtl() -> bool:
            st = emu.status()
            if not seen or seen[-1][:2] != (st.mode, st.armed):
                seen.append((st.mode, st.armed, round(st.position_enu[2], 1)))
            return st.mode == "rtl"
        try:
            await wait_for(in_rtl, 10.0)
        except AssertionError:  # an intermittent failure here: say what the vehicle did instead
            raise AssertionError(f"RTL accepted but never seen; (mode, armed, z) after it: {seen}") from None


async def test_fly_notices_a_flight_shorter_than_the_telemetry_period():
    """At speedup 100 a 5 m hop is over between two position reports: still 'landed'."""
    h = emulator.DEFAULT_HOME
    items = [MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=h.lat, y=h.lon, z=5.0),
             MissionItem(seq=1, command=Cmd.NAV_LAND, x=h.lat, y=h.lon, z=0.0)]
    async with vehicle_pair(speedup=100.0, timeouts=MissionTimeouts()) as (emu, v):
        rep = await asyncio.wait_for(fly(v, items), 10)
        assert rep.outcome == "landed" and not emu.status().armed
        rep2 = await asyncio.wait_for(fly(v, items), 10)  # a second flight in the same session
        assert rep2.outcome == "landed"


async def test_commands_survive_loss_and_time_out_on_silence():
    from groundstation.link import CommandTimeouts
    from groundstation.link.errors import CommandTimeoutError

    async with vehicle_pair(seed=3, drop=0.3) as (emu, v):
        v.action.timeouts = CommandTimeouts(ack_s=0.2, retries=8)
        await v.mission.upload(make_items(3))
        await v.action.arm()  # COMMAND_LONG or its ACK lost: resent with confirmation + 1
        await v.action.disarm()
        for ep in emu.endpoints:
            ep.incoming.drop = 0.999  # the vehicle hears nothing more (we still hear it)
        v.action.timeouts = CommandTimeouts(ack_s=0.1, retries=2)
        with pytest.raises(CommandTimeoutError, match="no COMMAND_ACK.*after 3 attempts"):
            await v.action.arm()


async def test_vehicle_that_signs_while_we_do_not_gets_a_hint():
    key = SigningKey(bytes(range(32)))
    async with vehicle_pair(signing_key=key.secret) as (emu, v):
        with pytest.raises(MissionTimeoutError, match="signs its messages.*--signing-key"):
            await v.mission.upload(make_items(3))
        assert len(emu.missions.items()) == 0


async def test_ardupilot_home_slot_is_added_on_upload_and_dropped_on_download():
    """ArduPilot keeps home at MISSION seq 0: the operator's item 0 (the takeoff) must not
    land there. The link adds the slot, strips it on download and shifts progress."""
    items = make_items(5)
    async with vehicle_pair(autopilot="ardupilot", speedup=20.0) as (emu, v):
        rep = await v.mission.upload(items)  # verified by read-back
        assert rep.count == 5 and rep.verified
        stored = emu.missions.items()
        assert len(stored) == 6 and stored[0].command == Cmd.NAV_WAYPOINT  # the vehicle's home
        assert compare_missions(items, [it.with_seq(it.seq - 1) for it in stored[1:]]) is None
        assert stored[1].command == Cmd.NAV_TAKEOFF  # the takeoff survived
        got = await v.mission.download()
        assert compare_missions(items, got) is None and [it.seq for it in got] == list(range(5))
        assert v.mission.home_item is not None and v.mission.home_item.seq == 0
        await v.action.arm()
        await v.action.start_mission()
        await wait_for(lambda: emu.status().mode == "mission", 2.0)
        assert emu.status().mission_seq >= 1  # the vehicle never flies its home slot
        await wait_for(lambda: v.telemetry.status.mission.total == 5, 2.0)
        assert 0 <= v.telemetry.status.mission.current < 5  # the operator's numbering
        await v.action.land()


async def test_px4_mission_goes_up_as_sent():
    items = make_items(4)
    async with vehicle_pair(autopilot="px4") as (emu, v):
        await v.mission.upload(items)
        assert compare_missions(items, list(emu.missions.items())) is None
        assert v.mission.home_item is None


async def test_fly_a_whole_mission_on_ardupilot():
    """Takeoff to landing through ArduPilot's home slot: progress in the operator's numbers."""
    h = emulator.DEFAULT_HOME
    items = [MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=h.lat, y=h.lon, z=6.0),
             MissionItem(seq=1, command=Cmd.NAV_WAYPOINT, x=h.lat + 0.0002, y=h.lon, z=6.0),
             MissionItem(seq=2, command=Cmd.NAV_LAND, x=h.lat + 0.0002, y=h.lon, z=0.0)]
    async with vehicle_pair(autopilot="ardupilot", speedup=50.0, timeouts=MissionTimeouts()) as (emu, v):
        rep = await asyncio.wait_for(fly(v, items), 30)
        assert rep.outcome == "landed", rep.message
        assert rep.max_item == 2 and rep.upload.count == 3  # the landing item, in our numbering
        assert not emu.status().armed and emu.status().mission_count == 4
        lat, _, _ = emu.vehicle.geodetic()
        assert lat == pytest.approx(h.lat + 0.0002, abs=2e-5)  # it went to the waypoint


async def test_fly_into_a_mountainside_ends_crashed_not_landed():
    """The emulator's crash check disarms on terrain contact; ``fly`` says crashed."""
    from dataclasses import replace

    from missions.convert import path_to_mission
    from missions.scenarios import load_scenario
    from sitl.emulator.config import config_for_scenario

    map1 = load_scenario("map1")
    ground = float(map1.terrain_height(100.0, 300.0))
    sc = replace(map1, start=(100.0, 300.0, ground + 10.0))
    into = np.array([[100.0, 300.0, ground + 10.0], [450.0, 300.0, ground + 40.0]])  # the mountain is 650 m
    items = path_to_mission(sc, into).items
    cfg = replace(config_for_scenario(sc, launch_xy=(100.0, 300.0)), speedup=10.0)
    emu = emulator.Emulator(cfg, ["udpin:127.0.0.1:0"], scenario=sc)
    await emu.start()
    try:
        v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=5,
                                  mission_timeouts=MissionTimeouts())
        try:
            rep = await fly(v, items, timeout_s=120)
        finally:
            await v.close()
        assert rep.outcome == "crashed", rep.message
        assert "Crash: Disarming" in rep.message and "check the vehicle" in rep.message
        assert emu.world is not None and emu.world.collisions == 1
        assert not emu.status().armed
    finally:
        await emu.stop()
