"""Seeded synthetic kilometre-scale DEMs as real GeoTIFFs (issue 22: large worlds).

:func:`write_synthetic_dem` writes a single-band float32 GeoTIFF of ``side x side`` cells
(default 5,000 x 5,000 = 25 million cells of 5 m: a 25 km square) with GeoKeys (projected
CRS by EPSG code, PixelIsArea, ModelTiepoint, ModelPixelScale), uncompressed and
contiguous, so :func:`missions.dem.read_geotiff` memory-maps it. The relief is fractal
value noise: ``octaves`` layers of uniform random lattice values, lattice spacing
``wavelength_m / 2^o`` and amplitude ``gain^o``, each interpolated with the quintic
smoothstep (continuous slope), summed and scaled to ``base_m + relief_m * [0, 1]``.
Rolling ridges of a few kilometres with hills and gullies down to ~125 m: not a real
landscape's statistics (no erosion, no rivers), but a raster of the size and the slopes
(up to ~30 degrees with the defaults) that real mountain DEMs have.

Memory: the raster is produced and written :data:`BLOCK_ROWS` rows at a time (each
octave interpolates only the lattice rows a block needs), so writing 25 million cells
holds a few blocks of 5,000 x 256 float64 (10 MB each), never the raster; the only
full-size object is the file. Same ``seed`` and settings, same file (byte for byte).

:func:`route_scenario_toml` writes the scenario that goes with it: a straight-line
route of ``route_m`` (default 20 km) along the raster's diagonal through its centre,
start and goal ``agl_m`` above the ground, bounds a margin around the route, ceiling
``ceiling_agl_m`` above the highest ground of the raster.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Rows produced (and written) at a time.
BLOCK_ROWS = 256
#: GeoTIFF tags: ModelPixelScale, ModelTiepoint, GeoKeyDirectory.
_PIXEL_SCALE, _TIEPOINT, _GEOKEYS = 33550, 33922, 34735


@dataclass(frozen=True, kw_only=True)
class SyntheticDem:
    """Settings of :func:`write_synthetic_dem` (defaults: the issue's 25-million-cell DEM).

    side_cells
        Cells per side (5,000: 25 million cells).
    cell_m
        Cell size (5 m, the bundled Christmas Island DEM's).
    base_m, relief_m
        Lowest and highest possible ground are ``base_m`` and ``base_m + relief_m``
        metres above the datum (200 m and 1,000 m).
    wavelength_m, octaves, gain
        Largest feature (4 km), number of octaves (6: down to 125 m) and amplitude ratio
        between octaves (0.5).
    epsg, centre_en
        Projected CRS (EPSG:32633, UTM 33N) and the raster centre's easting/northing.
    seed
        Seed of the lattice values.
    """

    side_cells: int = 5000
    cell_m: float = 5.0
    base_m: float = 200.0
    relief_m: float = 800.0
    wavelength_m: float = 4000.0
    octaves: int = 6
    gain: float = 0.5
    epsg: int = 32633
    centre_en: tuple[float, float] = (500_000.0, 5_200_000.0)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.side_cells, int) and 2 <= self.side_cells <= 100_000):
            raise ValueError(f"side must be an integer in 2..100000 cells, got {self.side_cells!r}")
        if not (math.isfinite(self.cell_m) and self.cell_m > 0):
            raise ValueError(f"cell size must be > 0 m, got {self.cell_m!r}")
        if not (math.isfinite(self.relief_m) and self.relief_m >= 0 and math.isfinite(self.base_m)):
            raise ValueError("base and relief must be finite, relief >= 0")
        if not (math.isfinite(self.wavelength_m) and self.wavelength_m > 0):
            raise ValueError(f"wavelength must be > 0 m, got {self.wavelength_m!r}")
        if not (isinstance(self.octaves, int) and 1 <= self.octaves <= 16):
            raise ValueError(f"octaves must be an integer in 1..16, got {self.octaves!r}")
        if not (0 < self.gain <= 1):
            raise ValueError(f"gain must be in (0, 1], got {self.gain!r}")

    @property
    def extent_m(self) -> float:
        return self.side_cells * self.cell_m


def _smooth(t: np.ndarray) -> np.ndarray:
    """Quintic smoothstep 6t^5 - 15t^4 + 10t^3 (slope 0 at the lattice points)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _lattices(s: SyntheticDem) -> list[tuple[float, float, np.ndarray]]:
    """(spacing m, amplitude, lattice values (ny, nx)) per octave, from ``s.seed``."""
    rng = np.random.default_rng(s.seed)
    out = []
    for o in range(s.octaves):
        spacing = s.wavelength_m / 2**o
        n = math.ceil(s.extent_m / spacing) + 2
        out.append((spacing, s.gain**o, rng.uniform(-1.0, 1.0, (n, n))))
    return out


def height_blocks(s: SyntheticDem) -> Iterator[np.ndarray]:
    """The raster, :data:`BLOCK_ROWS` rows at a time (float32, row 0 = north edge)."""
    lattices = _lattices(s)
    norm = sum(a for _, a, _ in lattices)
    x = (np.arange(s.side_cells) + 0.5) * s.cell_m
    cols = []
    for spacing, _, _ in lattices:
        g = x / spacing
        ix = np.floor(g).astype(np.intp)
        cols.append((ix, _smooth(g - ix)))
    for r0 in range(0, s.side_cells, BLOCK_ROWS):
        y = (np.arange(r0, min(s.side_cells, r0 + BLOCK_ROWS)) + 0.5) * s.cell_m
        acc = np.zeros((y.size, s.side_cells))
        for (spacing, amp, lat), (ix, fx) in zip(lattices, cols, strict=True):
            g = y / spacing
            iy = np.floor(g).astype(np.intp)
            fy = _smooth(g - iy)[:, None]
            lo = int(iy.min())
            band = lat[lo:int(iy.max()) + 2]  # the lattice rows this block needs
            rows = band[:, ix] * (1.0 - fx) + band[:, ix + 1] * fx  # along x, (rows, side)
            acc += amp * (rows[iy - lo] * (1.0 - fy) + rows[iy - lo + 1] * fy)
        yield (s.base_m + s.relief_m * (0.5 + 0.5 * acc / norm)).astype(np.float32)


def geotiff_tags(s: SyntheticDem) -> list[tuple[int, str, int, tuple[float | int, ...], bool]]:
    """tifffile ``extratags``: pixel scale, tiepoint (north-west corner), GeoKeys
    (projected, PixelIsArea, ProjectedCSType = ``s.epsg``)."""
    half = s.extent_m / 2
    e_nw, n_nw = s.centre_en[0] - half, s.centre_en[1] + half
    keys = (1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, s.epsg)
    return [(_PIXEL_SCALE, "d", 3, (s.cell_m, s.cell_m, 0.0), False),
            (_TIEPOINT, "d", 6, (0.0, 0.0, 0.0, e_nw, n_nw, 0.0), False),
            (_GEOKEYS, "H", len(keys), keys, False)]


def write_synthetic_dem(path: str | os.PathLike[str], s: SyntheticDem) -> Path:
    """Write the DEM of ``s`` to ``path`` atomically (a temporary file in the same
    directory, then rename): float32, uncompressed, contiguous, little-endian."""
    import tifffile

    target = Path(path)
    if target.exists() and not target.is_file():
        raise OSError(f"{target}: exists and is not a regular file; not replaced")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{target}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; a DEM is an ordinary data file
    os.close(fd)
    try:
        strips = (b.astype("<f4").tobytes() for b in height_blocks(s))
        tifffile.imwrite(tmp, strips, shape=(s.side_cells, s.side_cells), dtype="<f4", byteorder="<",
                         photometric="minisblack", extratags=geotiff_tags(s), metadata=None)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def route_scenario_toml(dem_path: str | os.PathLike[str], *, dem_ref: str | None = None,
                        route_m: float = 20_000.0, agl_m: float = 150.0, margin_m: float = 1_000.0,
                        ceiling_agl_m: float = 400.0, agl_band: tuple[float, float] | None = None,
                        name: str = "dem-route") -> str:
    """A terrain scenario over the DEM at ``dem_path``: a ``route_m`` straight-line route
    from south-west to north-east through the raster's centre (the frame's origin, home
    on the ground there), start and goal ``agl_m`` above the ground; bounds ``margin_m``
    around the route, from 10 m below the lowest ground to ``ceiling_agl_m`` above the
    highest ground of the raster; ``agl_band`` ``(min, max)`` keeps the flight that many
    metres above the ground (``altitude = {..., above_ground = true}``). ``dem_ref`` is the
    path written into the file (default: ``dem_path``; relative paths resolve against the
    scenario's directory)."""
    from missions.dem import place, raster_center_home, read_geotiff

    r = read_geotiff(Path(dem_path))
    home = raster_center_home(r)
    t = place(r, home)
    (x0, x1), (y0, y1) = t.extent()
    h = route_m / 2 / math.sqrt(2)
    b = h + margin_m
    if not (x0 <= -b and b <= x1 and y0 <= -b and b <= y1):
        raise ValueError(f"a {route_m:g} m route with a {margin_m:g} m margin does not fit on the raster "
                         f"({x1 - x0:.0f} m x {y1 - y0:.0f} m)")
    lo, hi = t.min_height, t.max_height
    zs, zg = (float(t.height(p, p)) + agl_m for p in (-h, h))
    ref = dem_ref if dem_ref is not None else str(dem_path)
    band = f", flight kept {agl_band[0]:g}-{agl_band[1]:g} m above the ground" if agl_band else ""
    desc = (f"Synthetic DEM route (issue 22): {route_m / 1000:g} km south-west to north-east over "
            f"{r.cells.shape[0]:,} x {r.cells.shape[1]:,} cells of {r.cell_e:g} m, start and goal "
            f"{agl_m:g} m above the ground{band}, ceiling {ceiling_agl_m:g} m above the highest ground. "
            "Made by tools/make_dem.py.")
    return "\n".join([
        f'name = "{name}"', 'kind = "terrain"', f'description = "{desc}"',
        f"bounds = {{ x = [{-b:.3f}, {b:.3f}], y = [{-b:.3f}, {b:.3f}], z = [{lo - 10:.3f}, {hi + ceiling_agl_m:.3f}] }}",
        f"start = [{-h:.3f}, {-h:.3f}, {zs:.3f}]", f"goal = [{h:.3f}, {h:.3f}, {zg:.3f}]",
        *([f"altitude = {{ min = {agl_band[0]:g}, max = {agl_band[1]:g}, above_ground = true }}"] if agl_band else []),
        f"home = {{ lat = {home.lat:.9f}, lon = {home.lon:.9f}, alt = {home.alt:.3f} }}",
        "", "[terrain]", f"dem = {_toml_string(ref)}", 'nodata = "obstacle"', 'outside = "obstacle"', ""])


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


__all__ = ["BLOCK_ROWS", "SyntheticDem", "geotiff_tags", "height_blocks", "route_scenario_toml",
           "write_synthetic_dem"]
