"""Telemetry panel: link, mode, armed, altitudes (AGL, AMSL), speed, climb, heading,
battery, GPS, mission item, distances, times, position; the upload progress."""

from __future__ import annotations

from typing import Any

from rich.table import Table
from textual.app import ComposeResult
from textual.containers import VerticalScroll
from textual.widgets import ProgressBar, Static

from groundstation.tui import formatting as fm

KEYS = ("c connect  u upload  s start   H hold  G resume  J jump  R RTL  L land   a acknowledge alarms")


class VehiclePanel(VerticalScroll):
    """Shows :func:`groundstation.tui.formatting.telemetry_lines` of the console's state."""

    #: The (label, value) rows shown last, and the console snapshot they show.
    lines: list[tuple[str, str]] = []
    shown: Any = None

    def compose(self) -> ComposeResult:
        yield Static(self._table(fm.telemetry_lines(None)), id="vehicle-lines")
        yield ProgressBar(total=1, show_eta=False, id="upload-progress")
        yield Static("keys: " + KEYS, id="vehicle-keys")

    @staticmethod
    def _table(lines: list[tuple[str, str]]) -> Table:
        t = Table.grid(padding=(0, 1))
        t.add_column(style="bold", no_wrap=True)
        t.add_column()
        for label, value in lines:
            style = "bold red" if value.startswith(("LOST", "not connected")) else ""
            t.add_row(label, value, style=style)
        return t

    def show(self, telemetry: Any, *, url: str = "", connected: bool = False, total: int = 0) -> None:
        lines = fm.telemetry_lines(telemetry, url=url, connected=connected, total=total)
        if lines != self.lines:
            self.lines, self.shown = lines, telemetry
            self.query_one("#vehicle-lines", Static).update(self._table(lines))

    def upload_progress(self, done: int, total: int) -> None:
        self.query_one("#upload-progress", ProgressBar).update(total=max(total, 1), progress=done)
