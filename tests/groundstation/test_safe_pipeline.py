"""One gate, one refusal text: the Python API and the CLI refuse each unsafe case of
issue 19 with the same words, and each goes ahead with the explicit override.

The cases live in ``_unsafe_cases.py`` (shared with the app's Pilot tests). For each: the
pipeline (``opening`` / ``build`` / ``check_mission`` / ``gate``, and the ``upload`` /
``start`` coroutines over a real link to the emulator) gives a reason that contains the
case's fragment, and the CLI's one error line carries that reason verbatim. Then
``force=True`` / ``--force`` goes ahead, except where an override cannot do anything
(starting with no mission aboard: the test says what happens then).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
import _unsafe_cases as uc  # noqa: E402

from groundstation.cli.app import main  # noqa: E402
from groundstation.pipeline import PipelineError, Refused, build, check_mission, gate, opening  # noqa: E402
from groundstation.pipeline import vehicle as ops  # noqa: E402

emulator = pytest.importorskip("sitl.emulator")
from missions import formats  # noqa: E402
from missions.mission import Mission  # noqa: E402
from missions.scenarios import load_scenario  # noqa: E402

#: Deadline for a state the emulator should reach (s): generous, on two busy cores.
DEADLINE_S = 20.0


# ----------------------------------------------------------------------------- helpers
def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """Run the console entry point in-process: (exit code, stdout, stderr). Commands that
    reach a vehicle wait up to 30 s for its heartbeat (the default 5 s is tight when a
    second CPU-bound job shares the two cores)."""
    if "--connect" in args and "--timeout" not in args:
        args = (*args, "--timeout", "30")
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    return int(e.value.code or 0), out.out, out.err


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("error: ")]


def api_check(file: Path, *, against: str | None = None, scenario: str | None = None, seed: int = 0):
    """What the CLI does with a path file, through the pipeline's functions: open (status
    recomputed; ``against``: refuse a path of another scenario), build as an upload
    (fence on), check (seed 0, the CLI's default ``--seed``)."""
    op = opening.open_path_file(file, scenario=scenario,
                                against=load_scenario(against) if against else None)
    opts = build.BuildOptions(mission=build.mission_options(), fence=True)
    built = build.build_mission(op.scenario, op.path, opts, source=str(file))
    return check_mission(built.mission, scenario=op.scenario, path=built.path,
                         rng=np.random.default_rng(seed), source=str(file))


@contextlib.contextmanager
def vehicle_for(case: uc.UnsafeCase, **kw):
    """An emulator in a thread for the case (vehicle where the case puts it); (emu, url)."""
    cfg = uc.emulator_config(case, **kw)
    with emulator.EmulatorThread(cfg, ["udpin:127.0.0.1:0"], scenario=load_scenario(case.scenario),
                                 rng=np.random.default_rng(0)) as emu:
        yield emu, f"udpout:127.0.0.1:{emu.addresses[0][1]}"


def on_link(url: str, fn):
    """``fn(vehicle)`` (a coroutine) over a fresh link to ``url``."""
    from groundstation.link.vehicle import Vehicle

    async def go():
        async with await Vehicle.connect(url, timeout_s=5.0) as v:
            return await fn(v)
    return asyncio.run(go())


def aboard(emu) -> tuple:
    return emu.emulator.missions.items()


def refused_line(file: Path, stage: str, reason: str) -> str:
    return f"error: {file}: refused to {stage}: {reason}; --force goes ahead anyway"


# ----------------------------------------------------------------------------- the mission itself
@pytest.mark.parametrize("name", ["colliding", "band", "unflyable"])
def test_mission_refused_with_the_same_reason_and_forced(name, tmp_path, monkeypatch, capsys):
    case = uc.CASES[name](tmp_path)
    f = case.files[0]
    chk = api_check(f)
    v = gate(chk, stage="upload")
    assert not v.ok and not v.allowed and case.reason in v.reason, v.reasons
    assert len(v.reasons) == 1, f"{name} should be unsafe for one reason only: {v.reasons}"
    forced = gate(chk, stage="upload", force=True)
    assert forced.allowed and forced.forced and forced.reason == v.reason
    with vehicle_for(case) as (emu, url):
        # the API over a real link: refused before anything is sent, same first reason
        with pytest.raises(Refused) as e:
            on_link(url, lambda veh: ops.upload(veh, chk))
        assert e.value.verdict.reason == v.reason and aboard(emu) == ()
        # the CLI: one line carrying the API's reason verbatim, exit 1, nothing sent
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url)
        assert code == 1 and error_lines(err) == [refused_line(f, "upload", v.reason)], err
        assert aboard(emu) == ()
        code, _, err = cli(monkeypatch, capsys, "fly", str(f), "--connect", url)
        assert code == 1 and error_lines(err) == [refused_line(f, "upload", v.reason)], err
        assert aboard(emu) == () and not emu.emulator.vehicle.armed
        # --force uploads it, saying what it overrode
        code, out, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url, "--force", "--json")
        assert code == 0, err
        assert f"warning: {f}: upload forced (--force) despite: {v.reason}" in err
        d = json.loads(out)
        assert d["forced"] and d["refused"] == v.reason
        assert [it.same_as(b) for it, b in zip(chk.mission.items, aboard(emu), strict=True)] \
            == [True] * len(chk.mission.items)
    with vehicle_for(case) as (emu, url):  # and so does the API's force=True
        up = on_link(url, lambda veh: ops.upload(veh, chk, force=True))
        assert up.verdict.forced and up.verdict.reason == v.reason
        assert len(aboard(emu)) == len(chk.mission.items)


def test_colliding_waypoints_file_with_scenario_names_the_leg(tmp_path, monkeypatch, capsys):
    """Issue 19, done when: upload / fly of a colliding .waypoints with --scenario env3 exit
    1 naming the leg; with --force it uploads. Without a scenario it is unchecked, said so."""
    case = uc.case_colliding(tmp_path)
    from planners.geometry import first_collision

    sc, p = load_scenario("env3"), case.waypoints[0]
    assert first_collision(sc, p[:3]) is None and first_collision(sc, p)[0] == 2
    a, b = p[2, :2], p[3, :2]  # leg 2 cuts three cylinders (their tops are above it)
    s = np.clip([(np.subtract(o.center[:2], a) @ (b - a)) / ((b - a) @ (b - a)) for o in sc.obstacles], 0, 1)
    cut = [i + 1 for i, (o, t) in enumerate(zip(sc.obstacles, s, strict=True))
           if np.linalg.norm(a + t * (b - a) - o.center[:2]) < o.radius and o.height > p[3, 2]]
    assert cut == [6, 10, 11]
    op = opening.open_path_file(case.files[0])
    wpl = build.export(op.scenario, op.path, tmp_path / "colliding.waypoints").path
    mission = formats.loads(wpl.read_text(), "wpl")
    chk = check_mission(mission, scenario=load_scenario("env3"), rng=np.random.default_rng(0), source=str(wpl))
    v = gate(chk)
    assert not v.ok and "hits an obstacle" in v.reason and v.reason.startswith("leg "), v.reasons
    with vehicle_for(case) as (emu, url):
        for cmd in (["upload", str(wpl), "--connect", url], ["fly", str(wpl), "--connect", url],
                    ["fly", str(wpl), "--speedup", "10"]):  # the last: the built-in emulator
            code, _, err = cli(monkeypatch, capsys, *cmd, "--scenario", "env3")
            assert code == 1 and error_lines(err) == [refused_line(wpl, "upload", v.reason)], (cmd, err)
        assert aboard(emu) == ()
        code, _, err = cli(monkeypatch, capsys, "upload", str(wpl), "--connect", url, "--scenario", "env3",
                           "--force")
        assert code == 0 and f"upload forced (--force) despite: {v.reason}" in err, err
        assert len(aboard(emu)) == len(mission.items)
    with vehicle_for(case) as (emu, url):
        code, _, err = cli(monkeypatch, capsys, "upload", str(wpl), "--connect", url)
        assert code == 0 and f"warning: {wpl}: unchecked: no scenario" in err, err
        assert len(aboard(emu)) == len(mission.items)


# ----------------------------------------------------------------------------- the vehicle
def test_vehicle_away_from_launch(tmp_path, monkeypatch, capsys):
    case = uc.case_away(tmp_path)
    f = case.files[0]
    chk = api_check(f)
    assert gate(chk).ok, "the path itself is safe"
    with vehicle_for(case) as (emu, url):
        facts = on_link(url, ops.vehicle_facts)
        v = gate(chk, stage="upload", vehicle=facts)
        assert not v.ok and v.reasons == (v.reason,) and case.reason in v.reason, v.reasons
        m = re.fullmatch(r"the vehicle is ([0-9.]+) m from .*", v.reason)
        assert m and abs(float(m[1]) - uc.AWAY_M) < 10, v.reason
        with pytest.raises(Refused) as e:
            on_link(url, lambda veh: ops.upload(veh, chk))
        assert e.value.verdict.reason == v.reason and aboard(emu) == ()
        for cmd in ("upload", "fly"):
            code, _, err = cli(monkeypatch, capsys, cmd, str(f), "--connect", url)
            assert code == 1 and error_lines(err) == [refused_line(f, "upload", v.reason)], err
        assert aboard(emu) == () and not emu.emulator.vehicle.armed
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url, "--force")
        assert code == 0 and f"upload forced (--force) despite: {v.reason}" in err, err
        assert len(aboard(emu)) == len(chk.mission.items)
        # a wider --launch-tolerance is the named threshold, not an override
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url,
                           "--launch-tolerance", str(uc.AWAY_M + 50))
        assert code == 0 and "forced" not in err, err
    with vehicle_for(case) as (emu, url):
        up = on_link(url, lambda veh: ops.upload(veh, chk, force=True))
        assert up.verdict.forced and up.verdict.reason == v.reason
        assert len(aboard(emu)) == len(chk.mission.items)


def test_path_of_another_scenario(tmp_path, monkeypatch, capsys):
    case = uc.case_other_scenario(tmp_path)
    f = case.files[0]
    env3 = load_scenario("env3")
    with pytest.raises(PipelineError) as e:
        opening.open_path_file(f, against=env3)
    why = str(e.value)
    assert case.reason in why and "map1" in why and "env3" in why
    with pytest.raises(PipelineError) as e2:  # what the app calls with env3 on screen
        opening.open_ref(str(f), against=env3)
    assert str(e2.value) == why
    # opened on its own, it is checked against map1, its own scenario
    assert opening.open_path_file(f).scenario.name == "map1"
    uc_env3 = uc.UnsafeCase(name="env3", files=case.files, scenario="env3", reason="",
                            waypoints=case.waypoints)
    with vehicle_for(uc_env3) as (emu, url):
        for cmd in (["upload", str(f), "--connect", url], ["fly", str(f), "--connect", url],
                    ["start", str(f), "--connect", url]):
            code, _, err = cli(monkeypatch, capsys, *cmd, "--scenario", "env3")
            assert code == 2 and err.strip().splitlines() == [f"error: {why}"], (cmd, err)
        assert aboard(emu) == ()
        # the override: checked against env3 (here it is safe there), with a warning naming both
        chk = api_check(f, scenario="env3")
        assert chk.scenario.name == "env3" and gate(chk).ok
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url, "--scenario", "env3",
                           "--force")
        assert code == 0, err
        assert f"warning: checked against env3 (--force) despite: {why}" in err
        assert [a.same_as(b) for a, b in zip(chk.mission.items, aboard(emu), strict=True)] \
            == [True] * len(chk.mission.items)


def test_start_with_no_mission_aboard(tmp_path, monkeypatch, capsys):
    case = uc.case_nothing_aboard(tmp_path)
    f = case.files[0]
    chk = api_check(f)
    with vehicle_for(case) as (emu, url):
        facts = on_link(url, ops.vehicle_facts)
        assert gate(chk, stage="upload", vehicle=facts).ok, "the mission and the vehicle are fine"
        v = gate(chk, stage="start", vehicle=facts, aboard=[])
        assert v.reasons == (v.reason,) and case.reason in v.reason, v.reasons
        with pytest.raises(Refused) as e:
            on_link(url, lambda veh: ops.start(veh, chk))
        assert e.value.verdict.reason == v.reason
        code, _, err = cli(monkeypatch, capsys, "start", str(f), "--connect", url)
        assert code == 1 and error_lines(err) == [refused_line(f, "start", v.reason)], err
        assert not emu.emulator.vehicle.armed
        # No override: forcing cannot fly a mission that is not there (before, the vehicle
        # was armed, refused MISSION_START and stayed armed on the ground).
        fv = gate(chk, stage="start", vehicle=facts, aboard=[], force=True)
        assert fv.forced and not fv.allowed and fv.final == (v.reason,)
        with pytest.raises(Refused) as e:
            on_link(url, lambda veh: ops.start(veh, chk, force=True))
        assert e.value.verdict.reason == v.reason and not emu.emulator.vehicle.armed
        code, _, err = cli(monkeypatch, capsys, "start", str(f), "--connect", url, "--force")
        assert code == 1 and error_lines(err) == [f"error: {f}: refused to start: {v.reason}"], err
        assert "forced" not in err and not emu.emulator.vehicle.armed
        # what is overridable stays so: a mission aboard that was not uploaded from here
        on_link(url, lambda veh: ops.upload(veh, chk))
        unknown = gate(check_mission(Mission(home=chk.mission.home), scenario=None, rng=np.random.default_rng(0)),
                       stage="start", vehicle=facts, aboard=aboard(emu), force=True)
        assert "was not checked and uploaded from here" in unknown.reason and unknown.allowed


def test_stale_verdict(tmp_path, monkeypatch, capsys):
    case = uc.case_stale(tmp_path)
    fa, fb = case.files
    chk_a, chk_b = api_check(fa), api_check(fb)
    assert len(chk_a.mission.items) == len(chk_b.mission.items) and chk_a.fingerprint != chk_b.fingerprint
    with vehicle_for(case) as (emu, url):
        facts = on_link(url, ops.vehicle_facts)
        # the pure gate: A checked, B aboard
        stale = gate(chk_a, stage="start", vehicle=facts, aboard=chk_b.mission.items)
        assert stale.reasons == (stale.reason,) and case.reason in stale.reason, stale.reasons
        assert gate(chk_a, stage="start", vehicle=facts, aboard=chk_a.mission.items).ok
        # over the link: A uploaded, B started
        on_link(url, lambda veh: ops.upload(veh, chk_a))
        with pytest.raises(Refused) as e:
            on_link(url, lambda veh: ops.start(veh, chk_b))
        v = e.value.verdict
        assert v.reasons == (v.reason,) and case.reason in v.reason
        assert v.reason == gate(chk_b, stage="start", vehicle=facts, aboard=aboard(emu)).reason
        assert not emu.emulator.vehicle.armed
    with vehicle_for(case) as (emu, url):
        # the CLI: upload A, then start B
        code, _, err = cli(monkeypatch, capsys, "upload", str(fa), "--connect", url)
        assert code == 0, err
        code, _, err = cli(monkeypatch, capsys, "start", str(fb), "--connect", url)
        assert code == 1 and error_lines(err) == [refused_line(fb, "start", v.reason)], err
        assert not emu.emulator.vehicle.armed
        # --force starts what is aboard (A, not B) and follows it until it lands
        code, out, err = cli(monkeypatch, capsys, "start", str(fb), "--connect", url, "--force", "--json",
                             "--max-flight", "120")
        assert f"start forced (--force) despite: {v.reason}" in err, err
        assert code == 0 and json.loads(out)["outcome"] == "landed", (out, err)
        assert all(a.same_as(b) for a, b in zip(chk_a.mission.items, aboard(emu), strict=True))


# ----------------------------------------------------------------------------- export
EXPORT_OPTIONS = ["--simplify", "1", "--end", "rtl", "--frame", "amsl", "--speed", "3"]


@pytest.mark.parametrize(("ext", "extra"), [(".waypoints", []), (".plan", ["--rally"])])
def test_export_same_bytes_from_cli_and_pipeline(ext, extra, tmp_path, monkeypatch, capsys):
    # a planned-looking path: SAFE_ENV3 resampled every 2 m (simplify has work to do)
    legs = [np.linspace(a, b, 8, endpoint=False) for a, b in zip(uc.SAFE_ENV3[:-1], uc.SAFE_ENV3[1:],
                                                                  strict=True)]
    wps = np.concatenate([*legs, [uc.SAFE_ENV3[-1]]]).tolist()
    f = uc.write_path(tmp_path, "planned.json", "env3", wps, planner="fpapf")
    cli_out, api_out = tmp_path / f"cli{ext}", tmp_path / f"api{ext}"
    code, _, err = cli(monkeypatch, capsys, "export", str(f), "--out", str(cli_out), *EXPORT_OPTIONS, *extra)
    assert code == 0, err
    op = opening.open_path_file(f)  # what the app does: open, then pipeline.build.export
    opts = build.BuildOptions(mission=build.mission_options(frame="amsl", end="rtl", speed_mps=3.0),
                              simplify_m=1.0, rally=bool(extra))
    ex = build.export(op.scenario, op.path, api_out, opts, source=str(f))
    assert ex.path == api_out.resolve() and not ex.replaced
    assert ex.built.summary["simplify"]["waypoints_after"] < len(wps)
    assert cli_out.read_bytes() == api_out.read_bytes()
    if ext == ".plan":
        m = formats.loads(api_out.read_text(), "plan")
        assert m.rally and m.fence, "the .plan carries the fence and the rally points"
    with pytest.raises(PipelineError, match="exists; not replaced"):
        build.export(op.scenario, op.path, api_out, opts, overwrite=False)
