"""The operator's terminal app: ``uavplan run [SCENARIO|FILE] [--connect URL]``.

Screens: :class:`~groundstation.tui.screens.start.StartScreen` (bundled scenarios and
files from the command line), :class:`~groundstation.tui.screens.scenario.ScenarioScreen`
(map, side view, planning, verification, export, vehicle), a prompt and the help screen.
The vehicle link lives on this app's asyncio loop (the pipeline's
:class:`~groundstation.pipeline.vehicle.VehicleSession`); without ``--connect`` the
built-in emulator is started on the first connect. Quitting while the vehicle is armed
asks first; losing the terminal (SIGHUP: a closed tmux or ssh session) ends the app
cleanly and leaves the vehicle to its own failsafe (RTL on link loss), which
:attr:`UavplanApp.hangup` records for ``uavplan run`` to say.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from textual.app import App
from textual.binding import Binding

from groundstation.pipeline import PipelineError, opening
from groundstation.pipeline.vehicle import VehicleSession

T = TypeVar("T")


class UavplanApp(App[None]):
    """Plan, verify, export, upload, fly and watch."""

    CSS_PATH = "app.tcss"
    TITLE = "uavplan"
    #: seconds a notice stays (Textual's default is 5): long enough to read a refusal's reason
    NOTIFICATION_TIMEOUT = 10.0
    BINDINGS = [
        Binding("question_mark", "help", "Help"),
        Binding("ctrl+q", "quit_app", "Quit", priority=True),
        Binding("ctrl+c", "quit_app", "Quit (asks as Ctrl+Q)", show=False, priority=True),
    ]

    def __init__(self, refs: list[str] | tuple[str, ...] = (), *, connect: str | None = None,
                 recorder: Any = None, speedup: float = 1.0, seed: int = 0,
                 export_dir: str | None = None, open_first: bool = True) -> None:
        """``recorder``: a :class:`groundstation.rerun_log.Recorder` (``--rerun``) or None."""
        super().__init__()
        self.refs = list(refs)
        self.session = VehicleSession(url=connect, speedup=speedup, seed=seed)
        self.session.add_listener(self._on_vehicle_status)
        self.export_dir = export_dir
        self.open_first = open_first
        self.recorder = recorder
        self._link_logger: Any = None
        self._link_logger_for: str | None = None
        self.hangup = False  # the terminal went away (SIGHUP)

    def notify(self, message: str, *args: Any, **kwargs: Any) -> None:
        """Every notification with control characters escaped (names, errors and vehicle
        messages come from files and the network)."""
        from groundstation.textsafe import printable

        super().notify(printable(message, newlines=True), *args, **kwargs)

    # -- lifecycle ---------------------------------------------------------------------------
    def on_mount(self) -> None:
        from groundstation.tui.screens.start import StartScreen

        self.push_screen(StartScreen(opening.catalogue(self.refs)))
        if self.refs and self.open_first:
            self.open_ref(self.refs[0])
        self._watch_hangup()

    def _watch_hangup(self) -> None:
        """SIGHUP (the terminal closed) ends the app instead of leaving it spinning on a
        dead terminal; the vehicle keeps flying under its own failsafe."""
        import asyncio
        import signal

        try:
            asyncio.get_running_loop().add_signal_handler(signal.SIGHUP, self._on_hangup)
        except (NotImplementedError, RuntimeError, ValueError, AttributeError):  # no SIGHUP here
            pass

    def _on_hangup(self) -> None:
        self.hangup = True
        self.exit(return_code=129)

    def action_quit_app(self) -> None:
        """Quit (Ctrl+Q, Ctrl+C, q on the start screen); while the vehicle is armed, or
        while a scenario holds paths, only after a confirmation."""
        from groundstation.tui.screens.dialogs import ConfirmScreen

        if isinstance(self.screen, ConfirmScreen) and getattr(self.screen, "quitting", False):
            return  # asked already
        fleet_armed = any(getattr(s, "fleet_armed", False) for s in self.screen_stack)  # screens/fleet.py
        if self.session.armed:
            st = self.session.status
            mode = st.mode if st is not None else "?"
            question = (f"The vehicle is armed ({mode}). Quit anyway? The link closes and "
                        "the vehicle is left to its own failsafe (usually RTL on link loss).")
        elif fleet_armed:
            question = ("Vehicles of the fleet are armed. Quit anyway? The links close and each "
                        "vehicle is left to its own failsafe (usually RTL on link loss).")
        else:
            plans = sum(len(getattr(s, "results", ())) for s in self.screen_stack)
            if not plans:  # nothing to lose
                self.exit()
                return
            question = f"Quit uavplan? The {plans} path(s) on screen are lost unless exported (e)."

        def answer(yes: bool | None) -> None:
            if yes:
                self.exit()

        dialog = ConfirmScreen(question, danger=self.session.armed or fleet_armed)
        dialog.quitting = True  # type: ignore[attr-defined]
        self.push_screen(dialog, answer)

    async def on_unmount(self) -> None:
        await self.session.close()

    def record(self, method: str, *args: Any, **kw: Any) -> Any:
        """Call ``self.recorder.<method>(...)`` when recording; a recording error is a
        warning, never a crash."""
        if self.recorder is None:
            return None
        try:
            return getattr(self.recorder, method)(*args, **kw)
        except Exception as e:
            import threading

            msg = f"rerun: {method} failed: {type(e).__name__}: {e}"
            if threading.get_ident() == self._thread_id:
                self.notify(msg, severity="warning")
            else:  # called from a planning worker
                self.call_from_thread(self.notify, msg, severity="warning")
            return None

    # -- opening ------------------------------------------------------------------------------
    def current_scenario_screen(self) -> Any:
        from groundstation.tui.screens.scenario import ScenarioScreen

        return self.screen if isinstance(self.screen, ScenarioScreen) else None

    def open_ref(self, ref: str, *, against: Any = None) -> bool:
        """Open a scenario or file; on a scenario screen a path/mission file joins its map;
        a fleet plan opens the fleet screen."""
        from groundstation.pipeline.fleet import is_fleet_plan_file
        from groundstation.tui.screens.scenario import ScenarioScreen

        if is_fleet_plan_file(ref):
            return self.open_fleet(ref)
        cur = self.current_scenario_screen()
        if against is None and cur is not None and opening.file_kind(ref) in ("path", "mission", "file") \
                and not ref.endswith(".toml"):
            against = cur.scenario
        opened = self._open_or_notify(ref, lambda: opening.open_ref(ref, against=against))
        if opened is None:
            return False
        if cur is not None and opened.scenario is cur.scenario and opened.result is not None:
            label = cur.add_result(opened.result, label=opened.label, mission=opened.mission)
            if opened.checked_against == "none":
                cur.unchecked.add(label)
            self.notify(f"opened {Path(ref).name}: {opened.note}")
            return True
        while len(self.screen_stack) > 2:
            self.pop_screen()
        self.record("log_scene", opened.scenario)
        self.push_screen(ScenarioScreen(opened))
        if opened.note:
            self.notify(f"opened {Path(ref).name}: {opened.note}")
        return True

    def open_fleet(self, ref: str) -> bool:
        """A fleet plan on the fleet screen (:mod:`groundstation.tui.screens.fleet`), its
        vehicles at ``--connect`` or on the built-in fleet emulator."""
        from groundstation.pipeline.fleet import open_fleet_plan
        from groundstation.tui.screens.fleet import FleetScreen

        op = self._open_or_notify(ref, lambda: open_fleet_plan(ref))
        if op is None:
            return False
        while len(self.screen_stack) > 2:
            self.pop_screen()
        s = self.session
        self.push_screen(FleetScreen(op, url=s.requested_url, speedup=s.speedup, seed=s.seed))
        return True

    def _open_or_notify(self, ref: str, opener: Callable[[], T]) -> T | None:
        """``opener()``, or None after a "cannot open" notice: the pipeline's own line for
        bad input, the exception's type and text for anything else (never a crash on a file)."""
        try:
            return opener()
        except PipelineError as e:
            self.notify(str(e), title="cannot open", severity="error", timeout=8)
        except Exception as e:
            self.notify(f"{ref}: {type(e).__name__}: {e}", title="cannot open", severity="error", timeout=8)
        return None

    def action_open_file(self) -> None:
        from groundstation.tui.screens.dialogs import PromptScreen

        def done(name: str | None) -> None:
            if name:
                self.open_ref(name)

        self.push_screen(PromptScreen("Open a scenario (.toml or bundled name), path (.json) or mission "
                                      "(.waypoints, .plan) file:", placeholder="file name"), done)

    # -- help -----------------------------------------------------------------------------------
    def action_help(self) -> None:
        from groundstation.tui.screens.dialogs import HelpScreen

        if isinstance(self.screen, HelpScreen):
            return
        from groundstation.tui.widgets import MapWidget

        rows: list[tuple[str, str]] = []
        for node in (self.screen, *self.screen.query(MapWidget)):
            for b in getattr(node, "BINDINGS", ()):
                if isinstance(b, Binding):
                    rows.append((b.key, b.description or b.action))
                elif isinstance(b, tuple) and len(b) >= 2:
                    rows.append((b[0], b[2] if len(b) > 2 else b[1]))
        rows += [(b.key, b.description) for b in self.BINDINGS if isinstance(b, Binding)]
        self.push_screen(HelpScreen(rows))

    # -- vehicle ---------------------------------------------------------------------------------
    def _on_vehicle_status(self, status: Any) -> None:
        scr = self.current_scenario_screen()
        if scr is not None:
            scr.vehicle_changed()
        if self.recorder is not None:
            sc = self.session.scenario
            name = sc.name if sc is not None else ""
            if self._link_logger is None or self._link_logger_for != name:
                self._link_logger = self.record("link_listener", scenario=sc)
                self._link_logger_for = name
            if self._link_logger is not None:
                try:
                    self._link_logger(status)
                except Exception:  # keep flying; the recording misses a sample
                    self._link_logger = None
