"""The emulator on loopback UDP with pymavlink's own ``mavutil`` as the client."""

from __future__ import annotations

import os
import socket
import threading
import time

os.environ["MAVLINK20"] = "1"  # mavutil picks its dialect from the environment

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.items import MissionItem
from missions.mavlink import item_to_message
from sitl.emulator import (
    DEFAULT_HOME,
    Emulator,
    EmulatorConfig,
    EmulatorThread,
    EndpointError,
    FlightMode,
)

KEY = bytes(range(1, 33))


def items(n: int) -> list[MissionItem]:
    out = [MissionItem(seq=0, command=22, x=DEFAULT_HOME.lat, y=DEFAULT_HOME.lon, z=10.0)]
    out += [MissionItem(seq=i, command=16, x=DEFAULT_HOME.lat + 1e-5 * i,
                        y=DEFAULT_HOME.lon - 2e-5 * i, z=10.0 + 0.01 * i, param2=3.0)
            for i in range(1, n)]
    return out


def client(port: int, *, sysid: int = 255, key: bytes | None = None):
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid,
                                   source_component=190)
    if key is not None:
        m.setup_signing(key, sign_outgoing=True)
    m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return m


def recv(m, kind, timeout=3.0, **match):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and all(getattr(msg, k) == v for k, v in match.items()):
            return msg
    raise AssertionError(f"no {kind} {match}")


def wait_for(predicate, timeout_s: float = 10.0) -> bool:
    """Poll ``predicate`` until it holds or ``timeout_s`` has passed."""
    t_end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.02)
    return True


def upload(m, mission, target=1):
    m.mav.mission_count_send(target, 1, len(mission), 0)
    while True:
        msg = recv(m, ["MISSION_REQUEST_INT", "MISSION_ACK"])
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        assert msg.get_srcSystem() == target
        m.mav.send(item_to_message(mission[msg.seq], target=(target, 1)))


def download(m, target=1):
    m.mav.mission_request_list_send(target, 1, 0)
    n = recv(m, "MISSION_COUNT").count
    got = []
    for seq in range(n):
        m.mav.mission_request_int_send(target, 1, seq, 0)
        it = recv(m, "MISSION_ITEM_INT", seq=seq)
        got.append(MissionItem.from_int(seq=it.seq, command=it.command, frame=it.frame,
                                        current=it.current, autocontinue=it.autocontinue,
                                        param1=it.param1, param2=it.param2, param3=it.param3,
                                        param4=it.param4, x=it.x, y=it.y, z=it.z))
    m.mav.mission_ack_send(target, 1, 0, 0)
    return got


@pytest.fixture
def emu():
    with EmulatorThread(EmulatorConfig(speedup=20.0), ["udpin:127.0.0.1:0"]) as e:
        yield e


def test_mavutil_upload_download_identical(emu):
    m = client(emu.addresses[0][1])
    hb = m.wait_heartbeat(timeout=3)
    assert (hb.get_srcSystem(), hb.get_srcComponent(), hb.autopilot) == (1, 1, mav.MAV_AUTOPILOT_PX4)
    assert m.mavlink20()
    mission = items(60)
    assert upload(m, mission) == mav.MAV_MISSION_ACCEPTED
    got = download(m)
    assert len(got) == 60 and all(a.same_as(b) for a, b in zip(got, mission, strict=True))
    m.mav.mission_request_int_send(1, 1, 60, 0)
    assert recv(m, "MISSION_ACK").type == mav.MAV_MISSION_INVALID_SEQUENCE
    m.close()


def test_flight_reports_progress_over_the_link():
    # 4x, not the fixture's 20x: at 20x a loaded machine's first HEARTBEAT after the start
    # can come when this short mission is already over
    with EmulatorThread(EmulatorConfig(speedup=4.0), ["udpin:127.0.0.1:0"]) as emu:
        _fly_and_watch(emu)


def _fly_and_watch(emu) -> None:
    m = client(emu.addresses[0][1])
    assert upload(m, items(4)) == mav.MAV_MISSION_ACCEPTED
    m.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    assert recv(m, "COMMAND_ACK", command=400).result == mav.MAV_RESULT_ACCEPTED
    m.mav.command_long_send(1, 1, 176, 0, 1, 4, 4, 0, 0, 0, 0)
    assert recv(m, "COMMAND_ACK", command=176).result == mav.MAV_RESULT_ACCEPTED
    hb = recv(m, "HEARTBEAT", timeout=3)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == (4 << 16) | (4 << 24)
    reached = recv(m, "MISSION_ITEM_REACHED", timeout=30, seq=3)
    assert reached.seq == 3
    cur = recv(m, "MISSION_CURRENT")
    assert cur.total == 4
    want = {"SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
            "EXTENDED_SYS_STATE", "BATTERY_STATUS", "GPS_RAW_INT", "VFR_HUD", "HEARTBEAT",
            "MISSION_CURRENT"}
    kinds = set()
    t_end = time.monotonic() + 10  # every stream runs at 1 Hz or more
    while not want <= kinds and time.monotonic() < t_end:
        msg = m.recv_match(blocking=True, timeout=0.1)
        if msg is not None:
            kinds.add(msg.get_type())
    assert want <= kinds, f"missing {sorted(want - kinds)}"
    m.close()


def test_two_emulators_share_a_link_without_interfering():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                     source_component=190)
    with EmulatorThread(EmulatorConfig(sysid=1), [f"udpout:127.0.0.1:{port}"]) as a, \
         EmulatorThread(EmulatorConfig(sysid=2, autopilot="ardupilot"),
                        [f"udpout:127.0.0.1:{port}"]) as b:
        seen = {}
        t_end = time.monotonic() + 3
        while len(seen) < 2 and time.monotonic() < t_end:
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if hb is not None:
                seen[hb.get_srcSystem()] = hb.autopilot
        assert seen == {1: mav.MAV_AUTOPILOT_PX4, 2: mav.MAV_AUTOPILOT_ARDUPILOTMEGA}
        assert upload(gcs, items(5), target=2) == mav.MAV_MISSION_ACCEPTED
        gcs.mav.command_long_send(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = recv(gcs, "COMMAND_ACK", command=400)
        assert ack.get_srcSystem() == 2
        assert wait_for(lambda: b.status().armed), b.status()
        sa, sb = a.status(), b.status()
        assert (sa.mission_count, sa.armed) == (0, False)
        assert (sb.mission_count, sb.armed) == (5, True)
    gcs.close()


def test_port_in_use_is_a_clear_error_and_stop_leaves_nothing():
    before = threading.active_count()
    with EmulatorThread(EmulatorConfig(), ["udpin:127.0.0.1:0"]) as first:
        port = first.addresses[0][1]
        with pytest.raises(EndpointError, match=f"port {port} is already in use"):
            EmulatorThread(EmulatorConfig(), ["udpout:127.0.0.1:9", f"udpin:127.0.0.1:{port}"]).start()
        assert threading.active_count() == before + 1
    assert threading.active_count() == before
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))  # the port is free again
    s.close()


async def test_asyncio_api_start_stop_and_bad_url():
    with pytest.raises(EndpointError, match="scheme"):
        Emulator(EmulatorConfig(), ["tcp:127.0.0.1:5760"])
    async with Emulator(EmulatorConfig(), ["udpin:127.0.0.1:0", "udpin:127.0.0.1:0"]) as e:
        assert e.running and len(e.addresses) == 2 and e.addresses[0] != e.addresses[1]
    assert not e.running and e.endpoints == []


def test_signing_over_udp_right_key_works_wrong_key_refused():
    cfg = EmulatorConfig(signing_key=KEY)
    with EmulatorThread(cfg, ["udpin:127.0.0.1:0"]) as emu:
        port = emu.addresses[0][1]
        good = client(port, key=KEY)
        good.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert recv(good, "COMMAND_ACK", command=400).result == mav.MAV_RESULT_ACCEPTED
        assert good.mav.signing.goodsig_count > 0  # the vehicle signs what it sends
        wrong = client(port, sysid=250, key=bytes(32))
        wrong.mav.command_long_send(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)
        unsigned = client(port, sysid=251)
        unsigned.mav.command_long_send(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)
        # both peers' heartbeat and disarm have been refused...
        assert wait_for(lambda: emu.status().rejected >= 4), emu.status()
        assert emu.status().armed  # ...and neither disarm got through
        for m in (good, wrong, unsigned):
            m.close()


def test_failsafe_rtl_when_ground_station_heartbeats_stop():
    cfg = EmulatorConfig(speedup=10.0, gcs_timeout_s=1.0)
    with EmulatorThread(cfg, ["udpin:127.0.0.1:0"]) as emu:
        m = client(emu.addresses[0][1])
        m.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        recv(m, "COMMAND_ACK", command=400)
        m.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, float("nan"))
        recv(m, "COMMAND_ACK", command=22)
        t_end = time.monotonic() + 3
        while emu.status().mode != FlightMode.HOLD.value and time.monotonic() < t_end:
            m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            t_silent = time.monotonic()
            time.sleep(0.2)
        assert emu.status().mode == FlightMode.HOLD.value
        text = recv(m, "STATUSTEXT", timeout=3)
        while b"failsafe" not in text.text.encode():
            text = recv(m, "STATUSTEXT", timeout=3)
        assert 0.9 <= time.monotonic() - t_silent <= 3.0  # 1 s timeout, slack for a busy machine
        assert emu.status().mode == FlightMode.RTL.value
        m.close()


def _lossy_round(seed: int) -> tuple[int, int]:
    """200 commands through a 50 % lossy emulator: (commands it got, ACKs we got)."""
    cfg = EmulatorConfig(drop=0.5)
    with EmulatorThread(cfg, ["udpin:127.0.0.1:0"], rng=np.random.default_rng(seed)) as emu:
        m = client(emu.addresses[0][1])
        for _ in range(200):
            m.mav.command_long_send(1, 1, 512, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                    0, 0, 0, 0, 0, 0)
            time.sleep(0.001)
        acks = 0
        quiet_until = time.monotonic() + 1.0  # the answers are in once 1 s passes without one
        t_end = time.monotonic() + 20
        while time.monotonic() < min(quiet_until, t_end):
            msg = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
            if msg is not None:
                acks += 1
                quiet_until = time.monotonic() + 1.0
        received = emu.status().received
        m.close()
    return received, acks


def test_lossy_link_acts_on_both_directions_reproducibly():
    (got_a, acks_a), (got_b, _) = _lossy_round(3), _lossy_round(3)
    assert got_a == got_b  # the same seed drops the same incoming datagrams
    assert 70 <= got_a <= 131  # about half of heartbeat + 200 commands arrive
    assert 0.3 * got_a <= acks_a <= 0.7 * got_a  # and about half of the answers return


def test_thread_call_runs_on_the_emulator_loop(emu):
    assert emu.call(emu.emulator.vehicle.arm) == mav.MAV_RESULT_ACCEPTED
    assert emu.status().armed
    assert emu.call(threading.current_thread).name == "uavplan-emulator"


async def test_a_crashed_loop_is_reported_not_silent(monkeypatch):
    import asyncio

    async with Emulator(EmulatorConfig(), ["udpin:127.0.0.1:0"]) as e:
        def boom(*args):
            raise RuntimeError("bug in the tick")

        monkeypatch.setattr(e, "_tick", boom)
        t_end = time.monotonic() + 10
        while e.running and time.monotonic() < t_end:
            await asyncio.sleep(0.01)
        assert not e.running
        with pytest.raises(RuntimeError, match="bug in the tick"):
            e.check()


def test_mavutil_fetches_and_sets_parameters(emu):
    m = client(emu.addresses[0][1])
    m.param_fetch_all()
    first = recv(m, "PARAM_VALUE")
    got = {first.param_id: first.param_value}
    while len(got) < first.param_count:
        v = recv(m, "PARAM_VALUE")
        got[v.param_id] = v.param_value
    assert got["COM_DL_LOSS_T"] == pytest.approx(5.0)
    m.param_set_send("COM_DL_LOSS_T", 2.0)
    assert recv(m, "PARAM_VALUE", param_id="COM_DL_LOSS_T").param_value == pytest.approx(2.0)
    assert emu.emulator.vehicle.config.gcs_timeout_s == pytest.approx(2.0)
    m.close()
