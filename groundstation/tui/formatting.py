"""Pure rendering and formatting for the terminal app: data in, Rich ``Text`` / strings out.

Nothing here touches Textual, files or the network, so every function is tested without
the app (``tests/groundstation/test_tui_formatting.py``).

* :func:`render_map`: top-down map of a scenario (terrain shading with contours, cylinders,
  radar circles, moving obstacles, start/goal, any number of paths, the vehicle and the
  first violation) into ``width x height`` character cells.
* :func:`render_profile`: side view, altitude along a path over the terrain and obstacles.
* :func:`cost_rows`, :func:`verify_rows`, :func:`vehicle_lines`, :func:`help_rows`: tables.

A terminal cell is about twice as tall as it is wide, so one row spans twice the
ground distance of one column (:data:`CELL_ASPECT`); maps keep the world's proportions.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rich.text import Text

from groundstation.textsafe import printable
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]

#: Height of a terminal cell over its width.
CELL_ASPECT = 2.0
#: Terrain shading, low to high (background colours).
TERRAIN_COLOURS = ("#1d3b24", "#24502c", "#2f6633", "#4a7a34", "#6e8a3a", "#8d8a45", "#9c7b4f",
                   "#8f6e5a", "#a08f86", "#c8c2bc")
#: Path colours by index (first planner, second, ...).
PATH_COLOURS = ("bright_cyan", "bright_magenta", "bright_yellow", "bright_green", "orange1",
                "deep_sky_blue1", "plum1", "spring_green1")
NO_DATA_BG = "grey15"
FLAT_BG = "#101820"


# ----------------------------------------------------------------------------- views
@dataclass(frozen=True)
class MapView:
    """The ground window a map shows: centre (m) and the width (m) it spans.

    ``span_x`` is the width across the whole widget; rows follow from :data:`CELL_ASPECT`.
    """

    cx: float
    cy: float
    span_x: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.span_x) and self.span_x > 0):
            raise ValueError("span_x must be a positive finite number")


def fit_view(scenario: Scenario, width: int, height: int, margin: float = 0.02) -> MapView:
    """The view that shows the scenario's whole horizontal bounds in ``width x height`` cells."""
    (x0, x1), (y0, y1) = scenario.bounds.x, scenario.bounds.y
    w, h = max(width, 1), max(height, 1)
    bx, by = (x1 - x0) * (1 + margin), (y1 - y0) * (1 + margin)
    dx = max(bx / w, by / (h * CELL_ASPECT))
    return MapView(cx=(x0 + x1) / 2, cy=(y0 + y1) / 2, span_x=dx * w)


def zoom(view: MapView, factor: float) -> MapView:
    """Zoom in (factor > 1) or out (< 1) about the centre."""
    return replace(view, span_x=view.span_x / factor)


def pan(view: MapView, fx: float, fy: float) -> MapView:
    """Move the centre by ``fx``, ``fy`` times the visible width (east, north)."""
    return replace(view, cx=view.cx + fx * view.span_x, cy=view.cy + fy * view.span_x)


def cell_centres(view: MapView, width: int, height: int) -> tuple[FloatArray, FloatArray]:
    """Ground coordinates of the cell centres: xs (width,) west to east, ys (height,) north to south."""
    dx = view.span_x / width
    dy = dx * CELL_ASPECT
    xs = view.cx + (np.arange(width, dtype=float) - (width - 1) / 2) * dx
    ys = view.cy - (np.arange(height, dtype=float) - (height - 1) / 2) * dy
    return xs.astype(np.float64), ys.astype(np.float64)


def world_to_cell(view: MapView, width: int, height: int, pts: ArrayLike) -> tuple[NDArray[np.int_], NDArray[np.int_], NDArray[np.bool_]]:
    """Column, row of points (..., >=2) and whether they fall inside the map."""
    p = np.asarray(pts, dtype=float)
    dx = view.span_x / width
    dy = dx * CELL_ASPECT
    col = np.floor((p[..., 0] - view.cx) / dx + width / 2).astype(int)
    row = np.floor((view.cy - p[..., 1]) / dy + height / 2).astype(int)
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    return col, row, inside


# ----------------------------------------------------------------------------- canvas
class _Canvas:
    """Characters and styles of a grid of cells, painted in layers, turned into Text."""

    def __init__(self, width: int, height: int, bg: str) -> None:
        self.w, self.h = width, height
        self.ch = np.full((height, width), " ", dtype="<U1")
        self.fg = np.full((height, width), "", dtype=object)
        self.bg = np.full((height, width), bg, dtype=object)

    def paint(self, mask: NDArray[np.bool_], ch: str, fg: str) -> None:
        self.ch[mask] = ch
        self.fg[mask] = fg

    def put(self, col: Any, row: Any, ch: str, fg: str) -> None:
        col, row = np.atleast_1d(col), np.atleast_1d(row)
        ok = (col >= 0) & (col < self.w) & (row >= 0) & (row < self.h)
        self.ch[row[ok], col[ok]] = ch
        self.fg[row[ok], col[ok]] = fg

    def text(self, start: int, end: int, s: str, fg: str, row: int) -> None:
        for k, c in enumerate(s[: max(end - start, 0)]):
            if 0 <= start + k < self.w and 0 <= row < self.h:
                self.ch[row, start + k] = c
                self.fg[row, start + k] = fg

    def to_text(self) -> Text:
        out = Text(no_wrap=True, overflow="crop")
        for r in range(self.h):
            run_start = 0
            for c in range(1, self.w + 1):
                if c == self.w or self.fg[r, c] != self.fg[r, run_start] or self.bg[r, c] != self.bg[r, run_start]:
                    fg, bg = self.fg[r, run_start], self.bg[r, run_start]
                    style = f"{fg} on {bg}" if fg else f"on {bg}"
                    out.append("".join(self.ch[r, run_start:c]), style=style)
                    run_start = c
            if r < self.h - 1:
                out.append("\n")
        return out

    def lines(self) -> list[str]:
        return ["".join(row) for row in self.ch]


def _polyline_cells(view: MapView, width: int, height: int, path: FloatArray) -> tuple[NDArray[np.int_], NDArray[np.int_]]:
    """Cells a polyline crosses (sampled at a third of a cell), inside the map only."""
    col, row, _ = _polyline_cells_legs(view, width, height, path)
    return col, row


def _polyline_cells_legs(view: MapView, width: int, height: int,
                         path: FloatArray) -> tuple[NDArray[np.int_], NDArray[np.int_], NDArray[np.int_]]:
    """As :func:`_polyline_cells`, with the index of the point each sample's leg starts at."""
    p = np.asarray(path, dtype=float)[:, :2]
    if len(p) == 1:
        pts, i = p, np.zeros(1, dtype=int)
    else:
        step = view.span_x / width / 3
        seg = np.diff(p, axis=0)
        with np.errstate(invalid="ignore"):
            n = np.clip(np.ceil(np.nan_to_num(np.linalg.norm(seg, axis=1) / step)), 1, 100_000).astype(int)
        t = np.concatenate([np.arange(k) / k for k in n])
        i = np.repeat(np.arange(len(seg)), n)
        pts = np.vstack([p[i] + t[:, None] * seg[i], p[-1:]])
        i = np.concatenate([i, [len(p) - 1]])
    col, row, ok = world_to_cell(view, width, height, pts)
    return col[ok], row[ok], i[ok]


# ----------------------------------------------------------------------------- the trail
#: What the flown trail's colour shows (``b`` switches): height above ground, tracking error.
TRAIL_MODES = ("agl", "error")
#: AGL bins, low (red: under the console's terrain alarm) to high.
AGL_COLOURS = ("red1", "orange1", "yellow1", "green3", "deep_sky_blue1")
#: Tracking-error bins, small to large; lower edges (m) around the 2 m acceptance radius.
ERROR_COLOURS = ("green3", "yellow1", "orange1", "red1", "magenta")
ERROR_EDGES_M = (0.0, 1.0, 2.0, 4.0, 8.0)
#: The narrowest AGL bin: the console's terrain alarm (``AlarmLimits.terrain_clearance_m``).
AGL_MIN_STEP_M = 5.0


def trail_values(scenario: Scenario, trail: ArrayLike, mode: str,
                 reference: ArrayLike | None = None) -> FloatArray:
    """Per trail point (k, 3): its height above the scenario's ground (``agl``) or its
    distance from ``reference``, the mission's polyline (``error``; NaN without one)."""
    from groundstation.console_state import polyline_distance

    p = np.asarray(trail, dtype=float).reshape(-1, 3)
    if mode == "agl":
        with np.errstate(invalid="ignore"):
            return np.asarray(p[:, 2] - np.asarray(scenario.terrain_height(p[:, 0], p[:, 1]), dtype=float))
    if mode == "error":
        ref = np.zeros((0, 3)) if reference is None else np.asarray(reference, dtype=float).reshape(-1, 3)
        return np.asarray(polyline_distance(p, ref), dtype=float)
    raise ValueError(f"trail mode must be one of {TRAIL_MODES}, got {mode!r}")


def _nice_step(x: float) -> float:
    """The smallest 1, 2 or 5 x 10^k at or above ``x`` (> 0)."""
    k = 10 ** math.floor(math.log10(x))
    return next(m * k for m in (1, 2, 5, 10) if m * k >= x * (1 - 1e-9))


def trail_bins(values: ArrayLike, mode: str) -> tuple[tuple[float, ...], tuple[str, ...]]:
    """Lower edges of the colour bins and their colours: fixed for the tracking error,
    for AGL five round steps (at least :data:`AGL_MIN_STEP_M`) that cover what was flown."""
    if mode == "error":
        return ERROR_EDGES_M, ERROR_COLOURS
    v = np.asarray(values, dtype=float)
    hi = float(np.nanmax(v)) if np.isfinite(v).any() else 0.0
    step = max(_nice_step(hi / len(AGL_COLOURS)) if hi > 0 else 0.0, AGL_MIN_STEP_M)
    return tuple(step * k for k in range(len(AGL_COLOURS))), AGL_COLOURS


def trail_colours(values: ArrayLike, mode: str) -> list[str]:
    """One colour per trail point (grey where the value is unknown)."""
    v = np.asarray(values, dtype=float)
    edges, colours = trail_bins(v, mode)
    k = np.clip(np.searchsorted(np.asarray(edges), np.nan_to_num(v, nan=0.0), side="right") - 1, 0, len(colours) - 1)
    return [colours[j] if np.isfinite(x) else "grey50" for j, x in zip(k, v, strict=True)]


def trail_legend(mode: str, values: ArrayLike) -> Text:
    """``∘ AGL m <5 5 10 15 20+`` with each edge in its bin's colour (the map's legend)."""
    edges, colours = trail_bins(values, mode)
    out = Text(no_wrap=True, overflow="ellipsis")
    out.append("∘ " + ("AGL m" if mode == "agl" else "track err m"), style="bold")
    for i, (e, c) in enumerate(zip(edges, colours, strict=True)):
        label = f"<{edges[1]:g}" if i == 0 else f"{e:g}+" if i == len(edges) - 1 else f"{e:g}"
        out.append(" ")
        out.append(f"■{label}", style=c)
    out.append(" (b)", style="grey62")
    return out


@dataclass(frozen=True)
class MapPath:
    """One path to draw: (n, 3) points, a label and its colour."""

    points: FloatArray
    label: str = ""
    colour: str = PATH_COLOURS[0]
    active: bool = True


def terrain_levels(heights: FloatArray, n: int = len(TERRAIN_COLOURS)) -> NDArray[np.int_]:
    """Shading level 0..n-1 of each finite height (min to max); -1 where there is no data."""
    h = np.asarray(heights, dtype=float)
    fin = np.isfinite(h)
    lev = np.full(h.shape, -1, dtype=int)
    if not fin.any():
        return lev
    lo, hi = float(h[fin].min()), float(h[fin].max())
    if hi - lo < 1e-9:
        lev[fin] = 0
        return lev
    lev[fin] = np.minimum(((h[fin] - lo) / (hi - lo) * n).astype(int), n - 1)
    return lev


def render_map(scenario: Scenario, paths: Sequence[MapPath] | Sequence[ArrayLike] = (), width: int = 80,
               height: int = 24, *, view: MapView | None = None, vehicle: ArrayLike | None = None,
               trail: ArrayLike | None = None, violation: ArrayLike | None = None,
               target: ArrayLike | None = None, t_s: float = 0.0, contours: bool = True,
               decorations: bool = True, cursor: ArrayLike | None = None,
               trail_colours: Sequence[str] | None = None, picked: ArrayLike | None = None) -> Text:
    """Top-down map of ``scenario`` in ``width x height`` cells.

    Parameters
    ----------
    paths
        :class:`MapPath` objects, or bare (n, 3) arrays (coloured by index).
    view
        Ground window (default: :func:`fit_view`).
    vehicle, trail, target
        Vehicle position (3,), its flown track (m, 3) and the current mission target (3,).
    violation
        Position (3,) of the first verification violation, marked ``X``.
    t_s
        Time at which moving obstacles are drawn (s since the vehicle armed).
    decorations
        A scale bar (bottom left) and a north arrow (top right).
    cursor
        A point (2 or 3,) marked ``✛`` (the map's cursor).
    trail_colours
        One colour per trail point (:func:`trail_colours`); white without.
    picked
        A waypoint (3,) being moved by the cursor, marked ``◆``.

    Legend: terrain shading (dark green low, light high) with ``·`` contours; ``█`` cylinder;
    ``○`` ring of a radar's range, ``R`` the radar; ``◍`` moving obstacle; ``S`` start,
    ``G`` goal; ``•`` waypoint and ``·`` leg of a path; ``@`` the vehicle, ``+`` its target;
    ``∘`` the flown trail; ``✛`` the cursor, ``◆`` a waypoint it is moving.
    """
    width, height = max(int(width), 1), max(int(height), 1)
    v = view or fit_view(scenario, width, height)
    xs, ys = cell_centres(v, width, height)
    X, Y = np.meshgrid(xs, ys)
    cv = _Canvas(width, height, FLAT_BG)
    dx = v.span_x / width
    reach = max(dx, dx * CELL_ASPECT) / 2
    (bx0, bx1), (by0, by1) = scenario.bounds.x, scenario.bounds.y
    inb = (X >= bx0) & (X <= bx1) & (Y >= by0) & (Y <= by1)
    if scenario.terrain is not None:
        with np.errstate(invalid="ignore"):
            h = np.asarray(scenario.terrain_height(X, Y), dtype=float)
        h = np.where(inb, h, np.nan)
        lev = terrain_levels(h)
        colours = np.array(TERRAIN_COLOURS + (NO_DATA_BG,), dtype=object)
        cv.bg = colours[lev]  # level -1 picks the no-data colour
        if contours:
            edge = np.zeros_like(inb)
            edge[:, 1:] |= (lev[:, 1:] != lev[:, :-1]) & (lev[:, 1:] >= 0) & (lev[:, :-1] >= 0)
            edge[1:, :] |= (lev[1:, :] != lev[:-1, :]) & (lev[1:, :] >= 0) & (lev[:-1, :] >= 0)
            cv.paint(edge, "·", "grey70")
    else:
        cv.bg = np.where(inb, FLAT_BG, "grey7").astype(object)
    # bounds frame when the view shows outside the scenario
    # radars: range ring at ground level and the site
    centres, radii = scenario.radar_arrays
    for c, r in zip(centres, radii, strict=True):
        d = np.hypot(X - c[0], Y - c[1])
        cv.paint(np.abs(d - r) <= reach, "○", "yellow")
    # cylinders
    cc, cr, _ = scenario.cylinder_arrays
    if len(cc):
        d = np.hypot(X[..., None] - cc[:, 0], Y[..., None] - cc[:, 1])
        inside = np.asarray((d <= cr + reach * 0.5).any(axis=-1), dtype=bool)
        cv.paint(inside, "█", "red3")
    if scenario.moving_obstacles:
        mp = scenario.moving_positions(t_s)
        for c, r in zip(mp, scenario.moving_radii, strict=True):
            cv.paint(np.hypot(X - c[0], Y - c[1]) <= r + reach * 0.5, "◍", "magenta")
    for c in centres:
        col, row, _ = world_to_cell(v, width, height, c)
        cv.put(col, row, "R", "bold yellow")
    # paths: inactive first so the active one is on top
    mps = [p if isinstance(p, MapPath) else MapPath(np.asarray(p, dtype=float), colour=PATH_COLOURS[i % len(PATH_COLOURS)])
           for i, p in enumerate(paths)]
    for mpth in sorted(mps, key=lambda m: m.active):
        pts = np.asarray(mpth.points, dtype=float)
        if pts.ndim != 2 or len(pts) == 0:
            continue
        col, row = _polyline_cells(v, width, height, pts)
        cv.put(col, row, "·" if mpth.active else "∙", mpth.colour)
        col, row, ok = world_to_cell(v, width, height, pts)
        cv.put(col[ok], row[ok], "•", f"bold {mpth.colour}")
    if trail is not None and len(np.atleast_2d(trail)) > 1:
        tr = np.atleast_2d(np.asarray(trail, dtype=float))
        col, row, leg = _polyline_cells_legs(v, width, height, tr)
        if trail_colours is not None and len(trail_colours) == len(tr):
            # each cell in the colour of the latest sample on it (the trail in time order)
            _, first_rev = np.unique((row * width + col)[::-1], return_index=True)
            last = len(col) - 1 - first_rev
            tc = np.asarray(trail_colours, dtype=object)[leg[last]]
            for c in sorted(set(tc)):
                sel = last[tc == c]
                cv.put(col[sel], row[sel], "∘", str(c))
        else:
            cv.put(col, row, "∘", "white")
    for end, ch, style in ((scenario.start, "S", "bold black on bright_green"),
                           (scenario.goal, "G", "bold black on bright_red")):
        col, row, _ = world_to_cell(v, width, height, np.asarray(end))
        cv.put(col, row, ch, style)
    for p, ch, style in ((target, "+", "bold bright_white"), (picked, "◆", "bold bright_white"),
                         (violation, "X", "bold white on magenta"),
                         (vehicle, "@", "bold black on bright_white"), (cursor, "✛", "bold bright_yellow")):
        if p is not None:
            col, row, _ = world_to_cell(v, width, height, np.asarray(p, dtype=float))
            cv.put(col, row, ch, style)
    if decorations and width >= 16 and height >= 3:
        bar, label = scale_bar_cells(v, width)
        cv.text(0, width, "├" + "─" * max(bar - 2, 0) + "┤" + " " + label, "bold white", height - 1)
        cv.text(width - 2, width, "N↑", "bold white", 0)
    return _fix_styles(cv)


def scale_bar_cells(view: MapView, width: int, max_frac: float = 0.3) -> tuple[int, str]:
    """A scale bar of a round length (1, 2, 5 x 10^k m) at most ``max_frac`` of the map
    wide: its length in columns (>= 2) and its label."""
    dx = view.span_x / max(width, 1)
    target = max(dx * max(width * max_frac, 2.0), 1e-9)
    nice = 10 ** math.floor(math.log10(target))
    for k in (5, 2, 1):
        if k * nice <= target:
            nice *= k
            break
    cols = max(int(round(nice / dx)), 2)
    label = f"{nice / 1000:g} km" if nice >= 1000 else f"{nice:g} m"
    return cols, label


def _fix_styles(cv: _Canvas) -> Text:
    """Styles that carry their own background (``... on ...``) win over the cell's."""
    on = np.frompyfunc(lambda s: isinstance(s, str) and " on " in s, 1, 1)(cv.fg).astype(bool)
    if on.any():
        parts = [s.split(" on ") for s in cv.fg[on]]
        cv.fg[on] = [a for a, _ in parts]
        cv.bg[on] = [b for _, b in parts]
    return cv.to_text()


def map_legend(paths: Sequence[MapPath], trail: Text | None = None) -> Text:
    """One line: the colour of each path's label (active one in bold), then the trail's
    colours (:func:`trail_legend`) when there is a trail."""
    out = Text(no_wrap=True, overflow="ellipsis")
    if trail is not None:
        out.append_text(trail)
    for i, p in enumerate(paths):
        if i or trail is not None:
            out.append("  ")
        out.append("■ ", style=p.colour)
        out.append(p.label or f"path {i + 1}", style="bold" if p.active else "")
    return out


def scale_bar(view: MapView, width: int) -> str:
    """``|--- 100 m ---|``-style label: the ground width of ten columns."""
    m = view.span_x / width * 10
    nice = 10 ** math.floor(math.log10(m))
    for k in (1, 2, 5, 10):
        if k * nice >= m:
            nice *= k
            break
    return f"10 cols ≈ {m:,.0f} m   view {view.span_x:,.0f} m wide, centre ({view.cx:,.0f}, {view.cy:,.0f})"


# ----------------------------------------------------------------------------- profile
def arc_samples(path: ArrayLike, n: int) -> tuple[FloatArray, FloatArray]:
    """``n`` points evenly spaced in horizontal distance along ``path`` (m, 3) and their distances."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return np.repeat(p[:1], n, axis=0), np.zeros(n)
    seg = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:  # vertical path
        s = np.linspace(0.0, 1.0, len(p))
    q = np.linspace(0.0, s[-1], n)
    pts = np.stack([np.interp(q, s, p[:, k]) for k in range(3)], axis=1)
    return pts, q


def distance_along(path: ArrayLike, point: ArrayLike) -> float:
    """Horizontal distance along ``path`` (m, 3) of the point on it nearest to ``point`` (2 or 3,)."""
    p = np.asarray(path, dtype=float)[:, :2]
    q = np.asarray(point, dtype=float)[:2]
    if len(p) < 2:
        return 0.0
    a, b = p[:-1], p[1:]
    ab = b - a
    L = np.linalg.norm(ab, axis=1)
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.maximum(L**2, 1e-12), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - q, axis=1)
    k = int(np.argmin(d))
    return float(L[:k].sum() + t[k] * L[k])


def render_profile(scenario: Scenario, path: ArrayLike | None, width: int = 80, height: int = 12, *,
                   violation: ArrayLike | None = None, vehicle_s: float | None = None,
                   vehicle_z: float | None = None, flown: ArrayLike | None = None) -> Text:
    """Side view: altitude (rows) against distance flown (columns) along ``path``.

    Ground (``█`` brown) and cylinders under the path (``▒`` red) are drawn below it; the
    path is ``•``; the altitude band, when the scenario has one, is dashed. Without a
    path the straight line from start to goal is shown. The top and bottom rows carry the
    altitude labels; ``vehicle_s`` marks where along the path the vehicle is, at its real
    altitude ``vehicle_z`` (local U, m) when given (else on the path); ``flown`` (k, 2)
    rows of (distance along the path, real altitude) draw the flown track ``∘``.
    """
    width, height = max(int(width), 8), max(int(height), 3)
    p = np.asarray(path if path is not None else [scenario.start, scenario.goal], dtype=float)
    pts, s = arc_samples(p, width)
    with np.errstate(invalid="ignore"):
        ground = np.asarray(scenario.terrain_height(pts[:, 0], pts[:, 1]), dtype=float)
    cc, cr, ch = scenario.cylinder_arrays
    top = np.full(width, np.nan)
    if len(cc):
        d = np.hypot(pts[:, None, 0] - cc[:, 0], pts[:, None, 1] - cc[:, 1])
        hit = d <= cr
        top = np.where(hit.any(axis=1), np.max(np.where(hit, ch, -np.inf), axis=1), np.nan)
    vals = [pts[:, 2], ground, top]
    fl = np.asarray(flown, dtype=float).reshape(-1, 2) if flown is not None else np.zeros((0, 2))
    vals.append(fl[:, 1])
    if vehicle_z is not None and math.isfinite(vehicle_z):
        vals.append(np.array([vehicle_z]))
    band = scenario.altitude
    band_lo = band_hi = None
    if band is not None:
        base = ground if band.above_ground else np.zeros(width)
        band_lo, band_hi = base + band.min, base + band.max
        vals += [band_lo, band_hi]
    allv = np.concatenate([np.asarray(a, dtype=float).ravel() for a in vals])
    allv = allv[np.isfinite(allv)]
    lo, hi = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
    pad = max((hi - lo) * 0.05, 1.0)
    lo, hi = lo - pad, hi + pad
    dz = (hi - lo) / height
    row_alt = hi - (np.arange(height) + 0.5) * dz  # centre altitude of each row, top first
    cv = _Canvas(width, height, "grey7")
    A = row_alt[:, None]
    cv.paint(np.isfinite(top)[None, :] & (A <= np.nan_to_num(top, nan=-np.inf)[None, :]), "▒", "red3")
    cv.paint(A <= np.nan_to_num(ground, nan=-np.inf)[None, :], "█", "#8d6e4a")
    cv.paint(~np.isfinite(ground)[None, :] & np.ones((height, 1), bool), "░", "grey30")

    def rows_of(z: ArrayLike) -> NDArray[np.int_]:
        return np.clip(np.floor((hi - np.asarray(z)) / dz).astype(int), 0, height - 1)

    cols = np.arange(width)
    if band_lo is not None and band_hi is not None:
        for b in (band_lo, band_hi):
            fin = np.isfinite(b)
            sel = cols[fin][::2]
            cv.put(sel, rows_of(b[fin])[::2], "╌", "grey50")
    cv.put(cols, rows_of(pts[:, 2]), "•", "bright_cyan")

    def col_of(d: Any) -> NDArray[np.int_]:
        return np.clip(np.round(np.asarray(d, dtype=float) / s[-1] * (width - 1)), 0, width - 1).astype(int)

    if len(fl) and s[-1] > 0:
        ok = np.all(np.isfinite(fl), axis=1)
        cv.put(col_of(fl[ok, 0]), rows_of(fl[ok, 1]), "∘", "white")
    if vehicle_s is not None and s[-1] > 0:
        c = int(col_of(vehicle_s))
        z = vehicle_z if vehicle_z is not None and math.isfinite(vehicle_z) else pts[c, 2]
        cv.put(c, rows_of(z), "@", "bold black on bright_white")
    if violation is not None:
        vz = np.asarray(violation, dtype=float)
        k = int(np.argmin(np.linalg.norm(pts[:, :2] - vz[:2], axis=1)))
        cv.put(k, rows_of(vz[2]), "X", "bold magenta")
    cv.text(0, width, f"{hi:.0f} m", "grey85", 0)
    cv.text(0, width, f"{lo:.0f} m", "grey85", height - 1)
    total = f"{s[-1]:,.0f} m"
    cv.text(width - len(total), width, total, "grey85", height - 1)
    return _fix_styles(cv)


# ----------------------------------------------------------------------------- tables
def fmt_num(v: Any, digits: int = 4) -> str:
    """Compact number: ``-`` for missing, ``inf``, ``nan``; ``digits`` significant digits."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return "-"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    if f != 0 and (abs(f) >= 10 ** (digits + 2) or abs(f) < 10 ** -(digits - 1)):
        return f"{f:.{digits - 1}e}"
    return f"{f:.{digits}g}" if abs(f) < 10**digits else f"{f:.0f}"


COST_COLUMNS: tuple[tuple[str, str], ...] = (
    ("planner", "Planner"), ("status", "Status"), ("total", "Total"), ("f1", "f1 length"),
    ("f2", "f2 threat"), ("f3", "f3 alt"), ("f4", "f4 smooth"), ("f5", "f5 radar"),
    ("length", "Length m"), ("min_clearance", "Min clear m"), ("runtime_s", "Time s"),
    ("nit", "Iter"), ("nfev", "Evals"),
)


def cost_row(result: Any, label: str | None = None) -> list[str]:
    """One table row for a :class:`planners.result.PlanResult` (see :data:`COST_COLUMNS`);
    ``label`` replaces the planner name (e.g. ``"ahapso s1"``)."""
    c, m = result.cost, result.metrics
    status = result.status + (f" ({result.reason})" if result.reason else "")
    vals: dict[str, Any] = {"planner": label or result.planner, "status": status, "runtime_s": result.runtime_s,
                            "nit": result.nit, "nfev": result.nfev}
    out = []
    for key, _ in COST_COLUMNS:
        v = vals[key] if key in vals else c.get(key, m.get(key))
        out.append(v if isinstance(v, str) else fmt_num(v, 3 if key == "runtime_s" else 4))
    return out


def cost_rows(results: Iterable[Any]) -> tuple[list[str], list[list[str]]]:
    """Header and rows comparing several plan results."""
    return [h for _, h in COST_COLUMNS], [cost_row(r) for r in results]


VERIFY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("rmse_m", "RMSE m"), ("max_error_m", "Max err m"), ("final_error_m", "Final err m"),
    ("mean_jerk_mps3", "Mean jerk"), ("max_jerk_mps3", "Max jerk"), ("peak_speed_mps", "Peak v"),
    ("peak_climb_mps", "Peak climb"), ("min_clearance_m", "Min clear m"),
)


def verify_rows(report: Any) -> tuple[list[str], list[list[str]]]:
    """Header and one row per controller of a :class:`sitl.verify.VerifyReport`."""
    head = ["Controller", "Verdict"] + [h for _, h in VERIFY_COLUMNS]
    rows = []
    for r in report.results:
        verdict = "executable" if r.executable else f"NO: {r.violation.limit}"
        rows.append([r.controller.upper(), verdict] + [fmt_num(r.metrics.get(k)) for k, _ in VERIFY_COLUMNS])
    return head, rows


def verify_verdict(report: Any) -> str:
    """One line: executable (best controller) or the first violation."""
    if report.executable:
        return f"executable: best controller {str(report.best).upper()}, flight time {report.reference.flight_time_s:.1f} s"
    first = first_violation(report)
    return "NOT executable" + (f": {first[0].upper()} {first[1].message}" if first else "")


def first_violation(report: Any) -> tuple[str, Any] | None:
    """(controller, violation) with the earliest violation time, or None."""
    vs = [(r.controller, r.violation) for r in report.results if r.violation is not None]
    return min(vs, key=lambda cv: cv[1].time_s) if vs else None


def vehicle_lines(status: Any, *, url: str = "", connected: bool = False, total: int = 0,
                  local: ArrayLike | None = None) -> list[tuple[str, str]]:
    """(label, value) pairs for the vehicle panel from a link ``VehicleStatus`` (or None)."""
    if not connected or status is None:
        return [("Link", "not connected" + (f" ({url})" if url else "")), ("Mode", "-"), ("Armed", "-"),
                ("Battery", "-"), ("Position", "-"), ("Mission", "-")]
    link = ("OK" if status.link_ok else "LOST") + (f"  {url}" if url else "")
    batt = "-"
    if status.battery is not None:
        b = status.battery
        batt = (f"{b.remaining_pct:.0f}%" if not math.isnan(b.remaining_pct) else "?") + (
            f"  {b.voltage_v:.1f} V" if not math.isnan(b.voltage_v) else "")
    pos = "no position"
    if status.position is not None:
        p = status.position
        pos = f"{p.lat_deg:.6f}, {p.lon_deg:.6f}  rel {p.rel_alt_m:.1f} m  {p.ground_speed_mps:.1f} m/s"
        if local is not None:
            e, n, u = np.asarray(local, dtype=float)
            pos += f"  (E {e:.0f}, N {n:.0f}, U {u:.0f})"
    m = status.mission
    n_items = m.total or total
    # as groundstation.link.format_status: the current item counted from 1
    mission = f"item {m.current + 1}/{n_items} (seq {m.current})" if n_items else "no mission"
    if m.reached >= 0:
        mission += f"  reached {m.reached}"
    # mode and message come from the vehicle: control characters escaped
    return [("Link", link), ("Mode", printable(status.mode or "?")),
            ("Armed", "ARMED" if status.armed else "disarmed"),
            ("Landed", printable(status.landed)), ("Battery", batt), ("Position", pos), ("Mission", mission),
            ("Message", printable(status.last_text or "-"))]


def _f(v: float, fmt: str, unit: str = "") -> str:
    return f"{v:{fmt}}{unit}" if v is not None and math.isfinite(v) else "-"


def telemetry_lines(t: Any, *, url: str = "", connected: bool = False,
                    total: int = 0) -> list[tuple[str, str]]:
    """(label, value) rows of the telemetry panel from a
    :class:`groundstation.console_state.ConsoleTelemetry` (or None)."""
    from groundstation.console_state import fmt_duration

    if not connected or t is None:
        return [("Link", "not connected" + (f" ({url})" if url else "")), ("Mode", "-"), ("Armed", "-"),
                ("Altitude", "-"), ("Speed", "-"), ("Battery", "-"), ("GPS", "-"), ("Mission", "-")]
    # whole seconds: the panel is redrawn when a line changes, not on every message
    age = "< 1 s" if t.data_age_s < 1 else _f(t.data_age_s, ".0f", " s")
    link = (f"OK  data {age} old" if t.link_ok else f"LOST  no data for {age}") + (f"  {url}" if url else "")
    alt = (f"AGL {_f(t.agl_m, '.1f', ' m')}  AMSL {_f(t.amsl_m, '.1f', ' m')}  "
           f"rel {_f(t.rel_alt_m, '.1f', ' m')}")
    hdg = f"{t.heading_deg:03.0f}°" if math.isfinite(t.heading_deg) else "-"
    speed = f"{_f(t.ground_speed_mps, '.1f', ' m/s')}  climb {_f(t.climb_mps, '+.1f', ' m/s')}  hdg {hdg}"
    batt = (f"{_f(t.battery_pct, '.0f', '%')}  {_f(t.battery_v, '.2f', ' V')}  "
            f"{fmt_duration(t.battery_left_s)} left")
    if math.isfinite(t.energy_used_wh):
        batt += f"  used {t.energy_used_wh:.1f} Wh"
    gps = (f"{t.gps_fix or '-'}  {t.satellites if t.satellites >= 0 else '-'} sats  "
           f"HDOP {_f(t.hdop, '.1f')}")
    n_items = t.total or total
    # as groundstation.link.format_status: the current item counted from 1
    mission = (f"item {t.current + 1}/{n_items} (seq {t.current})" if n_items and t.current >= 0
               else "no mission" if not n_items else f"{n_items} items")
    if t.reached:
        mission += f"  reached {max(t.reached)}"
    dist = f"next wp {_f(t.dist_next_m, ',.0f', ' m')}  home {_f(t.dist_home_m, ',.0f', ' m')}"
    times = f"in air {fmt_duration(t.time_in_air_s)}  since arming {fmt_duration(t.flight_time_s)}"
    pos = "no position"
    if math.isfinite(t.lat_deg):
        pos = f"{t.lat_deg:.6f}, {t.lon_deg:.6f}"
        if t.local is not None:
            e, n, u = t.local
            pos += f"  (E {e:.0f}, N {n:.0f}, U {u:.0f})"
    # mode and message come from the vehicle: control characters escaped
    return [("Link", link), ("Mode", printable(t.mode or "?")), ("Armed", "ARMED" if t.armed else "disarmed"),
            ("Landed", printable(t.landed)), ("Altitude", alt), ("Speed", speed), ("Battery", batt),
            ("GPS", gps), ("Mission", mission), ("Distance", dist), ("Time", times), ("Position", pos),
            ("Message", printable(t.last_text or "-"))]


def alarm_text(alarms: Sequence[Any]) -> Text:
    """The alarm bar: every active alarm, most urgent first (empty when none)."""
    out = Text(no_wrap=False)
    for i, a in enumerate(alarms):
        if i:
            out.append("  ")
        out.append(f" {printable(a.text)} ", style="bold white on red" if a.critical else "bold black on yellow")
    if alarms:
        out.append("  (a: acknowledge)", style="bold")
    return out


#: Short names of the mission commands a table shows.
COMMAND_NAMES = {16: "WAYPOINT", 17: "LOITER", 20: "RTL", 21: "LAND", 22: "TAKEOFF", 178: "SPEED",
                 5001: "FENCE CIRCLE+", 5002: "FENCE CIRCLE-", 5003: "FENCE VERTEX+", 5004: "FENCE VERTEX-",
                 5100: "RALLY"}
_FRAME_SHORT = {0: "AMSL", 3: "rel", 5: "AMSL", 6: "rel", 10: "terrain", 11: "terrain", 2: "-", 1: "local"}
MISSION_COLUMNS = ("", "Seq", "Command", "Lat", "Lon", "Alt", "Speed")


def mission_rows(items: Sequence[Any], *, cruise_mps: float = math.nan) -> list[list[str]]:
    """One row per mission item: mark (empty), seq, command, lat, lon, alt+frame, speed in effect."""
    rows = []
    speed = cruise_mps
    for it in items:
        cmd = int(it.command)
        if cmd == 178 and it.param2 > 0:
            speed = float(it.param2)
        pos = cmd in (16, 17, 21, 22) and not (it.x == 0 and it.y == 0)
        lat = f"{it.x:.6f}" if pos else "-"
        lon = f"{it.y:.6f}" if pos else "-"
        alt = f"{it.z:.1f} {_FRAME_SHORT.get(int(it.frame), str(it.frame))}" if cmd in (16, 17, 21, 22) else "-"
        rows.append(["", str(it.seq), COMMAND_NAMES.get(cmd, str(cmd)), lat, lon, alt,
                     _f(speed, ".1f", " m/s")])
    return rows


def mission_mark(seq: int, current: int, reached: Iterable[int]) -> Text:
    """The first column of the mission table: ``▶`` current, ``✓`` reached."""
    if seq == current:
        return Text("▶", style="bold black on bright_yellow")
    if seq in set(reached):
        return Text("✓", style="bold green")
    return Text("")


WAYPOINT_COLUMNS = ("#", "E m", "N m", "U m", "AGL m", "Clear m")


def waypoint_rows(scenario: Scenario, path: ArrayLike) -> list[list[str]]:
    """One row per waypoint of a path: index, local E/N/U, height above ground, clearance."""
    from planners.geometry import obstacle_clearance

    p = np.asarray(path, dtype=float).reshape(-1, 3)
    ground = np.asarray(scenario.terrain_height(p[:, 0], p[:, 1]), dtype=float)
    clear = np.asarray(obstacle_clearance(scenario, p), dtype=float)
    return [[str(i), f"{x:.1f}", f"{y:.1f}", f"{z:.1f}", f"{z - g:.1f}", fmt_num(c, 3)]
            for i, ((x, y, z), g, c) in enumerate(zip(p, ground, clear, strict=True))]


def cursor_text(scenario: Scenario, xy: ArrayLike, *, near: str = "") -> str:
    """The map cursor's readout: lat/lon, local E/N and the ground there (plus ``near``,
    e.g. the waypoint under it)."""
    from missions.convert import enu_to_geodetic

    x, y = (float(c) for c in np.asarray(xy, dtype=float)[:2])
    with np.errstate(invalid="ignore"):
        g = float(np.asarray(scenario.terrain_height(x, y)))
    lat, lon, _ = (float(c) for c in enu_to_geodetic(scenario.home, np.array([x, y, g if math.isfinite(g) else 0.0])))
    text = f"cursor {lat:.6f}, {lon:.6f}  E {x:,.0f} N {y:,.0f} m  ground {_f(g, ',.0f', ' m')}"
    return text + (f"  {near}" if near else "")


def cursor_short(scenario: Scenario, xy: ArrayLike) -> str:
    """The cursor's readout for the map's border (fits 80 columns): ``47.39783,8.54573 E100 N40``."""
    from missions.convert import enu_to_geodetic

    x, y = (float(c) for c in np.asarray(xy, dtype=float)[:2])
    lat, lon, _ = (float(c) for c in enu_to_geodetic(scenario.home, np.array([x, y, 0.0])))
    return f"{lat:.5f},{lon:.5f} E{x:.0f} N{y:.0f}"


def energy_text(est: Any) -> str:
    """``1.1 min, 4.0 Wh (5.4% of a full battery)`` of a
    :class:`groundstation.pipeline.energy.EnergyEstimate`: the CLI's words."""
    if est is None or not math.isfinite(est.time_s):
        return "no estimate"
    return str(est.summary())


def energy_phases(est: Any) -> str:
    """``takeoff 3 s, cruise 51 s, landing 10 s`` (empty when unknown): the CLI's words."""
    if est is None or not math.isfinite(est.time_s):
        return ""
    return str(est.phase_text())


def flown_text(flight: Any, est: Any = None) -> str:
    """What the last flight took (armed time, energy, battery used), against the estimate
    when there is one: ``flown 1:05 armed, 4.17 Wh (6% battery); estimated 1:05, 3.99 Wh:
    estimate/flown time 0.99, energy 0.96``."""
    from groundstation.console_state import fmt_duration

    text = (f"flown {fmt_duration(flight.armed_s)} armed, {_f(flight.energy_wh, '.2f', ' Wh')} "
            f"({_f(flight.used_pct, '.0f', '%')} battery)")
    if flight.crash:
        text = f"CRASHED (vehicle: {flight.crash}); check the vehicle before flying again; " + text
    if est is not None and math.isfinite(est.time_s):
        rt = est.time_s / flight.armed_s if flight.armed_s > 0 else math.nan
        re_ = est.energy_wh / flight.energy_wh if math.isfinite(flight.energy_wh) and flight.energy_wh > 0 \
            else est.battery_pct / flight.used_pct if flight.used_pct > 0 else math.nan
        text += (f"; estimated {fmt_duration(est.time_s)}, {fmt_num(est.energy_wh, 3)} Wh: "
                 f"estimate/flown time {_f(rt, '.2f')}, energy {_f(re_, '.2f')}")
    return text


def symbol_legend(scenario: Scenario) -> str:
    """The map's symbols that this scenario uses."""
    parts = ["@ vehicle", "+ target", "∘ flown", "S start", "G goal", "• waypoint"]
    if scenario.obstacles:
        parts.append("█ obstacle")
    if scenario.moving_obstacles:
        parts.append("◍ moving")
    if scenario.radars:
        parts.append("R/○ radar")
    if scenario.terrain is not None:
        parts.append("· contour")
    return "  ".join(parts)


def help_rows(bindings: Iterable[tuple[str, str]]) -> list[tuple[str, str]]:
    """(key, description) rows with readable key names, in the given order, without repeats."""
    names = {"question_mark": "?", "escape": "Esc", "enter": "Enter", "plus": "+", "minus": "-",
             "ctrl+c": "Ctrl+C", "ctrl+q": "Ctrl+Q", "delete": "Del", "insert": "Ins", "backspace": "Backspace",
             "equals_sign": "=", "left_square_bracket": "[", "right_square_bracket": "]"}
    seen: set[str] = set()
    out = []
    for key, desc in bindings:
        shown = ",".join(names.get(k.strip(), k.strip()) for k in key.split(","))
        if shown in seen:
            continue
        seen.add(shown)
        out.append((shown, desc))
    return out


def scenario_summary(scenario: Scenario) -> str:
    """Two lines: name, kind, size and features."""
    b = scenario.bounds
    size = f"{b.x[1] - b.x[0]:,.0f} x {b.y[1] - b.y[0]:,.0f} x {b.z[1] - b.z[0]:,.0f} m"
    feats = []
    if scenario.terrain is not None:
        feats.append(type(scenario.terrain).__name__.replace("Terrain", "").lower() + " terrain")
    for n, what in ((len(scenario.obstacles), "cylinders"), (len(scenario.radars), "radars"),
                    (len(scenario.moving_obstacles), "moving obstacles")):
        if n:
            feats.append(f"{n} {what}")
    return f"{printable(scenario.name)} ({scenario.kind}): {size}; " + (", ".join(feats) or "empty")


def progress_text(done: int, total: int, best: float, label: str = "iteration") -> str:
    """``iteration 12/300  best 123.4``."""
    return f"{label} {done}/{total}  best {fmt_num(best)}"


__all__ = [
    "AGL_COLOURS", "ERROR_COLOURS", "ERROR_EDGES_M", "TRAIL_MODES", "cursor_short", "cursor_text", "energy_phases", "energy_text",
    "flown_text", "trail_bins", "trail_colours", "trail_legend", "trail_values",
    "COMMAND_NAMES", "MISSION_COLUMNS", "WAYPOINT_COLUMNS", "alarm_text", "mission_mark", "mission_rows",
    "scale_bar_cells", "symbol_legend", "telemetry_lines", "waypoint_rows",
    "CELL_ASPECT", "COST_COLUMNS", "MapPath", "MapView", "PATH_COLOURS", "VERIFY_COLUMNS", "arc_samples",
    "cell_centres", "cost_row", "cost_rows", "distance_along", "first_violation", "fit_view", "fmt_num", "help_rows",
    "map_legend", "pan", "progress_text", "render_map", "render_profile", "scale_bar", "scenario_summary",
    "terrain_levels", "vehicle_lines", "verify_rows", "verify_verdict", "world_to_cell", "zoom",
]
