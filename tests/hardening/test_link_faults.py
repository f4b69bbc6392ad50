"""Link faults against the emulator: loss, duplicates, reordering, a stalled vehicle, a
reboot mid-flight, a second ground station, Ctrl-C mid-upload. Every trial reads the
vehicle's store directly: it must hold the old mission or the complete new one.

A couple of trials per setting in ``make test``; >= 100 per setting in the slow run (the
same runner as ``uavplan bench reliability``).
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from groundstation.experiments import reliability as rel
from groundstation.link import LinkConfig, MissionTimeouts, Vehicle
from groundstation.link.errors import LinkError, MissionError
from groundstation.link.flight import fly
from groundstation.link.mission import compare_missions
from missions.mission import renumber

emulator = pytest.importorskip("sitl.emulator")


def check_rows(trials, *, min_rate: float) -> None:
    for row in rel.summarize(trials):
        s = rel.setting(row["setting"])
        assert row["corrupted"] == 0, row
        if s.expect_ok:
            assert row["completion_rate"] >= (min_rate if s.drop < 0.25 else min_rate - 0.1), row
        else:
            assert row["completed"] == 0 and row["clean_failures"] == row["trials"], row
            assert row["outcomes"]["old"] == row["trials"], row


def test_classify_tells_partial_and_mixed_lists_from_complete_ones():
    rng = np.random.default_rng(3)
    old = rel.random_mission(rng, 6, (47.0, 8.0))
    new = rel.random_mission(rng, 6, (47.0, 8.0))
    cands = {"new": new, "old": old}
    assert rel.classify(renumber(new), cands) == "new"
    assert rel.classify(renumber(old), cands) == "old"
    assert rel.classify(renumber(new[:-1]), cands) == "corrupt"
    assert rel.classify(renumber(new[:3] + old[3:]), cands) == "corrupt"
    assert rel.classify(renumber(new[::-1]), cands) == "corrupt"
    assert rel.classify((), {"empty": []}) == "empty"


@pytest.mark.parametrize("name", rel.SETTING_NAMES)
def test_fault_setting_a_few_trials(name):
    n = 1 if name == "stall" else 2  # a stall costs the full timeout chain (~2 s)
    trials = asyncio.run(rel.run_setting(rel.setting(name), n, np.random.default_rng(7),
                                         config=rel.TrialConfig(items=10)))
    assert len(trials) == n
    # same ids: COUNTs crossing before the first item cancel both (about 1 trial in 40), honestly
    check_rows(trials, min_rate=1.0 if rel.setting(name).drop <= 0.1 and not rel.setting(name).same_ids else 0.5)
    if name == "stall":
        assert all(t["error"] in ("LinkLostError", "MissionTimeoutError", "MissionCancelledError")
                   for t in trials), trials


@pytest.mark.slow
@pytest.mark.parametrize("name", rel.SETTING_NAMES)
def test_fault_setting_100_trials(name):
    trials = asyncio.run(rel.run_setting(rel.setting(name), 100, np.random.default_rng(11)))
    check_rows(trials, min_rate=0.9)  # loss-30: 0.8 (timing under load decides the rest)


async def _pair(speedup: float = 1.0, link_timeout_s: float = 1.0, timeout_scale: float = 0.2,
                **cfg):
    timeouts = MissionTimeouts().scaled(timeout_scale)
    emu = emulator.Emulator(emulator.EmulatorConfig(speedup=speedup, item_timeout_s=timeouts.item_s, **cfg),
                            ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", mission_timeouts=timeouts,
                              config=LinkConfig(link_timeout_s=link_timeout_s))
    return emu, v


async def test_ctrl_c_mid_upload_leaves_the_old_mission_and_a_usable_vehicle():
    # the protocol's own timeouts: scaled down, a loaded machine makes the vehicle cancel the
    # upload itself before the test can
    emu, v = await _pair(drop=0.1, timeout_scale=1.0)
    try:
        home = (emu.config.home.lat, emu.config.home.lon)
        rng = np.random.default_rng(5)
        old, new = rel.random_mission(rng, 8, home), rel.random_mission(rng, 60, home)
        await v.mission.upload(old)
        task = asyncio.ensure_future(v.mission.upload(new))
        t_end = time.monotonic() + 10.0
        while ((emu.missions.upload_progress or (0, 0))[0] < 2
               and not task.done() and time.monotonic() < t_end):
            await asyncio.sleep(0.005)
        progress = emu.missions.upload_progress
        assert not task.done() and progress is not None and 2 <= progress[0] < 60, (
            f"upload not under way: {progress}, {task}")
        task.cancel()  # what Ctrl-C does to the running coroutine
        with pytest.raises(asyncio.CancelledError):
            await task
        assert compare_missions(old, list(emu.missions.items())) is None
        # the vehicle gives up on the abandoned transfer itself; a new upload then works
        t_end = time.monotonic() + 10.0
        while emu.missions.uploading and time.monotonic() < t_end:
            await asyncio.sleep(0.01)
        assert not emu.missions.uploading, "the vehicle kept waiting for the abandoned upload"
        await v.mission.upload(new)
        assert compare_missions(new, list(emu.missions.items())) is None
    finally:
        await v.close()
        await emu.stop()


async def test_fly_reports_a_reboot_mid_flight_instead_of_a_landing():
    emu, v = await _pair(speedup=2.0, link_timeout_s=3.0)
    port = emu.addresses[0][1]
    emu2 = None
    try:
        items = rel.random_mission(np.random.default_rng(1), 6, (emu.config.home.lat, emu.config.home.lon))
        flight = asyncio.ensure_future(fly(v, items, timeout_s=20))
        t_end = time.monotonic() + 10
        while emu.vehicle.pos[2] < 10 and time.monotonic() < t_end:
            await asyncio.sleep(0.05)
        t_end = time.monotonic() + 5
        while not (v.telemetry.status.armed and v.telemetry.status.mission.total == 6
                   and v.telemetry.status.boot_ms > 0) and time.monotonic() < t_end:
            await asyncio.sleep(0.05)  # until telemetry shows the flight
        assert v.telemetry.status.armed and v.telemetry.status.mission.total == 6
        await emu.stop()
        emu2 = emulator.Emulator(emu.config, [f"udpin:127.0.0.1:{port}"], rng=np.random.default_rng(1))
        for _ in range(50):
            try:
                await emu2.start()
                break
            except emulator.EndpointError:
                await asyncio.sleep(0.02)
        with pytest.raises(LinkError) as ei:  # never a FlightReport saying "landed"
            await flight
        assert isinstance(ei.value, MissionError) or "lost mid-flight" in str(ei.value), ei.value
        if isinstance(ei.value, MissionError):
            assert "restarted mid-flight" in str(ei.value) or "changed mid-flight" in str(ei.value)
        assert v.telemetry.status.reboots >= 1 or v.telemetry.status.mission.total == 0
    finally:
        await v.close()
        if emu2 is not None:
            await emu2.stop()
        await emu.stop()


def test_bench_reliability_command_table_json_and_bad_input(tmp_path):
    import json

    from typer.testing import CliRunner

    import groundstation.cli  # noqa: F401
    from groundstation.cli.app import app

    runner = CliRunner()
    out = tmp_path / "rel.json"
    r = runner.invoke(app, ["bench", "reliability", "--trials", "2", "--settings", "loss-0,dup-20",
                            "--items", "6", "--json", str(out), "--no-progress"])
    assert r.exit_code == 0, r.output
    assert "loss-0" in r.stdout and "dup-20" in r.stdout and "corrupted" in r.stdout
    doc = json.loads(out.read_text())
    assert [row["setting"] for row in doc["table"]] == ["loss-0", "dup-20"]
    assert len(doc["trials"]) == 4 and all(t["outcome"] == "new" for t in doc["trials"])
    r = runner.invoke(app, ["bench", "reliability", "--settings", "loss-99", "--json", str(tmp_path / "x.json")])
    assert r.exit_code == 2 and "loss-99" in r.stderr and "\n" not in r.stderr.strip()
    assert not (tmp_path / "x.json").exists()
