"""The fleet's widgets: the fleet table and the map with every vehicle in its own colour.

Formatting is pure (:func:`fleet_colour`, :func:`fleet_cells`, :func:`overlay`), so it is
tested without the app; the widgets only hold state and draw it.

* :class:`FleetTable`: one row per vehicle of the fleet plan: its colour and number (as
  on the map), sysid, name, link, mode, armed, battery, current mission item, and the
  separation to the nearest other vehicle (red below the plan's minimum);
* :class:`FleetMap`: the app's :class:`~groundstation.tui.widgets.map_view.MapWidget`
  (terrain, obstacles, pan/zoom keys) with each vehicle's planned path, its flown
  trail and its marker (its number on its colour) drawn over it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from rich.text import Text
from textual.widgets import DataTable

from groundstation.tui import formatting as fm
from groundstation.tui.widgets.map_view import MapWidget

#: One colour per vehicle, in fleet order (cycled past ten): bright, distinct on the dark
#: terrain shading, none of them the obstacles' red or the radar rings' yellow.
FLEET_COLOURS = ("bright_cyan", "bright_magenta", "bright_green", "orange1", "deep_sky_blue1",
                 "hot_pink", "chartreuse1", "medium_purple1", "gold1", "spring_green1")

FLEET_COLUMNS = ("", "Sysid", "Vehicle", "Link", "Mode", "Armed", "Batt", "Item", "Nearest")


def fleet_colour(index: int) -> str:
    return FLEET_COLOURS[index % len(FLEET_COLOURS)]


def fleet_mark(index: int) -> str:
    """The vehicle's one-character mark on the map: 1-9, then a-z, then ``*``."""
    if index < 9:
        return str(index + 1)
    return chr(ord("a") + index - 9) if index < 35 else "*"


def fleet_cells(rows: Sequence[Any], *, min_separation_m: float, selected: int | None = None) -> list[list[Text]]:
    """The table's cells of :class:`groundstation.pipeline.fleet.FleetRow` s."""
    out = []
    for i, r in enumerate(rows):
        colour = fleet_colour(i)
        mark = Text(f" {fleet_mark(i)} ", style=f"bold black on {colour}")
        if not r.connected:
            link = Text("-", style="dim")
        elif r.link_ok:
            link = Text("ok", style="green")
        else:
            link = Text("LOST", style="bold red")
        batt = "-" if not math.isfinite(r.battery_pct) else f"{r.battery_pct:.0f}%"
        item = f"{r.current}/{r.total}" if r.connected else "-"
        near = r.nearest_m
        if not math.isfinite(near):
            near_t = Text("-", style="dim")
        else:
            near_t = Text(f"{near:.1f} m", style="bold red" if near < min_separation_m else "")
        name = Text(r.name, style="bold" if r.sysid == selected else "")
        out.append([mark, Text(str(r.sysid)), name, link, Text(r.mode or "-"),
                    Text("ARMED", style="bold") if r.armed else Text("no", style="dim"),
                    Text(batt, style="red" if math.isfinite(r.battery_pct) and r.battery_pct < 25 else ""),
                    Text(item), near_t])
    return out


def overlay(text: Text, marks: dict[tuple[int, int], tuple[str, str]]) -> Text:
    """``text`` (rows joined by newlines) with the cells ``(row, col)`` replaced by
    ``(character, style)``."""
    if not marks:
        return text
    lines = text.split("\n", allow_blank=True)
    by_row: dict[int, list[tuple[int, str, str]]] = {}
    for (r, c), (ch, style) in marks.items():
        by_row.setdefault(r, []).append((c, ch, style))
    out = Text(no_wrap=True, overflow="crop")
    for r, line in enumerate(lines):
        if r:
            out.append("\n")
        cells = sorted(x for x in by_row.get(r, []) if 0 <= x[0] < len(line))
        prev = 0
        for c, ch, style in cells:
            out.append_text(line[prev:c])
            out.append(ch[:1], style=style)
            prev = c + 1
        out.append_text(line[prev:])
    return out


class FleetTable(DataTable):
    """One row per vehicle (:func:`fleet_cells`); the cursor row is the vehicle commanded."""

    def __init__(self, **kw: Any) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kw)
        self.sysids: list[int] = []
        self._cells: list[list[str]] = []

    def on_mount(self) -> None:
        self.add_columns(*FLEET_COLUMNS)

    @property
    def selected_sysid(self) -> int | None:
        if not self.sysids:
            return None
        return self.sysids[min(max(self.cursor_row, 0), len(self.sysids) - 1)]

    def show(self, rows: Sequence[Any], *, min_separation_m: float) -> None:
        cells = fleet_cells(rows, min_separation_m=min_separation_m, selected=self.selected_sysid)
        plain = [[c.plain for c in row] for row in cells]
        if plain == self._cells:
            return
        row = self.cursor_row
        self.clear()
        self.sysids = [r.sysid for r in rows]
        for c in cells:
            self.add_row(*c)
        self._cells = plain
        if self.sysids:
            self.move_cursor(row=min(max(row, 0), len(self.sysids) - 1))


class FleetMap(MapWidget):
    """The scenario map with every vehicle of the fleet in its own colour."""

    def __init__(self, scenario: Any, **kw: Any) -> None:
        super().__init__(scenario, **kw)
        #: per vehicle, in fleet order: (its position (3,) or None, its trail (m, 3))
        self.fleet: list[tuple[np.ndarray | None, np.ndarray]] = []
        self.selected = -1

    def show_fleet(self, paths: Sequence[np.ndarray], fleet: list[tuple[np.ndarray | None, np.ndarray]],
                   selected: int = -1) -> None:
        """Each vehicle's planned path, its position and trail; ``selected``: the index of
        the vehicle commanded (its path drawn on top)."""
        self.fleet, self.selected = fleet, selected
        self.show(paths=[fm.MapPath(np.asarray(p, dtype=float), label=f"vehicle {fleet_mark(i)}",
                                    colour=fleet_colour(i), active=i == selected) for i, p in enumerate(paths)])

    def fleet_marks(self, width: int, height: int) -> dict[tuple[int, int], tuple[str, str]]:
        """The cells of every trail (``∘``) and vehicle mark, in the vehicle's colour."""
        v = self.current_view()
        marks: dict[tuple[int, int], tuple[str, str]] = {}
        for i, (_, trail) in enumerate(self.fleet):
            tr = np.asarray(trail, dtype=float).reshape(-1, 3)
            if len(tr):
                col, row, ok = fm.world_to_cell(v, width, height, tr)
                for c, r in zip(col[ok], row[ok], strict=True):
                    marks[(int(r), int(c))] = ("∘", fleet_colour(i))
        for i, (pos, _) in enumerate(self.fleet):  # vehicles on top of every trail
            if pos is None:
                continue
            col, row, ok = fm.world_to_cell(v, width, height, np.asarray(pos, dtype=float))
            if bool(np.atleast_1d(ok)[0]):
                style = f"bold black on {fleet_colour(i)}"
                if i == self.selected:
                    style = f"bold reverse {fleet_colour(i)}"
                marks[(int(np.atleast_1d(row)[0]), int(np.atleast_1d(col)[0]))] = (fleet_mark(i), style)
        return marks

    def render(self) -> Text:
        base = super().render()
        w, h = self.size.width, self.size.height
        if w < 2 or h < 2 or not self.fleet:
            return base
        try:
            return overlay(base, self.fleet_marks(w, h))
        except Exception as e:  # a drawing bug must not crash the app
            return Text(f"cannot draw the fleet: {type(e).__name__}: {e}", style="red")


__all__ = ["FLEET_COLOURS", "FLEET_COLUMNS", "FleetMap", "FleetTable", "fleet_cells", "fleet_colour", "fleet_mark",
           "overlay"]
