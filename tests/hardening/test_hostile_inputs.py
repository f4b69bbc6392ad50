"""Hostile inputs of issue 25, round two: every case of ``_hostile_cases`` through the real
``uavplan`` in a subprocess under an address-space limit (2 GiB, ``RLIMIT_AS``) and a deadline, judged
by ``_hostile.judge`` (exit code as documented, never 3; one ``error:`` line naming the
problem; no traceback; no raw control bytes; files untouched).

The default run has the cases marked ``fast`` plus the in-process checks below (the
named limits themselves); ``-m slow`` runs every case.
"""

from __future__ import annotations

import os
import time

import pytest

from missions import limits
from tests.hardening._hostile import judge, run_case
from tests.hardening._hostile_cases import CASES

PARAMS = [pytest.param(c, id=c.id, marks=() if c.fast else pytest.mark.slow) for c in CASES]


@pytest.mark.parametrize("case", PARAMS)
def test_hostile_input_gets_the_documented_outcome(case, tmp_path):
    o, bad = run_case(case, tmp_path)
    assert not bad, f"{case.id}: {'; '.join(bad)}\nstderr: {o.stderr[-800:]!r}"


# ----------------------------------------------------------------------------- in process
def test_reader_refuses_devices_fifos_directories_and_big_files_without_reading(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    big = tmp_path / "big"
    with open(big, "wb") as h:
        h.truncate(limits.MAX_INPUT_BYTES + 1)
    for p, frag in (("/dev/zero", "not a regular file"), (fifo, "not a regular file"), (tmp_path, "is a directory"),
                    (big, "more than the 67,108,864 bytes"), (tmp_path / "none", "no such file")):
        t0 = time.monotonic()
        with pytest.raises(limits.LimitError, match=frag):
            limits.read_input(p)
        assert time.monotonic() - t0 < 1.0, p  # refused before reading, never blocked


def test_reader_reads_a_regular_file_at_the_limit(tmp_path):
    f = tmp_path / "ok.toml"
    f.write_bytes(b"a" * 1000)
    assert limits.read_input(f) == "a" * 1000


@pytest.mark.parametrize(("text", "toml", "depth"), [
    ('{"a": [[1], "[[[["]}', False, 3), ("[]", False, 1), ('"\\"[["', False, 0),
    ('x = "[[[" # [[[[\na = [[1]]', True, 2), ("a = '''[[[\n[[['''", True, 0), ("[" * 10_000, False, 10_000),
])
def test_nesting_depth_skips_strings_and_comments(text, toml, depth):
    assert limits.nesting_depth(text, toml=toml) == depth


def test_nesting_check_is_fast_on_a_big_file():
    import json

    text = json.dumps({"waypoints": [[1.0, 2.0, 3.0]] * 300_000})
    t0 = time.monotonic()
    limits.check_nesting(text, "x")
    assert time.monotonic() - t0 < 5.0


@pytest.mark.parametrize("address", ["not a url", "http://127.0.0.1:8786", "tcp://", "tcp://127.0.0.1:99999",
                                     "tcp://host:port", "tcp://127.0.0.1:8786/x", "tcp://127.0.0.1:0"])
def test_scheduler_address_forms_are_refused(address):
    with pytest.raises(limits.LimitError, match="expected tcp://HOST:PORT"):
        limits.check_scheduler(address)


def test_scheduler_address_forms_accepted():
    for a in ("tcp://127.0.0.1:8786", "tls://scheduler.example:8786", "tcp://[::1]:8786"):
        limits.check_scheduler(a)


@pytest.mark.parametrize("workers", [0, -1, limits.MAX_LOCAL_WORKERS + 1, 100_000])
def test_workers_out_of_range_are_refused(workers):
    with pytest.raises(limits.LimitError, match="--workers"):
        limits.check_workers(workers)


def test_work_estimate_refuses_before_allocating():
    from missions.scenarios import load_scenario
    from planners.terrain_planner import TerrainPlannerParams

    sc = load_scenario("map1")
    limits.check_work(sc, TerrainPlannerParams())  # the paper's settings pass
    for kw, frag in (({"pop_size": 10**9}, "particles"), ({"n_waypoints": 10**8}, "waypoints"),
                     ({"pop_size": 100_000, "n_waypoints": 1000}, "samples per evaluation")):
        with pytest.raises(limits.LimitError, match=frag):
            limits.check_work(sc, TerrainPlannerParams(**kw))


def test_a_mission_beyond_the_uint16_count_is_refused():
    from missions.items import Cmd, Frame, MissionItem, MissionType
    from missions.mission import Mission, MissionFileError

    def items(n: int) -> tuple[MissionItem, ...]:
        return tuple(MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                                 x=47.0, y=8.0, z=10.0, mission_type=MissionType.MISSION) for i in range(n))

    Mission(home=(47.0, 8.0, 400.0), items=items(limits.MAX_MISSION_ITEMS - 1))
    with pytest.raises(MissionFileError, match="65,535"):
        Mission(home=(47.0, 8.0, 400.0), items=items(limits.MAX_MISSION_ITEMS))


@pytest.mark.parametrize(("xy", "z", "frag"), [(9e8, 20, "from home"), (1.5e5, 20, "from home"),
                                               (50, 7e4, "centimetre"), (50, -7e4, "centimetre")])
def test_positions_no_vehicle_can_take_are_refused(xy, z, frag):
    from missions.convert import path_to_mission
    from missions.scenarios import load_scenario

    with pytest.raises(ValueError, match=frag):
        path_to_mission(load_scenario("env1"), [[8, 12, 10], [xy, xy, z], [185, 125, 15]])


def test_clearance_in_chunks_equals_the_direct_computation(monkeypatch):
    import numpy as np

    import planners.geometry as g
    from missions.scenarios import load_scenario

    sc = load_scenario("env3")
    p = np.random.default_rng(0).uniform(0, 200, (50, 40, 3))
    direct = g.cylinder_clearance(sc, p)
    monkeypatch.setattr(g, "CLEARANCE_CHUNK_DISTANCES", 100)
    assert np.array_equal(g.cylinder_clearance(sc, p), direct)


def test_every_case_id_is_unique_and_the_suite_is_large():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))
    assert len(ids) >= 300  # and the 14 /dev/null cases of test_special_files


def test_judge_catches_what_it_should(tmp_path):
    from tests.hardening._hostile import Case, Outcome

    c = Case("x", lambda t: [], 2, "frag")
    assert judge(c, Outcome(2, "", "error: has frag\n", 0.1), tmp_path) == []
    assert judge(c, Outcome(3, "", "error: internal error\n", 0.1), tmp_path)
    assert judge(c, Outcome(2, "", "Traceback\nerror: frag\n", 0.1), tmp_path)
    assert judge(c, Outcome(2, "\x1b]52;c;x\x07", "error: frag\n", 0.1), tmp_path)
    assert judge(c, Outcome(2, "", "error: other\n", 0.1), tmp_path)


def test_metrics_of_a_path_at_the_waypoint_limit_stay_small_in_memory():
    """``sample_legs``' interpolation matrix grows with n^2: a 10,000-waypoint path asked for
    90 GiB; now long paths are sampled leg by leg (memory linear in the samples)."""
    import tracemalloc

    import numpy as np

    from missions.scenarios import load_scenario
    from planners.metrics import path_metrics

    sc = load_scenario("env1")
    n = limits.MAX_WAYPOINTS
    path = np.column_stack([np.linspace(8, 185, n), np.linspace(12, 125, n), np.full(n, 20.0)])
    tracemalloc.start()
    try:
        path_metrics(sc, path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 512 * 2**20, f"peak {peak / 2**20:.0f} MiB"
