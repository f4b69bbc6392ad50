"""PNG figures of planned paths (3D over terrain, radars, cylinders), convergence curves and
tracking (reference vs flown, error over time: ``uavplan verify --plot``, the demo).

Plots watch; they don't steer: these functions take finished results and return PNG
bytes (matplotlib's Agg backend, no display); the CLI writes them atomically.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from planners.scenario import Scenario  # noqa: E402


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _sphere(ax, center: Sequence[float], radius: float, color: str) -> None:
    u, v = np.mgrid[0:2 * np.pi:24j, 0:np.pi:12j]
    ax.plot_wireframe(center[0] + radius * np.cos(u) * np.sin(v),
                      center[1] + radius * np.sin(u) * np.sin(v),
                      center[2] + radius * np.cos(v), color=color, linewidth=0.4, alpha=0.6)


def _cylinder(ax, center: Sequence[float], radius: float, height: float) -> None:
    t, z = np.mgrid[0:2 * np.pi:24j, 0:1:2j]
    ax.plot_surface(center[0] + radius * np.cos(t), center[1] + radius * np.sin(t), z * height,
                    color="tab:gray", alpha=0.5, linewidth=0)


def path_png(scenario: Scenario, paths: Mapping[str, ArrayLike], *, title: str = "",
             grid: int = 80) -> bytes:
    """3D view: terrain surface, radar spheres, cylinders, start/goal and each path.

    ``paths`` maps a label to an ``(n, 3)`` path.
    """
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    b = scenario.bounds
    if scenario.terrain is not None:
        X, Y = np.meshgrid(np.linspace(*b.x, grid), np.linspace(*b.y, grid))
        Z = scenario.terrain_height(X, Y)
        Z = np.where(np.isfinite(Z), Z, np.nan)
        ax.plot_surface(X, Y, Z, cmap="terrain", alpha=0.55, linewidth=0, antialiased=False)
    for r in scenario.radars:
        _sphere(ax, r.center, r.radius, "tab:red")
    for c in scenario.obstacles:
        _cylinder(ax, c.center, c.radius, c.height)
    for i, (label, p) in enumerate(paths.items()):
        p = np.asarray(p, dtype=float)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-o", markersize=2.5, linewidth=1.6,
                color=f"C{i % 10}", label=label, zorder=10)
    s, g = scenario.start, scenario.goal
    ax.scatter(*s, color="black", marker="^", s=40, label="start", zorder=11)
    ax.scatter(*g, color="black", marker="*", s=80, label="goal", zorder=11)
    ax.set(xlim=b.x, ylim=b.y, zlim=b.z, xlabel="x east (m)", ylabel="y north (m)", zlabel="z (m)")
    ax.set_title(title or scenario.name)
    ax.legend(loc="upper left", fontsize=8)
    ax.view_init(elev=35, azim=-120)
    return _png(fig)


def convergence_png(curves: Mapping[str, ArrayLike], *, title: str = "",
                    ylabel: str = "best fitness (median over runs)") -> bytes:
    """Convergence curves: label -> best-so-far fitness per iteration (log scale)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (label, y) in enumerate(curves.items()):
        y = np.asarray(y, dtype=float)
        it = np.arange(1, y.size + 1)
        finite = np.isfinite(y)
        ax.plot(it[finite], y[finite], color=f"C{i % 10}", label=label, linewidth=1.4)
    ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel=ylabel, title=title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


# ----------------------------------------------------------------------------- tracking
def report_png(scenario: Scenario, report: Any, title: str = "") -> bytes:
    """PNG: top view and altitude of reference vs flown, and the error over time."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2), dpi=110)
    ax_xy, ax_z, ax_e = fig.subplots(1, 3)
    ref = report.reference
    for o in scenario.obstacles:
        ax_xy.add_patch(matplotlib.patches.Circle(o.center, o.radius, color="0.6", alpha=0.6))
    for r in scenario.radars:
        ax_xy.add_patch(matplotlib.patches.Circle(r.center[:2], r.radius, color="tab:red", alpha=0.15))
    ax_xy.plot(ref.pos[:, 0], ref.pos[:, 1], "k--", lw=1.2, label="reference")
    ax_xy.plot(ref.waypoints[:, 0], ref.waypoints[:, 1], "k.", ms=4)
    ax_z.plot(ref.t, ref.pos[:, 2], "k--", lw=1.2, label="reference")
    if scenario.terrain is not None:
        ax_z.plot(ref.t, scenario.terrain_height(ref.pos[:, 0], ref.pos[:, 1]), color="tab:brown",
                  lw=1, label="ground under reference")
    for v in report.results:
        f = v.flight
        lab = f"{v.controller.upper()} ({'ok' if v.executable else v.violation.limit})"
        ax_xy.plot(f.pos[:, 0], f.pos[:, 1], lw=1, label=lab)
        ax_z.plot(f.t, f.pos[:, 2], lw=1, label=lab)
        ax_e.plot(f.t, f.error, lw=1, label=lab)
        if v.violation is not None:
            ax_xy.plot(*v.violation.position[:2], "x", color="tab:red", ms=8)
            ax_e.axvline(v.violation.time_s, color="tab:red", lw=0.6, ls=":")
    ax_e.axhline(report.thresholds.max_error_m, color="0.3", lw=0.8, ls="--", label="error limit")
    ax_xy.set(xlabel="x east (m)", ylabel="y north (m)", title="top view", aspect="equal")
    ax_z.set(xlabel="t (s)", ylabel="z (m)", title="altitude")
    ax_e.set(xlabel="t (s)", ylabel="||p - p_ref|| (m)", title="tracking error", yscale="log")
    ax_xy.legend(fontsize=7)
    ax_e.legend(fontsize=7)
    verdict = "executable" if report.executable else "not executable"
    fig.suptitle(title or f"{scenario.name}: {verdict}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
