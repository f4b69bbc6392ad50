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

    done = []

    def altered(msg, src, link, now):  # the vehicle stored item 2 with another altitude (once)
        store = list(srv.stores[int(MissionType.MISSION)])
        if store and not done:
            done.append(1)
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


# ----------------------------------------------------------------------------- two stations
def mission(n: int, dz: float) -> list[MissionItem]:
    return [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                        x=47.3977 + 1e-5 * i, y=8.5456 + 1e-5 * dz, z=20.0 + dz) for i in range(n)]


async def _two_stations(same_ids: bool):
    from groundstation.link import LinkConfig, MissionTimeouts

    emu = emulator.Emulator(EmulatorConfig(item_timeout_s=0.05), ["udpin:127.0.0.1:0"],
                            rng=np.random.default_rng(0))
    await emu.start()
    url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"
    t = MissionTimeouts().scaled(0.2)
    vs = [await Vehicle.connect(url, timeout_s=20.0, mission_timeouts=t,
                                config=LinkConfig(system_id=255 if same_ids else 255 - k, link_timeout_s=5.0))
          for k in range(2)]
    return emu, vs


async def _wait(cond, what: str, deadline_s: float = 20.0) -> None:
    import asyncio
    import time

    t_end = time.monotonic() + deadline_s
    while not cond():
        assert time.monotonic() < t_end, f"{what} within {deadline_s} s"
        await asyncio.sleep(0.001)


@pytest.mark.parametrize("same_ids", [True, False], ids=["same sysid-compid", "other sysid"])
async def test_second_station_mid_upload_is_refused_and_the_first_verified(same_ids):
    """The issue's case: two uploads at once both reported failure. The vehicle serves one
    transfer at a time (PX4, ArduPilot): a MISSION_COUNT during an upload is answered DENIED.
    The first station's upload completes and reads back intact; the second is refused in
    one line naming what happened. With the same ids both hear every request: the second
    must not answer the first's requests with its own items (a mix of two missions)."""
    import asyncio

    from groundstation.link.errors import MissionDeniedError

    emu, (a, b) = await _two_stations(same_ids)
    try:
        ours, theirs = mission(200, 0.0), mission(150, 5.0)
        first = asyncio.ensure_future(a.mission.upload(ours))
        await _wait(lambda: (emu.missions.upload_progress or (0, 0))[0] >= 2, "the first upload under way")
        with pytest.raises(MissionDeniedError) as e:
            await b.mission.upload(theirs)
        report = await first
        assert report.verified and report.count == 200
        msg = str(e.value)
        assert "refused: the vehicle is receiving another ground station's mission upload" in msg, msg
        assert "did not take this one" in msg and "\n" not in msg
        held = emu.missions.items()
        assert len(held) == 200 and all(h.same_as(o.with_seq(i)) for i, (h, o) in enumerate(zip(held, ours, strict=True)))
    finally:
        for v in (a, b):
            await v.close()
        await emu.stop()


async def test_same_ids_at_the_same_instant_never_leave_a_mix_and_say_what_the_vehicle_holds():
    """Both COUNTs before any item: both stations answer the vehicle's request for item 0.
    The vehicle sees two different item 0 from one sysid/compid and cancels; whatever the
    timing, each station's report matches what the vehicle holds afterwards: success only
    with its own mission aboard, a failure never while its mission is aboard intact."""
    import asyncio

    from groundstation.experiments.reliability import classify
    from groundstation.link.errors import LinkError

    emu, (a, b) = await _two_stations(True)
    try:
        old = mission(5, 9.0)
        emu.missions._replace(int(MissionType.MISSION), tuple(old))
        for delay in (0.0, 0.0005, 0.002):
            ours, theirs = mission(60, 0.0), mission(61, 5.0)

            async def later(delay=delay, theirs=theirs):
                await asyncio.sleep(delay)
                return await b.mission.upload(theirs)

            res = await asyncio.gather(a.mission.upload(ours), later(), return_exceptions=True)
            held = classify(emu.missions.items(), {"a": ours, "b": theirs, "old": old})
            assert held != "corrupt", f"delay {delay}: a mix of two missions aboard"
            for k, (who, r) in enumerate(zip("ab", res, strict=True)):
                if isinstance(r, BaseException):
                    assert isinstance(r, LinkError), r
                    assert held != who, f"{who} reported {r} with its mission aboard"
                    assert "\n" not in str(r)
                else:  # verified at the time: the other one's mission only if it came later
                    ok_other = not isinstance(res[1 - k], BaseException)
                    assert held == who or ok_other, f"{who} reported success, vehicle holds {held}"
            await _wait(lambda: not emu.missions.uploading, "the vehicle idle again")
    finally:
        for v in (a, b):
            await v.close()
        await emu.stop()


async def test_another_stations_mission_read_back_says_it_took_over():
    """Our upload completed, then another station's completed before our read-back: the
    list aboard shares no item with ours. Not 'item 3 differs' (as if ours were garbled) but
    who: another ground station's upload took over."""
    from groundstation.link.errors import MissionTakenOverError

    emu = emulator.Emulator(EmulatorConfig(), ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    srv = emu.missions
    answer = srv._on_request_list
    other = mission(7, 5.0)

    def theirs_landed(msg, src, link, now):
        srv._replace(int(MissionType.MISSION), tuple(it.with_seq(i) for i, it in enumerate(other)))
        return answer(msg, src, link, now)

    v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=20.0)
    try:
        srv._on_request_list = theirs_landed
        with pytest.raises(MissionTakenOverError) as e:
            await v.mission.upload(mission(4, 0.0))
        msg = str(e.value)
        assert msg.startswith("another ground station's upload took over: the vehicle holds a different "
                              "mission (7 items), not this one"), msg
        assert isinstance(e.value, MissionVerifyError)  # callers that catch the verify error still do
    finally:
        await v.close()
        await emu.stop()


# ----------------------------------------------------------------------------- state machines
def _veh(name: str, **fields):
    from pymavlink.dialects.v20 import common as mavlink

    msg = getattr(mavlink, f"MAVLink_{name}_message")(**fields)
    msg._header = mavlink.MAVLink_header(msg.id, srcSystem=1, srcComponent=1)
    return msg


def test_upload_answers_only_requests_its_own_transfer_can_cause():
    """With a second station on the same ids, the vehicle's requests to it reach us too: a
    request past one beyond our highest (or any but seq 0 before our first) is not ours."""
    from pymavlink.dialects.v20 import common as mavlink

    from groundstation.link.errors import MissionDeniedError
    from groundstation.link.mission_protocol import MissionTimeouts, Upload

    up = Upload(items(5), target=(1, 1), timeouts=MissionTimeouts())
    up.start(0.0)
    req = {"target_system": 255, "target_component": 190, "mission_type": 0}
    assert up.on_message(_veh("mission_request_int", seq=3, **req), 0.0) == []  # theirs, mid-transfer
    assert up.state == "count" and up.foreign == 1
    assert [m.seq for m in up.on_message(_veh("mission_request_int", seq=0, **req), 0.0)] == [0]
    assert up.on_message(_veh("mission_request_int", seq=2, **req), 0.0) == []  # we sent only 0
    assert [m.seq for m in up.on_message(_veh("mission_request_int", seq=1, **req), 0.0)] == [1]
    assert [m.seq for m in up.on_message(_veh("mission_request_int", seq=0, **req), 0.0)] == [0]  # a repeat
    # DENIED while our items are requested refuses someone else's MISSION_COUNT
    up.on_message(_veh("mission_ack", type=mavlink.MAV_MISSION_DENIED, **req), 0.0)
    assert not up.done and up.foreign == 3
    # DENIED before our first request refuses ours
    up2 = Upload(items(5), target=(1, 1), timeouts=MissionTimeouts())
    up2.start(0.0)
    up2.on_message(_veh("mission_ack", type=mavlink.MAV_MISSION_DENIED, **req), 0.0)
    assert up2.done and isinstance(up2.error, MissionDeniedError)


def test_vehicle_cancels_when_one_seq_comes_with_two_different_items():
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from missions.mavlink import item_to_message
    from sitl.emulator.mission import MissionServer

    enc, gcs = mav.MAVLink(None), (255, 190)
    s = MissionServer()
    old = tuple(it.with_seq(i) for i, it in enumerate(mission(2, 9.0)))
    s._replace(int(MissionType.MISSION), old)
    texts: list[str] = []
    s._statustext = lambda sev, text: texts.append(text)
    a, b = mission(3, 0.0), mission(3, 5.0)
    s.handle(enc.mission_count_encode(1, 1, 3, 0), src=gcs, now=0.0)
    s.handle(item_to_message(a[0], target=(1, 1)), src=gcs, now=0.0)
    same = s.handle(item_to_message(a[0], target=(1, 1)), src=gcs, now=0.0)  # a plain repeat
    assert [o.msg.get_type() for o in same] == ["MISSION_REQUEST_INT"] and s.uploading
    out = s.handle(item_to_message(b[0], target=(1, 1)), src=gcs, now=0.0)  # another sender's item 0
    assert [(o.msg.get_type(), o.msg.type) for o in out] == [("MISSION_ACK", mav.MAV_MISSION_OPERATION_CANCELLED)]
    assert not s.uploading and s.items() == old
    assert any("two senders for item 0" in t for t in texts)


@pytest.mark.slow
def test_two_uavplan_uploads_at_once_one_verified_one_refused(tmp_path):
    """Two ``uavplan upload`` processes (same sysid/compid 255/190) to one vehicle: the
    second starts while the first's 9,000 items flow. The first exits 0 verified by read-back,
    the second exits 1 naming the other upload; the vehicle holds the first intact."""
    import subprocess
    import sys
    import time

    from groundstation.experiments.reliability import classify
    from missions import wpl
    from missions.mission import Mission
    from sitl.emulator import EmulatorThread

    home = (47.397742, 8.545594, 488.0)
    # near home (the gate's launch check: the first item within 5 m of the vehicle)
    ours, theirs = ([replace(it, x=home[0] + 1e-6 * (i % 1000), y=home[1]) for i, it in enumerate(m)]
                    for m in (mission(9000, 0.0), mission(50, 5.0)))
    for name, m in (("a", ours), ("b", theirs)):
        (tmp_path / f"{name}.waypoints").write_text(wpl.dumps(Mission(home=home, items=tuple(m))))
    cli = [sys.executable, "-c", "from groundstation.console import main; main()"]
    with EmulatorThread(EmulatorConfig(), ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0)) as emu:
        url = f"udpout:127.0.0.1:{emu.emulator.addresses[0][1]}"
        a = subprocess.Popen([*cli, "upload", "a.waypoints", "--connect", url, "--timeout", "30"], cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            t_end = time.monotonic() + 120
            while (emu.emulator.missions.upload_progress or (0, 0))[0] < 1:
                assert time.monotonic() < t_end and a.poll() is None, f"the first upload never started: {a.communicate()}"
                time.sleep(0.01)
            b = subprocess.run([*cli, "upload", "b.waypoints", "--connect", url, "--timeout", "30"], cwd=tmp_path,
                               capture_output=True, text=True, timeout=180)
            out_a, err_a = a.communicate(timeout=300)
        finally:
            a.kill()
        held = classify(emu.emulator.missions.items(), {"a": ours, "b": theirs})
    assert a.returncode == 0 and "verified by read-back" in out_a, err_a
    assert b.returncode == 1, b.stderr
    last = b.stderr.strip().splitlines()[-1]
    assert last.startswith("error: mission upload refused: the vehicle is receiving another ground station's"), last
    assert "Traceback" not in b.stderr + err_a
    assert held == "a"
