"""Terrain surfaces: the paper's analytic peaks and a regular grid (for DEMs).

Both answer ``height(x, y)`` for arrays of any (broadcastable) shape, vectorized
with numpy. The grid form uses bilinear interpolation so that a DEM (issue 15)
plugs in through the same query as the synthetic peaks. A DEM (:class:`RasterTerrain`)
keeps its raster as given (a memory map of a kilometre-scale GeoTIFF, issue 22) and
reads only the corner cells of the points asked for.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Largest ``a^2 (|u| + |cu|)^2`` (squared distance in spreads) for which
#: :meth:`PeakTerrain.height` uses the expanded, matrix-product form: the exponent's
#: rounding error is then below ~1e6 * 2.2e-16, i.e. heights within ~1e-9 relative.
EXPANSION_MAX_SCALE = 1e6


@dataclass(frozen=True, kw_only=True)
class Peak:
    """One peak of the sum-of-exponentials model.

    z(x, y) = h * exp(-((x - xi) / xsi)^2 - ((y - yi) / ysi)^2)  (paper, "Problem Formulation").
    """

    center: tuple[float, float]
    height: float
    spread: tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class PeakTerrain:
    """Sum of exponential peaks (paper eq. for z(x, y))."""

    peaks: tuple[Peak, ...]

    @cached_property
    def _arrays(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        if not self.peaks:
            e = np.zeros(0)
            return e, e, e, e, e
        c = np.array([p.center for p in self.peaks], dtype=float)
        s = np.array([p.spread for p in self.peaks], dtype=float)
        h = np.array([p.height for p in self.peaks], dtype=float)
        return c[:, 0], c[:, 1], 1.0 / s[:, 0], 1.0 / s[:, 1], h

    @cached_property
    def _expanded(self) -> tuple[float, float, FloatArray, float, float]:
        """The exponents as one small matrix: ``-(a (x - xc))^2 - (b (y - yc))^2 = M @
        [u^2, u, v^2, v, 1]`` with ``u = x - ox``, ``v = y - oy`` about the peaks' mean
        centre. Returns ``(ox, oy, M (peaks, 5), a2max, offset)``: the largest of ``a^2, b^2``
        and the largest ``|cu|, |cv|`` (for the rounding guard of :meth:`height`)."""
        xc, yc, ixs, iys, _ = self._arrays
        ox, oy = float(xc.mean()), float(yc.mean())
        cu, cv = xc - ox, yc - oy
        a2, b2 = ixs * ixs, iys * iys
        m = np.stack([-a2, 2 * a2 * cu, -b2, 2 * b2 * cv, -(a2 * cu * cu + b2 * cv * cv)], axis=1)
        offset = float(np.max(np.abs(np.concatenate([cu, cv]))))
        return ox, oy, np.ascontiguousarray(m), float(max(a2.max(), b2.max())), offset

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Terrain height at (x, y); output has the broadcast shape of x and y.

        The exponents of all peaks at all points come from one matrix product
        (:attr:`_expanded`, a BLAS call) instead of per-peak subtract/scale/square
        passes: about 2x faster on a map1 swarm's samples. Expanding the square costs
        cancellation: the exponent's absolute error is about ``eps * s`` with
        ``s = a^2 (|u| + |cu|)^2``; when ``s`` exceeds ``EXPANSION_MAX_SCALE`` (a point
        hundreds of spreads from the peaks' centre, e.g. sharp peaks on a wide map) the
        direct per-peak form is used, so heights stay within ~1e-10 relative either way.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape)
        if not self.peaks:
            return np.zeros(shape)
        ox, oy, m, a2max, offset = self._expanded
        feats = np.empty((5, math.prod(shape)))  # rows u^2, u, v^2, v, 1 over the points
        np.subtract(x, ox, out=feats[1].reshape(shape))  # a view, also for shape ()
        np.subtract(y, oy, out=feats[3].reshape(shape))
        u, v = feats[1], feats[3]
        np.multiply(u, u, out=feats[0])
        np.multiply(v, v, out=feats[2])
        with np.errstate(invalid="ignore"):
            reach2 = max(float(feats[0].max(initial=0.0)), float(feats[2].max(initial=0.0)))
        if not (a2max * (math.sqrt(reach2) + offset) ** 2 <= EXPANSION_MAX_SCALE):  # also NaN, inf
            return self._height_direct(x, y, shape)
        feats[4] = 1.0
        e = m @ feats  # (peaks, points)
        np.exp(e, out=e)
        return (self._arrays[4] @ e).reshape(shape)

    def _height_direct(self, x: FloatArray, y: FloatArray, shape: tuple[int, ...]) -> FloatArray:
        xc, yc, ixs, iys, h = self._arrays
        # peaks on the leading axis, points on the (long) inner axis: numpy's inner loops
        # then run over the points, not over the handful of peaks
        xf = np.broadcast_to(x, shape).reshape(1, -1)
        yf = np.broadcast_to(y, shape).reshape(1, -1)
        a = np.subtract(xf, xc[:, None])
        a *= ixs[:, None]
        np.square(a, out=a)
        b = np.subtract(yf, yc[:, None])
        b *= iys[:, None]
        np.square(b, out=b)
        a += b
        np.negative(a, out=a)
        np.exp(a, out=a)
        return (h @ a).reshape(shape)

    @property
    def max_height(self) -> float:
        return float(sum(p.height for p in self.peaks))

    @property
    def min_feature(self) -> float:
        """Smallest horizontal length scale (the smallest spread)."""
        if not self.peaks:
            return np.inf
        return float(min(min(p.spread) for p in self.peaks))


def _bilinear(h: NDArray[Any], fc: FloatArray, fr: FloatArray,
              gather: Callable[[NDArray[np.intp], NDArray[np.intp]], FloatArray] | None = None
              ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Bilinear heights of grid ``h`` (row = y) at fractional (column, row) indices,
    clamped to the grid: ``(z, the four corner heights (4, ...), non-finite index mask)``.
    Shared by :class:`GridTerrain` and :class:`RasterTerrain`, which differ in what the
    edges and nodata cells mean. ``gather(i, j)`` returns the heights of cells ``(i, j)``,
    ``(i, j + 1)``, ``(i + 1, j)``, ``(i + 1, j + 1)`` stacked (the raster applies its datum
    and nodata there); only the query's corners are read, never the whole grid."""
    nr, nc = h.shape
    nonfinite = ~(np.isfinite(fc) & np.isfinite(fr))  # NaN/inf coordinates: the caller's NaN
    cc = np.clip(np.where(nonfinite, 0.0, fc), 0.0, nc - 1.0)
    cr = np.clip(np.where(nonfinite, 0.0, fr), 0.0, nr - 1.0)
    j = np.minimum(np.floor(cc).astype(np.intp), nc - 2)
    i = np.minimum(np.floor(cr).astype(np.intp), nr - 2)
    tx = cc - j
    ty = cr - i
    if gather is None:
        corners = np.stack([h[i, j], h[i, j + 1], h[i + 1, j], h[i + 1, j + 1]])
    else:
        corners = gather(i, j)
    h00, h01, h10, h11 = corners
    with np.errstate(invalid="ignore"):  # inf corners (nodata as obstacle) times 0
        z = h00 * (1 - tx) * (1 - ty) + h01 * tx * (1 - ty) + h10 * (1 - tx) * ty + h11 * tx * ty
    return z, corners, nonfinite


def _off_grid(h: FloatArray, fc: FloatArray, fr: FloatArray) -> NDArray[np.bool_]:
    """Fractional (column, row) indices outside ``h``'s cell centres."""
    nr, nc = h.shape
    return (fc < 0) | (fc > nc - 1) | (fr < 0) | (fr > nr - 1)


@dataclass(frozen=True, kw_only=True, eq=False)
class GridTerrain:
    """Heights on a regular grid, bilinearly interpolated.

    ``heights[i, j]`` is the height at ``(x0 + j*dx, y0 + i*dy)`` (row = y, column = x).
    Points outside the grid take the value given by ``outside``: ``"clamp"`` uses the
    nearest edge cell, a float uses that height (e.g. ``inf`` to make them obstacles).
    NaN cells (nodata) interpolate to NaN unless ``nodata_height`` is given.
    """

    x0: float
    y0: float
    dx: float
    dy: float
    heights: FloatArray = field(repr=False)
    outside: str | float = "clamp"
    nodata_height: float | None = None

    def __post_init__(self) -> None:
        h = np.array(self.heights, dtype=float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ValueError("grid terrain needs a 2-D height array of at least 2x2")
        if not (self.dx > 0 and self.dy > 0):
            raise ValueError("grid spacing must be positive")
        if self.outside != "clamp" and (isinstance(self.outside, str)
                                        or not isinstance(self.outside, (int, float))):
            raise ValueError(f"outside must be 'clamp' or a height, got {self.outside!r}")
        if self.nodata_height is not None:
            h = np.where(np.isnan(h), self.nodata_height, h)
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)

    @property
    def x1(self) -> float:
        return self.x0 + (self.heights.shape[1] - 1) * self.dx

    @property
    def y1(self) -> float:
        return self.y0 + (self.heights.shape[0] - 1) * self.dy

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        fx = (x - self.x0) / self.dx
        fy = (y - self.y0) / self.dy
        z, _, bad = _bilinear(self.heights, fx, fy)
        if self.outside != "clamp":
            z = np.where(_off_grid(self.heights, fx, fy), float(self.outside), z)
        return np.where(bad, np.nan, z) if np.any(bad) else z

    @property
    def max_height(self) -> float:
        return float(np.nanmax(self.heights))

    @property
    def min_feature(self) -> float:
        return float(min(self.dx, self.dy))



#: Rows of the raster visited at a time by the whole-raster scans of :class:`RasterTerrain`
#: (highest cell, largest step between neighbours): 256 rows of a 5,000-column raster are
#: 10 MB of float64, so a scan of a 25-million-cell DEM never holds more than that.
SCAN_ROWS = 256


@dataclass(frozen=True, kw_only=True, eq=False)
class RasterTerrain:
    """A georeferenced elevation raster (DEM) seen from the scenario's local ENU frame.

    The raster keeps its own cells; a local point (x, y) maps to fractional cell indices
    through an affine map fitted at the frame origin, ``col = c0 + a @ (x, y)``,
    ``row = r0 + b @ (x, y)``. For a projected raster (UTM, MGA) that map is exact to
    first order: it carries the grid convergence (a rotation of a fraction of a degree)
    and the projection's scale factor; the second-order error over a few kilometres is
    millimetres. Heights are bilinear between cell centres, so a query at a cell centre
    returns that cell's value.

    ``cells`` are the raster as stored (any real dtype, typically float32 or int16, and
    typically a read-only ``numpy.memmap`` of the GeoTIFF: ``missions.dem``); a height is
    ``cells[row, col] - datum_m`` metres above the frame datum (``datum_m`` is
    ``home.alt``). Cells equal to ``nodata_value`` (the file's GDAL_NODATA; relative
    tolerance 1e-6, since float32 files store -3.4028234e+38 where the tag says
    -3.402823e+38) or not finite are nodata.

    Memory: the raster is never copied (a memory map is held as a plain read-only
    ndarray view of its pages). A query reads the four corner cells of each point (one
    ``np.take`` from the flat view, so a memory map pages in only the cells a swarm's
    samples touch) and allocates about a dozen float64 arrays the size of the query
    (for a swarm of 50 paths x 67 samples, 30 kB; for the exact check of 51 candidate
    paths of 11 legs x 257 samples, 17 MB), whatever the raster's size. The whole-raster
    scans (:attr:`max_height`, :attr:`min_height`, :meth:`max_cell_steps`) run once per
    terrain, :data:`SCAN_ROWS` rows at a time, and are cached.

    Nodata cells and points outside the raster follow ``nodata`` / ``outside``:
    ``"obstacle"`` (default) makes them infinitely high, so any path through them
    collides; ``"clamp"`` (outside only) uses the nearest edge cell; a float uses that
    height (in the local frame, metres above the datum). Nothing is ever silently
    treated as zero.
    """

    cells: NDArray[Any] = field(repr=False)
    origin_cell: tuple[float, float]  # (col, row) of local (0, 0)
    col_per_m: tuple[float, float]  # d col / d(x, y)
    row_per_m: tuple[float, float]  # d row / d(x, y)
    cell_size_m: float
    datum_m: float = 0.0
    nodata_value: float | None = None
    nodata: str | float = "obstacle"
    outside: str | float = "obstacle"
    source: str = ""

    def __post_init__(self) -> None:
        c = self.cells
        if not isinstance(c, np.ndarray):  # an ndarray (or memmap) is kept as it is: no copy
            c = np.asarray(c, dtype=float)
        if c.ndim != 2 or min(c.shape) < 2:
            raise ValueError("a DEM needs a 2-D raster of at least 2x2 cells")
        if not (np.issubdtype(c.dtype, np.floating) or np.issubdtype(c.dtype, np.integer)):
            raise ValueError(f"a DEM needs real cell values, got dtype {c.dtype}")
        for name in ("nodata", "outside"):
            v = getattr(self, name)
            if isinstance(v, str) and v not in ("obstacle", "clamp"):
                raise ValueError(f"{name} must be 'obstacle', 'clamp' or a height, got {v!r}")
        if self.nodata == "clamp":
            raise ValueError("nodata cannot be 'clamp'; use 'obstacle' or a fill height")
        if isinstance(c, np.memmap) or c.flags.writeable:
            # a plain read-only view (of the map's pages, or of the caller's array, which
            # stays writable): numpy.memmap's Python-level __getitem__ costs more than the
            # gathers of a swarm's samples themselves
            c = c.view(np.ndarray)
            c.setflags(write=False)
        object.__setattr__(self, "cells", c)

    def _heights_of(self, raw: NDArray[Any]) -> FloatArray:
        """Cell values (any shape) as local heights: ``raw - datum``, nodata per policy
        (``inf`` for obstacle)."""
        v = np.asarray(raw, dtype=float) - self.datum_m
        bad = ~np.isfinite(v)
        nd = self.nodata_value
        if nd is not None and math.isfinite(nd):
            bad |= np.abs(v - (nd - self.datum_m)) <= 1e-6 * abs(nd)
        if np.any(bad):
            v[bad] = np.inf if self.nodata == "obstacle" else float(self.nodata)  # type: ignore[arg-type]
        return v

    @property
    def heights(self) -> FloatArray:
        """The whole raster as local heights (``inf`` where nodata is an obstacle): a full
        float64 copy (8 bytes a cell), for tools and tests on small rasters. Queries go
        through :meth:`height`, which never copies the raster."""
        return self._heights_of(self.cells)

    def cell_of(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Fractional (col, row) of local points."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        c = self.origin_cell[0] + self.col_per_m[0] * x + self.col_per_m[1] * y
        r = self.origin_cell[1] + self.row_per_m[0] * x + self.row_per_m[1] * y
        return c, r

    def local_of(self, col: ArrayLike, row: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Local (x, y) of fractional cell indices (inverse of :meth:`cell_of`)."""
        m = np.array([self.col_per_m, self.row_per_m])
        inv = np.linalg.inv(m)
        dc = np.asarray(col, dtype=float) - self.origin_cell[0]
        dr = np.asarray(row, dtype=float) - self.origin_cell[1]
        return inv[0, 0] * dc + inv[0, 1] * dr, inv[1, 0] * dc + inv[1, 1] * dr

    def _corners(self, i: NDArray[np.intp], j: NDArray[np.intp]) -> FloatArray:
        """Local heights of the four corner cells of each query point, (4, ...): one
        gather from the flat raster (a view of the memory map) and one datum/nodata pass."""
        c = self.cells
        nc = c.shape[1]
        k = i * nc + j
        idx = np.stack([k, k + 1, k + nc, k + nc + 1])
        flat = c.reshape(-1) if c.flags.c_contiguous else None  # a view: no copy
        raw = np.take(flat, idx) if flat is not None else c[idx // nc, idx % nc]
        return self._heights_of(raw)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        fc, fr = self.cell_of(x, y)
        z, corners, nonfinite = _bilinear(self.cells, fc, fr, gather=self._corners)
        # an infinite (nodata-as-obstacle) corner makes the whole cell an obstacle
        bad = ~np.isfinite(corners).all(axis=0)
        if np.any(bad):
            z = np.where(bad, np.inf, z)
        if self.outside != "clamp":
            fill = np.inf if self.outside == "obstacle" else float(self.outside)
            z = np.where(_off_grid(self.cells, fc, fr), fill, z)
        return np.where(nonfinite, np.nan, z) if np.any(nonfinite) else z

    def _row_blocks(self, overlap: int = 0) -> Iterator[FloatArray]:
        """Local heights of :data:`SCAN_ROWS` rows at a time (consecutive blocks share
        ``overlap`` rows)."""
        nr = self.cells.shape[0]
        for r0 in range(0, nr - overlap, SCAN_ROWS):
            yield self._heights_of(self.cells[r0:min(nr, r0 + SCAN_ROWS + overlap)])

    @cached_property
    def _extremes(self) -> tuple[float, float]:
        lo, hi = np.inf, -np.inf
        for h in self._row_blocks():
            finite = np.isfinite(h)
            lo = min(lo, float(np.min(h, where=finite, initial=np.inf)))
            hi = max(hi, float(np.max(h, where=finite, initial=-np.inf)))
        return (lo, hi) if math.isfinite(hi) else (0.0, 0.0)

    @property
    def max_height(self) -> float:
        """Highest finite cell (local frame); 0 when no cell is finite. One scan, cached."""
        return self._extremes[1]

    @property
    def min_height(self) -> float:
        """Lowest finite cell (local frame); 0 when no cell is finite (same scan)."""
        return self._extremes[0]

    @cached_property
    def _cell_steps(self) -> tuple[float, float]:
        steps = [0.0, 0.0]  # along a row (axis 1), along a column (axis 0)
        nr = self.cells.shape[0]
        for r0 in range(0, nr - 1, SCAN_ROWS):
            raw = self.cells[r0:min(nr, r0 + SCAN_ROWS + 1)]  # consecutive blocks share a row
            fast = self._raw_steps(raw)
            block = fast if fast is not None else self._local_steps(self._heights_of(raw))
            steps = [max(a, b) for a, b in zip(steps, block, strict=True)]
        return steps[0], steps[1]

    def _raw_steps(self, raw: NDArray[Any]) -> tuple[float, float] | None:
        """Steps of a block of float cells without nodata, in the cells' own dtype (8x
        faster than widening to float64 first: a 25-million-cell scan in 0.03 s, not
        0.2 s); ``None`` when the block needs the general form (integers, nodata, or an
        overflow). A float32 difference is rounded by at most 2^-24 of itself, so the
        result is raised by 2^-22 to stay an upper bound."""
        if raw.dtype not in (np.float32, np.float64) or not np.isfinite(raw).all():
            return None
        nd = self.nodata_value
        if nd is not None and math.isfinite(nd):
            tol = 2e-6 * abs(nd) + 1.0  # wider than the nodata test: a near value takes the exact path
            big = float(np.finfo(raw.dtype).max)  # bounds within the dtype (float32 sentinels sit at its edge)
            lo, hi = max(nd - tol, -big), min(nd + tol, big)
            if np.any((raw >= lo) & (raw <= hi)):
                return None
        out = []
        # one buffer for both differences: fresh 5 MB arrays per block cost page faults
        # that took longer than the arithmetic
        buf = np.empty(raw.size, dtype=raw.dtype)
        for d_shape, a, b in (((raw.shape[0], raw.shape[1] - 1), raw[:, 1:], raw[:, :-1]),
                              ((raw.shape[0] - 1, raw.shape[1]), raw[1:], raw[:-1])):
            d = buf[:d_shape[0] * d_shape[1]].reshape(d_shape)
            np.subtract(a, b, out=d)
            np.abs(d, out=d)
            m = float(d.max(initial=0.0))
            if not math.isfinite(m):
                return None
            out.append(m * (1.0 + 2.0**-22) if raw.dtype == np.float32 else m)
        return out[0], out[1]

    @staticmethod
    def _local_steps(h: FloatArray) -> tuple[float, float]:
        """Steps of a block of local heights (float64, inf for nodata walls)."""
        out = []
        for axis in (1, 0):
            with np.errstate(invalid="ignore"):  # inf - inf next to nodata walls
                d = np.diff(h, axis=axis)
            np.abs(d, out=d)
            out.append(float(np.max(d, where=np.isfinite(d), initial=0.0)))
        return out[0], out[1]

    def max_cell_steps(self) -> tuple[float, float]:
        """Largest height difference (m) between finite neighbours along a row (next
        column) and along a column (next row): the slope bound of the raster per cell
        index (``planners.geometry.terrain_lipschitz``). Infinite cells (nodata as an
        obstacle) are walls, not slopes, and are left out. One scan, cached."""
        return self._cell_steps

    @property
    def min_feature(self) -> float:
        return float(self.cell_size_m)

    def extent(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Local x and y ranges covered by the raster's cell centres (axis-aligned hull)."""
        nr, nc = self.cells.shape
        x, y = self.local_of(np.array([0, nc - 1, 0, nc - 1]), np.array([0, 0, nr - 1, nr - 1]))
        return (float(x.min()), float(x.max())), (float(y.min()), float(y.max()))


Terrain = PeakTerrain | GridTerrain | RasterTerrain
