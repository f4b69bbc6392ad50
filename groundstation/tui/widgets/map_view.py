"""Top-down map widget: state in, :func:`groundstation.tui.formatting.render_map` out.

Keys while focused: arrows pan, ``+``/``-`` zoom, ``0`` fits the scenario, ``f`` follows
the vehicle; the mouse wheel zooms, a click centres the map there, and the point under
the mouse is reported (:class:`MapWidget.CursorMoved`) for the lat/lon readout.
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
    ]

    class CursorMoved(Message):
        """The ground point (x, y, local m) under the mouse."""

        def __init__(self, xy: tuple[float, float]) -> None:
            super().__init__()
            self.xy = xy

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
        self.cursor: np.ndarray | None = None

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
            return fm.render_map(self.scenario, self.paths, w, h, view=self.current_view(), vehicle=self.vehicle,
                                 trail=self.trail, target=self.target, violation=self.violation, t_s=self.t_s,
                                 cursor=self.cursor)
        except Exception as e:  # a drawing bug must not crash the app
            return Text(f"cannot draw: {type(e).__name__}: {e}", style="red")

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
        x, y = self.world_at(event.x, event.y)
        self.view = fm.MapView(cx=x, cy=y, span_x=self.current_view().span_x)
        self.follow = False
        self.refresh()
