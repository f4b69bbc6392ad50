"""The app's replanning switch (groundstation/tui/replan_panel.py): what the map draws for
a replan, and what the switch says when it cannot start."""

from __future__ import annotations

import dataclasses

import numpy as np

from groundstation.replan.knowledge import KnownZone, Track
from groundstation.replan.monitor import ReplanRecord
from groundstation.tui.replan_panel import KNOWN_COLOUR, ROUTE_COLOUR, ReplanSwitch, map_overlay
from planners.scenario import TimedZone


def _record(outcome: str = "replanned") -> ReplanRecord:
    zone = KnownZone(ident=2, zone=TimedZone(kind="cylinder", center=(50.0, 60.0, 0.0), radius=8.0, height=40.0),
                     sim_s=1.0, wall_s=1.0)
    track = Track(icao=0xA00001, callsign="OBST1", pos=np.array([10.0, 20.0, 15.0]), vel=np.array([2.0, 0.0, 0.0]),
                  sim_s=1.0, wall_s=1.0)
    new = np.array([[0.0, 0.0, 20.0], [30.0, 60.0, 20.0], [0.0, 120.0, 20.0]]) if outcome == "replanned" else None
    return ReplanRecord(outcome=outcome, cause="zone 2 in 4.0 s near (50, 52, 20)", reason="", how="repair",
                        reveal_wall_s=1.0, reveal_sim_s=1.0, detect_wall_s=1.1, accepted_wall_s=1.3,
                        accepted_sim_s=1.3, plan_s=0.01, gate_s=0.02, upload_s=0.1,
                        old_route=np.array([[0.0, 0.0, 20.0], [0.0, 120.0, 20.0]]), new_route=new,
                        known_zones=(zone,), known_tracks=(track,), conflict_point=(50.0, 52.0, 20.0))


def test_the_map_shows_the_known_zone_the_tracks_line_the_conflict_and_the_new_route():
    ov = map_overlay(_record())
    by = {label: (colour, pts) for label, colour, pts in ov.paths}
    colour, ring = by["zone 2"]
    assert colour == KNOWN_COLOUR and np.allclose(np.hypot(ring[:, 0] - 50.0, ring[:, 1] - 60.0), 8.0)
    colour, line = by["OBST1"]
    assert np.allclose(line[[0, -1]], [[10.0, 20.0, 15.0], [30.0, 20.0, 15.0]])  # 10 s ahead at 2 m/s
    colour, route = by["replan"]
    assert colour == ROUTE_COLOUR and np.allclose(route[1], [30.0, 60.0, 20.0])
    assert np.allclose(ov.conflict, [50.0, 52.0, 20.0])
    # a turning track is drawn on its predicted arc (CTRV), not on its tangent
    rec = _record()
    turning = dataclasses.replace(rec.known_tracks[0], turn_rate_rps=0.2)
    arc = {label: pts for label, _, pts in map_overlay(dataclasses.replace(rec, known_tracks=(turning,))).paths}["OBST1"]
    assert np.allclose(arc, turning.predict(turning.sim_s + np.linspace(0.0, 10.0, len(arc))))
    assert arc[-1, 1] > 25.0  # turned left (counter-clockwise) by 2 rad over 10 s
    held = map_overlay(_record("hold"))
    assert "replan" not in {label for label, _, _ in held.paths} and held.conflict is not None


class _Session:
    def __init__(self, connected: bool, uploaded=None) -> None:
        self.connected, self.uploaded, self.vehicle = connected, uploaded, None


def test_the_switch_says_why_it_cannot_start():
    assert "not connected" in ReplanSwitch(_Session(False)).toggle()
    sw = ReplanSwitch(_Session(True))
    assert "upload" in sw.toggle() and not sw.on


async def test_p_in_the_app_is_the_replanning_switch():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from _pilot import messages, wait_until

    from groundstation.tui.app import UavplanApp

    app = UavplanApp(["env3-popup"], speedup=10)
    async with app.run_test(size=(160, 50)) as pilot:
        scr = app.screen
        assert ("P", "replanning on/off") in scr.flight_controls()
        await pilot.press("P")
        await wait_until(pilot, lambda: any("replanning" in m for m in messages(app)), what="the switch's answer")
        assert any("replanning: not connected" in m for m in messages(app)), messages(app)
        assert not scr.replan_switch.on
