"""The experiments' own figures, as PNG bytes (the front-end writes them).

Path and convergence figures shared with ``plan`` are in :mod:`groundstation.plot3d`.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

import numpy as np

from planners.scenario import Scenario


def _figure(size: tuple[float, float], dpi: int = 100) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=dpi)  # no pyplot: nothing global to close


def _png(fig: Any) -> bytes:
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def convergence_by_method_png(series: Mapping[str, tuple[np.ndarray, np.ndarray]], *, xlabel: str,
                              ylabel: str, title: str) -> bytes:
    """One line per method, ``series[method] = (x, y)``, log-scaled y."""
    fig = _figure((6, 4))
    ax = fig.subplots()
    for m, (x, y) in series.items():
        ax.plot(x, y, label=m)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return _png(fig)


def top_view_png(sc: Scenario, paths: Mapping[str, Any], title: str) -> bytes:
    """Top view: cylinders (shaded by height), moving obstacles' tracks, the paths."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import colormaps
    from matplotlib.patches import Circle

    fig = _figure((7, 7))
    ax = fig.subplots()
    greys, tab20 = colormaps["Greys"], colormaps["tab20"]
    top = max([o.height for o in sc.obstacles] + [1.0])
    for o in sc.obstacles:
        ax.add_patch(Circle(o.center, o.radius, color=greys(0.3 + 0.6 * o.height / top), alpha=0.8))
        ax.annotate(f"{o.height:.0f}", o.center, ha="center", va="center", fontsize=6, color="white")
    if sc.moving_obstacles:
        t = np.linspace(0, 120, 400)
        track = sc.moving_positions(t)
        for k, m in enumerate(sc.moving_obstacles):
            ax.plot(track[:, k, 0], track[:, k, 1], "--", color="tab:red", linewidth=0.8)
            ax.add_patch(Circle(tuple(track[0, k, :2]), m.radius, color="tab:red", alpha=0.25))
    colors = tab20(np.arange(len(paths)) % 20) if len(paths) > 10 else [f"C{i}" for i in range(len(paths))]
    for (label, p), color in zip(paths.items(), colors, strict=True):
        p = np.asarray(p, dtype=float)
        ax.plot(p[:, 0], p[:, 1], "-", color=color, linewidth=1.4, label=label)
    ax.plot(*sc.start[:2], "k^", label="start")
    ax.plot(*sc.goal[:2], "k*", markersize=10, label="goal")
    ax.set(xlim=sc.bounds.x, ylim=sc.bounds.y, aspect="equal", xlabel="x east (m)",
           ylabel="y north (m)", title=title)
    ax.legend(fontsize=7, loc="upper left")
    return _png(fig)


__all__ = ["convergence_by_method_png", "top_view_png"]
