"""The app's in-flight replanning switch (issue 21): ``P`` turns replanning on and off.

:class:`ReplanSwitch` runs one :class:`groundstation.replan.monitor.ReplanMonitor` beside
the flight of the mission uploaded from the app (the session's checked mission: its
scenario is what the replanner plans on), on the app's asyncio loop like every other
MAVLink exchange; the planner runs in a worker thread (the monitor's own). Each replan
is shown as a notification (its record's line) and drawn on the map with what the ground
station knows (:func:`map_overlay`, pure): the known zones' outlines, each track's
predicted path, the predicted conflict (the map's red mark) and the new route.

The screen needs one hook: :func:`install` (idempotent) binds ``P`` on it and returns the
``(key, what)`` row of :meth:`ScenarioScreen.flight_controls`.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
KEY = "P"
ROUTE_COLOUR = "bright_green"
KNOWN_COLOUR = "red"
_CIRCLE_POINTS = 24
_TRACK_AHEAD_S = 10.0  # a track's predicted path drawn this far ahead
_TRACK_POINTS = 11  # ... as this many points (one a second)


@dataclass(frozen=True)
class Overlay:
    """What the map draws for the last replan: polylines and the conflict mark."""

    paths: tuple[tuple[str, str, FloatArray], ...]  # (label, colour, (n, 3) points)
    conflict: FloatArray | None


def _circle(cx: float, cy: float, r: float, z: float) -> FloatArray:
    a = np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS + 1)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), np.full(len(a), z)])


def map_overlay(record: Any) -> Overlay:
    """The map's view of a :class:`~groundstation.replan.monitor.ReplanRecord`."""
    paths: list[tuple[str, str, FloatArray]] = []
    for kz in record.known_zones:
        z = kz.zone
        top = z.height if z.kind == "cylinder" else z.center[2]
        paths.append((f"zone {kz.ident}", KNOWN_COLOUR, _circle(z.center[0], z.center[1], z.radius, top)))
    for tr in record.known_tracks:
        # where the ground station predicts it (CTRV: an arc of its turn; a line when straight)
        ahead = np.asarray(tr.predict(tr.sim_s + np.linspace(0.0, _TRACK_AHEAD_S, _TRACK_POINTS)), dtype=float)
        paths.append((tr.callsign or f"{tr.icao:06X}", KNOWN_COLOUR, ahead))
    if record.new_route is not None and record.route_accepted:
        paths.append(("replan", ROUTE_COLOUR, np.asarray(record.new_route, dtype=float)))
    conflict = None if record.conflict_point is None else np.asarray(record.conflict_point, dtype=float)
    return Overlay(paths=tuple(paths), conflict=conflict)


class ReplanSwitch:
    """Replanning on or off for the session's flight (see the module docstring)."""

    def __init__(self, session: Any, *, on_record: Callable[[Any], None] | None = None,
                 params: Any = None, seed: int = 0) -> None:
        self.session = session
        self.on_record = on_record
        self.params = params
        self.seed = seed
        self.monitor: Any = None
        self._task: asyncio.Task[None] | None = None
        self.last: Any = None  # the last ReplanRecord

    @property
    def on(self) -> bool:
        return self._task is not None and not self._task.done()

    def toggle(self) -> str:
        """Turn replanning on (needs a connected vehicle and a mission uploaded from
        here, checked against its scenario) or off; the message to show."""
        if self.on:
            self.stop()
            return "replanning off"
        from groundstation.replan.monitor import ReplanMonitor

        s = self.session
        check = getattr(s, "uploaded", None)
        if not getattr(s, "connected", False):
            return "replanning: not connected (press c to connect)"
        if check is None or check.scenario is None:
            return "replanning: upload a path of this scenario first (u)"
        self.monitor = ReplanMonitor(s.vehicle, check.scenario, check.mission, params=self.params,
                                     rng=np.random.default_rng(self.seed), on_record=self._record)
        self._task = asyncio.ensure_future(self._run(self.monitor))
        return (f"replanning on: traffic within {self.monitor.params.horizon_s:g} s and known zones, "
                f"{self.monitor.params.margin_m:g} m margin")

    async def _run(self, monitor: Any) -> None:
        from groundstation.replan.monitor import warm_up

        await asyncio.to_thread(warm_up, monitor.static)
        await monitor.run()

    def _record(self, record: Any) -> None:
        self.last = record
        if self.on_record is not None:
            self.on_record(record)

    def stop(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()

    async def aclose(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task


def install(screen: Any) -> list[tuple[str, str]]:
    """Give ``screen`` (a ScenarioScreen) the switch once: ``P`` toggles it, each replan
    is notified and drawn on its map. Returns the flight-controls row."""
    if getattr(screen, "replan_switch", None) is None:
        def shown(record: Any) -> None:
            mon, console = screen.replan_switch.monitor, getattr(screen.session, "console", None)
            if record.route_accepted and mon is not None and console is not None:
                with contextlib.suppress(Exception):  # the Mission tab shows what the vehicle flies now
                    console.set_mission(mon.route.mission)
            screen.app.notify(record.line(), severity="information" if record.route_accepted
                              else "warning", timeout=6)
            _draw(screen, map_overlay(record))

        screen.replan_switch = ReplanSwitch(screen.session, on_record=shown)

        def action_replan() -> None:
            screen.app.notify(screen.replan_switch.toggle(), timeout=4)

        screen.action_replan = action_replan  # Textual finds actions on the instance
        with contextlib.suppress(Exception):  # a screen without bindings keeps the row only
            screen._bindings.bind(KEY, "replan", "Replanning on/off", show=False)
    return [(KEY, "replanning on/off")]


def _draw(screen: Any, overlay: Overlay) -> None:
    from groundstation.tui import formatting as fm
    from groundstation.tui.widgets.map_view import MapWidget

    base = [p for p in getattr(screen, "_map_paths", [])]
    extra = [fm.MapPath(points, label=label, colour=colour, active=False) for label, colour, points in overlay.paths]
    with contextlib.suppress(Exception):  # the map may be gone (screen closing)
        screen.query_one(MapWidget).show(paths=base + extra, violation=overlay.conflict)
