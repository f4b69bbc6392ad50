"""Vehicle-side mission protocol state machine, driven without sockets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.items import MissionItem
from missions.mavlink import item_to_message
from sitl.emulator.lossy import LossyLink
from sitl.emulator.mission import MissionServer, Outgoing

ENC = mav.MAVLink(None)
GCS = (255, 190)
HOME = (47.397742, 8.545594)


def wp(seq: int, *, mission_type: int = 0, command: int = 16, lat: float | None = None,
       frame: int = 6, param1: float = 0.0) -> MissionItem:
    return MissionItem(seq=seq, command=command, frame=frame, x=lat if lat is not None
                       else HOME[0] + 1e-4 * seq, y=HOME[1] + 2e-5 * seq, z=10.0 + seq,
                       param1=param1, mission_type=mission_type)


def item_msg(item: MissionItem) -> mav.MAVLink_message:
    return item_to_message(item, target=(1, 1))


def types(out: list[Outgoing]) -> list[str]:
    return [o.msg.get_type() for o in out]


def only(out: list[Outgoing], kind: str) -> mav.MAVLink_message:
    assert types(out) == [kind], types(out)
    return out[0].msg


def upload(server: MissionServer, items: list[MissionItem], *, mission_type: int = 0,
           now: float = 0.0) -> mav.MAVLink_message:
    """Upload in order; returns the final MISSION_ACK."""
    out = server.handle(ENC.mission_count_encode(1, 1, len(items), mission_type), src=GCS, now=now)
    for item in items:
        req = only(out, "MISSION_REQUEST_INT")
        assert req.seq == item.seq
        out = server.handle(item_msg(item), src=GCS, now=now)
    return only(out, "MISSION_ACK")


def test_upload_requests_each_item_with_request_int_addressed_to_sender():
    s = MissionServer()
    out = s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=(42, 7), link="L", now=0.0)
    req = only(out, "MISSION_REQUEST_INT")
    assert (req.target_system, req.target_component, req.seq) == (42, 7, 0)
    assert out[0].link == "L"
    items = [wp(i) for i in range(3)]
    for i, item in enumerate(items):
        out = s.handle(item_msg(item), src=(42, 7), link="L", now=0.0)
        if i < 2:
            assert only(out, "MISSION_REQUEST_INT").seq == i + 1
    ack = only(out, "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ACCEPTED and (ack.target_system, ack.target_component) == (42, 7)
    assert all(a.same_as(b) for a, b in zip(s.items(), items, strict=True))
    assert s.generation == 1


@pytest.mark.parametrize("bad_seq", [0, 2])  # duplicate of the previous item / jumps ahead
def test_duplicate_or_out_of_order_item_gets_rerequest_of_expected(bad_seq):
    s = MissionServer()
    s.handle(ENC.mission_count_encode(1, 1, 4, 0), src=GCS, now=0.0)
    s.handle(item_msg(wp(0)), src=GCS, now=0.0)  # now expecting 1
    out = s.handle(item_msg(wp(bad_seq)), src=GCS, now=0.1)
    assert only(out, "MISSION_REQUEST_INT").seq == 1
    assert s.uploading and s.items() == ()


def test_missing_item_rerequested_after_250ms_five_times_then_cancelled_old_kept():
    s = MissionServer()
    old = [wp(i) for i in range(2)]
    upload(s, old)
    s.handle(ENC.mission_count_encode(1, 1, 5, 0), src=GCS, now=10.0)
    s.handle(item_msg(wp(0)), src=GCS, now=10.0)  # request for 1 went out at t=10.0
    assert s.poll(10.2) == []  # before 250 ms: nothing
    times = [10.25 + 0.25 * k for k in range(5)]
    for t in times:
        assert only(s.poll(t), "MISSION_REQUEST_INT").seq == 1
        assert s.poll(t + 0.1) == []
    ack = only(s.poll(times[-1] + 0.25), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_OPERATION_CANCELLED
    assert not s.uploading
    assert [i.seq for i in s.items()] == [0, 1] and s.items()[1].same_as(old[1])


def test_progress_resets_retry_budget():
    s = MissionServer(item_retries=2)
    s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=GCS, now=0.0)
    assert only(s.poll(0.25), "MISSION_REQUEST_INT").seq == 0
    assert only(s.poll(0.5), "MISSION_REQUEST_INT").seq == 0
    s.handle(item_msg(wp(0)), src=GCS, now=0.6)
    assert only(s.poll(0.85), "MISSION_REQUEST_INT").seq == 1
    assert only(s.poll(1.1), "MISSION_REQUEST_INT").seq == 1
    assert only(s.poll(1.35), "MISSION_ACK").type == mav.MAV_MISSION_OPERATION_CANCELLED


@pytest.mark.parametrize("bad, code", [
    (wp(1, lat=95.0), mav.MAV_MISSION_INVALID_PARAM5_X),
    (MissionItem(seq=1, command=16, x=47.0, y=200.0, z=5.0), mav.MAV_MISSION_INVALID_PARAM6_Y),
    (wp(1, frame=1), mav.MAV_MISSION_UNSUPPORTED_FRAME),  # LOCAL_NED
    (wp(1, command=5100), mav.MAV_MISSION_UNSUPPORTED),  # rally point in the mission
])
def test_invalid_item_acked_with_error_code_and_old_mission_kept(bad, code):
    s = MissionServer()
    old = [wp(0)]
    upload(s, old)
    s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=GCS, now=0.0)
    s.handle(item_msg(wp(0)), src=GCS, now=0.0)
    ack = only(s.handle(item_msg(bad), src=GCS, now=0.0), "MISSION_ACK")
    assert ack.type == code
    assert not s.uploading and s.poll(5.0) == []
    assert len(s.items()) == 1 and s.items()[0].same_as(old[0])
    # the transfer is over: further items are not answered
    assert s.handle(item_msg(wp(2)), src=GCS, now=0.1) == []


def test_injected_item_error():
    s = MissionServer(reject_item=(2, mav.MAV_MISSION_DENIED))
    s.handle(ENC.mission_count_encode(1, 1, 4, 0), src=GCS, now=0.0)
    s.handle(item_msg(wp(0)), src=GCS, now=0.0)
    s.handle(item_msg(wp(1)), src=GCS, now=0.0)
    assert only(s.handle(item_msg(wp(2)), src=GCS, now=0.0), "MISSION_ACK").type == mav.MAV_MISSION_DENIED
    assert s.items() == ()


def test_count_too_large_is_no_space_and_zero_clears():
    s = MissionServer(max_items=10)
    upload(s, [wp(0), wp(1)])
    ack = only(s.handle(ENC.mission_count_encode(1, 1, 11, 0), src=GCS, now=0.0), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_NO_SPACE and len(s.items()) == 2
    ack = only(s.handle(ENC.mission_count_encode(1, 1, 0, 0), src=GCS, now=0.0), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ACCEPTED and s.items() == ()


def test_other_partner_denied_during_upload_same_partner_restarts_only_before_its_first_item():
    s = MissionServer()
    s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=GCS, now=0.0)
    assert only(s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=GCS, now=0.0),
                "MISSION_REQUEST_INT").seq == 0  # our request was lost: COUNT again
    s.handle(item_msg(wp(0)), src=GCS, now=0.0)
    ack = only(s.handle(ENC.mission_count_encode(1, 1, 2, 0), src=(200, 1), now=0.0), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_DENIED and (ack.target_system, ack.target_component) == (200, 1)
    # after an item, a COUNT with the partner's ids is busy too (PX4); the upload goes on
    ack = only(s.handle(ENC.mission_count_encode(1, 1, 2, 0), src=GCS, now=0.0), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_DENIED
    assert only(s.handle(item_msg(wp(1)), src=GCS, now=0.0), "MISSION_REQUEST_INT").seq == 2


def test_lost_final_ack_is_repeated_when_last_item_is_resent():
    s = MissionServer()
    upload(s, [wp(0), wp(1)])
    ack = only(s.handle(item_msg(wp(1)), src=GCS, now=0.3), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    assert s.handle(item_msg(wp(1)), src=(9, 9), now=0.3) == []  # not from the uploader


def test_gcs_cancel_keeps_old_mission():
    s = MissionServer()
    upload(s, [wp(0)])
    s.handle(ENC.mission_count_encode(1, 1, 3, 0), src=GCS, now=0.0)
    s.handle(ENC.mission_ack_encode(1, 1, mav.MAV_MISSION_OPERATION_CANCELLED, 0), src=GCS, now=0.1)
    assert not s.uploading and len(s.items()) == 1


def test_float_mission_item_accepted():
    s = MissionServer()
    s.handle(ENC.mission_count_encode(1, 1, 1, 0), src=GCS, now=0.0)
    it = wp(0)
    msg = ENC.mission_item_encode(1, 1, 0, it.frame, it.command, 0, 1, 0, 0, 0, 0, it.x, it.y, it.z, 0)
    assert only(s.handle(msg, src=GCS, now=0.0), "MISSION_ACK").type == mav.MAV_MISSION_ACCEPTED
    assert abs(s.items()[0].x - it.x) < 1e-5  # float32 precision of MISSION_ITEM


def test_download_any_order_repeats_and_past_end():
    s = MissionServer()
    items = [wp(i) for i in range(6)]
    upload(s, items)
    count = only(s.handle(ENC.mission_request_list_encode(1, 1, 0), src=GCS, now=0.0), "MISSION_COUNT")
    assert (count.count, count.target_system, count.target_component) == (6, *GCS)
    for seq in [4, 0, 5, 0, 3, 2, 1]:  # several outstanding at once, one repeated
        got = only(s.handle(ENC.mission_request_int_encode(1, 1, seq, 0), src=GCS, now=0.0),
                   "MISSION_ITEM_INT")
        back = MissionItem.from_int(seq=got.seq, command=got.command, frame=got.frame,
                                    current=got.current, autocontinue=got.autocontinue,
                                    param1=got.param1, param2=got.param2, param3=got.param3,
                                    param4=got.param4, x=got.x, y=got.y, z=got.z)
        assert back.same_as(items[seq])
    for seq in (6, 100):
        ack = only(s.handle(ENC.mission_request_int_encode(1, 1, seq, 0), src=GCS, now=0.0), "MISSION_ACK")
        assert ack.type == mav.MAV_MISSION_INVALID_SEQUENCE


def test_deprecated_mission_request_answered_with_mission_item():
    s = MissionServer()
    upload(s, [wp(0), wp(1)])
    got = only(s.handle(ENC.mission_request_encode(1, 1, 1, 0), src=GCS, now=0.0), "MISSION_ITEM")
    assert got.seq == 1 and abs(got.x - wp(1).x) < 1e-5


def test_download_during_upload_serves_old_mission():
    s = MissionServer()
    upload(s, [wp(0), wp(1)])
    s.handle(ENC.mission_count_encode(1, 1, 5, 0), src=GCS, now=0.0)
    s.handle(item_msg(wp(0, param1=3.0)), src=GCS, now=0.0)
    assert only(s.handle(ENC.mission_request_list_encode(1, 1, 0), src=(7, 1), now=0.0),
                "MISSION_COUNT").count == 2


def test_types_are_stored_separately_and_cleared_separately():
    s = MissionServer()
    mission = [wp(i) for i in range(3)]
    fence = [MissionItem(seq=i, command=5001, frame=5, param1=4, x=HOME[0] + (i % 2) * 1e-3,
                         y=HOME[1] + (i // 2) * 1e-3, mission_type=1) for i in range(4)]
    rally = [MissionItem(seq=0, command=5100, frame=6, x=HOME[0], y=HOME[1], z=20, mission_type=2)]
    assert upload(s, mission).type == mav.MAV_MISSION_ACCEPTED
    assert upload(s, fence, mission_type=1).type == mav.MAV_MISSION_ACCEPTED
    ack = upload(s, rally, mission_type=2)
    assert ack.type == mav.MAV_MISSION_ACCEPTED and ack.mission_type == 2
    assert [len(s.items(t)) for t in (0, 1, 2)] == [3, 4, 1]
    count = only(s.handle(ENC.mission_request_list_encode(1, 1, 1), src=GCS, now=0.0), "MISSION_COUNT")
    assert count.count == 4 and count.mission_type == 1
    got = only(s.handle(ENC.mission_request_int_encode(1, 1, 0, 2), src=GCS, now=0.0), "MISSION_ITEM_INT")
    assert got.command == 5100 and got.mission_type == 2
    ack = only(s.handle(ENC.mission_clear_all_encode(1, 1, 1), src=GCS, now=0.0), "MISSION_ACK")
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    assert [len(s.items(t)) for t in (0, 1, 2)] == [3, 0, 1]
    only(s.handle(ENC.mission_clear_all_encode(1, 1, mav.MAV_MISSION_TYPE_ALL), src=GCS, now=0.0), "MISSION_ACK")
    assert [len(s.items(t)) for t in (0, 1, 2)] == [0, 0, 0]


def test_fence_item_in_fence_store_validated():
    s = MissionServer()
    bad = MissionItem(seq=0, command=5001, frame=5, param1=2, x=HOME[0], y=HOME[1], mission_type=1)
    s.handle(ENC.mission_count_encode(1, 1, 1, 1), src=GCS, now=0.0)
    assert only(s.handle(item_msg(bad), src=GCS, now=0.0), "MISSION_ACK").type == mav.MAV_MISSION_INVALID_PARAM1


def test_set_current():
    s = MissionServer()
    upload(s, [wp(i) for i in range(4)])
    cur = only(s.handle(ENC.mission_set_current_encode(1, 1, 2), src=GCS, now=0.0), "MISSION_CURRENT")
    assert cur.seq == 2 and cur.total == 4 and s.current == 2
    texts = []
    s._statustext = lambda sev, text: texts.append(text)
    cur = only(s.handle(ENC.mission_set_current_encode(1, 1, 9), src=GCS, now=0.0), "MISSION_CURRENT")
    assert cur.seq == 2 and texts and "9" in texts[0]


def test_not_mission_messages_are_ignored():
    s = MissionServer()
    assert s.handle(ENC.heartbeat_encode(6, 8, 0, 0, 0), src=GCS, now=0.0) == []


class _Gcs:
    """A minimal ground-station side (the link issue writes the real one): answers every
    request with its item, repeats MISSION_COUNT when nothing comes for 0.5 s."""

    def __init__(self, items):
        self.items = items
        self.ack = None
        self.next_count = 0.0

    def handle(self, msg, now):
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_INT":
            self.next_count = now + 1.5
            return [item_msg(self.items[msg.seq])]
        if kind == "MISSION_ACK":
            self.ack = msg.type
        return []

    def poll(self, now):
        if self.ack is None and now >= self.next_count:
            self.next_count = now + 1.5
            return [ENC.mission_count_encode(1, 1, len(self.items), 0)]
        return []


def _simulate(s: MissionServer, gcs: _Gcs, up: LossyLink, down: LossyLink, *,
              t_max: float, check=lambda: None) -> None:
    """Run vehicle and ground station against each other through the shims (10 ms steps)."""
    pack = mav.MAVLink(None, 255, 190)
    unpack_v, unpack_g = mav.MAVLink(None), mav.MAVLink(None)
    now, dt = 0.0, 0.01
    to_vehicle = [m.pack(pack) for m in gcs.poll(now)]
    while gcs.ack is None and now < t_max:
        replies: list[mav.MAVLink_message] = []
        for b in [d for raw in to_vehicle for d in up.push(raw, now)] + up.flush(now):
            for msg in unpack_v.parse_buffer(b) or []:
                replies += [o.msg for o in s.handle(msg, src=GCS, now=now)]
        replies += [o.msg for o in s.poll(now)]
        to_vehicle = []
        for b in [d for m in replies for d in down.push(m.pack(pack), now)] + down.flush(now):
            for msg in unpack_g.parse_buffer(b) or []:
                to_vehicle += [m.pack(pack) for m in gcs.handle(msg, now)]
        to_vehicle += [m.pack(pack) for m in gcs.poll(now)]
        check()
        now += dt


@pytest.mark.parametrize("seed", range(4))
def test_upload_over_lossy_link_completes_identical(seed):
    """Loss, duplicates and reordering in both directions (simulated clock)."""
    rng = np.random.default_rng(seed)
    up, down = (LossyLink(drop=0.2, duplicate=0.1, reorder=0.1, rng=r) for r in rng.spawn(2))
    s = MissionServer()
    items = [wp(i) for i in range(40)]
    gcs = _Gcs(items)
    _simulate(s, gcs, up, down, t_max=60.0)
    assert up.dropped > 0 and down.dropped > 0 and (up.duplicated + down.duplicated) > 0
    assert gcs.ack == mav.MAV_MISSION_ACCEPTED
    assert len(s.items()) == 40 and all(a.same_as(b) for a, b in zip(s.items(), items, strict=True))


@settings(max_examples=25, deadline=None)
@given(drop=st.floats(0.0, 0.7), duplicate=st.floats(0.0, 0.3), reorder=st.floats(0.0, 0.3),
       seed=st.integers(0, 2**32 - 1))
def test_store_is_always_the_old_or_the_complete_new_mission(drop, duplicate, reorder, seed):
    """Whatever the link does, the vehicle never holds a partial mission."""
    rng = np.random.default_rng(seed)
    up, down = (LossyLink(drop=drop, duplicate=duplicate, reorder=reorder, rng=r)
                for r in rng.spawn(2))
    s = MissionServer()
    old = [wp(i, param1=1.0) for i in range(3)]
    upload(s, old)
    new = [wp(i) for i in range(15)]
    gcs = _Gcs(new)

    def check():
        stored = s.items()
        assert len(stored) in (3, 15)
        ref = old if len(stored) == 3 else new
        assert all(a.same_as(b) for a, b in zip(stored, ref, strict=True))

    _simulate(s, gcs, up, down, t_max=5.0, check=check)
    if gcs.ack == mav.MAV_MISSION_ACCEPTED:
        assert len(s.items()) == 15


def test_lossy_link_is_reproducible_and_reorders():
    def run(seed):
        link = LossyLink(drop=0.3, duplicate=0.2, reorder=0.2, rng=np.random.default_rng(seed))
        out = []
        for i in range(200):
            out += link.push(bytes([i]), i * 0.01)
        return out
    a, b = run(5), run(5)
    assert a == b and a != run(6)
    seqs = [x[0] for x in a]
    assert len(set(seqs)) < 200  # some dropped
    assert any(y < x for x, y in zip(seqs, seqs[1:], strict=False))  # some reordered
    assert any(y == x for x, y in zip(seqs, seqs[1:], strict=False))  # some duplicated
    assert LossyLink().push(b"x", 0.0) == [b"x"]  # no shim without probabilities
