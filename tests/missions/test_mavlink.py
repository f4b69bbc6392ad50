"""The shared MAVLink vocabulary: item codec, degE7 scale, mode tables, enum names."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from missions import mavlink as vocab
from missions.items import Cmd, Frame, MissionItem, MissionType

PX4 = mavlink.MAV_AUTOPILOT_PX4
APM = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


@pytest.mark.parametrize(("enum", "members", "prefix"), [
    ("MAV_CMD", Cmd, "MAV_CMD_"), ("MAV_FRAME", Frame, "MAV_FRAME_"),
    ("MAV_MISSION_TYPE", MissionType, "MAV_MISSION_TYPE_")])
def test_item_enums_carry_the_dialects_numbers_under_its_names(enum, members, prefix):
    for m in members:
        assert mavlink.enums[enum][int(m)].name == prefix + m.name


def test_px4_modes_agree_with_pymavlink_mavutil():
    from pymavlink import mavutil  # only here: importing it picks a process-wide dialect

    for name in ("MANUAL", "ALTCTL", "POSCTL", "AUTO", "ACRO", "OFFBOARD", "STABILIZED"):
        assert getattr(vocab, f"PX4_MAIN_{name}") == getattr(mavutil, f"PX4_CUSTOM_MAIN_MODE_{name}")
    for name in ("READY", "TAKEOFF", "LOITER", "MISSION", "RTL", "LAND"):
        assert getattr(vocab, f"PX4_AUTO_{name}") == getattr(mavutil, f"PX4_CUSTOM_SUB_MODE_AUTO_{name}")


@pytest.mark.parametrize("autopilot", [PX4, APM, mavlink.MAV_AUTOPILOT_GENERIC])
@pytest.mark.parametrize("mode", vocab.FLIGHT_MODES)
def test_every_flight_mode_round_trips_and_the_emulator_reads_what_the_link_asks(autopilot, mode):
    from sitl.emulator.modes import AUTOPILOTS, FlightMode, decode_custom_mode, decode_set_mode

    assert vocab.flight_mode(autopilot, vocab.custom_mode(autopilot, mode)) == mode
    ap = next(k for k, v in AUTOPILOTS.items() if v == autopilot)
    _, p2, p3 = vocab.set_mode_params(autopilot, mode)
    assert decode_set_mode(ap, p2, p3) is FlightMode(mode)  # the link's request, as read
    assert decode_custom_mode(ap, vocab.custom_mode(autopilot, mode)) is FlightMode(mode)


def test_mode_names_for_display():
    assert vocab.mode_name(PX4, vocab.px4_custom_mode(4, 4)) == "MISSION"
    assert vocab.mode_name(PX4, vocab.px4_custom_mode(4, 3)) == "HOLD"
    assert vocab.mode_name(PX4, vocab.px4_custom_mode(9, 0)) == "MODE9.0"
    assert vocab.mode_name(APM, apm.COPTER_MODE_POSHOLD) == "POSHOLD"
    assert vocab.mode_name(APM, 250) == "MODE250"
    assert vocab.flight_mode(APM, apm.COPTER_MODE_ACRO) is None
    with pytest.raises(ValueError, match="unknown mode 'warp' for ArduPilot"):
        vocab.set_mode_params(APM, "warp")


def test_enum_names_and_descriptions():
    assert vocab.enum_name("MAV_RESULT", mavlink.MAV_RESULT_DENIED) == "MAV_RESULT_DENIED"
    assert vocab.describe("MAV_MISSION_RESULT", mavlink.MAV_MISSION_NO_SPACE).startswith(
        "MAV_MISSION_NO_SPACE (4): ")
    assert vocab.describe("MAV_RESULT", 99) == "unknown MAV_RESULT 99"
    assert vocab.enum_name("MAV_CMD", 64999) is None
    assert vocab.LANDED_STATES[mavlink.MAV_LANDED_STATE_IN_AIR] == "in_air"


def test_dege7_scale():
    assert vocab.deg_to_e7(47.3977419) == 473977419
    assert vocab.e7_to_deg(-1223974256) == pytest.approx(-122.3974256, abs=1e-9)


_CODEC = mavlink.MAVLink(None, 255, 190)
_CODEC.robust_parsing = True


def _wire(msg):
    return _CODEC.parse_char(msg.pack(_CODEC))


finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)  # params and z are float32


@settings(max_examples=200, deadline=None, database=None)
@given(seq=st.integers(0, 65535), command=st.sampled_from(list(Cmd)),
       frame=st.sampled_from(list(Frame)), mtype=st.sampled_from(list(MissionType)),
       lat=st.floats(-90, 90), lon=st.floats(-180, 180), z=finite, params=st.lists(finite, min_size=4, max_size=4))
def test_item_codec_round_trips_through_the_wire(seq, command, frame, mtype, lat, lon, z, params):
    if frame not in vocab.GLOBAL_FRAMES:
        lat, lon = lat * 10, lon * 10  # metres in local frames
    it = MissionItem(seq=seq, command=command, frame=frame, x=lat, y=lon, z=z,
                     param1=params[0], param2=params[1], param3=params[2], param4=params[3],
                     mission_type=mtype)
    back = vocab.message_to_item(_wire(vocab.item_to_message(it, target=(1, 1))))
    tol = 1e-7 if frame in vocab.GLOBAL_FRAMES else 1e-4  # degE7, or metres * 1e4
    assert back.same_as(it, deg_tol=tol), (it, back)
    got = vocab.message_to_item(_wire(vocab.item_to_float_message(it, target=(1, 1))))
    # MISSION_ITEM carries x/y as float32 (24-bit mantissa: about 1e-5 degrees at 180)
    assert math.isclose(got.x, it.x, rel_tol=1.2e-7, abs_tol=1e-30)
    assert math.isclose(got.y, it.y, rel_tol=1.2e-7, abs_tol=1e-30)
    assert (got.seq, got.command, got.frame, got.mission_type) == (seq, command, frame, mtype)


def test_item_codec_overrides_seq_and_mission_type():
    it = MissionItem(seq=7, command=Cmd.NAV_RALLY_POINT, x=47.0, y=8.0, z=30.0)
    msg = vocab.item_to_message(it, target=(3, 4), seq=0, mission_type=MissionType.RALLY)
    assert (msg.target_system, msg.target_component, msg.seq, msg.mission_type) == (3, 4, 0, 2)
    assert (msg.x, msg.y) == (470000000, 80000000)
