"""Modal screens: a one-line prompt (file names), the key-binding help, a yes/no
confirmation (arming, overrides of the gate, quitting while armed, replacing a file) and
the export dialog with the CLI's options."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Checkbox, DataTable, Input, Label, Select, Static

from groundstation.tui.formatting import help_rows


class PromptScreen(ModalScreen[str | None]):
    """Ask for one line of text (Enter accepts, Esc cancels)."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, question: str, value: str = "", *, placeholder: str = "") -> None:
        super().__init__(classes="dialog")
        self.question, self.value, self.placeholder = question, value, placeholder

    def compose(self) -> ComposeResult:
        with Vertical(id="prompt-box"):
            yield Label(self.question, id="prompt-question")
            yield Input(value=self.value, placeholder=self.placeholder, id="prompt-input")
            yield Static("Enter: OK   Esc: cancel", classes="hint")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.dismiss(event.value.strip() or None)

    def action_cancel(self) -> None:
        self.dismiss(None)


class HelpScreen(ModalScreen[None]):
    """Every key binding of the screen underneath and of the app."""

    BINDINGS = [Binding("escape,q,question_mark", "close", "Close")]

    def __init__(self, bindings: list[tuple[str, str]]) -> None:
        super().__init__(classes="dialog")
        self.rows = help_rows(bindings)

    def compose(self) -> ComposeResult:
        with Vertical(id="help-box"):
            yield Label("Keys (Esc closes; letters act when no text field has focus — Esc or Enter leaves one)",
                        id="help-title")
            yield DataTable(id="help-table", cursor_type="none", zebra_stripes=True)

    def on_mount(self) -> None:
        t = self.query_one(DataTable)
        t.add_columns("Key", "Action")
        for k, d in self.rows:
            t.add_row(k, d)

    def action_close(self) -> None:
        self.dismiss(None)


class ConfirmScreen(ModalScreen[bool]):
    """A yes/no question (y or Enter: yes; n or Esc: no). ``danger`` marks an override of a
    refusal: then only ``y`` says yes, so a reflexive Enter does not override the gate."""

    BINDINGS = [Binding("y", "answer(True)", "Yes"), Binding("n,escape", "answer(False)", "No"),
                Binding("enter", "enter", "Yes", show=False)]

    def __init__(self, question: str, *, danger: bool = False) -> None:
        super().__init__(classes="dialog")
        self.question, self.danger = question, danger

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box"):
            yield Label(self.question, id="confirm-question")
            yield Static("y: yes   n/Esc: no" if self.danger else "y/Enter: yes   n/Esc: no", classes="hint")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)

    def action_enter(self) -> None:
        if not self.danger:
            self.dismiss(True)


@dataclass(frozen=True, kw_only=True)
class ExportRequest:
    """What the export dialog asks for: the file and the same options as ``uavplan export``."""

    filename: str
    end: str = "land"
    frame: str = "relative"
    speed_mps: float | None = None
    simplify_m: float | None = None
    fence: bool | None = None  # None: on for .plan / .kml (as the CLI)
    rally: bool = False


class ExportScreen(ModalScreen["ExportRequest | None"]):
    """The export dialog: file name (shown as an absolute path) and the CLI's options."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, filename: str) -> None:
        super().__init__(classes="dialog")
        self.filename = filename

    def compose(self) -> ComposeResult:
        with Vertical(id="export-box"):
            yield Label("Export the active path (.waypoints, .plan or .kml):", id="export-question")
            yield Input(value=self.filename, id="export-file")
            yield Static("", id="export-abs", classes="hint")
            with Horizontal(classes="export-row"):
                yield Select([("end: land", "land"), ("end: RTL", "rtl")], value="land", allow_blank=False,
                             id="export-end")
                yield Select([("frame: relative", "relative"), ("frame: AMSL", "amsl"),
                              ("frame: terrain", "terrain")], value="relative", allow_blank=False,
                             id="export-frame")
                yield Select([("fence: default", "default"), ("fence: on", "on"), ("fence: off", "off")],
                             value="default", allow_blank=False, id="export-fence")
            with Horizontal(classes="export-row"):
                yield Input(placeholder="speed m/s (blank: cruise)", id="export-speed")
                yield Input(placeholder="simplify TOL m (blank: none)", id="export-simplify")
                yield Checkbox("rally points", id="export-rally")
            yield Static("Enter in the file field: export   Esc: cancel", classes="hint")

    def on_mount(self) -> None:
        self._show_abs(self.filename)
        self.query_one("#export-file", Input).focus()

    def _show_abs(self, name: str) -> None:
        p = Path(name).expanduser()
        self.query_one("#export-abs", Static).update(f"-> {p if p.is_absolute() else Path.cwd() / p}")

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "export-file":
            self._show_abs(event.value)

    def _number(self, wid: str) -> float | None:
        text = self.query_one(f"#{wid}", Input).value.strip()
        if not text:
            return None
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"{wid.removeprefix('export-')}: {text!r} is not a number") from None

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        name = self.query_one("#export-file", Input).value.strip()
        if not name:
            self.dismiss(None)
            return
        try:
            speed, simplify = self._number("export-speed"), self._number("export-simplify")
        except ValueError as e:
            self.app.notify(str(e), severity="error")
            return
        fence = {"default": None, "on": True, "off": False}[str(self.query_one("#export-fence", Select).value)]
        self.dismiss(ExportRequest(filename=name, end=str(self.query_one("#export-end", Select).value),
                                   frame=str(self.query_one("#export-frame", Select).value),
                                   speed_mps=speed, simplify_m=simplify, fence=fence,
                                   rally=self.query_one("#export-rally", Checkbox).value))

    def action_cancel(self) -> None:
        self.dismiss(None)
