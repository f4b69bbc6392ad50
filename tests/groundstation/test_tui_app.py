"""The terminal app driven by Textual's Pilot: plan, verify, export, connect, upload, fly.

Small planning budgets and the built-in emulator at 10x speed keep the whole file fast;
10x rather than 20x leaves the flight seconds between the keys the test presses.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _pilot import errors, messages, wait_until  # noqa: E402

from groundstation.pipeline import opening, planning
from groundstation.tui.app import UavplanApp
from groundstation.tui.screens.dialogs import ConfirmScreen, ExportScreen, HelpScreen, PromptScreen
from groundstation.tui.screens.scenario import ScenarioScreen
from groundstation.tui.screens.start import StartScreen
from groundstation.tui.widgets import CostTable, MapWidget, VerifyTable
from missions import formats
from missions.scenarios import scenario_names

SIZE = (160, 50)


async def type_into(pilot, selector: str, text: str) -> None:
    await pilot.click(selector)
    inp = pilot.app.screen.query_one(selector)
    inp.value = ""
    await pilot.press(*text)
    await pilot.press("escape")  # leaves the field: letters are commands again


async def test_map1_plan_verify_export_upload_fly(tmp_path):
    app = UavplanApp(["map1"], speedup=10, export_dir=str(tmp_path))
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen) and scr.scenario.name == "map1"
        assert str(scr.query_one("#planner").value) == "ahapso"
        await type_into(pilot, "#pop", "20")
        await type_into(pilot, "#iters", "15")
        assert isinstance(scr.focused, MapWidget)
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, what="plan")
        (label, res), = scr.results.items()
        assert res.planner == "ahapso" and res.nit == 15 and res.status == "exact"
        table = scr.query_one(CostTable)
        assert table.row_count == 1
        row = table.get_row_at(0)
        assert row[0] == label == "ahapso s1" and row[1] == "exact" and float(row[2]) == pytest.approx(res.cost["total"], rel=1e-3)
        assert scr.query_one(MapWidget).paths[0].points.shape == res.path.shape
        assert scr.query_one("#plan-progress").progress == 15

        # verify (one controller keeps the test short)
        scr.query_one("#controllers").value = "lqr"
        await pilot.press("v")
        await wait_until(pilot, lambda: scr.report is not None, what="verify")
        assert scr.query_one(VerifyTable).row_count == 1
        assert scr.report_of == label and scr.report.results[0].controller == "lqr"
        verdict = str(scr.query_one("#verdict").render())
        assert ("executable" in verdict) and label in verdict
        if not scr.report.executable:  # the first violation is marked on the map
            assert scr.query_one(MapWidget).violation is not None

        # export: the default name in the export directory, then a .plan by name
        await pilot.press("e")
        assert isinstance(app.screen, ExportScreen)
        assert str(tmp_path) in str(app.screen.query_one("#export-abs").render())  # the absolute path
        await pilot.press("enter")
        out = tmp_path / "map1_ahapso_s1.waypoints"
        assert out.exists()
        assert any(m.startswith(f"wrote {out} (wpl)") for m in messages(app)), messages(app)
        mission = formats.loads(out.read_text(), "wpl")
        assert len(mission.items) == len(res.path) + 2  # takeoff, speed, waypoints, land
        await pilot.press("e")
        app.screen.query_one("#export-file").value = str(tmp_path / "m.plan")
        await pilot.press("enter")
        plan_items = formats.loads((tmp_path / "m.plan").read_text(), "plan").items
        assert len(plan_items) == len(mission.items)
        assert all(a.same_as(b) for a, b in zip(plan_items, mission.items, strict=True))
        assert any(m.startswith("wrote") and "m.plan" in m for m in messages(app))
        await pilot.press("e")
        app.screen.query_one("#export-file").value = str(tmp_path / "m.kml")
        await pilot.press("enter")
        from missions import kml

        assert kml.loads((tmp_path / "m.kml").read_text()).shape[0] >= len(res.path)

        # vehicle: built-in emulator, upload with read-back, start, the item advances
        await pilot.press("c")
        await wait_until(pilot, lambda: app.session.connected, what="connect")
        assert app.session.emulator is not None and app.session.emulator_scenario == "map1"
        await pilot.press("u")
        await wait_until(pilot, lambda: bool(scr.uploads) or errors(app), timeout_s=90,
                         what=lambda: f"upload (errors: {errors(app)})")
        assert not errors(app) and scr.uploads[-1].reports[-1].verified
        assert app.session.mission_total == len(mission.items)
        assert len(app.session.emulator.emulator.missions.items()) == len(mission.items)
        await pilot.press("s")  # the gate passes; the app asks before arming
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen) and app.screen.query("#confirm-question"),
                         what="arm confirmation")
        assert "Arm and start" in str(app.screen.query_one("#confirm-question").render())
        await pilot.press("y")
        await wait_until(pilot, lambda: app.session.status.mission.current >= 3, timeout_s=90,
                         what="mission item 3")
        await wait_until(pilot, lambda: scr.query_one(MapWidget).vehicle is not None, what="vehicle on map")

        def panel_shows_progress() -> bool:  # the panel refreshes on its own timer: wait, don't sleep
            panel = dict(scr.query_one("#vehicle-panel").lines)
            mission = panel.get("Mission", "")
            return (panel.get("Armed") == "ARMED" and panel.get("Link", "").startswith("OK")
                    and mission.startswith("item ") and int(mission.split()[1].split("/")[0]) >= 4)

        await wait_until(pilot, panel_shows_progress,
                         what=lambda: f"vehicle panel armed, link OK, item >= 4 ({dict(scr.query_one('#vehicle-panel').lines)})")
        assert scr.query_one(MapWidget).target is not None
        # flight commands are capitals and the costly ones ask first
        await pilot.press("R")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen) and app.screen.query("#confirm-question"),
                         what="RTL question")
        await pilot.press("y")
        await wait_until(pilot, lambda: app.session.status.mode == "RTL", what="RTL")
        t_rtl = time.monotonic()
        await pilot.press("L")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmScreen) and app.screen.query("#confirm-question"),
                         what="land question")
        await pilot.press("y")

        def state() -> str:
            st = app.session.status
            return (f"mode {st.mode}, armed {st.armed}, landed {st.landed}, {time.monotonic() - t_rtl:.1f} s"
                    f" after RTL, errors {errors(app)}")

        # The vehicle acknowledges LAND while still armed (RTL from item 4 lasts ~10 s at 10x), then
        # touches down. The LAND mode itself can fall between two 1 Hz heartbeats when it
        # is given late in RTL's own descent, so the test waits for the ACK and the landing.
        await wait_until(pilot, lambda: "landing" in messages(app) or errors(app),
                         what=lambda: f"LAND acknowledged ({state()})")
        assert not errors(app), state()
        await wait_until(pilot, lambda: app.session.status.landed == "on_ground",
                         what=lambda: f"on the ground after LAND ({state()})")
        assert not errors(app), errors(app)
        emu = app.session.emulator
    assert not emu._thread, "the emulator stopped with the app"


async def test_env3_fpapf_and_compare_planners():
    app = UavplanApp(["env3"])
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert str(scr.query_one("#planner").value) == "fpapf"
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, what="fpapf")
        res = next(iter(scr.results.values()))
        assert res.planner == "fpapf" and res.status == "exact"
        names = planning.planners_for(scr.scenario)
        await pilot.press("right_square_bracket")
        assert scr.query_one("#planner").value == names[(names.index("fpapf") + 1) % len(names)]
        await pilot.press("left_square_bracket")
        assert scr.query_one("#planner").value == "fpapf"
        scr.query_one("#planner").value = "iapf"
        await pilot.press("p")
        await wait_until(pilot, lambda: len(scr.results) == 2 and scr.planning is None, what="iapf")
        m = scr.query_one(MapWidget)
        assert [p.active for p in m.paths] == [False, True] and len(m.paths) == 2
        assert scr.query_one(CostTable).row_count == 2
        await pilot.press("n")
        assert scr.active == next(iter(scr.results))
        assert [p.active for p in m.paths] == [True, False]


async def test_cancel_a_long_plan_and_keys_work_while_planning():
    app = UavplanApp(["map1"])
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        scr.query_one("#pop").value = "50"
        scr.query_one("#iters").value = "100000"
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.last_progress is not None and scr.last_progress.done >= 3,
                         what="progress")
        assert scr.planning == "ahapso"
        # responsive: a tab switch is handled while the plan runs
        await pilot.press("2")
        assert scr.query_one("#tabs").active == "verify" and scr.planning == "ahapso"
        assert len(scr.query_one("#convergence").data) >= 1
        t0 = time.monotonic()
        await pilot.press("x")
        await wait_until(pilot, lambda: scr.planning is None, timeout_s=10, what="cancel")
        assert time.monotonic() - t0 < 10
        (label, res), = scr.results.items()
        assert "cancelled" in label and res.nit < 100000
        assert res.extra["message"] == "stopped by callback"
        assert any(m.startswith("cancelled") for m in messages(app))


async def test_bad_files_show_error_notifications(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("not a mission\n")
    broken = tmp_path / "broken.json"
    broken.write_text('{"waypoints": [[0, 0]]}')
    import json

    from missions.fleetfile import PLAN_KIND
    fleet = tmp_path / "fleet.json"  # a fleet plan by its kind, with no vehicles
    fleet.write_text(json.dumps({"kind": PLAN_KIND, "vehicles": 3}))
    app = UavplanApp([str(bad)])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        assert isinstance(app.screen, StartScreen)
        assert any("bad.waypoints" in e for e in errors(app))
        for name in (str(tmp_path / "missing.plan"), str(broken), "nosuchscenario", str(fleet)):
            await pilot.press("o")
            assert isinstance(app.screen, PromptScreen)
            app.screen.query_one("#prompt-input").value = name
            await pilot.press("enter")
            await pilot.pause()
            assert isinstance(app.screen, StartScreen)
        errs = errors(app)
        assert any("missing.plan" in e for e in errs)
        assert any("broken.json" in e and "waypoints" in e for e in errs)
        assert any("nosuchscenario" in e for e in errs)
        assert any("fleet.json" in e for e in errs), errs
        # actions without a path are errors, not crashes
        app.open_ref("env1")
        await pilot.pause()
        for key in ("v", "e", "u", "s"):
            await pilot.press(key)
        await pilot.pause()
        assert any("nothing to verify" in e for e in errors(app))
        assert any("not connected" in e for e in errors(app))


async def test_start_screen_lists_scenarios_and_files_help_and_mission_file(tmp_path):
    from missions.convert import path_to_mission

    sc = opening.load_scenario("env2")
    path = np.array([sc.start, [50.0, 10.0, 12.0], sc.goal], dtype=float)
    f = tmp_path / "m.waypoints"
    f.write_text(formats.dumps(path_to_mission(sc, path), "wpl"))
    app = UavplanApp([str(f)], open_first=False)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, StartScreen)
        refs = [e.ref for e in scr.entries]
        assert refs[0] == str(f) and set(scenario_names()) <= set(refs)
        assert all(e.description for e in scr.entries)
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        keys = dict(app.screen.rows)
        assert keys["Enter"] == "Open" and keys["o"].startswith("Open file") and "?" in keys
        await pilot.press("escape")
        # open env2 from the list (third bundled entry after the file) then the mission file on it
        ol = scr.query_one("#entries")
        ol.highlighted = refs.index("env2")
        await pilot.press("enter")
        assert isinstance(app.screen, ScenarioScreen) and app.screen.scenario.name == "env2"
        await pilot.press("question_mark")
        keys = dict(app.screen.rows)
        for k in ("p", "x", "v", "e", "c", "u", "s", "H", "G", "J", "R", "L", "a", "+,=", "?"):
            assert k in keys, k
        await pilot.press("escape")
        app.open_ref(str(f))
        await pilot.pause()
        scr2 = app.screen
        assert isinstance(scr2, ScenarioScreen) and scr2.scenario.name == "env2"
        label = scr2.active
        assert label and "m.waypoints" in label and label in scr2.missions
        got = scr2.results[label].path
        assert np.allclose(got[:, :2], path[:, :2], atol=0.05)


def test_cli_run_rejects_unknown_scenario():
    from typer.testing import CliRunner

    import groundstation.cli  # noqa: F401
    from groundstation.cli.app import UserError, app

    r = CliRunner().invoke(app, ["run", "nosuchscenario"])
    assert isinstance(r.exception, UserError) and "nosuchscenario" in str(r.exception)
    r = CliRunner().invoke(app, ["tui", "--help"])
    assert r.exit_code == 0 and "--connect" in r.output


async def test_rerun_records_scene_plan_and_path(tmp_path):
    from rerun.chunk import RrdReader

    from groundstation.rerun_log import entities as E
    from groundstation.rerun_log.cli import recording

    out = tmp_path / "session.rrd"
    with recording(out, name="tui test") as rec:
        app = UavplanApp(["env3"], recorder=rec)
        async with app.run_test(size=SIZE) as pilot:
            scr = app.screen
            await pilot.press("p")
            await wait_until(pilot, lambda: scr.results and scr.planning is None, what="fpapf")
            label = scr.active
            assert not [m for m in messages(app) if m.startswith("rerun")]
    paths = {str(ch.entity_path).lstrip("/") for ch in RrdReader(out).stream()}
    assert any(p.startswith(E.scene("env3")) for p in paths)
    assert any(p.startswith(E.plan("env3", "fpapf")) for p in paths), "the planner callback was logged"
    assert any(p.startswith(E.path("env3", label)) for p in paths), "the result path was logged"


async def test_connect_url_uses_that_vehicle_and_shows_link_loss():
    from sitl.emulator import EmulatorThread
    from sitl.emulator.config import config_for_scenario

    sc = opening.load_scenario("env1")
    emu = EmulatorThread(config_for_scenario(sc), ["udpin:127.0.0.1:0"], scenario=sc,
                         rng=np.random.default_rng(0)).start()
    try:
        url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"
        app = UavplanApp(["env1"], connect=url)
        async with app.run_test(size=SIZE) as pilot:
            scr = app.screen
            await pilot.press("c")
            await wait_until(pilot, lambda: app.session.connected, what="connect")
            assert app.session.emulator is None and app.session.url == url
            await wait_until(pilot, lambda: emu.status().gcs_seen, what="our heartbeat at the vehicle")
            await wait_until(pilot, lambda: dict(scr.query_one("#vehicle-panel").lines).get("Link", "").startswith("OK")
                             and dict(scr.query_one("#vehicle-panel").lines)["Link"].endswith(url),
                             what=lambda: f"link OK shown ({dict(scr.query_one('#vehicle-panel').lines)})")
            emu.stop()
            await wait_until(pilot, lambda: dict(scr.query_one("#vehicle-panel").lines)["Link"].startswith("LOST"),
                             timeout_s=10, what="link lost shown")
            assert not errors(app)
    finally:
        emu.stop()


async def test_upload_and_fly_on_an_ardupilot_vehicle(tmp_path):
    """ArduPilot keeps its home at MISSION seq 0: through the app the operator's items keep
    their numbers (upload verified, the takeoff not overwritten, progress counts our items)."""
    from pymavlink.dialects.v20 import common as mavlink

    from sitl.emulator import EmulatorThread
    from sitl.emulator.config import config_for_scenario

    sc = opening.load_scenario("map1")
    emu = EmulatorThread(config_for_scenario(sc, autopilot="ardupilot", speedup=10.0, item_timeout_s=1.0), ["udpin:127.0.0.1:0"],
                         scenario=sc, rng=np.random.default_rng(0)).start()
    try:
        url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"
        app = UavplanApp(["map1"], connect=url, export_dir=str(tmp_path))
        async with app.run_test(size=SIZE) as pilot:
            scr = app.screen
            await type_into(pilot, "#pop", "20")
            await type_into(pilot, "#iters", "15")
            await pilot.press("p")
            await wait_until(pilot, lambda: scr.results and scr.planning is None, what="plan")
            await pilot.press("c")
            await wait_until(pilot, lambda: app.session.connected, what="connect")
            await pilot.press("u")
            await wait_until(pilot, lambda: bool(scr.uploads) or errors(app), timeout_s=90, what="upload")
            assert not errors(app), errors(app)
            total = app.session.mission_total
            stored = emu.emulator.missions.items()
            assert len(stored) == total + 1  # the vehicle's home at 0, then ours
            assert stored[1].command == mavlink.MAV_CMD_NAV_TAKEOFF
            await pilot.press("s")
            await wait_until(pilot, lambda: (isinstance(app.screen, ConfirmScreen)
                                             and app.screen.query("#confirm-question")) or errors(app),
                             what="arm confirmation")
            assert not errors(app), errors(app)
            await pilot.press("y")
            await wait_until(pilot, lambda: app.session.status.mission.current >= 3, timeout_s=90,
                             what=lambda: f"mission item 3 ({app.session.status.mission}, errors {errors(app)})")
            assert app.session.status.mission.total == total

            def panel_counts_our_items() -> bool:
                mission = dict(scr.query_one("#vehicle-panel").lines).get("Mission", "")
                return mission.startswith("item ") and mission.split()[1].endswith(f"/{total}")

            await wait_until(pilot, panel_counts_our_items,
                             what=lambda: f"panel 'item k/{total}' ({dict(scr.query_one('#vehicle-panel').lines)})")
            assert emu.status().mission_seq >= 4  # the vehicle's numbering: ours plus its home slot
            assert not errors(app), errors(app)
    finally:
        emu.stop()


async def test_unexpected_errors_are_notifications_not_crashes(monkeypatch):
    from groundstation.pipeline import build
    from groundstation.tui import formatting

    app = UavplanApp(["env1"])
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, what="plan")

        def boom(*a, **k):
            raise RuntimeError("simulated bug")

        monkeypatch.setattr(build, "default_export_name", boom)
        monkeypatch.setattr(planning, "build_params", boom)
        monkeypatch.setattr(formatting, "render_map", boom)
        await pilot.press("e", "p", "plus", "minus", "left")
        await pilot.pause()
        assert app.is_running and app.screen is scr
        errs = errors(app)
        assert any("export: RuntimeError: simulated bug" in e for e in errs)
        assert any("plan: RuntimeError: simulated bug" in e for e in errs)
        assert "simulated bug" in str(scr.query_one(MapWidget).render())


async def test_path_file_opens_on_its_scenario_and_verifies(tmp_path):
    from missions import pathfile

    doc = pathfile.PathDoc(waypoints=np.array([[5.0, 5.0, 10.0], [60.0, 5.0, 12.0], [190.0, 190.0, 15.0]]),
                           scenario="env2", planner="mytool", status="approximate")
    f = tmp_path / "p.json"
    f.write_text(pathfile.dumps(doc))
    app = UavplanApp([str(f)])
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen) and scr.scenario.name == "env2"
        label = scr.active
        assert label == "mytool (p.json)" and np.allclose(scr.results[label].path, doc.waypoints)
        from planners.metrics import path_metrics

        m = path_metrics(scr.scenario, doc.waypoints)  # status recomputed, not copied from the file
        assert (scr.results[label].status == "exact") == bool(m["success"])
        assert scr.results[label].metrics["length"] == pytest.approx(m["length"])
        scr.query_one("#controllers").value = "elqr"
        await pilot.press("v")
        await wait_until(pilot, lambda: scr.report is not None, what="verify")
        assert scr.report.results[0].controller == "elqr"
