"""QGC WPL 110 .waypoints: round trips, pymavlink's MAVWPLoader, MAVProxy's `wp load`."""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from missions import wpl
from missions.convert import MissionOptions, mission_to_path, path_to_mission
from missions.items import MissionItem
from missions.mission import MissionFileError
from missions.scenarios import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("map1")


@pytest.fixture(scope="module")
def path(scenario):
    rng = np.random.default_rng(3)
    xy = np.cumsum(rng.uniform(20, 60, size=(25, 2)), axis=0)
    z = scenario.terrain_height(xy[:, 0], xy[:, 1]) + rng.uniform(80, 200, 25)
    return np.column_stack([xy, z])


@pytest.mark.parametrize("frame", ["relative", "amsl", "terrain"])
@pytest.mark.parametrize("end", ["land", "rtl"])
def test_round_trip_path_mission_file_mission(scenario, path, frame, end):
    m = path_to_mission(scenario, path, MissionOptions(frame=frame, end=end))
    back = wpl.loads(wpl.dumps(m))
    assert back.same_as(m)                        # 1e-7 deg, 1 cm, params, frames, commands
    for a, b in zip(m.items, back.items, strict=True):
        assert a.int_xy() == b.int_xy()           # identical MISSION_ITEM_INT integers
    assert np.abs(mission_to_path(scenario, back) - path).max() < 0.01


def test_file_layout(scenario, path):
    m = path_to_mission(scenario, path)
    lines = wpl.dumps(m).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [ln.split("\t") for ln in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert len(rows) == len(m.items) + 1
    home = rows[0]
    assert home[:4] == ["0", "1", "0", "16"]        # Mission Planner's home row
    assert float(home[8]) == pytest.approx(m.home[0], abs=1e-8)
    assert float(home[10]) == pytest.approx(m.home[2], abs=1e-6)
    for r in rows[1:]:
        assert int(r[0]) >= 1
        for col in (8, 9):                          # lat / lon with 8 decimals
            assert re.fullmatch(r"-?\d+\.\d{8,}", r[col]), r[col]


def _write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "m.waypoints"
    f.write_text(text)
    return f


def test_mavwp_loader_reads_the_same_items(scenario, path, tmp_path):
    from pymavlink import mavwp

    m = path_to_mission(scenario, path, MissionOptions(end="rtl"))
    f = _write(tmp_path, wpl.dumps(m))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(f)) == len(m.items) + 1
    for k, ref in enumerate(m.with_home_item()):
        w = loader.wp(k)
        got = MissionItem(seq=w.seq, command=w.command, frame=w.frame, current=w.current,
                          autocontinue=w.autocontinue, param1=w.param1, param2=w.param2,
                          param3=w.param3, param4=w.param4, x=w.x, y=w.y, z=w.z)
        assert got.same_as(ref), (k, got, ref)
        assert got.current == ref.current


def test_pymavlink_own_writer_loses_precision(scenario, path, tmp_path):
    """Why we write our own: mavwp.save keeps 6 decimals (~10 cm)."""
    from pymavlink import mavwp

    m = path_to_mission(scenario, path)
    loader = mavwp.MAVWPLoader()
    loader.load(str(_write(tmp_path, wpl.dumps(m))))
    saved = tmp_path / "resaved.waypoints"
    loader.save(str(saved))
    theirs = wpl.loads(saved.read_text())
    err = max(abs(a.x - b.x) for a, b in zip(m.items, theirs.items, strict=True))
    assert err > 1e-7          # beyond MISSION_ITEM_INT precision
    assert wpl.loads(wpl.dumps(m)).same_as(m)


def test_reads_mission_planner_style_files():
    text = ("QGC WPL 110\r\n"
            "0\t1\t0\t16\t0\t0\t0\t0\t-35.363262\t149.165237\t584.090000\t1\r\n"
            "# a comment line\r\n"
            "1\t0\t3\t22\t0.000000\t0.000000\t0.000000\t0.000000\t0.0\t0.0\t20.0\t1\r\n"
            "2 0 3 16 0 0 0 0 -35.36 149.16 40 1\r\n")    # spaces instead of tabs
    m = wpl.loads(text)
    assert m.home == (-35.363262, 149.165237, 584.09)
    assert [it.command for it in m.items] == [22, 16]
    assert [it.seq for it in m.items] == [0, 1]


def _home(rest: str = "") -> str:
    return "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t500\t1\n" + rest


@pytest.mark.parametrize("text,pattern", [
    ("", r"line 1: expected header"),
    ("QGC WPL 100\n", r"line 1: expected header"),
    ("QGC WPL 110\n", r"line 2: no home row"),
    (_home("1\t0\t6\t16\t0\t0\t0\t0\t47.1\t8.1\n"), r"line 3: expected 12 .*got 10"),
    (_home("1\t0\tsix\t16\t0\t0\t0\t0\t47.1\t8.1\t30\t1\n"), r"line 3, column 3 \(FRAME\)"),
    (_home("1\t0\t6\t16\t0\tx\t0\t0\t47.1\t8.1\t30\t1\n"), r"line 3, column 6 \(P2\)"),
    (_home("1\t0\t6\t16\t0\t0\t0\t0\t97.1\t8.1\t30\t1\n"), r"line 3, column 9 \(LAT\)"),
    (_home("1\t0\t6\t16\t0\t0\t0\t0\t47.1\t181\t30\t1\n"), r"line 3, column 10 \(LON\)"),
    (_home("1\t0\t6\t16\t0\t0\t0\t0\t47.1\t8.1\tinf\t1\n"), r"line 3, column 11 \(ALT\)"),
    (_home("1\t2\t6\t16\t0\t0\t0\t0\t47.1\t8.1\t30\t1\n"), r"line 3, column 2 \(CURRENT\)"),
    (_home("1\t0\t6\t16\t0\t0\t0\t0\t47.1\t8.1\t30\t7\n"), r"line 3, column 12 \(AUTOCONTINUE\)"),
    (_home("\n3\t0\t6\t16\t0\t0\t0\t0\t47.1\t8.1\t30\t1\n"), r"line 4, column 1 \(INDEX\): expected 1"),
    (_home("1\t0\t-6\t16\t0\t0\t0\t0\t47.1\t8.1\t30\t1\n"), r"line 3, column 3 \(FRAME\)"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tnan\t8.0\t500\t1\n", r"line 2, column 9"),
])
def test_malformed_files_name_line_and_column(text, pattern):
    with pytest.raises(MissionFileError, match=pattern) as e:
        wpl.loads(text)
    assert "\n" not in str(e.value)


def test_nan_parameters_survive():
    m = wpl.loads(_home("1\t0\t6\t16\t0\t2\t0\tnan\t47.1\t8.1\t30\t1\n"))
    assert math.isnan(m.items[0].param4)
    assert "nan" in wpl.dumps(m)


# -- MAVProxy's `wp load` ---------------------------------------------------------------
MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


@pytest.mark.skipif(not os.path.exists(MAVPROXY), reason="MAVProxy not installed")
def test_mavproxy_wp_load_uploads_our_items(scenario, path, tmp_path):
    """Run MAVProxy headless with `wp load FILE` and play the vehicle on its link.

    MAVProxy reads the file with its own loader, sends MISSION_COUNT and answers our
    MISSION_REQUEST_INT with MISSION_ITEM_INT: every item must arrive as we wrote it.
    """
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    m = path_to_mission(scenario, path[:6])
    f = _write(tmp_path, wpl.dumps(m))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    vehicle = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1,
                                         source_component=1)
    proc = subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master=udpout:127.0.0.1:{port}", "--non-interactive",
         "--target-system=1", "--target-component=1",
         f"--state-basedir={tmp_path}", "--cmd", f"wp load {f}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        cwd=tmp_path)
    try:
        deadline = time.monotonic() + 30
        count = None
        while count is None and time.monotonic() < deadline:
            vehicle.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                       mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
            msg = vehicle.recv_match(type="MISSION_COUNT", blocking=True, timeout=0.5)
            if msg is not None:
                count = msg
        assert count is not None, "MAVProxy never sent MISSION_COUNT"
        assert count.count == len(m.items) + 1
        gcs = (count.get_srcSystem(), count.get_srcComponent())
        got = []
        for seq in range(count.count):
            item = None
            for _ in range(10):
                vehicle.mav.mission_request_int_send(*gcs, seq)
                item = vehicle.recv_match(type=["MISSION_ITEM_INT", "MISSION_ITEM"],
                                          blocking=True, timeout=0.5)
                if item is not None and item.seq == seq:
                    break
            assert item is not None and item.seq == seq, f"no item {seq}"
            got.append(item)
        vehicle.mav.mission_ack_send(*gcs, 0)
        for ref, w in zip(m.with_home_item(), got, strict=True):
            if w.get_type() == "MISSION_ITEM_INT":
                x, y = w.x, w.y
                theirs = MissionItem.from_int(seq=w.seq, command=w.command, frame=w.frame,
                                              current=w.current, autocontinue=w.autocontinue,
                                              param1=w.param1, param2=w.param2,
                                              param3=w.param3, param4=w.param4, x=x, y=y, z=w.z)
            else:
                theirs = MissionItem(seq=w.seq, command=w.command, frame=w.frame,
                                     param1=w.param1, param2=w.param2, param3=w.param3,
                                     param4=w.param4, x=w.x, y=w.y, z=w.z)
            # float32 z on the wire: 1 cm at the heights we fly
            assert theirs.command == ref.command and theirs.frame == ref.frame
            assert abs(theirs.x - ref.x) <= 1e-7 and abs(theirs.y - ref.y) <= 1e-7
            assert abs(theirs.z - ref.z) <= 0.01
    finally:
        proc.kill()
        proc.wait(timeout=10)
        vehicle.close()


# -- property: any path in the bounds survives path -> mission -> file -> mission ---------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from missions import qgcplan  # noqa: E402

_coords = arrays(np.float64, st.tuples(st.integers(2, 12), st.just(3)),
                 elements=st.floats(0.0, 1000.0, allow_nan=False, width=64))


@settings(max_examples=40, deadline=None)
@given(p=_coords, frame=st.sampled_from(["relative", "amsl", "terrain"]),
       int_frames=st.booleans(), fmt=st.sampled_from(["wpl", "plan"]))
def test_round_trip_property(scenario, p, frame, int_frames, fmt):
    p = p.copy()
    p[:, 2] = np.maximum(p[:, 2], scenario.terrain_height(p[:, 0], p[:, 1]))
    p[0, 2] = float(scenario.terrain_height(p[0, 0], p[0, 1])) + 3.0   # above takeoff minimum
    m = path_to_mission(scenario, p, MissionOptions(frame=frame, int_frames=int_frames))
    mod = wpl if fmt == "wpl" else qgcplan
    back = mod.loads(mod.dumps(m))
    assert back.same_as(m)
    assert all(a.int_xy() == b.int_xy() for a, b in zip(m.items, back.items, strict=True))
    assert np.abs(mission_to_path(scenario, back) - p).max() < 0.01


def test_a_position_beyond_the_reach_names_its_line_and_the_distance():
    home = "0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.0\t1"
    near = "1\t0\t3\t16\t0\t0\t0\t0\t47.3980000\t8.5460000\t20.0\t1"
    far = "2\t0\t3\t16\t0\t0\t0\t0\t8.5460000\t47.3980000\t20.0\t1"  # lat/lon swapped
    text = "\n".join(["QGC WPL 110", home, "# a comment line still counts", near, far]) + "\n"
    with pytest.raises(MissionFileError, match=r"^line 5: mission item 1 \(8\.5460000, 47\.3980000\) "
                                                r"is [\d,.]+ km from home, beyond the 100 km"):
        wpl.loads(text)
    assert len(wpl.loads(text.replace(far, far.replace("8.5460000\t47.3980000", "47.3990000\t8.5470000"))).items) == 2
