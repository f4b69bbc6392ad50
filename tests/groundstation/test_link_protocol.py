"""Ground-station mission state machines, driven without sockets.

Two kinds of tests: hand-fed message sequences (every branch of the GCS side), and
the GCS machines paired with the emulator's vehicle-side ``MissionServer`` through an
in-memory lossy channel on a simulated clock (loss, duplicates, reordering), with every
message packed and parsed by pymavlink so the bytes on the wire are real.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.errors import (
    MissionAckError,
    MissionInvalidError,
    MissionNoSpaceError,
    MissionTimeoutError,
    MissionUnsupportedFrameError,
    mission_ack_error,
)
from groundstation.link.mission import compare_missions
from groundstation.link.mission_protocol import (
    Clear,
    Download,
    MissionTimeouts,
    Upload,
)
from missions.items import Cmd, MissionItem, MissionType
from missions.mavlink import item_to_message, message_to_item

TO = MissionTimeouts()
GCS = (255, 190)
VEHICLE = (1, 1)
_codec_gcs = mavlink.MAVLink(None, *GCS)
_codec_veh = mavlink.MAVLink(None, *VEHICLE)


def wire(msg, src_codec, dst_codec):
    """Pack with one codec and parse with another: what a real link does to a message."""
    data = msg.pack(src_codec)
    return dst_codec.parse_char(bytes(data))


def make_items(n: int, *, seed: int = 0) -> list[MissionItem]:
    rng = np.random.default_rng(seed)
    lat = 47.39 + rng.uniform(0, 0.01, n)
    lon = 8.54 + rng.uniform(0, 0.01, n)
    alt = rng.uniform(20, 120, n)
    items = [MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=float(lat[0]), y=float(lon[0]),
                         z=float(alt[0]))]
    items += [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, param2=2.0, x=float(lat[i]),
                          y=float(lon[i]), z=float(alt[i])) for i in range(1, n)]
    return items


def veh(name, **kw):
    """A vehicle-side message as the vehicle codec would decode it at the GCS."""
    fn = getattr(_codec_veh, name + "_encode")
    return wire(fn(**kw), _codec_veh, _codec_gcs)


# -- hand-fed sequences ----------------------------------------------------------------
def test_item_message_roundtrip_keeps_precision():
    it = MissionItem(seq=3, command=Cmd.NAV_WAYPOINT, param1=1.5, x=47.3977421, y=8.5455938, z=33.25)
    msg = wire(item_to_message(it, target=VEHICLE, seq=3, mission_type=MissionType.MISSION), _codec_gcs, _codec_veh)
    assert msg.get_type() == "MISSION_ITEM_INT" and msg.x == 473977421 and msg.y == 85455938
    back = message_to_item(msg)
    assert back.same_as(it)
    assert not back.same_as(MissionItem(seq=3, command=Cmd.NAV_WAYPOINT, param1=1.5,
                                        x=47.3977431, y=8.5455938, z=33.25))


def test_upload_answers_every_request_including_repeats():
    items = make_items(3)
    up = Upload(items, target=VEHICLE, timeouts=TO)
    (count,) = up.start(0.0)
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    out = up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0), 0.01)
    assert [m.seq for m in out] == [0]
    out = up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0), 0.02)
    assert [m.seq for m in out] == [0], "a repeated request must be answered again"
    # the legacy MISSION_REQUEST is answered with MISSION_ITEM_INT too
    out = up.on_message(veh("mission_request", target_system=255, target_component=190, seq=1), 0.03)
    assert out[0].get_type() == "MISSION_ITEM_INT" and out[0].seq == 1
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=2), 0.04)
    assert not up.done
    up.on_message(veh("mission_ack", target_system=255, target_component=190, type=0), 0.05)
    assert up.done and up.error is None


def test_upload_ignores_early_accept_and_other_mission_type():
    up = Upload(make_items(2), target=VEHICLE, timeouts=TO)
    up.start(0.0)
    up.on_message(veh("mission_ack", target_system=255, target_component=190, type=0), 0.01)
    assert not up.done, "an ACK before the last item is a stale one"
    out = up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0,
                            mission_type=MissionType.FENCE), 0.02)
    assert out == []


def test_upload_outlives_the_cancel_of_an_abandoned_transfer_but_not_a_later_one():
    cancelled = mavlink.MAV_MISSION_OPERATION_CANCELLED
    up = Upload(make_items(2), target=VEHICLE, timeouts=TO)
    up.start(0.0)
    # the vehicle timing out the upload we abandoned, arriving after our new COUNT
    up.on_message(veh("mission_ack", target_system=255, target_component=190, type=cancelled), 0.01)
    assert not up.done
    out = up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0), 0.02)
    assert [m.seq for m in out] == [0]
    up.on_message(veh("mission_ack", target_system=255, target_component=190, type=cancelled), 0.03)
    assert up.done and isinstance(up.error, MissionAckError) and up.error.code == cancelled


def test_upload_resends_count_then_times_out():
    up = Upload(make_items(4), target=VEHICLE, timeouts=TO)
    up.start(0.0)
    assert up.on_tick(1.0) == []  # before the 1.5 s deadline
    sent = 0
    t = 0.0
    while not up.done:
        t = up.deadline
        sent += len(up.on_tick(t))
    assert sent == TO.retries
    assert isinstance(up.error, MissionTimeoutError)
    assert "MISSION_COUNT" in str(up.error)
    assert t == pytest.approx(TO.protocol_s * (TO.retries + 1))


def test_upload_resends_last_item_on_item_timeout_and_stalls_with_seq():
    up = Upload(make_items(5), target=VEHICLE, timeouts=TO)
    up.start(0.0)
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0), 0.0)
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=1), 0.01)
    out = up.on_tick(0.01 + TO.item_s)
    assert [m.seq for m in out] == [1]
    # progress resets the retry budget
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=2), 0.3)
    assert up.attempts == 0
    while not up.done:
        up.on_tick(up.deadline)
    assert isinstance(up.error, MissionTimeoutError)
    assert "after item 2 of 5" in str(up.error)


# DENIED (14) answers a MISSION_COUNT: mid-items it is another station's being refused
# (tests/hardening/test_misleading_outcomes.py); its typing is tested on MISSION_COUNT there
@pytest.mark.parametrize("code", [c for c in range(1, 16) if c != mavlink.MAV_MISSION_DENIED])
def test_every_mission_ack_error_code_is_typed_and_named(code):
    up = Upload(make_items(3), target=VEHICLE, timeouts=TO)
    up.start(0.0)
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=0), 0.0)
    up.on_message(veh("mission_request_int", target_system=255, target_component=190, seq=1), 0.0)
    up.on_message(veh("mission_ack", target_system=255, target_component=190, type=code), 0.0)
    assert up.done
    err = up.error
    assert isinstance(err, MissionAckError) and err.code == code
    name = mavlink.enums["MAV_MISSION_RESULT"][code].name
    assert name in str(err) and f"({code})" in str(err) and "item 1 of 3" in str(err)


def test_ack_error_classes():
    assert isinstance(mission_ack_error(4, "x"), MissionNoSpaceError)
    assert isinstance(mission_ack_error(2, "x"), MissionUnsupportedFrameError)
    assert isinstance(mission_ack_error(9, "x"), MissionInvalidError)
    assert mission_ack_error(9, "x").code == 9


def test_download_windowed_requests_duplicates_and_timeouts():
    items = make_items(12)
    dl = Download(target=VEHICLE, timeouts=TO)
    (lst,) = dl.start(0.0)
    assert lst.get_type() == "MISSION_REQUEST_LIST"
    out = dl.on_message(veh("mission_count", target_system=255, target_component=190, count=12), 0.0)
    assert [m.seq for m in out] == list(range(TO.window))
    answer = {i: wire(item_to_message(items[i], target=GCS, seq=i, mission_type=0), _codec_veh, _codec_gcs) for i in range(12)}
    out = dl.on_message(answer[2], 0.01)  # out of order: one more request goes out
    assert [m.seq for m in out] == [TO.window]
    assert dl.on_message(answer[2], 0.02) == []  # duplicate ignored
    out = dl.on_tick(TO.item_s + 0.001)  # items 0,1,3,4 and 5 time out together
    assert sorted(m.seq for m in out) == [0, 1, 3, 4]
    for i in [0, 1, 3, 4, 5, 6, 7, 8, 9, 10]:
        dl.on_message(answer[i], 0.3)
    assert not dl.done
    out = dl.on_message(answer[11], 0.31)
    assert dl.done and out[0].get_type() == "MISSION_ACK" and out[0].type == 0
    assert compare_missions(items, dl.result) is None


def test_download_stalls_with_clear_message_and_empty_list():
    dl = Download(target=VEHICLE, timeouts=TO)
    dl.start(0.0)
    dl.on_message(veh("mission_count", target_system=255, target_component=190, count=3), 0.0)
    while not dl.done:
        dl.on_tick(dl.deadline)
    assert isinstance(dl.error, MissionTimeoutError) and "item 0" in str(dl.error)
    empty = Download(target=VEHICLE, timeouts=TO)
    empty.start(0.0)
    out = empty.on_message(veh("mission_count", target_system=255, target_component=190, count=0), 0.0)
    assert empty.done and empty.result == [] and out[0].get_type() == "MISSION_ACK"


def test_clear_retries_then_accepts():
    cl = Clear(mission_type=MissionType.RALLY, target=VEHICLE, timeouts=TO)
    (m,) = cl.start(0.0)
    assert m.get_type() == "MISSION_CLEAR_ALL" and m.mission_type == MissionType.RALLY
    assert len(cl.on_tick(TO.protocol_s)) == 1
    cl.on_message(veh("mission_ack", target_system=255, target_component=190, type=0), 2.0)
    assert not cl.done, "an ACK for another mission type does not count"
    cl.on_message(veh("mission_ack", target_system=255, target_component=190, type=0,
                      mission_type=MissionType.RALLY), 2.0)
    assert cl.done and cl.error is None


def test_compare_missions_names_the_first_difference():
    a = make_items(4)
    b = list(a)
    b[2] = MissionItem(seq=2, command=a[2].command, param2=2.0, x=a[2].x + 1e-5, y=a[2].y, z=a[2].z)
    assert compare_missions(a, a) is None
    assert "item 2 differs" in compare_missions(a, b)
    assert "3 items" in compare_missions(a, a[:3])


# -- paired with the vehicle's state machine over a lossy in-memory channel -------------
class LossyChannel:
    """Datagrams with latency, loss, duplication and reordering, on a simulated clock."""

    def __init__(self, rng, *, drop=0.0, duplicate=0.0, reorder=0.0, latency_s=0.002):
        self.rng, self.drop, self.duplicate, self.reorder = rng, drop, duplicate, reorder
        self.latency_s = latency_s
        self.heap: list = []
        self.counter = itertools.count()

    def send(self, now, dest, data):
        if self.rng.random() < self.drop:
            return
        copies = 2 if self.rng.random() < self.duplicate else 1
        for _ in range(copies):
            delay = self.latency_s
            if self.rng.random() < self.reorder:
                delay += self.rng.uniform(0, 0.02)
            heapq.heappush(self.heap, (now + delay, next(self.counter), dest, data))


def run_pair(fsm, server, rng, *, drop=0.0, duplicate=0.0, reorder=0.0, limit_s=600.0):
    """Run a GCS transfer against the vehicle's MissionServer until it finishes."""
    ch = LossyChannel(rng, drop=drop, duplicate=duplicate, reorder=reorder)
    gcs_codec = mavlink.MAVLink(None, *GCS)
    veh_codec = mavlink.MAVLink(None, *VEHICLE)
    gcs_rx = mavlink.MAVLink(None)
    veh_rx = mavlink.MAVLink(None)

    def to_vehicle(now, msgs):
        for m in msgs:
            ch.send(now, "veh", bytes(m.pack(gcs_codec)))

    def to_gcs(now, outs):
        for o in outs:
            ch.send(now, "gcs", bytes(o.msg.pack(veh_codec)))

    now = 0.0
    to_vehicle(now, fsm.start(now))
    poll_dt = 0.01
    next_poll = poll_dt
    while not fsm.done:
        t_next = min(ch.heap[0][0] if ch.heap else math.inf, fsm.deadline, next_poll)
        now = t_next
        assert now < limit_s, "simulated transfer did not finish"
        if now == next_poll:
            to_gcs(now, server.poll(now))
            next_poll += poll_dt
        while ch.heap and ch.heap[0][0] <= now:
            _, _, dest, data = heapq.heappop(ch.heap)
            if dest == "veh":
                msg = veh_rx.parse_char(data)
                hdr = msg.get_header()
                to_gcs(now, server.handle(msg, src=(hdr.srcSystem, hdr.srcComponent), now=now))
            else:
                to_vehicle(now, fsm.on_message(gcs_rx.parse_char(data), now))
        to_vehicle(now, fsm.on_tick(now))
    return now


@pytest.fixture
def server():
    mission = pytest.importorskip("sitl.emulator.mission")
    return mission.MissionServer()


@pytest.mark.parametrize("loss", [0.0, 0.1, 0.2])
def test_200_items_upload_and_download_through_loss(server, loss):
    rng = np.random.default_rng(7)
    items = make_items(200, seed=1)
    kw = dict(drop=loss, duplicate=loss / 2, reorder=loss / 2)
    up = Upload(items, target=VEHICLE, timeouts=TO)
    run_pair(up, server, rng, **kw)
    assert up.error is None, up.error
    assert compare_missions(items, server.items(MissionType.MISSION)) is None
    dl = Download(target=VEHICLE, timeouts=TO)
    run_pair(dl, server, rng, **kw)
    assert dl.error is None, dl.error
    assert compare_missions(items, dl.result) is None
    if loss:
        assert up.retries_used + dl.retries_used > 0, "loss must have cost some resends"


def test_50_percent_loss_fails_cleanly_and_keeps_old_mission(server):
    rng = np.random.default_rng(3)
    old = make_items(10, seed=5)
    up = Upload(old, target=VEHICLE, timeouts=TO)
    run_pair(up, server, rng)
    assert up.error is None
    new = make_items(200, seed=6)
    up2 = Upload(new, target=VEHICLE, timeouts=TO)
    run_pair(up2, server, rng, drop=0.5, duplicate=0.1, reorder=0.1)
    assert up2.error is not None
    assert isinstance(up2.error, (MissionTimeoutError, MissionAckError))
    assert "upload" in str(up2.error)
    assert compare_missions(old, server.items(MissionType.MISSION)) is None


def test_fence_and_rally_are_separate_lists(server):
    rng = np.random.default_rng(0)
    fence = [MissionItem(seq=i, command=Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1=4,
                         x=47.39 + 0.01 * (i in (1, 2)), y=8.54 + 0.01 * (i in (2, 3)),
                         mission_type=MissionType.FENCE) for i in range(4)]
    rally = [MissionItem(seq=0, command=Cmd.NAV_RALLY_POINT, x=47.391, y=8.541, z=30,
                         mission_type=MissionType.RALLY)]
    mission = make_items(5)
    for items, mtype in ((mission, MissionType.MISSION), (fence, MissionType.FENCE),
                         (rally, MissionType.RALLY)):
        up = Upload(items, mission_type=mtype, target=VEHICLE, timeouts=TO)
        run_pair(up, server, rng)
        assert up.error is None, up.error
    for items, mtype in ((mission, MissionType.MISSION), (fence, MissionType.FENCE),
                         (rally, MissionType.RALLY)):
        dl = Download(mission_type=mtype, target=VEHICLE, timeouts=TO)
        run_pair(dl, server, rng)
        assert compare_missions(items, dl.result, mission_type=mtype) is None
    cl = Clear(mission_type=MissionType.FENCE, target=VEHICLE, timeouts=TO)
    run_pair(cl, server, rng)
    assert cl.error is None and server.items(MissionType.FENCE) == ()
    assert len(server.items(MissionType.RALLY)) == 1


def test_vehicle_rejecting_an_item_stops_with_its_code():
    mission = pytest.importorskip("sitl.emulator.mission")
    srv = mission.MissionServer(reject_item=(7, mavlink.MAV_MISSION_INVALID_PARAM7))
    up = Upload(make_items(20), target=VEHICLE, timeouts=TO)
    run_pair(up, srv, np.random.default_rng(0))
    assert isinstance(up.error, MissionInvalidError)
    assert up.error.code == mavlink.MAV_MISSION_INVALID_PARAM7
    assert "MAV_MISSION_INVALID_PARAM7" in str(up.error) and "item 7" in str(up.error)
    assert up.highest == 7, "no item past the rejected one is sent"


def test_upload_beyond_capacity_is_no_space():
    mission = pytest.importorskip("sitl.emulator.mission")
    srv = mission.MissionServer(max_items=50)
    up = Upload(make_items(51), target=VEHICLE, timeouts=TO)
    run_pair(up, srv, np.random.default_rng(0))
    assert isinstance(up.error, MissionNoSpaceError) and "on MISSION_COUNT" in str(up.error)
