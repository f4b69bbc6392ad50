"""Side-view widget: :func:`groundstation.tui.formatting.render_profile` of the active path."""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.text import Text
from textual.widget import Widget

from groundstation.tui import formatting as fm
from planners.scenario import Scenario


class ProfileWidget(Widget):
    """Altitude along the active path over the ground and the obstacles under it, with the
    vehicle at its real altitude and the altitudes it flew."""

    def __init__(self, scenario: Scenario, **kw: Any) -> None:
        super().__init__(**kw)
        self.scenario = scenario
        self.path: np.ndarray | None = None
        self.violation: np.ndarray | None = None
        self.vehicle_s: float | None = None  # the vehicle's horizontal distance along the path
        self.vehicle_z: float | None = None  # its real altitude (local U, m)
        self.flown: np.ndarray | None = None  # (k, 2) distance along the path, real altitude

    def show(self, **changes: Any) -> None:
        for k, v in changes.items():
            if not hasattr(self, k):
                raise AttributeError(k)
            setattr(self, k, v)
        self.refresh()

    def render(self) -> Text:
        w, h = self.size.width, self.size.height
        if w < 8 or h < 3:
            return Text("")
        try:
            return fm.render_profile(self.scenario, self.path, w, h, violation=self.violation,
                                     vehicle_s=self.vehicle_s, vehicle_z=self.vehicle_z, flown=self.flown)
        except Exception as e:  # a drawing bug must not crash the app
            return Text(f"cannot draw: {type(e).__name__}: {e}", style="red")
