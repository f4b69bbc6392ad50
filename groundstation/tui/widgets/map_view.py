"""Top-down map widget: state in, :func:`groundstation.tui.formatting.render_map` out.

Keys while focused: arrows pan, ``+``/``-`` zoom, ``0`` fits the scenario, ``f`` follows
the vehicle; ``h`` ``j`` ``k`` ``l`` move the cursor ``✛`` a cell west, south, north, east
(the map pans to keep it in view), and at the cursor Enter picks up the active path's
nearest waypoint and puts it down, ``i`` inserts a waypoint into the nearest leg, Delete
or Backspace removes the nearest waypoint (:class:`MapWidget.EditAt`: the screen edits
the path and has the pipeline check it). The mouse wheel zooms, a click puts the cursor
there. The cursor (:class:`MapWidget.CursorMoved`) and the mouse's point feed the
lat/lon readout.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.text import Text
from textual import events
from textual.binding import Binding
from textual.message import Message
from textual.widget import Widget

from groundstation.tui import formatting as fm
from planners.scenario import Scenario


class MapWidget(Widget, can_focus=True):
    """Draws the scenario, the paths, the vehicle and the first violation."""

    BINDINGS = [
        Binding("left", "pan(-0.1, 0)", "Pan west", show=False),
        Binding("right", "pan(0.1, 0)", "Pan east", show=False),
        Binding("up", "pan(0, 0.1)", "Pan north", show=False),
        Binding("down", "pan(0, -0.1)", "Pan south", show=False),
        Binding("plus,equals_sign", "zoom(1.5)", "Zoom in", show=False),
        Binding("minus", "zoom(0.6667)", "Zoom out", show=False),
        Binding("0", "fit", "Fit map", show=False),
        Binding("f", "follow", "Follow the vehicle (toggle)", show=False),
        Binding("h", "cursor(-1, 0)", "Map cursor west", show=False),
        Binding("j", "cursor(0, 1)", "Map cursor south", show=False),
        Binding("k", "cursor(0, -1)", "Map cursor north", show=False),
        Binding("l", "cursor(1, 0)", "Map cursor east", show=False),
        Binding("enter", "edit_at('move')", "Pick up the waypoint at the map cursor / put it down there",
                show=False),
        Binding("i", "edit_at('insert')", "Insert a waypoint at the map cursor (into the nearest leg)", show=False),
        Binding("delete,backspace", "edit_at('delete')", "Delete the waypoint at the map cursor", show=False),
    ]

    class CursorMoved(Message):
        """The ground point (x, y, local m) under the mouse or the cursor; ``cursor``: the
        map's cursor moved (not only the mouse)."""

        def __init__(self, xy: tuple[float, float], *, cursor: bool = False) -> None:
            super().__init__()
            self.xy = xy
            self.cursor = cursor

    class EditAt(Message):
        """Edit the active path at the cursor: ``op`` is move, insert or delete."""

        def __init__(self, op: str, xy: tuple[float, float]) -> None:
            super().__init__()
            self.op, self.xy = op, xy

    def __init__(self, scenario: Scenario, **kw: Any) -> None:
        super().__init__(**kw)
        self.scenario = scenario
        self.paths: list[fm.MapPath] = []
        self.view: fm.MapView | None = None
        self.vehicle: np.ndarray | None = None
        self.trail: np.ndarray | None = None
        self.target: np.ndarray | None = None
        self.violation: np.ndarray | None = None
        self.t_s = 0.0
        self.follow = False
        self.cursor: np.ndarray | None = None  # (2,) local m, on a cell centre
        self.picked: np.ndarray | None = None  # the waypoint the cursor is moving
        self.trail_mode = fm.TRAIL_MODES[0]
        self.trail_reference: np.ndarray | None = None  # the mission's polyline (tracking error)

    # -- state -------------------------------------------------------------------------
    def show(self, **changes: Any) -> None:
        """Set any of paths, vehicle, trail, target, violation, t_s, scenario and redraw."""
        for k, v in changes.items():
            if not hasattr(self, k):
                raise AttributeError(k)
            setattr(self, k, v)
        if "scenario" in changes:
            self.view = None
        if self.follow and self.vehicle is not None and "vehicle" in changes:
            v = self.current_view()
            self.view = fm.MapView(cx=float(self.vehicle[0]), cy=float(self.vehicle[1]), span_x=v.span_x)
        self.refresh()

    def current_view(self) -> fm.MapView:
        w, h = max(self.size.width, 1), max(self.size.height, 1)
        return self.view or fm.fit_view(self.scenario, w, h)

    def render(self) -> Text:
        w, h = self.size.width, self.size.height
        if w < 2 or h < 2:
            return Text("")
        try:
            colours = None
            if self.trail is not None and len(self.trail) > 1:
                colours = fm.trail_colours(self.trail_values(), self.trail_mode)
            return fm.render_map(self.scenario, self.paths, w, h, view=self.current_view(), vehicle=self.vehicle,
                                 trail=self.trail, target=self.target, violation=self.violation, t_s=self.t_s,
                                 cursor=self.cursor, trail_colours=colours, picked=self.picked)
        except Exception as e:  # a drawing bug must not crash the app
            return Text(f"cannot draw: {type(e).__name__}: {e}", style="red")

    def trail_values(self) -> np.ndarray:
        """AGL or tracking error of each trail point (:attr:`trail_mode`)."""
        if self.trail is None or len(self.trail) == 0:
            return np.zeros(0)
        return fm.trail_values(self.scenario, self.trail, self.trail_mode, self.trail_reference)

    def trail_legend(self) -> Any:
        """The trail's colour legend (None without a trail)."""
        if self.trail is None or len(self.trail) < 2:
            return None
        return fm.trail_legend(self.trail_mode, self.trail_values())

    # -- the cursor ------------------------------------------------------------------------
    def cursor_cell(self) -> tuple[int, int]:
        """Column and row of the cursor (the centre cell when there is none yet)."""
        w, h = max(self.size.width, 1), max(self.size.height, 1)
        if self.cursor is None:
            return w // 2, h // 2
        col, row, _ = fm.world_to_cell(self.current_view(), w, h, self.cursor)
        return int(col), int(row)

    def action_cursor(self, dcol: int, drow: int) -> None:
        """Move the cursor a cell (placing it at the centre first); pan when it leaves the view."""
        w, h = max(self.size.width, 1), max(self.size.height, 1)
        col, row = self.cursor_cell()
        if self.cursor is not None:
            col, row = col + dcol, row + drow
        v = self.current_view()
        dx = v.span_x / w
        if not (0 <= col < w and 0 <= row < h):  # pan by what it overshot, keep it on the edge
            sx = col - min(max(col, 0), w - 1)
            sy = row - min(max(row, 0), h - 1)
            self.view = fm.MapView(cx=v.cx + sx * dx, cy=v.cy - sy * dx * fm.CELL_ASPECT, span_x=v.span_x)
            self.follow = False
            col, row = col - sx, row - sy
        self.set_cursor(self.world_at(col, row))

    def set_cursor(self, xy: tuple[float, float]) -> None:
        self.cursor = np.asarray(xy, dtype=float)
        self.refresh()
        self.post_message(self.CursorMoved((float(self.cursor[0]), float(self.cursor[1])), cursor=True))

    def action_edit_at(self, op: str) -> None:
        if self.cursor is None:
            self.app.notify("no map cursor yet: move it with h j k l or click the map", severity="warning")
            return
        self.post_message(self.EditAt(op, (float(self.cursor[0]), float(self.cursor[1]))))

    def cell_m(self) -> float:
        """Ground width (m) of one column."""
        return self.current_view().span_x / max(self.size.width, 1)

    # -- navigation ------------------------------------------------------------------------
    def action_pan(self, fx: float, fy: float) -> None:
        self.view = fm.pan(self.current_view(), fx, fy)
        self.refresh()

    def action_zoom(self, factor: float) -> None:
        v = fm.zoom(self.current_view(), factor)
        if 1.0 <= v.span_x <= 1e6:  # from a metre across to a whole region
            self.view = v
        self.refresh()

    def action_fit(self) -> None:
        self.view = None
        self.follow = False
        self.refresh()

    def action_follow(self) -> None:
        self.follow = not self.follow
        if self.follow and self.vehicle is not None:
            self.show(vehicle=self.vehicle)
        self.app.notify("map follows the vehicle" if self.follow else "map stays put", timeout=2)

    def world_at(self, x: int, y: int) -> tuple[float, float]:
        """Ground point (local m) of the cell at column ``x``, row ``y``."""
        v = self.current_view()
        xs, ys = fm.cell_centres(v, max(self.size.width, 1), max(self.size.height, 1))
        return float(xs[min(max(x, 0), len(xs) - 1)]), float(ys[min(max(y, 0), len(ys) - 1)])

    def on_mouse_move(self, event: events.MouseMove) -> None:
        self.post_message(self.CursorMoved(self.world_at(event.x, event.y)))

    def on_mouse_scroll_up(self, event: events.MouseScrollUp) -> None:
        self.action_zoom(1.25)
        event.stop()

    def on_mouse_scroll_down(self, event: events.MouseScrollDown) -> None:
        self.action_zoom(0.8)
        event.stop()

    def on_click(self, event: events.Click) -> None:
        self.set_cursor(self.world_at(event.x, event.y))
