"""The fleet screen: a fleet plan's vehicles on one map, a fleet table, one vehicle commanded.

Opened for a fleet plan (``uavplan run FLEETPLAN.json [--connect URL]``, or a fleet plan
chosen on the start screen). Everything goes through the pipeline's
:class:`~groundstation.pipeline.fleet.FleetSession`: the fleet is checked when the screen
opens (separation and timing recomputed from the file, every mission checked alone, in a
worker thread); ``u`` uploads every mission through the fleet gate, ``s`` starts every
vehicle at its launch time through the gate at ``start`` (after a question); the in-flight
commands (``H`` hold, ``G`` resume, ``R`` RTL and ``L`` land, which ask first) go to the
vehicle selected in the fleet table (``j``/``k`` or the arrow keys on the table, or its
number) through :func:`groundstation.pipeline.vehicle.command`, the single vehicle's.
Without ``--connect``, ``c`` starts the built-in fleet emulator (all vehicles behind one
endpoint, each on its launch point).

Map: every vehicle's planned path, trail and position in its own colour, marked with its
number; the table's colours and numbers are the map's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Static

from groundstation.pipeline import PipelineError, Refused
from groundstation.pipeline.fleet import FleetSession, OpenedFleet
from groundstation.tui.guard import guarded, run_job
from groundstation.tui.widgets.fleet_table import FleetMap, FleetTable, fleet_mark

#: Seconds between redraws of the table and the map (2 Hz, as the single vehicle's map).
REFRESH_S = 0.5
#: Trail points kept per vehicle (at 2 Hz: ten minutes).
TRAIL_POINTS = 1200


class FleetScreen(Screen):
    """A fleet plan's vehicles: map, fleet table, commands to the selected vehicle."""

    DEFAULT_CSS = """
    #fleet-main { height: 1fr; }
    #fleet-map { width: 3fr; height: 1fr; }
    #fleet-side { width: 2fr; min-width: 40; }
    #fleet-info, #fleet-status, #fleet-keys { height: auto; padding: 0 1; }
    #fleet-info, #fleet-keys { color: $text-muted; }
    #fleet-table { height: 1fr; }
    """

    BINDINGS = [
        Binding("c", "connect", "Connect"),
        Binding("u", "upload", "Upload all"),
        Binding("s", "start", "Start all"),
        Binding("H", "hold", "Hold the selected vehicle", show=False),
        Binding("G", "resume", "Resume the selected vehicle's mission", show=False),
        Binding("R", "rtl", "RTL the selected vehicle (asks)", show=False),
        Binding("L", "land", "Land the selected vehicle (asks)", show=False),
        Binding("j", "select(1)", "Next vehicle", show=False),
        Binding("k", "select(-1)", "Previous vehicle", show=False),
        Binding("m", "focus_map", "Focus map", show=False),
        Binding("t", "focus_table", "Focus the fleet table", show=False),
        Binding("escape", "back", "Back"),
        *(Binding(str(i), f"pick({i - 1})", f"Select vehicle {i}", show=False) for i in range(1, 10)),
    ]

    def __init__(self, fleet: OpenedFleet, *, url: str | None = None, speedup: float = 1.0, seed: int = 0) -> None:
        super().__init__()
        self.opened = fleet
        self.session = FleetSession(fleet, url=url, speedup=speedup, seed=seed)
        self.trails: dict[int, list[np.ndarray]] = {v.sysid: [] for v in fleet.doc.vehicles}
        self.errors: list[str] = []
        self.launches: list[str] = []

    # -- layout ---------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        doc = self.opened.doc
        yield Header()
        with Horizontal(id="fleet-main"):
            yield FleetMap(self.opened.scenario, id="fleet-map")
            with Vertical(id="fleet-side"):
                yield Static(f"fleet of {len(doc.vehicles)} on {self.opened.scenario.name}, "
                             f"minimum separation {doc.min_separation_m:g} m", id="fleet-info")
                yield FleetTable(id="fleet-table")
                yield Static("checking the fleet ...", id="fleet-status")
                yield Static("keys: c connect  u upload all  s start all   on the selected vehicle "
                             "(1-9, j/k): H hold  G resume  R RTL  L land   Esc back", id="fleet-keys")
        yield Footer()

    def on_mount(self) -> None:
        from groundstation.textsafe import printable

        self.sub_title = printable(f"fleet {self.opened.path.name}")
        self.refresh_fleet()
        self._check_worker()
        self.set_interval(REFRESH_S, self.refresh_fleet)

    async def on_unmount(self) -> None:
        await self.session.close()

    @property
    def fleet_armed(self) -> bool:
        """Whether a vehicle of this fleet is armed (the app asks before quitting then)."""
        return self.session.armed

    def error(self, msg: str) -> None:
        self.errors.append(msg)
        self.app.notify(msg, severity="error", timeout=10)

    # -- the fleet's check (CPU: a thread) ------------------------------------------------
    @work(thread=True, exclusive=True, group="fleet-check", exit_on_error=False)
    def _check_worker(self) -> None:
        try:
            fc = self.session.run_check()
        except PipelineError as e:
            self.app.call_from_thread(self._status, f"fleet check failed: {e}")
            self.app.call_from_thread(self.error, str(e))
            return
        except Exception as e:
            self.app.call_from_thread(self.error, f"fleet check failed: {type(e).__name__}: {e}")
            return
        reasons = fc.reasons
        text = ("fleet checked: separation kept, every mission passes alone" if not reasons
                else f"fleet check: {len(reasons)} reason(s) to refuse; first: {reasons[0]}")
        self.app.call_from_thread(self._status, text)

    def _status(self, text: str) -> None:
        from groundstation.textsafe import printable

        self.query_one("#fleet-status", Static).update(printable(text))

    # -- drawing ----------------------------------------------------------------------
    def selected_index(self) -> int:
        t = self.query_one(FleetTable)
        sid = t.selected_sysid
        return self.opened.index(sid) if sid is not None else 0

    def refresh_fleet(self) -> None:
        rows = self.session.rows()
        for r in rows:
            if r.position is not None and r.armed:
                tr = self.trails[r.sysid]
                if not tr or float(np.linalg.norm(tr[-1] - r.position)) > 0.5:
                    tr.append(r.position)
                    del tr[:-TRAIL_POINTS]
        self.query_one(FleetTable).show(rows, min_separation_m=self.opened.doc.min_separation_m)
        fleet = [(r.position, np.array(self.trails[r.sysid]).reshape(-1, 3)) for r in rows]
        self.query_one(FleetMap).show_fleet([v.waypoints for v in self.opened.doc.vehicles], fleet,
                                            selected=self.selected_index())

    # -- actions ----------------------------------------------------------------------
    def _job(self, what: str, coro: Any) -> None:
        run_job(self, what, coro, group="fleet", after=self.refresh_fleet)

    def _confirm(self, question: str, then: Callable[[], None], *, danger: bool = False,
                 refused: str = "not done") -> None:
        from groundstation.tui.screens.dialogs import ConfirmScreen

        def answer(yes: bool | None) -> None:
            if yes:
                then()
            else:
                self.app.notify(refused)

        self.app.push_screen(ConfirmScreen(question, danger=danger), answer)

    @guarded
    def action_connect(self) -> None:
        async def go() -> str:
            url = await self.session.connect()
            return f"connected to {len(self.session.links)} vehicles at {url}"

        what = "connect" + ("" if self.session.requested_url else " (starting the built-in fleet emulator)")
        self.app.notify(what + " ...", timeout=2)
        self._job("connect", go())

    def _ready(self, what: str) -> bool:
        if not self.session.connected:
            self.error(f"{what}: not connected (press c to connect)")
            return False
        if self.session.check is None:
            self.error(f"{what}: the fleet is still being checked; try again in a moment")
            return False
        return True

    @guarded
    def action_upload(self) -> None:
        """Every mission to its vehicle through the fleet gate; a vehicle's own refusal may
        be overridden (``y``), the fleet's separation and timing never."""
        if not self._ready("upload"):
            return

        async def go() -> str:
            verdict = await self.session.upload_verdict()
            if verdict.ok:
                return self._uploaded(await self.session.upload())
            why = "\n".join(f"- {r}" for r in verdict.reasons)
            self.error(verdict.refusal())
            if not verdict.final:  # a vehicle's own refusal: the operator may override it
                self._confirm(f"{verdict.refusal()}\n\n{why}\n\nUpload anyway?",
                              lambda: self._job("upload", self._force_upload()), danger=True)
            return ""

        self.app.notify("uploading every mission ...", timeout=3)
        self._job("upload", go())

    async def _force_upload(self) -> str:
        return self._uploaded(await self.session.upload(force=True))

    def _uploaded(self, verdict: Any) -> str:
        n = len(self.session.links)
        forced = f" (forced despite: {verdict.reason})" if verdict.forced else ""
        self._status(f"{n} missions uploaded, verified by read-back{forced}")
        return f"uploaded {n} missions, each verified by read-back{forced}"

    @guarded
    def action_start(self) -> None:
        """Arm and start every vehicle at its launch time, after a question."""
        if not self._ready("start"):
            return
        if not self.session.uploaded:
            self.error("start: upload the fleet first (u)")
            return
        doc = self.opened.doc
        last = max(v.launch_s for v in doc.vehicles)
        scale = self.session.time_scale
        self._confirm(f"Arm and start {len(doc.vehicles)} vehicles at their launch times "
                      f"(the last {last * scale:.1f} s from now)?",
                      lambda: self._job("start", self._start()), refused="not started")

    async def _start(self, *, force: bool = False) -> str:
        """Start all; a vehicle's own refusal asks for an override (``y``), the fleet's
        separation and timing are final."""
        def launched(sysid: int, msg: str, failed: bool) -> None:
            self.launches.append(msg)
            if failed:
                self.error(msg)
            else:
                self.app.notify(msg, timeout=3)

        try:
            lines = await self.session.start(force=force, on_launch=launched)
        except Refused as e:
            if force or e.verdict.final:
                raise
            v = e.verdict
            why = "\n".join(f"- {r}" for r in v.reasons)
            self.error(v.refusal())
            self._confirm(f"{v.refusal()}\n\n{why}\n\nArm and start every vehicle anyway?",
                          lambda: self._job("start", self._start(force=True)), danger=True, refused="not started")
            return ""
        self._status("; ".join(lines))
        forced = " (forced)" if force else ""
        return f"starting {len(lines)} vehicles at their launch times{forced}"

    # -- the selected vehicle ---------------------------------------------------------------
    def action_select(self, step: int) -> None:
        t = self.query_one(FleetTable)
        if t.sysids:
            t.move_cursor(row=(t.cursor_row + step) % len(t.sysids))
            self.refresh_fleet()

    def action_pick(self, index: int) -> None:
        t = self.query_one(FleetTable)
        if 0 <= index < len(t.sysids):
            t.move_cursor(row=index)
            self.refresh_fleet()

    def _command(self, what: str, *, ask: bool = False) -> None:
        sid = self.query_one(FleetTable).selected_sysid
        if sid is None or not self.session.connected:
            self.error(f"{what}: not connected (press c to connect)")
            return
        i = self.opened.index(sid)
        name = self.opened.doc.vehicles[i].name
        if not ask:
            self._job(what, self.session.command(sid, what))
            return
        self._confirm(f"{what.upper() if what == 'rtl' else what.capitalize()} vehicle {fleet_mark(i)} "
                      f"({name}, sysid {sid}) now?", lambda: self._job(what, self.session.command(sid, what)),
                      refused=f"not done: {what}")

    @guarded
    def action_hold(self) -> None:
        self._command("hold")

    @guarded
    def action_resume(self) -> None:
        self._command("resume")

    @guarded
    def action_rtl(self) -> None:
        self._command("rtl", ask=True)

    @guarded
    def action_land(self) -> None:
        self._command("land", ask=True)

    def action_focus_map(self) -> None:
        self.query_one(FleetMap).focus()

    def action_focus_table(self) -> None:
        self.query_one(FleetTable).focus()

    def action_back(self) -> None:
        if self.session.armed:
            self._confirm("Vehicles of this fleet are armed. Leave the fleet screen? The links close and "
                          "each vehicle is left to its own failsafe (usually RTL on link loss).",
                          self._leave, danger=True, refused="staying")
            return
        self._leave()

    def _leave(self) -> None:
        self.app.pop_screen()


__all__ = ["FleetScreen"]
