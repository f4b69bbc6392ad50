"""The app's replanning switch in a real flight (issue 21): env3-popup flown through the app
on its built-in emulator, driven by Textual's Pilot: P turns replanning on, the pop-up
cylinder appears on the route, the ground station replans round it, the emulator counts no
collision and no violation, and the vehicle lands at the goal. ``slow``: a whole flight
(the emulator at 4x, about 30 s on two busy cores).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # --import-mode=importlib: shared helpers
from _pilot import errors, messages, wait_until  # noqa: E402

from groundstation.tui.app import UavplanApp
from groundstation.tui.replan_panel import ROUTE_COLOUR
from groundstation.tui.screens.dialogs import ConfirmScreen
from groundstation.tui.screens.scenario import ScenarioScreen
from groundstation.tui.widgets import MapWidget

SIZE = (160, 48)


def _dialog(app) -> str:
    if isinstance(app.screen, ConfirmScreen) and app.screen.query("#confirm-question"):
        return str(app.screen.query_one("#confirm-question").render())
    return ""


@pytest.mark.slow
async def test_the_apps_replanning_switch_flies_round_the_pop_up_cylinder_without_collision():
    app = UavplanApp(["env3-popup"], speedup=4)
    async with app.run_test(size=SIZE) as pilot:
        scr = app.screen
        assert isinstance(scr, ScenarioScreen)
        await pilot.press("p")
        await wait_until(pilot, lambda: scr.results and scr.planning is None, timeout_s=120, what="plan")
        await pilot.press("c")
        await wait_until(pilot, lambda: app.session.connected, what="connect")
        await pilot.press("u")
        await wait_until(pilot, lambda: bool(scr.uploads) or _dialog(app), timeout_s=90,
                         what=lambda: f"upload (errors {errors(app)})")
        assert scr.uploads and not _dialog(app), f"the gate refused the planned path: {_dialog(app)}"
        await pilot.press("P")
        await wait_until(pilot, lambda: scr.replan_switch.on, what=lambda: f"replanning on ({messages(app)[-3:]})")
        assert any("replanning on" in m for m in messages(app))
        await pilot.press("s")
        await wait_until(pilot, lambda: "Arm and start" in _dialog(app), what="arm question")
        await pilot.press("y")
        await wait_until(pilot, lambda: app.session.armed, what=lambda: f"armed ({errors(app)})")

        def replanned() -> bool:
            last = scr.replan_switch.last
            return last is not None and last.outcome in ("replanned", "resumed")

        await wait_until(pilot, replanned, timeout_s=120,
                         what=lambda: f"a replan (records {scr.replan_switch.monitor.records if scr.replan_switch.monitor else None}, "
                                      f"{messages(app)[-3:]})")
        rec = scr.replan_switch.last
        assert rec.cause.startswith("zone 1"), rec.cause
        assert any(m.startswith("replan (zone 1") for m in messages(app)), messages(app)
        # the map draws the new route and the known zone (map_overlay, via the switch)
        drawn = scr.query_one(MapWidget)
        labels = {(p.label, p.colour) for p in drawn.paths}
        assert ("replan", ROUTE_COLOUR) in labels and any(lbl == "zone 1" for lbl, _ in labels), labels

        emu = app.session.emulator
        await wait_until(pilot, lambda: emu.status().world_s > 0 and not emu.status().armed, timeout_s=240,
                         what=lambda: f"landed ({emu.status().line()})")
        st = emu.status()
        goal = scr.scenario.goal
        e, n, _ = st.position_enu
        assert st.collisions == 0 and st.violations == 0, st
        assert math.hypot(e - goal[0], n - goal[1]) < 5.0, (st.position_enu, goal)
        await scr.replan_switch.aclose()
