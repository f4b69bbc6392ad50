"""A 100 m box with a straight line through it: the small scenarios the cost, metric and
geometry tests build their cases on (each test adds the obstacles it needs)."""

from __future__ import annotations

import numpy as np

from planners.scenario import Bounds, Home, Scenario

HOME = Home(lat=47.0, lon=8.0, alt=400.0)
LINE = np.array([[0, 0, 10], [50, 0, 10], [100, 0, 10]], dtype=float)


def scen(**kw) -> Scenario:
    """An empty 100 x 100 x 50 m obstacle scenario from (0, 0, 10) to (100, 0, 10)."""
    base = dict(name="t", kind="obstacles", bounds=Bounds(x=(0, 100), y=(0, 100), z=(0, 50)),
                start=(0, 0, 10), goal=(100, 0, 10), home=HOME)
    base.update(kw)
    return Scenario(**base)
