"""Scenario view: map and side view, planning, results, verification, export, vehicle,
the mission aboard, waypoint editing and the alarms.

Handlers only call :mod:`groundstation.pipeline` (the same functions as the CLI) and its
:class:`~groundstation.pipeline.vehicle.VehicleSession`; planning, verification and the
pre-upload check run in thread workers that report back with messages, MAVLink runs on
the app's loop. Every upload and every start goes through the pipeline's gate; a
refusal is shown with its reason and overridden only by an explicit confirmation.

During a flight everything shown (telemetry, alarms, the mission table's marks, the
vehicle on the map and on the side view at its real altitude) comes from the session's
:class:`groundstation.console_state.ConsoleState`. Flight commands are capital letters
(H hold, G resume, J jump, R RTL, L land), apart from the planning keys; jump, RTL and
land ask first. A replanning switch (in-flight replanning) belongs in
:meth:`ScenarioScreen.flight_controls`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.screen import Screen
from textual.widgets import (
    DataTable,
    Footer,
    Header,
    Input,
    ProgressBar,
    Select,
    Sparkline,
    Static,
    TabbedContent,
    TabPane,
)

from groundstation.pipeline import PipelineError, build, opening, planning
from groundstation.pipeline.checks import (
    CONTROLLER_CHOICES,
    check_mission,
    controllers_for,
    path_reasons,
    run_verify,
)
from groundstation.tui import formatting as fm
from groundstation.tui.guard import guarded, run_job
from groundstation.tui.widgets import (
    CostTable,
    IntegerInput,
    MapWidget,
    MissionTable,
    ProfileWidget,
    VehiclePanel,
    VerifyTable,
    WaypointTable,
)

TRAIL_MAX = 5000
#: The map and the side view follow the vehicle at 2 Hz (the panel and the alarms at 5 Hz):
#: drawing them is the app's heaviest work, and the link shares its loop.
MAP_PERIOD_S = 0.5


class PlanProgress(Message):
    """A planner callback's progress, posted from the planning thread."""

    def __init__(self, run: int, progress: planning.Progress) -> None:
        super().__init__()
        self.run = run
        self.progress = progress


class ScenarioScreen(Screen):
    """One scenario with its plans and the vehicle flying one of them."""

    BINDINGS = [
        Binding("p", "plan", "Plan"),
        Binding("x", "cancel_plan", "Cancel plan", show=False),
        Binding("v", "verify", "Verify"),
        Binding("e", "export", "Export", show=False),
        Binding("o", "app.open_file", "Open file", show=False),
        Binding("n", "next_path", "Next path", show=False),
        Binding("c", "connect", "Connect"),
        Binding("u", "upload", "Upload"),
        Binding("s", "start", "Start"),
        # flight commands: capitals, away from the planning letters
        Binding("H", "hold", "Hold (pause the mission)", show=False),
        Binding("G", "resume", "Resume the mission", show=False),
        Binding("J", "jump", "Jump to the item selected in the Mission tab", show=False),
        Binding("R", "rtl", "RTL (asks)", show=False),
        Binding("L", "land", "Land (asks)", show=False),
        Binding("a", "acknowledge", "Acknowledge alarms", show=False),
        Binding("m", "focus_map", "Focus map", show=False),
        Binding("b", "trail_mode", "Trail colour: AGL / tracking error", show=False),
        Binding("right_square_bracket", "cycle('#planner', 1)", "Next planner", show=False),
        Binding("left_square_bracket", "cycle('#planner', -1)", "Previous planner", show=False),
        Binding("t", "cycle('#controllers', 1)", "Next verify controller set", show=False),
        Binding("1", "tab('results')", "Results tab", show=False),
        Binding("2", "tab('verify')", "Verify tab", show=False),
        Binding("3", "tab('vehicle')", "Vehicle tab", show=False),
        Binding("4", "tab('mission')", "Mission tab", show=False),
        Binding("5", "tab('edit')", "Edit tab (waypoints of the active path)", show=False),
        Binding("question_mark", "app.help", "Help"),
        Binding("escape", "back", "Back"),
    ]

    #: The footer's keys (short names): on the ground planning and the link, in flight the
    #: flight commands (every key works in both; the help screen lists all of them)
    FOOTER_GROUND = {"plan": "Plan", "verify": "Verify", "connect": "Connect", "upload": "Upload", "start": "Start"}
    FOOTER_FLIGHT = {"hold": "Hold", "resume": "Resume", "rtl": "RTL", "land": "Land", "plan": "Plan"}

    #: CSS classes by terminal size: 80x24 folds the side panel's extras (app.tcss)
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (120, "-wide")]
    VERTICAL_BREAKPOINTS = [(0, "-short"), (36, "-tall")]

    def __init__(self, opened: opening.Opened) -> None:
        super().__init__(id="scenario")
        self.opened = opened
        self.scenario = opened.scenario
        self.results: dict[str, Any] = {}  # label -> PlanResult, in order of arrival
        self.missions: dict[str, Any] = {}  # label -> Mission for paths read from mission files
        self.active: str | None = None
        self.report: Any = None  # VerifyReport of the active path
        self.report_of: str | None = None
        self._run = 0
        self._cancel = threading.Event()
        self.planning: str | None = None
        self.plan_started = 0.0
        self.last_progress: planning.Progress | None = None
        self.trail: list[np.ndarray] = []
        self.item_xy: np.ndarray | None = None  # (n, 3) local positions of the uploaded items (nan: none)
        self._vehicle_dirty = False
        self.checks: dict[str, Any] = {}  # label -> pipeline MissionCheck of that very path
        self.unchecked: set[str] = set()  # labels of missions of no known scenario
        self.refusals: list[Any] = []  # every Verdict the gate refused with, in order
        self.uploads: list[Any] = []  # every pipeline Uploaded (verdict, reports), in order
        self.flown: list[tuple[float, float]] = []  # (distance along the active path, real altitude)
        self.edit_reasons: tuple[str, ...] = ()  # what the pipeline said of the last edit
        self._alarms_shown: set[str] = set()
        self._alarm_keys: tuple[str, ...] = ()
        #: alarm key -> the data age (s) each time it appeared on screen
        self.alarm_ages: dict[str, list[float]] = {}
        self._transfer = False
        self._drawn_t = -1e9  # monotonic time the map and side view last took the vehicle
        self.picked: tuple[str, int] | None = None  # (path label, waypoint index) the map cursor moves
        self.estimates: dict[str, Any] = {}  # label -> EnergyEstimate of its checked mission
        self.flight_estimate: Any = None  # EnergyEstimate of the mission uploaded last
        self.flights: list[Any] = []  # console FlightRecords of the flights that ended, in order
        self._footer_armed: bool | None = None
        self._map_paths: list[fm.MapPath] = []
        self._legend_plain = ""

    # -- layout ---------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        sc = self.scenario
        names = planning.planners_for(sc)
        yield Header(show_clock=False)
        yield Static("", id="alarms")
        with Horizontal(id="main"):
            with Vertical(id="left"):
                yield MapWidget(sc, id="map")
                yield Static("", id="legend")
                yield Static(fm.symbol_legend(sc), id="map-info")
                yield ProfileWidget(sc, id="profile")
            with Vertical(id="side"):
                yield Static(fm.scenario_summary(sc), id="scenario-info")
                with Horizontal(id="plan-controls"):
                    yield Select([(n, n) for n in names], value=planning.default_planner(sc), allow_blank=False,
                                 id="planner")
                    yield IntegerInput(placeholder="pop", id="pop", what="population",
                                       tooltip="population (blank: default)")
                    yield IntegerInput(placeholder="iters", id="iters", what="iterations",
                                       tooltip="iterations or steps (blank: default)")
                    yield IntegerInput(value="1", placeholder="seed", id="seed", what="seed", tooltip="seed")
                yield Static("p plan  x cancel  v verify  e export  n next path  ? help", id="plan-status")
                yield ProgressBar(total=100, show_eta=False, id="plan-progress")
                yield Sparkline([], id="convergence")
                with TabbedContent(initial="results", id="tabs"):
                    with TabPane("Results", id="results"):
                        yield CostTable(id="costs")
                    with TabPane("Verify", id="verify"):
                        yield Select([(c.upper() if c != "all" else "PID + LQR + ELQR", c)
                                      for c in CONTROLLER_CHOICES], value="all", allow_blank=False,
                                     id="controllers")
                        yield VerifyTable(id="verify-table")
                        yield Static("not verified yet (v)", id="verdict")
                    with TabPane("Vehicle", id="vehicle"):
                        yield VehiclePanel(id="vehicle-panel")
                    with TabPane("Mission", id="mission"):
                        yield Static("no mission uploaded from here", id="mission-info")
                        yield MissionTable(id="mission-table")
                    with TabPane("Edit", id="edit"):
                        yield Static("Enter move  i insert after  Del delete; on the map (h j k l moves its "
                                     "cursor) Enter picks up and puts down, i inserts, Del deletes; each edit "
                                     "is checked at once", id="edit-status")
                        yield WaypointTable(id="waypoints")
        # compact and without the palette key (Ctrl+P still opens it): at 80 columns every key fits
        yield Footer(compact=True, show_command_palette=False)

    @property
    def active_bindings(self) -> dict[str, Any]:
        """The footer shows the keys of the phase (:data:`FOOTER_GROUND` on the ground,
        :data:`FOOTER_FLIGHT` while armed) under short names, then help, back and quit."""
        from dataclasses import replace

        from textual.binding import ActiveBinding

        shown = self.FOOTER_FLIGHT if self._armed() else self.FOOTER_GROUND
        out: dict[str, Any] = {}
        for key, ab in super().active_bindings.items():
            b = ab.binding
            if b.action in self.FOOTER_GROUND or b.action in self.FOOTER_FLIGHT:
                b = replace(b, show=b.action in shown, description=shown.get(b.action, b.description))
            out[key] = ActiveBinding(ab.node, b, ab.enabled, ab.tooltip)
        # the phase's keys first, in the order of the dictionary
        order = {a: i for i, a in enumerate(shown)}
        return dict(sorted(out.items(), key=lambda kv: order.get(kv[1].binding.action, len(order))))

    def _armed(self) -> bool:
        """Armed, as the console's state says (what the rest of the screen shows)."""
        try:
            t = self.telemetry()
        except Exception:  # no app yet (the footer asks early)
            return False
        return bool(t is not None and t.armed)

    def on_mount(self) -> None:
        self.sub_title = self.scenario.name
        if self.opened.result is not None:
            label = self.add_result(self.opened.result, label=self.opened.label or "file",
                                    mission=self.opened.mission)
            if self.opened.checked_against == "none":
                self.unchecked.add(label)
        self.query_one(MapWidget).focus()
        self.set_interval(0.2, self._refresh_vehicle)
        self.refresh_vehicle_panel()
        self.flight_controls()  # installs the replanning switch (P)

    def on_unmount(self) -> None:
        self._cancel.set()  # a running plan stops at its next callback instead of outliving the app

    # -- helpers -----------------------------------------------------------------------------
    def error(self, message: str) -> None:
        self.app.notify(message, severity="error", timeout=8)

    def _int(self, wid: str) -> int | None:
        text = self.query_one(f"#{wid}", Input).value.strip()
        if not text:
            return None
        try:
            return int(text)
        except ValueError:
            raise PipelineError(f"{wid}: {text!r} is not an integer") from None

    def active_result(self) -> Any:
        return self.results.get(self.active) if self.active else None

    def add_result(self, result: Any, *, label: str | None = None, mission: Any = None) -> str:
        """Show a path under ``label``; a path replacing another of the same label drops
        every verdict of the old one (verification, the pre-upload check)."""
        label = label or result.planner
        self.results.pop(label, None)
        self.results[label] = result
        self.checks.pop(label, None)
        self.unchecked.discard(label)
        if self.report_of == label:
            self.report, self.report_of = None, None
            self.query_one(VerifyTable).clear(columns=True)
            self.query_one("#verdict", Static).update(f"{label}: a new path, not verified yet (v)")
        if mission is not None:
            self.missions[label] = mission
        else:
            self.missions.pop(label, None)
        self.set_active(label)
        return label

    def set_active(self, label: str) -> None:
        self.active = label
        self.report = None if self.report_of != label else self.report
        self._redraw()

    def _redraw(self) -> None:
        paths = [fm.MapPath(np.asarray(r.path), label=k, colour=fm.PATH_COLOURS[i % len(fm.PATH_COLOURS)],
                            active=(k == self.active)) for i, (k, r) in enumerate(self.results.items())]
        viol = None
        if self.report is not None and self.report_of == self.active:
            first = fm.first_violation(self.report)
            viol = np.asarray(first[1].position) if first else None
        self.query_one(MapWidget).show(paths=paths, violation=viol)
        self._map_paths = paths
        self._update_legend(force=True)
        act = self.active_result()
        self.query_one(ProfileWidget).show(path=None if act is None else np.asarray(act.path), violation=viol)
        self.query_one(CostTable).show(self.results, self.active)
        self.query_one(WaypointTable).show_path(self.scenario, None if act is None else np.asarray(act.path))
        if self.picked is not None and self.picked[0] != self.active:
            self._drop_pick()
        if self.session.uploaded is None or not self.uploads:
            self.query_one("#mission-info", Static).update(self._path_estimate_text())

    def _update_legend(self, *, force: bool = False) -> None:
        """The legend line: the trail's colours (when there is a trail) and the paths."""
        text = fm.map_legend(self._map_paths, trail=self.query_one(MapWidget).trail_legend())
        if force or text.plain != self._legend_plain:  # a redraw relayouts: only on change
            self._legend_plain = text.plain
            self.query_one("#legend", Static).update(text)

    def _path_estimate_text(self) -> str:
        """The active path's flight time and energy, as its mission would fly (before upload)."""
        act = self.active_result()
        if act is None:
            return "no mission uploaded from here"
        try:
            est = self.path_estimate(np.asarray(act.path, dtype=float), self.missions.get(self.active or ""))
        except Exception as e:  # an estimate must not stop a redraw
            return f"{self.active}: no estimate ({type(e).__name__}: {e})"
        return f"{self.active}: estimated {fm.energy_text(est)}; {fm.energy_phases(est)}"

    def path_estimate(self, path: np.ndarray, mission: Any = None) -> Any:
        """The pipeline's time and energy estimate of the mission a path becomes
        (as the upload check builds it), or of a mission read from a file."""
        from groundstation.pipeline import MissionCheck
        from groundstation.pipeline.energy import mission_energy

        if mission is None:
            mission = build.build_mission(self.scenario, path, build.BuildOptions()).mission
        return mission_energy(MissionCheck(mission=mission, scenario=self.scenario))

    @guarded
    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if isinstance(event.data_table, CostTable) and event.row_key.value in self.results:
            self.set_active(str(event.row_key.value))

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.query_one(MapWidget).focus()

    # -- actions: navigation --------------------------------------------------------------
    def action_focus_map(self) -> None:
        self.query_one(MapWidget).focus()

    def action_cycle(self, selector: str, step: int) -> None:
        """Choose the next (previous) option of a Select from the keyboard."""
        sel = self.query_one(selector, Select)
        values = [v for _, v in sel._options if v is not Select.BLANK]
        if values:
            i = values.index(sel.value) if sel.value in values else -1
            sel.value = values[(i + step) % len(values)]
            self.app.notify(f"{'planner' if selector == '#planner' else 'verify with'}: {sel.value}", timeout=2)

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab

    def action_back(self) -> None:
        if isinstance(self.focused, Input):
            self.query_one(MapWidget).focus()
            return
        if self.picked is not None:
            self.app.notify(f"waypoint {self.picked[1]} stays where it was", timeout=3)
            self._drop_pick()
            return
        if len(self.app.screen_stack) <= 2:
            return
        if self.session.armed or self.results:
            from groundstation.tui.screens.dialogs import ConfirmScreen

            def answer(yes: bool | None) -> None:
                if yes:
                    self.app.pop_screen()

            what = ("The vehicle is armed. Leave this screen anyway? (the link stays up)" if self.session.armed
                    else f"Leave {self.scenario.name}? Its {len(self.results)} path(s) are discarded "
                         "(export them first with e).")
            self.app.push_screen(ConfirmScreen(what, danger=self.session.armed), answer)
            return
        self.app.pop_screen()

    @guarded
    def action_next_path(self) -> None:
        if not self.results:
            self.app.notify("no paths yet: press p to plan")
            return
        keys = list(self.results)
        i = keys.index(self.active) if self.active in keys else -1
        self.set_active(keys[(i + 1) % len(keys)])

    # -- planning --------------------------------------------------------------------------
    @guarded
    def action_plan(self) -> None:
        planner = str(self.query_one("#planner", Select).value)
        try:
            pop, iters, seed = self._int("pop"), self._int("iters"), self._int("seed")
            params = planning.build_params(planner, strict=False, pop=pop, iters=iters)
        except PipelineError as e:
            self.error(str(e))
            return
        total = planning.budget_of(planner, params)
        self._cancel.set()  # a previous run stops at its next callback
        self._cancel = threading.Event()
        self._run += 1
        self.planning = planner
        self.plan_started = time.monotonic()
        self.last_progress = None
        bar = self.query_one("#plan-progress", ProgressBar)
        bar.update(total=total or None, progress=0)
        self.query_one(Sparkline).data = []
        self.query_one("#plan-status", Static).update(f"planning {planner} (seed {seed}) ... x cancels")
        self._plan_worker(self._run, planner, params, seed, total, self._cancel)

    @work(thread=True, exclusive=True, group="plan", exit_on_error=False)
    def _plan_worker(self, run: int, planner: str, params: Any, seed: int | None, total: int,
                     cancel: threading.Event) -> None:
        progress = planning.progress_callback(total, cancel, lambda p: self.post_message(PlanProgress(run, p)))
        logger = self.app.record("plan_logger", self.scenario, planner, planner_params=params)  # type: ignore[attr-defined]
        cb = planning.chain(logger, progress)
        try:
            try:
                result = planning.run_plan(self.scenario, planner, params, rng=np.random.default_rng(seed),
                                           callback=cb)
            finally:
                if logger is not None:
                    logger.close()
        except PipelineError as e:
            self.app.call_from_thread(self._plan_failed, run, str(e))
            return
        except Exception as e:  # a planner bug must not take the app down
            self.app.call_from_thread(self._plan_failed, run, f"{planner} failed: {type(e).__name__}: {e}")
            return
        self.app.call_from_thread(self._plan_done, run, planner, seed, result, cancel.is_set())

    @guarded
    def on_plan_progress(self, msg: PlanProgress) -> None:
        if msg.run != self._run or self.planning is None:
            return  # a late report from a run that has finished or was replaced
        p = msg.progress
        self.last_progress = p
        bar = self.query_one("#plan-progress", ProgressBar)
        bar.update(total=p.total or None, progress=p.done)
        hist = [h for h in p.history if np.isfinite(h)]
        if len(hist) > 200:
            hist = hist[:: max(len(hist) // 200, 1)]
        self.query_one(Sparkline).data = hist
        label = planning.budget_unit(self.planning or "") or "call"
        self.query_one("#plan-status", Static).update(
            f"{self.planning}: " + fm.progress_text(p.done, p.total, p.best, label) + "   x cancels")

    def _plan_failed(self, run: int, message: str) -> None:
        if run == self._run:
            self.planning = None
            self.query_one("#plan-status", Static).update(f"plan failed: {message}")
        self.error(message)

    @guarded
    def _plan_done(self, run: int, planner: str, seed: int | None, result: Any, cancelled: bool) -> None:
        if run != self._run and not cancelled:
            return
        if run == self._run:
            self.planning = None
        label = f"{planner} s{seed}" if seed is not None else planner
        if cancelled:
            label += " (cancelled)"
        self.add_result(result, label=label)
        self.app.record("log_result", self.scenario, result, label)  # type: ignore[attr-defined]
        hist = [h for h in np.asarray(result.history, dtype=float).tolist() if np.isfinite(h)]
        if hist:
            self.query_one(Sparkline).data = hist[:: max(len(hist) // 200, 1)]
        bar = self.query_one("#plan-progress", ProgressBar)
        if not cancelled:  # done: full, also when a step loop arrived before its budget
            bar.update(total=bar.total or 1, progress=bar.total or 1)
        text = (f"{label}: {result.status}" + (f" ({result.reason})" if result.reason else "")
                + f", total cost {fm.fmt_num(result.cost.get('total'))}, {result.runtime_s:.2f} s")
        self.query_one("#plan-status", Static).update(text)
        self.app.notify(("cancelled: " if cancelled else "") + text,
                        severity="warning" if cancelled or result.status == "failed" else "information")
        self.action_tab("results")

    def action_cancel_plan(self) -> None:
        if self.planning is None:
            self.app.notify("no plan is running")
            return
        self._cancel.set()
        self.query_one("#plan-status", Static).update(f"cancelling {self.planning} ...")

    # -- verification ------------------------------------------------------------------------
    @guarded
    def action_verify(self) -> None:
        act = self.active_result()
        if act is None:
            self.error("nothing to verify: plan or open a path first")
            return
        controllers = str(self.query_one("#controllers", Select).value)
        self.query_one("#verdict", Static).update(f"verifying {self.active} with {controllers} ...")
        self.action_tab("verify")
        self._verify_worker(self.active, np.asarray(act.path), controllers)

    @work(thread=True, exclusive=True, group="verify", exit_on_error=False)
    def _verify_worker(self, label: str, path: np.ndarray, controllers: str) -> None:
        try:
            report = run_verify(self.scenario, path, controllers=controllers_for(controllers), seed=0,
                                source="verify")
        except PipelineError as e:
            self.app.call_from_thread(self._verify_failed, str(e))
            return
        except Exception as e:
            self.app.call_from_thread(self._verify_failed, f"verify failed: {type(e).__name__}: {e}")
            return
        self.app.call_from_thread(self._verify_done, label, report)

    def _verify_failed(self, message: str) -> None:
        self.query_one("#verdict", Static).update(message)
        self.error(message)

    @guarded
    def _verify_done(self, label: str, report: Any) -> None:
        res = self.results.get(label)
        if res is None or not np.array_equal(np.asarray(res.path), np.asarray(report.waypoints)):
            self.app.notify(f"{label}: the path changed while it was verified; verify again (v)",
                            severity="warning")
            return
        self.report, self.report_of = report, label
        path = self.results[label].path if label in self.results else None
        self.app.record("log_verify", self.scenario, report, waypoints=path)  # type: ignore[attr-defined]
        self.query_one(VerifyTable).show(report)
        verdict = fm.verify_verdict(report)
        self.query_one("#verdict", Static).update(
            f"[b]{label}[/b]: [{'green' if report.executable else 'red'}]{verdict}[/]")
        self.app.notify(f"{label}: {verdict}", severity="information" if report.executable else "warning")
        if label == self.active:
            self._redraw()

    # -- export ---------------------------------------------------------------------------------
    @guarded
    def action_export(self) -> None:
        act = self.active_result()
        if act is None:
            self.error("nothing to export: plan or open a path first")
            return
        from pathlib import Path

        from groundstation.tui.screens.dialogs import ExportScreen

        default = build.default_export_name(self.scenario, self.active or act.planner)
        base = getattr(self.app, "export_dir", None)
        default = str((Path(base) if base else Path.cwd()) / default)
        path = np.asarray(act.path)
        label = self.active or act.planner

        def chosen(req: Any) -> None:
            if req is not None:
                self._export(label, path, req)

        self.app.push_screen(ExportScreen(default), chosen)

    @guarded
    def _export(self, label: str, path: np.ndarray, req: Any, overwrite: bool = False) -> None:
        """The export the dialog asked for, through ``pipeline.build.export`` (the CLI's own);
        an existing file is replaced only after a question."""
        from groundstation.tui.screens.dialogs import ConfirmScreen

        opts = build.BuildOptions(
            mission=build.mission_options(frame=req.frame, end=req.end, speed_mps=req.speed_mps),
            simplify_m=req.simplify_m, fence=req.fence, rally=req.rally)
        target = build.output_target(req.filename)
        build.export_format(target)
        if target.exists() and not overwrite:
            def answer(yes: bool | None) -> None:
                if yes:
                    self._export(label, path, req, overwrite=True)
                else:
                    self.app.notify(f"not exported: {target} kept")

            self.app.push_screen(ConfirmScreen(f"{target} exists. Replace it?"), answer)
            return
        done = build.export(self.scenario, path, target, opts, overwrite=True, source=label)
        for w in done.built.warnings:
            self.app.notify(f"warning: {w}", severity="warning", timeout=8)
        self.app.notify(done.line())

    # -- vehicle ---------------------------------------------------------------------------------
    @property
    def session(self) -> Any:
        return self.app.session  # type: ignore[attr-defined]

    def _vehicle_job(self, what: str, coro: Any) -> None:
        run_job(self, what, coro, group="vehicle", after=self.refresh_vehicle_panel)

    @guarded
    def action_connect(self) -> None:
        self.action_tab("vehicle")

        async def go() -> str:
            url = await self.session.connect(self.scenario)
            self.trail.clear()
            return f"connected to vehicle {self.session.vehicle.system_id} at {url}"

        what = "connect" + ("" if self.session.requested_url else " (starting the built-in emulator)")
        self.app.notify(what + " ...", timeout=2)
        self._vehicle_job("connect", go())

    @guarded
    def action_upload(self) -> None:
        """Check the active path (the pipeline's check: every leg, the band, flyability),
        ask the gate, confirm an override, upload mission, fence and rally."""
        act = self.active_result()
        if act is None:
            self.error("nothing to upload: plan or open a path first")
            return
        if not self.session.connected:
            self.error("upload: not connected (press c to connect)")
            return
        label = self.active or act.planner
        path = np.asarray(act.path)
        self.action_tab("vehicle")  # drawn now, while the check runs, not during the transfer
        # an executable verdict of this very path is enough; a refusal by the controllers the
        # operator picked is not the last word (the check flies all three)
        report = self.report if self.report_of == label and self.report.executable else None
        chk = self.checks.get(label)
        if chk is not None:  # checked already (a new path under this label drops its check)
            self._checked(label, path, chk)
            return
        self.app.notify(f"checking {label} before the upload ...", timeout=3)
        self._check_worker(label, path, self.missions.get(label), report, label in self.unchecked)

    @work(thread=True, exclusive=True, group="check", exit_on_error=False)
    def _check_worker(self, label: str, path: np.ndarray, mission: Any, report: Any, unchecked: bool) -> None:
        try:
            if mission is None:  # a planned path: the mission the CLI would build (fence on)
                built = build.build_mission(self.scenario, path, build.BuildOptions(), source=label)
                mission, checked_path = built.mission, built.path
            else:  # a mission file: as it is
                checked_path = None
            chk = check_mission(mission, scenario=None if unchecked else self.scenario, path=checked_path,
                                rng=np.random.default_rng(0), report=report, source=label)
        except PipelineError as e:
            self.app.call_from_thread(self.error, str(e))
            return
        except Exception as e:
            self.app.call_from_thread(self.error, f"upload check failed: {type(e).__name__}: {e}")
            return
        self.app.call_from_thread(self._checked, label, path, chk)

    @guarded
    def _checked(self, label: str, path: np.ndarray, chk: Any) -> None:
        res = self.results.get(label)
        if res is None or not np.array_equal(np.asarray(res.path), path):
            self.app.notify(f"{label} changed while it was checked; press u again", severity="warning")
            return
        self.checks[label] = chk
        for note in chk.notes:
            self.app.notify(f"{label}: {note}", severity="warning", timeout=8)
        from groundstation.pipeline.energy import mission_energy

        est = self.estimates[label] = mission_energy(chk)
        self.app.notify(f"{label}: estimated {fm.energy_text(est)}" + (f"; {fm.energy_phases(est)}" if est.phases else ""),
                        timeout=8)

        async def go() -> str:
            verdict = await self.session.upload_verdict(chk)
            if verdict.ok:
                return await self._upload(label, chk, force=False)
            self._ask_override(verdict, f"Upload {label} anyway?",
                               lambda: self._vehicle_job("upload", self._upload(label, chk, force=True)))
            return ""

        self._vehicle_job("upload", go())

    def _ask_override(self, verdict: Any, question: str, then: Callable[[], None]) -> None:
        """The gate refused: a confirmation dialog naming the reason; ``y`` overrides."""
        from groundstation.tui.screens.dialogs import ConfirmScreen

        why = "\n".join(f"- {r}" for r in verdict.reasons)
        self.refusals.append(verdict)
        self.error(verdict.refusal())

        def answer(yes: bool | None) -> None:
            if yes:
                then()
            else:
                self.app.notify(f"not done: {verdict.reason}")

        self.app.push_screen(ConfirmScreen(f"{verdict.refusal()}\n\n{why}\n\n{question}", danger=True), answer)

    async def _upload(self, label: str, chk: Any, *, force: bool) -> str:
        panel = self.query_one(VehiclePanel)

        def progress(phase: str, done: int, total: int) -> None:
            panel.upload_progress(done, total)

        self._transfer = True  # no map redraws meanwhile: the transfer shares this loop
        try:
            up = await self.session.upload(chk, force=force, progress=progress)
        finally:
            self._transfer = False
        self.uploads.append(up)
        self.flight_estimate = self.estimates.get(label)
        mission = chk.mission
        self.app.record("log_mission", mission, scenario=self.scenario)  # type: ignore[attr-defined]
        self.item_xy = self._items_local(mission)
        self.trail.clear()
        self.flown.clear()
        self.query_one(MissionTable).show_mission(mission.items, cruise_mps=mission.cruise_speed_mps)
        est = (fm.energy_text(self.flight_estimate) if self.flight_estimate is not None
               else f"flight {fm.fmt_num(chk.estimate_s / 60, 3)} min")
        self.query_one("#mission-info", Static).update(
            f"{label}: {len(mission.items)} items aboard; estimated {est}.  J jumps to the selected item (asks)")
        rep = up.reports[-1] if up.reports else None
        extra = "".join(f", {r.count} {'fence' if r.mission_type == 1 else 'rally'} items"
                        for r in up.reports[:-1])
        forced = f" (forced despite: {up.verdict.reason})" if up.verdict.forced else ""
        if rep is None:
            return f"uploaded nothing of {label}"
        return (f"uploaded {rep.count} mission items of {label}{extra}"
                + (", verified by read-back" if rep.verified else "")
                + f" in {rep.upload_s + rep.verify_s:.2f} s{forced}")

    def _items_local(self, mission: Any) -> np.ndarray:
        from missions.convert import geodetic_to_enu

        out = np.full((len(mission.items), 3), np.nan)
        for i, it in enumerate(mission.items):
            if it.x != 0 or it.y != 0:
                out[i] = geodetic_to_enu(self.scenario.home, it.x, it.y, self.scenario.home.alt).reshape(3)
        return out

    @guarded
    def action_start(self) -> None:
        """Arm and start the uploaded mission: the gate again (the mission read back from the
        vehicle must be the one checked), then a confirmation."""
        from groundstation.tui.screens.dialogs import ConfirmScreen

        if not self.session.connected:
            self.error("start: not connected (press c to connect)")
            return

        async def go() -> str:
            self._transfer = True
            try:
                verdict = await self.session.start_verdict()
            finally:
                self._transfer = False
            if not verdict.ok:
                self._ask_override(verdict, "Arm and start anyway?",
                                   lambda: self._vehicle_job("start", self._start(force=True)))
                return ""
            n = self.session.mission_total

            def answer(yes: bool | None) -> None:
                if yes:
                    self._vehicle_job("start", self._start(force=False))
                else:
                    self.app.notify("not started")

            est = (fm.energy_text(self.flight_estimate) if self.flight_estimate is not None
                   else f"{verdict.estimate_s / 60:.1f} min")
            self.app.push_screen(ConfirmScreen(f"Arm and start the mission ({n} items) now? "
                                               f"(estimated {est})"), answer)
            return ""

        self._vehicle_job("start", go())

    async def _start(self, *, force: bool) -> str:
        self._transfer = True  # the mission is read back: no map redraws meanwhile
        try:
            verdict = await self.session.start(force=force)
        finally:
            self._transfer = False
        return "mission started" + (f" (forced despite: {verdict.reason})" if verdict.forced else "")

    # -- flight commands: through the pipeline (VehicleSession.command) ---------------------
    def flight_controls(self) -> list[tuple[str, str]]:
        """(key, what) of the in-flight commands; P, the replanning switch, is installed
        here (groundstation.tui.replan_panel)."""
        from groundstation.tui.replan_panel import install

        return [("H", "hold"), ("G", "resume"), ("J", "jump"), ("R", "RTL"), ("L", "land"), *install(self)]

    def _flight_command(self, what: str, seq: int | None = None, *, ask: str = "") -> None:
        if not self.session.connected:
            self.error(f"{what}: not connected (press c to connect)")
            return
        if not ask:
            self._vehicle_job(what, self.session.command(what, seq))
            return
        from groundstation.tui.screens.dialogs import ConfirmScreen

        def answer(yes: bool | None) -> None:
            if yes:
                self._vehicle_job(what, self.session.command(what, seq))
            else:
                self.app.notify(f"not done: {what}")

        self.app.push_screen(ConfirmScreen(ask), answer)

    @guarded
    def action_hold(self) -> None:
        self._flight_command("hold")

    @guarded
    def action_resume(self) -> None:
        self._flight_command("resume")

    @guarded
    def action_rtl(self) -> None:
        self._flight_command("rtl", ask="Return to launch now? The mission stops; the vehicle climbs to its "
                                        "RTL altitude, flies home and lands.")

    @guarded
    def action_land(self) -> None:
        self._flight_command("land", ask="Land here now? The vehicle descends where it is.")

    @guarded
    def action_jump(self) -> None:
        table = self.query_one(MissionTable)
        seq = table.selected_seq
        if seq is None:
            self.error("jump: no mission aboard (upload one; pick the item in the Mission tab, 4)")
            return
        it = table.items[seq]
        name = fm.COMMAND_NAMES.get(int(it.command), str(it.command))
        ask = f"Make mission item {seq} ({name}) current? The vehicle flies there next, straight."
        t = self.telemetry()
        tgt = self.item_xy[seq] if self.item_xy is not None and seq < len(self.item_xy) else None
        if t is not None and t.local is not None and tgt is not None and np.all(np.isfinite(tgt)):
            reasons, _ = path_reasons(self.scenario, np.array([t.local, tgt]))  # the pipeline's leg check
            if reasons:
                ask += f"\n\nWARNING: the straight leg from here {reasons[0].removeprefix('leg 0 ')}."
        self._flight_command("jump", seq, ask=ask)

    def action_acknowledge(self) -> None:
        c = self.session.console
        keys = c.dismiss() if c is not None else []
        self.app.notify(f"acknowledged: {', '.join(keys)}" if keys else "no alarm to acknowledge", timeout=3)
        self.refresh_vehicle_panel()

    # -- editing the active path ------------------------------------------------------------
    @guarded
    def on_waypoint_table_edit(self, event: WaypointTable.Edit) -> None:
        act = self.active_result()
        if act is None:
            return
        path = np.asarray(act.path, dtype=float)
        i = event.index
        if event.op == "delete":
            if len(path) <= 2:
                self.error("delete: a path keeps at least 2 waypoints")
                return
            self.apply_edit(np.delete(path, i, axis=0), f"waypoint {i} deleted")
        elif event.op == "insert":
            new = (path[i] + path[i + 1]) / 2 if i + 1 < len(path) else path[i] + (path[i] - path[i - 1]) / 2
            self.apply_edit(np.insert(path, i + 1, new, axis=0), f"waypoint {i + 1} inserted")
        else:
            from groundstation.tui.screens.dialogs import PromptScreen

            def done(text: str | None) -> None:
                if text:
                    self._move(i, text)

            e, n, u = path[i]
            self.app.push_screen(PromptScreen(f"Move waypoint {i} to E N U (m, local):",
                                              value=f"{e:.1f} {n:.1f} {u:.1f}"), done)

    @guarded
    def _move(self, i: int, text: str) -> None:
        try:
            xyz = [float(v) for v in text.replace(",", " ").split()]
        except ValueError:
            xyz = []
        if len(xyz) != 3 or not np.all(np.isfinite(xyz)):
            self.error(f"move: {text!r} is not three numbers E N U")
            return
        act = self.active_result()
        path = np.array(act.path, dtype=float)
        path[i] = xyz
        self.apply_edit(path, f"waypoint {i} moved")

    def apply_edit(self, path: np.ndarray, what: str) -> str:
        """The edited path becomes the active one (label ``<label> edited``) and is checked
        at once by the pipeline (legs, band); the result is shown in the Edit tab and the
        first hit marked on the map. Returns the new label."""
        base = (self.active or "path").removesuffix(" edited")
        label = f"{base} edited"
        res = opening.path_status(self.scenario, path, label)
        self.add_result(res, label=label)
        reasons, where = path_reasons(self.scenario, path)
        self.edit_reasons = reasons
        if reasons:
            text = f"[red]{what}: {'; '.join(reasons)}[/]"
            self.query_one(MapWidget).show(violation=where)
            self.query_one(ProfileWidget).show(violation=where)
            self.app.notify(f"{label}: {reasons[0]}", severity="warning", timeout=8)
        else:
            clear = res.metrics.get("min_clearance")
            text = (f"[green]{what}: every leg clear (min clearance {fm.fmt_num(clear, 3)} m), in the band[/]"
                    "; u checks flyability and uploads")
        self.query_one("#edit-status", Static).update(text)
        return label

    # -- editing at the map's cursor -------------------------------------------------------
    def on_map_widget_cursor_moved(self, event: MapWidget.CursorMoved) -> None:
        near = ""
        act = self.active_result()
        m = self.query_one(MapWidget)
        if event.cursor and act is not None:
            i, d = self._nearest_waypoint(np.asarray(act.path, dtype=float), event.xy)
            if d <= self._reach_m():
                near = f"waypoint {i}"
        if self.picked is not None:
            near = f"moving waypoint {self.picked[1]}: Enter puts it here, Esc cancels"
        text = fm.cursor_text(self.scenario, event.xy, near=near)
        self.query_one("#map-info", Static).update(text, layout=False)  # one fixed line: no relayout
        if event.cursor:  # in the map's border: shown at 80x24 too, where the info line folds
            m.border_subtitle = fm.cursor_short(self.scenario, event.xy) + (" ◆" if self.picked else "")

    def _reach_m(self) -> float:
        """How near the cursor a waypoint must be to be the one edited: 3 columns."""
        return 3.0 * self.query_one(MapWidget).cell_m()

    @staticmethod
    def _nearest_waypoint(path: np.ndarray, xy: Any) -> tuple[int, float]:
        d = np.hypot(path[:, 0] - xy[0], path[:, 1] - xy[1])
        i = int(np.argmin(d))
        return i, float(d[i])

    def _drop_pick(self) -> None:
        self.picked = None
        self.query_one(MapWidget).show(picked=None)

    def _ground(self, x: float, y: float) -> float:
        return float(np.asarray(self.scenario.terrain_height(x, y)))

    @guarded
    def on_map_widget_edit_at(self, event: MapWidget.EditAt) -> None:
        """Move, insert or delete the active path's waypoint at the cursor; the new
        waypoint keeps the height above ground it had (inserted: the leg's, interpolated),
        and the edit is checked at once like a table edit (:meth:`apply_edit`)."""
        act = self.active_result()
        if act is None:
            self.error(f"{event.op}: no path to edit (plan or open one first)")
            return
        path = np.asarray(act.path, dtype=float)
        x, y = event.xy
        i, d = self._nearest_waypoint(path, event.xy)
        far = d > self._reach_m()
        where = f"E {x:,.0f} N {y:,.0f}"
        self.action_tab("edit")
        if event.op == "move" and self.picked is None:
            if far:
                self.error(f"move: no waypoint at the cursor (the nearest, {i}, is {d:,.0f} m away)")
                return
            self.picked = (self.active or "", i)
            self.query_one(MapWidget).show(picked=path[i])
            self.query_one("#edit-status", Static).update(
                f"waypoint {i} picked up: move the cursor (h j k l), Enter puts it down, Esc cancels")
            return
        if event.op == "move":
            _, i = self.picked  # type: ignore[misc]
            self._drop_pick()
            if i >= len(path):
                self.error("move: the path changed; pick the waypoint up again")
                return
            agl = path[i, 2] - self._ground(path[i, 0], path[i, 1])
            new = path.copy()
            new[i] = (x, y, self._ground(x, y) + agl)
            self.apply_edit(new, f"waypoint {i} moved to {where} ({agl:,.0f} m above ground)")
        elif event.op == "delete":
            if far:
                self.error(f"delete: no waypoint at the cursor (the nearest, {i}, is {d:,.0f} m away)")
                return
            if len(path) <= 2:
                self.error("delete: a path keeps at least 2 waypoints")
                return
            self.apply_edit(np.delete(path, i, axis=0), f"waypoint {i} deleted")
        else:
            from groundstation.console_state import polyline_distance

            k, t = self._nearest_leg(path, np.array([x, y]))
            a, b = path[k], path[k + 1]
            agl_a = a[2] - self._ground(a[0], a[1])
            agl_b = b[2] - self._ground(b[0], b[1])
            agl = agl_a + t * (agl_b - agl_a)
            new = np.insert(path, k + 1, (x, y, self._ground(x, y) + agl), axis=0)
            off = float(polyline_distance(np.array([[x, y, 0.0]]), path[k:k + 2] * [1, 1, 0])[0])
            self.apply_edit(new, f"waypoint {k + 1} inserted at {where} ({off:,.0f} m off leg {k})")

    @staticmethod
    def _nearest_leg(path: np.ndarray, xy: np.ndarray) -> tuple[int, float]:
        """The leg (index of its first waypoint) horizontally nearest ``xy``, and where
        along it (0..1) the nearest point is."""
        a, ab = path[:-1, :2], np.diff(path[:, :2], axis=0)
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
        d = np.linalg.norm(a + t[:, None] * ab - xy, axis=1)
        k = int(np.argmin(d))
        return k, float(t[k])

    def action_trail_mode(self) -> None:
        m = self.query_one(MapWidget)
        modes = fm.TRAIL_MODES
        m.trail_mode = modes[(modes.index(m.trail_mode) + 1) % len(modes)]
        m.refresh()
        self._update_legend()
        what = "height above ground" if m.trail_mode == "agl" else "tracking error (distance from the mission)"
        self.app.notify(f"trail coloured by {what}", timeout=3)

    def vehicle_changed(self) -> None:
        """Telemetry arrived (called on the app's loop); drawn by the next 5 Hz refresh."""
        self._vehicle_dirty = True

    @guarded
    def _refresh_vehicle(self) -> None:
        if self._transfer:
            return
        t = self.telemetry()
        if t is not None and not t.link_ok:
            self._vehicle_dirty = True  # silence is news too: the link alarm needs no message
        if self._vehicle_dirty:
            self._vehicle_dirty = False
            self.refresh_vehicle_panel()

    def telemetry(self) -> Any:
        """The console's snapshot now (None when not connected)."""
        c = self.session.console
        return c.snapshot() if c is not None and self.session.connected else None

    def refresh_vehicle_panel(self) -> None:
        s = self.session
        t = self.telemetry()
        self.query_one(VehiclePanel).show(t, url=s.url or (s.requested_url or "built-in emulator"),
                                          connected=t is not None, total=s.mission_total)
        self._show_alarms(t.alarms if t is not None else ())
        armed = bool(t is not None and t.armed)
        if armed != self._footer_armed:  # the footer shows the flight keys while armed
            self._footer_armed = armed
            self.refresh_bindings()
        if t is None:
            return
        self.query_one(MissionTable).show_progress(t.current, t.reached)
        if t.last_flight is not None and (not self.flights or self.flights[-1] is not t.last_flight):
            self._flight_ended(t.last_flight)
        now = time.monotonic()
        if t.local is None or now - self._drawn_t < MAP_PERIOD_S:
            return
        self._drawn_t = now
        local = np.asarray(t.local, dtype=float)
        if not self.trail or np.linalg.norm(self.trail[-1] - local) > 0.5:
            self.trail.append(local)
            del self.trail[:-TRAIL_MAX]
        target = None
        if self.item_xy is not None and 0 <= t.current < len(self.item_xy):
            tgt = self.item_xy[t.current]
            target = tgt if np.all(np.isfinite(tgt[:2])) else None
        c = self.session.console
        ref = c.track_reference if c is not None else None  # follows a replanned mission too
        self.query_one(MapWidget).show(vehicle=local, trail=np.array(self.trail), target=target,
                                       t_s=t.flight_time_s, trail_reference=ref)
        self._update_legend()
        act = self.active_result()
        if act is not None:
            d = fm.distance_along(np.asarray(act.path), local)
            if t.armed and (not self.flown or abs(self.flown[-1][0] - d) > 0.5
                            or abs(self.flown[-1][1] - local[2]) > 0.5):
                self.flown.append((d, float(local[2])))
                del self.flown[:-TRAIL_MAX]
            self.query_one(ProfileWidget).show(vehicle_s=d, vehicle_z=float(local[2]),
                                               flown=np.array(self.flown) if self.flown else None)

    def _flight_ended(self, flight: Any) -> None:
        """The vehicle disarmed (or its last battery report of the flight came in): what
        was flown against the estimate, in the Mission tab (and a notice, once a flight)."""
        again = bool(self.flights) and self.flights[-1].armed_s == flight.armed_s
        if again:
            self.flights[-1] = flight
        else:
            self.flights.append(flight)
        text = fm.flown_text(flight, self.flight_estimate)
        self.query_one("#mission-info", Static).update(text)
        if not again:
            crashed = bool(flight.crash)
            self.app.notify(text, title="crashed" if crashed else "landed", timeout=10,
                            severity="error" if crashed else "information")

    def _show_alarms(self, alarms: Any) -> None:
        """The alarm bar; a new alarm also rings the bell and leaves a notice."""
        bar = self.query_one("#alarms", Static)
        texts = tuple(a.text for a in alarms)
        if texts != self._alarm_keys:  # a redraw of the bar relayouts the screen: only on change
            self._alarm_keys = texts
            bar.display = bool(alarms)
            bar.update(fm.alarm_text(alarms))
        keys = {a.key for a in alarms}
        for a in alarms:
            if a.key not in self._alarms_shown:
                self.alarm_ages.setdefault(a.key, [])
                self.alarm_ages[a.key].append(self.telemetry().data_age_s if self.telemetry() else float("nan"))
                self.app.bell()
                # a warning notice: the red bar is the loud part; errors are refusals and failures
                self.app.notify(a.text, title="ALARM", severity="warning", timeout=8)
        self._alarms_shown = keys
