"""Geofence check: the FENCE store as polygons and circles in the local frame.

Fence items follow the MAVLink mission protocol: NAV_FENCE_POLYGON_VERTEX_INCLUSION /
_EXCLUSION come in runs of ``param1`` consecutive vertices, one polygon per
run; NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION are circles of radius
``param1``. The vehicle is in breach when outside any inclusion shape or inside any
exclusion shape (horizontal only: fences are infinitely tall columns, as in PX4).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from missions.convert import geodetic_to_enu
from missions.items import Cmd, MissionItem
from planners.scenario import Home

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FenceShape:
    """A polygon ``(k, 2)`` or a circle (``points`` = its centre ``(1, 2)``, ``radius_m``)."""

    inclusion: bool
    points: FloatArray
    radius_m: float = 0.0

    @property
    def is_circle(self) -> bool:
        return self.radius_m > 0

    def contains(self, xy: FloatArray) -> bool:
        if self.is_circle:
            return float(np.hypot(*(xy - self.points[0]))) <= self.radius_m
        return point_in_polygon(xy, self.points)

    def describe(self) -> str:
        side = "outside inclusion" if self.inclusion else "inside exclusion"
        return f"{side} {'circle' if self.is_circle else 'polygon'}"


def point_in_polygon(xy: FloatArray, poly: FloatArray) -> bool:
    """Even-odd rule, vectorized over the polygon's edges."""
    x, y = float(xy[0]), float(xy[1])
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(crosses & (x < x_at)) % 2)


def fence_shapes(items: Sequence[MissionItem], datum: Home) -> list[FenceShape]:
    """Shapes of a FENCE store; incomplete polygon runs are ignored."""
    if not items:
        return []
    enu = geodetic_to_enu(datum, [it.x for it in items], [it.y for it in items],
                          [datum.alt] * len(items))[:, :2]
    shapes: list[FenceShape] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (Cmd.NAV_FENCE_CIRCLE_INCLUSION, Cmd.NAV_FENCE_CIRCLE_EXCLUSION):
            shapes.append(FenceShape(it.command == Cmd.NAV_FENCE_CIRCLE_INCLUSION, enu[i:i + 1], float(it.param1)))
            i += 1
            continue
        n = int(it.param1)
        run = items[i:i + n]
        if n >= 3 and len(run) == n and all(r.command == it.command for r in run):
            shapes.append(FenceShape(it.command == Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, enu[i:i + n]))
            i += n
        else:
            i += 1
    return shapes


def breach(shapes: Sequence[FenceShape], xy: FloatArray) -> FenceShape | None:
    """The first shape ``xy`` violates, or None."""
    for s in shapes:
        if s.contains(xy) != s.inclusion:
            return s
    return None
