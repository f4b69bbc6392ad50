"""The operator's console during a flight, driven by Textual's Pilot on the built-in emulator:
the mission table follows MISSION_CURRENT, jump/hold/resume reach the vehicle, an edit that
cuts an obstacle is flagged at once, link loss sounds within 3 s, AGL and the side view
show the real altitude, env4's obstacles move, keys that quit or leave ask first.

One short env3 flight (emulator at 5x) carries most checks in the default suite; the map1
(AGL, side view) and env4 (moving obstacles) flights are ``slow`` and stop as soon as they
have shown what they check.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _pilot import errors, messages, wait_until  # noqa: E402

from groundstation.pipeline import opening
from groundstation.tui import formatting as fm
from groundstation.tui.app import UavplanApp
from groundstation.tui.screens.dialogs import ConfirmScreen, HelpScreen, PromptScreen
from groundstation.tui.screens.scenario import ScenarioScreen
from groundstation.tui.screens.start import StartScreen
from groundstation.tui.widgets import (
    MapWidget,
    MissionTable,
    ProfileWidget,
    VehiclePanel,
    WaypointTable,
)
from missions.convert import geodetic_to_enu
from planners.geometry import terrain_clearance

SIZE = (160, 48)


def dialog(app) -> str:
    if isinstance(app.screen, ConfirmScreen) and app.screen.query("#confirm-question"):
        return str(app.screen.query_one("#confirm-question").render())
    return ""


async def fly(pilot, app, scr) -> None:
    """Connect to the built-in emulator, upload the active path, confirm the start."""
    await pilot.press("c")
    await wait_until(pilot, lambda: app.session.connected and app.session.console is not None, what="connect")
    await pilot.press("u")
    await wait_until(pilot, lambda: bool(scr.uploads) or dialog(app), timeout_s=90,
                     what=lambda: f"upload (errors {errors(app)})")
    if dialog(app):  # the gate refused (a hand-made path): these tests override on purpose
        await pilot.press("y")
        await wait_until(pilot, lambda: bool(scr.uploads), timeout_s=60, what=lambda: f"forced upload ({errors(app)})")
    await pilot.press("s")
    await wait_until(pilot, lambda: "Arm and start" in dialog(app) or "anyway" in dialog(app), what="arm question")
    await pilot.press("y")
    if "anyway" in dialog(app):
        await pilot.press("y")
    await wait_until(pilot, lambda: app.session.armed,
                     what=lambda: f"armed (errors {errors(app)}, dialog {dialog(app)!r}, {messages(app)[-3:]})")


async def test_env3_flight_mission_table_jump_hold_resume_edit_and_link_loss():
    app = UavplanApp(["env3"], speedup=5)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen)
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, what="plan")
        (label, res), = scr.results.items()
        assert res.status == "exact"

        # an edit that cuts an obstacle is flagged at once, before any upload
        await pilot.press("5")
        table = scr.query_one(WaypointTable)
        assert table.row_count == len(res.path)
        table.focus()
        table.move_cursor(row=1)
        await pilot.press("enter")
        await wait_until(pilot, lambda: isinstance(app.screen, PromptScreen) and app.screen.query("#prompt-input"),
                         what="move prompt")
        c = scr.scenario.obstacles[0]
        app.screen.query_one("#prompt-input").value = f"{c.center[0]} {c.center[1]} 10"
        await pilot.press("enter")
        await wait_until(pilot, lambda: scr.active == f"{label} edited", what="edited path")
        assert scr.edit_reasons and "hits an obstacle" in scr.edit_reasons[0]
        assert "hits an obstacle" in str(scr.query_one("#edit-status").render())
        assert scr.query_one(MapWidget).violation is not None
        assert scr.results[f"{label} edited"].status == "failed"
        await pilot.press("i")  # insert after the moved waypoint: checked again
        await wait_until(pilot, lambda: len(scr.results[scr.active].path) == len(res.path) + 1, what="insert")
        await pilot.press("delete")
        await pilot.press("delete")
        await wait_until(pilot, lambda: len(scr.results[scr.active].path) == len(res.path) - 1, what="delete")
        scr.set_active(label)  # fly the planned path

        await fly(pilot, app, scr)
        await pilot.press("4")
        mt = scr.query_one(MissionTable)
        assert mt.row_count == app.session.mission_total == scr.uploads[-1].reports[-1].count
        emu = app.session.emulator

        def vehicle_current() -> int:
            return emu.call(lambda: emu.emulator.missions.current)

        # the current item advances in the table, reached ones are ticked
        await wait_until(pilot, lambda: mt.current >= 3, timeout_s=60, what=lambda: f"table current >= 3 ({mt.current})")
        assert str(mt.get_cell(str(mt.current), mt.ordered_columns[0].key)) == "▶"
        assert mt.reached and all(str(mt.get_cell(str(k), mt.ordered_columns[0].key)) == "✓"
                                  for k in mt.reached if k != mt.current)

        # hold: the mission pauses where the vehicle is
        await pilot.press("H")
        await wait_until(pilot, lambda: scr.telemetry().mode == "HOLD", what="HOLD")
        held = vehicle_current()
        t_hold = scr.telemetry().flight_time_s
        # braking from cruise speed takes a couple of seconds; then the vehicle stays put
        await wait_until(pilot, lambda: scr.telemetry().flight_time_s > t_hold + 3, what="3 s of hold")
        p0, t_hold = np.asarray(scr.telemetry().local), scr.telemetry().flight_time_s
        await wait_until(pilot, lambda: scr.telemetry().flight_time_s > t_hold + 3, what="3 s more of hold")
        assert np.linalg.norm(np.asarray(scr.telemetry().local) - p0) < 1.0 and vehicle_current() == held

        # jump to item 2 (asks), MISSION_CURRENT on the vehicle follows
        mt.move_cursor(row=2)
        await pilot.press("J")
        await wait_until(pilot, lambda: "current?" in dialog(app), what="jump question")
        await pilot.press("y")
        await wait_until(pilot, lambda: vehicle_current() == 2, what=lambda: f"vehicle item 2 ({vehicle_current()})")
        await wait_until(pilot, lambda: mt.current == 2, what="table shows item 2")

        # resume: the mission continues from there
        await pilot.press("G")
        await wait_until(pilot, lambda: scr.telemetry().mode == "MISSION", what="MISSION again")
        await wait_until(pilot, lambda: vehicle_current() > 2, timeout_s=60, what="mission goes on after resume")
        panel = dict(scr.query_one(VehiclePanel).lines)
        assert panel["Armed"] == "ARMED" and panel["Link"].startswith("OK") and "AGL" in panel["Altitude"]
        assert scr.query_one(MapWidget).t_s > 0  # moving obstacles are drawn at the flight time

        # link loss: the alarm bar within 3 s of the last message
        await pilot.press("a")  # whatever sounds now (this path passes close to a cylinder) is heard

        def radio_silence() -> None:  # the vehicle's radio goes quiet; it keeps flying
            for ep in emu.emulator.endpoints:
                ep.outgoing.drop = 1.0

        emu.call(radio_silence)

        def bar() -> str:
            return str(scr.query_one("#alarms").render()) if scr.query_one("#alarms").display else ""

        await wait_until(pilot, lambda: "LINK LOST" in bar(), timeout_s=10, what=lambda: f"link alarm ({bar()!r}, {scr.telemetry()}, dropped "
                         f"{[ep.outgoing.dropped for ep in emu.emulator.endpoints]})")
        age = scr.alarm_ages["link"][0]  # the data age when the bar first showed it
        assert age <= 3.0, f"link alarm after {age:.1f} s"
        await pilot.press("a")  # acknowledged: the bar goes, the state stays lost
        await wait_until(pilot, lambda: not scr.query_one("#alarms").display, what="acknowledged")
        assert not scr.telemetry().link_ok


@pytest.mark.slow  # a second flight; the default suite keeps env3's (formatting tests cover the side view)
async def test_map1_agl_is_terrain_clearance_and_the_side_view_shows_real_altitude():
    app = UavplanApp(["map1"], speedup=10)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        sc = scr.scenario
        s, g = np.asarray(sc.start, dtype=float), np.asarray(sc.goal, dtype=float)
        path = np.array([s, [150.0, 600.0, 300.0], [500.0, 850.0, 320.0], g])
        scr.add_result(opening.path_status(sc, path, "detour"), label="detour")
        await fly(pilot, app, scr)
        def over_terrain() -> bool:
            t = scr.telemetry()
            return (t.local is not None and t.agl_m > 30
                    and float(sc.terrain_height(t.local[0], t.local[1])) > 5)

        await wait_until(pilot, over_terrain, timeout_s=90, what="30 m up over rising ground")
        prof = scr.query_one(ProfileWidget)
        await wait_until(pilot, lambda: prof.vehicle_z is not None, what="vehicle on the side view")
        panel = scr.query_one(VehiclePanel)
        t = panel.shown  # the snapshot the panel shows now
        # the reported position, taken to the scenario's frame on its own, and its terrain clearance
        p = geodetic_to_enu(sc.home, t.lat_deg, t.lon_deg, t.amsl_m).reshape(1, 3)
        shown_agl = float(dict(panel.lines)["Altitude"].split()[1])
        assert shown_agl == pytest.approx(float(terrain_clearance(sc, p)[0]), abs=1.0)
        assert float(sc.terrain_height(p[0, 0], p[0, 1])) > 1  # over terrain, not the datum
        # hold there, then off the line: the side view settles on the real altitude
        await pilot.press("H")
        await wait_until(pilot, lambda: scr.telemetry().mode == "HOLD", what="HOLD")
        # off the planned line (the emulator follows the planned legs): 25 m straight up
        emu, z = app.session.emulator, float(scr.telemetry().local[2])
        emu.call(lambda: emu.emulator.vehicle.takeoff(z - float(emu.emulator.vehicle.launch[2]) + 25.0))
        await wait_until(pilot, lambda: scr.telemetry().local[2] > z + 24.0 and scr.telemetry().mode == "HOLD",
                         timeout_s=60, what=lambda: f"25 m up and holding ({scr.telemetry().local}, from {z:.1f})")
        await wait_until(pilot, lambda: abs(prof.vehicle_z - scr.telemetry().local[2]) < 1.0, timeout_s=30,
                         what=lambda: f"side view at the real altitude ({prof.vehicle_z}, {scr.telemetry().local})")
        t = scr.telemetry()
        d = fm.distance_along(path, np.asarray(t.local))
        planned_z = float(np.interp(d, np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path[:, :2], axis=0).T))]),
                                    path[:, 2]))
        assert abs(planned_z - prof.vehicle_z) > 20  # the planned line is elsewhere: the test means something
        assert prof.flown is not None and len(prof.flown) >= 2


@pytest.mark.slow  # a third flight; test_tui_formatting checks the drawing at two times in the default suite
async def test_env4_moving_obstacles_drawn_at_the_flight_time():
    app = UavplanApp(["env4"], speedup=5)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        sc = scr.scenario
        path = np.array([[10.0, 10.0, 60.0], [180.0, 40.0, 60.0], [180.0, 180.0, 60.0]])
        scr.add_result(opening.path_status(sc, path, "high"), label="high")
        await fly(pilot, app, scr)
        m = scr.query_one(MapWidget)
        w, h = m.size.width, m.size.height
        before = fm.render_map(sc, [], w, h, view=m.current_view(), t_s=0.0).plain
        await wait_until(pilot, lambda: m.t_s > 5.0, timeout_s=30, what="5 s of flight")
        now = m.render().plain
        ring0 = {i for i, ch in enumerate(before) if ch == "◍"}
        ring1 = {i for i, ch in enumerate(now) if ch == "◍"}
        assert ring0 and ring1 and ring0 != ring1


async def test_keys_help_ctrl_c_and_esc_ask_before_losing_work():
    app = UavplanApp(["env3"])
    async with app.run_test(size=(80, 24)) as pilot:
        scr = app.screen
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        keys = {k for k, _ in app.screen.rows}
        assert {"H", "G", "J", "R", "L", "a", "f", "Ctrl+C", "Ctrl+Q", "4", "5"} <= keys
        await pilot.press("escape")
        scr.add_result(opening.path_status(scr.scenario, np.array([scr.scenario.start, scr.scenario.goal]), "s"),
                       label="straight")
        await pilot.press("escape")  # Esc with a path on screen asks
        await wait_until(pilot, lambda: "discarded" in dialog(app), what="leave question")
        await pilot.press("n")
        await wait_until(pilot, lambda: app.screen is scr, what="stays")
        await pilot.press("ctrl+c")  # Ctrl+C asks as Ctrl+Q does
        await wait_until(pilot, lambda: "Quit uavplan?" in dialog(app), what="quit question")
        await pilot.press("n")
        await wait_until(pilot, lambda: app.screen is scr and app.is_running, what="still running")
        await pilot.press("R")  # RTL without a link: refused with a reason, nothing asked
        await wait_until(pilot, lambda: any("not connected" in e for e in errors(app)), what="refusal")
        await pilot.press("escape")
        await pilot.press("y")
        await wait_until(pilot, lambda: isinstance(app.screen, StartScreen), what="back on the start screen")
        await pilot.press("q")  # nothing to lose any more: q quits at once
        await wait_until(pilot, lambda: not app.is_running, what="quit")


async def test_env3_energy_estimate_shown_before_upload_and_against_the_flown_energy():
    """The whole env3 mission at 20x: the estimate (time and energy) before the upload and
    in the start question; after landing the flown energy (BATTERY_STATUS) against it."""
    app = UavplanApp(["env3"], speedup=20)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, what="plan")
        (label, _), = scr.results.items()
        assert "Wh" in str(scr.query_one("#mission-info").render())  # the active path's, before any check
        scr.query_one("#controllers").value = "pid"  # one controller's verdict is enough for the upload
        await pilot.press("v")
        await wait_until(pilot, lambda: scr.report_of == label, what="verified")
        await pilot.press("c")
        await wait_until(pilot, lambda: app.session.connected and app.session.console is not None, what="connect")
        await pilot.press("u")
        await wait_until(pilot, lambda: bool(scr.uploads), timeout_s=90, what=lambda: f"upload ({errors(app)})")
        est = scr.estimates[label]
        assert scr.flight_estimate is est and est.time_s == pytest.approx(scr.checks[label].estimate_s)
        shown = [i for i, s in enumerate(messages(app)) if s.startswith(f"{label}: estimated") and "Wh" in s]
        uploaded = [i for i, s in enumerate(messages(app)) if s.startswith("uploaded")]
        assert shown and uploaded and shown[0] < uploaded[0]  # said before the upload was done
        await pilot.press("s")
        await wait_until(pilot, lambda: "Arm and start" in dialog(app), what="arm question")
        assert f"{est.energy_wh:.1f} Wh" in dialog(app) and fm.energy_text(est) in dialog(app)
        await pilot.press("y")
        await wait_until(pilot, lambda: app.session.armed, what="armed")
        console = app.session.console
        await wait_until(pilot, lambda: scr.flights and not console.raw.post_flight, timeout_s=90,
                         what=lambda: f"landed and the last battery report ({scr.flights}, {messages(app)[-3:]})")
        flown = scr.flights[-1]
        ratio = est.energy_wh / flown.energy_wh
        print(f"env3: estimate {est.time_s:.1f} s {est.energy_wh:.2f} Wh; flown {flown.armed_s:.1f} s armed "
              f"{flown.energy_wh:.2f} Wh; energy estimate/flown {ratio:.3f}")
        assert 0.9 <= ratio <= 1.1, (est, flown)
        info = str(scr.query_one("#mission-info").render())
        assert "estimate/flown" in info and f"energy {ratio:.2f}" in info
        assert any(s.startswith("flown") for s in messages(app))
        # the trail by tracking error: measured against the mission aboard, mostly within the
        # acceptance radius (2 m)
        m = scr.query_one(MapWidget)
        await pilot.press("b")
        await wait_until(pilot, lambda: m.trail_mode == "error", what="trail by tracking error")
        err = m.trail_values()
        assert len(err) >= 5 and np.isfinite(err).all() and float(np.median(err)) < 2.0, err  # 2 Hz of wall time


@pytest.mark.slow  # whole missions: map1's is 12 minutes of vehicle time
@pytest.mark.parametrize(("name", "speedup"), [("map1", 20), ("env3", 2)])  # env3: a heartbeat is 2 s
async def test_flight_time_and_energy_estimates_within_10_percent_of_the_flown(name, speedup):
    """The default plan (seed 1) flown whole through the app: the estimate of time (armed,
    takeoff to landing) and energy against what the vehicle reported."""
    app = UavplanApp([name], speedup=speedup)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, timeout_s=120, what="plan")
        await fly(pilot, app, scr)
        await wait_until(pilot, lambda: scr.flights and not app.session.console.raw.post_flight, timeout_s=240,
                         what=lambda: f"landed ({messages(app)[-3:]})")
        est, flown = scr.flight_estimate, scr.flights[-1]
        rt, re_ = est.time_s / flown.armed_s, est.energy_wh / flown.energy_wh
        print(f"{name} at {speedup}x: estimate {est.time_s:.1f} s {est.energy_wh:.2f} Wh, flown {flown.armed_s:.1f} s "
              f"armed {flown.energy_wh:.2f} Wh: time {rt:.3f}, energy {re_:.3f}")
        assert 0.9 <= rt <= 1.1 and 0.9 <= re_ <= 1.1, (est, flown)
