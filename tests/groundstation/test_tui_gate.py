"""The app refuses what the CLI and the Python API refuse, with the same words (issue 19).

Each unsafe case of :mod:`_unsafe_cases` is opened in the app (Textual's Pilot), the
operator presses the key, and the app must show the gate's refusal holding the case's
reason fragment (the same fragment the API and CLI tests of ``test_safe_pipeline.py``
assert), must not upload or arm on ``n``, and must go ahead on the explicit override
``y`` where an override makes sense. Plus: a replaced path loses its verdict, Ctrl+Q asks
while armed, a path of another scenario is refused naming both.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from groundstation.tui.app import UavplanApp
from groundstation.tui.screens.dialogs import ConfirmScreen
from groundstation.tui.screens.scenario import ScenarioScreen

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
import _unsafe_cases as cases  # noqa: E402
from _pilot import errors, messages, wait_until  # noqa: E402

SIZE = (160, 50)


def question(app) -> str:
    return str(app.screen.query_one("#confirm-question").render())


def dialog_up(app) -> bool:
    """A confirmation dialog is on screen and composed (its question can be read)."""
    return isinstance(app.screen, ConfirmScreen) and bool(app.screen.query("#confirm-question"))


def stored(emu) -> list:
    """The MISSION items the emulated vehicle holds (its own thread owns them)."""
    return list(emu.call(emu.emulator.missions.items))


async def connect(pilot, app) -> None:
    await pilot.press("c")
    await wait_until(pilot, lambda: app.session.connected and app.session.status.position is not None,
                     what=lambda: f"connected with a position (errors {errors(app)})")


async def refused(pilot, app, key: str, reason: str, stage: str) -> str:
    """Press ``key``; the gate's refusal comes as an error and a dialog that names it."""
    scr = app.screen
    n = len(scr.refusals)
    await pilot.press(key)
    await wait_until(pilot, lambda: dialog_up(app),
                     what=lambda: f"a refusal dialog after {key!r} (errors {errors(app)})")
    assert len(scr.refusals) == n + 1, "the dialog comes with the gate's refusal"
    line = scr.refusals[-1].refusal()
    assert line.startswith(f"refused to {stage}: ") and reason in line, (reason, line)
    assert line in question(app) and app.screen.danger  # the dialog names the reason
    return line


@pytest.fixture
def emulator_for():
    """An emulator thread for a case (the vehicle where the case puts it); stopped after."""
    from sitl.emulator import EmulatorThread

    started = []

    def make(case, **kw):
        from missions.scenarios import load_scenario

        emu = EmulatorThread(cases.emulator_config(case, **kw), ["udpin:127.0.0.1:0"],
                             scenario=load_scenario(case.scenario), rng=np.random.default_rng(0)).start()
        started.append(emu)
        return emu, f"udpout:127.0.0.1:{emu.addresses[0][1]}"

    yield make
    for emu in started:
        emu.stop()


@pytest.mark.parametrize("name", ["colliding", "band", "unflyable", "away"])
async def test_upload_refused_with_the_reason_then_forced(name, tmp_path, emulator_for):
    case = cases.CASES[name](tmp_path)
    emu, url = emulator_for(case)
    app = UavplanApp([str(case.files[0])], connect=url)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen) and scr.scenario.name == case.scenario
        await connect(pilot, app)
        line = await refused(pilot, app, "u", case.reason, "upload")
        await pilot.press("n")  # no: nothing goes to the vehicle
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), what="dialog closed")
        assert stored(emu) == [] and app.session.uploaded is None
        # the explicit override: the same reason again, then y
        assert await refused(pilot, app, "u", case.reason, "upload") == line
        await pilot.press("y")
        await wait_until(pilot, lambda: bool(scr.uploads), timeout_s=90,
                         what=lambda: f"forced upload ({errors(app)})")
        up = scr.uploads[-1]
        assert up.verdict.forced and case.reason in up.verdict.reason
        assert up.reports[-1].verified
        assert len(stored(emu)) == len(app.session.uploaded.mission.items) > 0


async def test_start_with_nothing_aboard_is_refused(tmp_path, emulator_for):
    case = cases.CASES["nothing_aboard"](tmp_path)
    emu, url = emulator_for(case)
    app = UavplanApp([str(case.files[0])], connect=url)
    async with app.run_test(size=SIZE) as pilot:
        await connect(pilot, app)
        await refused(pilot, app, "s", case.reason, "start")
        await pilot.press("n")
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), what="dialog closed")
        assert not app.session.status.armed and not emu.status().armed


async def test_start_of_a_mission_that_changed_aboard_is_refused_then_forced(tmp_path, emulator_for):
    from missions.convert import path_to_mission
    from missions.mission import renumber
    from missions.scenarios import load_scenario

    case = cases.CASES["stale"](tmp_path)
    emu, url = emulator_for(case)
    app = UavplanApp([str(case.files[0])], connect=url)
    async with app.run_test(size=SIZE) as pilot:
        await connect(pilot, app)
        scr = app.screen
        await pilot.press("u")  # A: safe, uploaded without a question
        await wait_until(pilot, lambda: bool(scr.uploads) or errors(app), timeout_s=90, what="upload of A")
        assert not errors(app), errors(app)
        # another ground station replaces the mission aboard with B (same length)
        other = path_to_mission(load_scenario(case.scenario), case.waypoints[1])
        emu.call(emu.emulator.missions._replace, 0, renumber(list(other.items)))
        await refused(pilot, app, "s", case.reason, "start")
        await pilot.press("n")
        await wait_until(pilot, lambda: not isinstance(app.screen, ConfirmScreen), what="dialog closed")
        assert not emu.status().armed
        await refused(pilot, app, "s", case.reason, "start")
        await pilot.press("y")  # the operator overrides: the vehicle flies what it holds
        await wait_until(pilot, lambda: emu.status().armed, timeout_s=90,
                         what=lambda: f"armed after the forced start ({errors(app)})")


async def test_a_safe_path_uploads_and_starts_after_one_confirmation(tmp_path, emulator_for):
    case = cases.CASES["nothing_aboard"](tmp_path)  # the safe env3 path, vehicle on its launch point
    emu, url = emulator_for(case, speedup=1.0)  # real time: still armed while Ctrl+Q and Esc are tried
    app = UavplanApp([str(case.files[0])], connect=url)
    async with app.run_test(size=SIZE) as pilot:
        await connect(pilot, app)
        scr = app.screen
        await pilot.press("u")
        await wait_until(pilot, lambda: bool(scr.uploads) or errors(app), timeout_s=90, what="upload")
        assert not errors(app) and not isinstance(app.screen, ConfirmScreen)
        assert scr.uploads[-1].verdict.ok and scr.uploads[-1].reports[-1].verified
        n = len(app.session.uploaded.mission.items)
        fence = app.session.uploaded.mission.fence
        assert fence and len(emu.call(emu.emulator.missions.items, 1)) == len(fence)  # the fence went too
        await pilot.press("s")
        await wait_until(pilot, lambda: dialog_up(app), what="arm confirmation")
        assert not app.screen.danger and f"({n} items)" in question(app)
        assert not emu.status().armed, "nothing is armed before the operator says yes"
        await pilot.press("y")
        await wait_until(pilot, lambda: emu.status().armed, what=lambda: f"armed ({errors(app)})")
        # the app knows from the next heartbeat (1 Hz): only then is Ctrl+Q's question the armed one
        await wait_until(pilot, lambda: app.session.armed, what="the app sees the vehicle armed")
        # Ctrl+Q while armed asks first; n keeps the app running
        await pilot.press("ctrl+q")
        await wait_until(pilot, lambda: dialog_up(app), what="quit confirmation")
        assert "armed" in question(app) and "failsafe" in question(app)
        await pilot.press("n")
        await pilot.pause()
        assert app.is_running
        # Esc on the scenario screen while armed asks too; n stays
        scr = app.screen
        await pilot.press("escape")
        await wait_until(pilot, lambda: dialog_up(app), what="leave confirmation")
        assert "armed" in question(app) and "Leave this screen" in question(app)
        await pilot.press("n")
        await wait_until(pilot, lambda: app.screen is scr, what="back on the scenario screen")


async def test_path_of_another_scenario_is_refused_naming_both(tmp_path):
    case = cases.CASES["other_scenario"](tmp_path)
    app = UavplanApp(["env3"])
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert app.open_ref(str(case.files[0])) is False
        await pilot.pause()
        assert any(case.reason in e for e in errors(app)), errors(app)
        assert app.screen is scr and not scr.results


async def test_a_replaced_path_loses_its_verdict(tmp_path, emulator_for):
    """Verify A (executable); a new path under the same label drops that verdict and the
    upload checks the new one: the colliding B is refused although A was executable."""
    from groundstation.pipeline import opening

    safe = cases.CASES["nothing_aboard"](tmp_path)
    bad = cases.CASES["colliding"](tmp_path)
    emu, url = emulator_for(safe)
    app = UavplanApp(["env3"], connect=url)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        sc = scr.scenario
        scr.add_result(opening.path_status(sc, safe.waypoints[0], "mine"), label="mine")
        scr.query_one("#controllers").value = "elqr"
        await pilot.press("v")
        await wait_until(pilot, lambda: scr.report is not None, what="verify")
        assert scr.report.executable and scr.report_of == "mine"
        scr.add_result(opening.path_status(sc, bad.waypoints[0], "mine"), label="mine")  # replaced
        assert scr.report is None and scr.report_of is None
        assert "not verified" in str(scr.query_one("#verdict").render())
        await connect(pilot, app)
        await refused(pilot, app, "u", bad.reason, "upload")
        await pilot.press("n")


async def test_opened_notice_shows_the_recomputed_status(tmp_path):
    import json

    f = tmp_path / "claims_exact.json"
    f.write_text(json.dumps({"scenario": "env3", "planner": "liar", "status": "exact",
                             "waypoints": cases.COLLIDING_ENV3}))
    app = UavplanApp([str(f)])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.pause()
        opened = [m for m in messages(app) if m.startswith("opened claims_exact.json")]
        assert opened and "failed (collision on leg 2)" in opened[0], messages(app)
        assert app.screen.results[app.screen.active].status == "failed"


@pytest.mark.parametrize("ext", ["waypoints", "plan"])
async def test_app_export_equals_cli_export_with_the_same_options(ext, tmp_path):
    """The export dialog's options are the CLI's: the same path, the same options, the
    same bytes (and an existing file is replaced only after a question)."""
    from typer.testing import CliRunner

    import groundstation.cli  # noqa: F401  (registers the commands)
    from groundstation.cli.app import app as cli

    f = cases.write_path(tmp_path, "p.json", "env3", cases.SAFE_ENV3)
    cli_out = tmp_path / f"cli.{ext}"
    extra = ["--rally"] if ext == "plan" else []
    r = CliRunner().invoke(cli, ["export", str(f), "--out", str(cli_out), "--end", "rtl", "--frame", "amsl",
                                 "--speed", "3", "--simplify", "1", *extra])
    assert r.exit_code == 0, r.output
    app_out = tmp_path / f"app.{ext}"
    app = UavplanApp([str(f)])
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("e")
        await wait_until(pilot, lambda: bool(app.screen.query("#export-file")), what="export dialog")
        d = app.screen
        d.query_one("#export-file").value = str(app_out)
        d.query_one("#export-end").value = "rtl"
        d.query_one("#export-frame").value = "amsl"
        d.query_one("#export-speed").value = "3"
        d.query_one("#export-simplify").value = "1"
        d.query_one("#export-rally").value = ext == "plan"
        d.query_one("#export-file").focus()
        await pilot.press("enter")
        await wait_until(pilot, app_out.exists, what=lambda: f"the app's export ({errors(app)})")
        assert app_out.read_bytes() == cli_out.read_bytes()
        # again to the same file: a question first; n keeps the file as it is
        before = app_out.stat().st_mtime_ns
        await pilot.press("e")
        await wait_until(pilot, lambda: bool(app.screen.query("#export-file")), what="export dialog")
        app.screen.query_one("#export-file").value = str(app_out)
        app.screen.query_one("#export-file").focus()
        await pilot.press("enter")
        await wait_until(pilot, lambda: dialog_up(app), what="replace question")
        assert "exists" in question(app) and str(app_out) in question(app)
        await pilot.press("n")
        await pilot.pause()
        assert app_out.stat().st_mtime_ns == before
