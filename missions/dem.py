"""GeoTIFF elevation models for scenarios (``terrain.dem = "PATH.tif"``).

Read with **tifffile** and georeferenced with **pyproj** rather than rasterio: both are
pure wheels without a bundled GDAL, and a DEM scenario needs only the single-band raster,
its ModelTiepoint/ModelPixelScale and the projected CRS, all of which tifffile exposes as
GeoTIFF keys. The raster is placed in the scenario's local ENU frame around ``home``
(or around the raster's centre when the scenario gives no home) by an affine map fitted
at the origin (see :class:`planners.terrain.RasterTerrain`).

Kilometre-scale rasters (issue 22): a DEM of tens of millions of cells is not read into
memory. When the image is stored uncompressed and contiguously (one strip, or strips /
full-width tiles back to back, no predictor: what GDAL writes by default and what
``missions.synthetic_dem`` writes), the cells are a read-only ``numpy.memmap`` of the
file at the image's offset (tifffile's ``TiffPage.is_final`` says when; an unaligned
offset, as in the bundled Christmas Island file, is fine for numpy). The operating
system pages in the cells that are read: the queries' corner cells and, once per
terrain, the slope scan's sequential pass (``RasterTerrain.max_cell_steps``); those pages
are the file's, shared by every process planning on it and dropped under memory pressure
rather than swapped. Measured on the 25-million-cell synthetic DEM (100 MB): loading a
scenario takes 0.15-0.3 s and 30 MB, a 20 km plan at the paper's budget adds 7 MB of the
process's own memory, and the mapped raster shows as ~95 MB of file-backed resident
pages (the loader before issue 22: 1.5 s and 850 MB, a float64 copy plus NaN masks). A
mapped file must not be rewritten in place while in use (atomic writers, as
``missions.synthetic_dem``'s, replace it instead). Other layouts (compressed, predicted,
narrow tiles) are decoded once into an array of the file's own dtype (4 bytes a cell for
float32: 100 MB for 25 million cells; at most :data:`MAX_DECODED_BYTES`), never widened
to float64. Either way :class:`~planners.terrain.RasterTerrain` keeps the cells as they
are, without a copy.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d

from planners.scenario import Home
from planners.terrain import RasterTerrain

#: Largest raster decoded into memory (compressed or otherwise not memory-mappable
#: layouts): 1 GB, e.g. 250 million float32 cells. A memory-mapped raster costs no memory
#: of its own and is bounded by its file.
MAX_DECODED_BYTES = 2**30


class DemError(ValueError):
    """The raster cannot be read or georeferenced."""


@dataclass(frozen=True, kw_only=True, eq=False)
class GeoRaster:
    """A single-band raster: ``cells[row, col]`` as stored (read-only; a memory map when
    the file allows one), ``nodata`` the file's GDAL_NODATA value (None without one),
    cell centre of (0, 0) at projected (e0, n0), ``cell`` metres, CRS as a pyproj CRS."""

    cells: np.ndarray
    e0: float
    n0: float
    cell_e: float
    cell_n: float
    crs: Any
    path: str
    nodata: float | None = None
    memory_mapped: bool = False

    @property
    def heights(self) -> np.ndarray:
        """The whole raster as float64 with NaN for nodata: a full copy (8 bytes a cell),
        for tools and tests on small rasters."""
        return nodata_as_nan(self.cells, self.nodata)

    def cell_center_projected(self, col: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.e0 + np.asarray(col) * self.cell_e, self.n0 - np.asarray(row) * self.cell_n

    def to_geodetic(self, e: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from pyproj import Transformer

        t = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        lon, lat = t.transform(e, n)
        return np.asarray(lat), np.asarray(lon)

    def from_geodetic(self, lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from pyproj import Transformer

        t = Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)
        e, n = t.transform(lon, lat)
        return np.asarray(e), np.asarray(n)


def _crs_from_geokeys(g: dict[str, Any], path: str) -> Any:
    from pyproj import CRS

    pcs = g.get("ProjectedCSTypeGeoKey")
    code = int(pcs) if pcs is not None else 32767
    if code not in (0, 32767):
        return CRS.from_epsg(code)
    proj = g.get("ProjectionGeoKey")
    name = getattr(proj, "name", str(proj))
    if name.startswith("UTM_zone_"):
        zone, hemi = int(name[9:-1]), name[-1]
        datum = int(g.get("GeogGeodeticDatumGeoKey", 6326))
        # GDA94 (6283) and WGS84 (6326) agree to well under a metre: GRS80 ellipsoid.
        ellps = "GRS80" if datum == 6283 else "WGS84"
        return CRS.from_proj4(f"+proj=utm +zone={zone} {'+south' if hemi == 'S' else ''} "
                              f"+ellps={ellps} +towgs84=0,0,0 +units=m +no_defs")
    raise DemError(f"{path}: unsupported GeoTIFF projection ({name}); need an EPSG code or UTM")


def nodata_as_nan(cells: np.ndarray, nodata: float | None) -> np.ndarray:
    """``cells`` (any shape) as float64 with NaN where nodata or not finite."""
    h = np.array(cells, dtype=float)
    if nodata is not None and math.isfinite(nodata):
        # float32 rasters store -3.4028234e+38 while the tag says -3.402823e+38
        h[np.abs(h - nodata) <= 1e-6 * abs(nodata)] = np.nan
    h[~np.isfinite(h)] = np.nan
    return h


def _cells(tif: Any, page: Any, p: str, memory_map: bool) -> tuple[np.ndarray, bool]:
    """The page's cells without widening: a read-only memory map of the file when the
    image is stored in final form (uncompressed, contiguous), else one decode."""
    if memory_map and page.is_final and page.dtype is not None and page.samplesperpixel == 1:
        end, size = int(page.dataoffsets[0]) + int(page.nbytes), Path(p).stat().st_size
        if end > size:
            raise DemError(f"{p}: truncated: the raster's cells end at byte {end:,}, the file has {size:,}")
        cells = np.memmap(p, dtype=page.dtype.newbyteorder(tif.byteorder), mode="r",
                          offset=int(page.dataoffsets[0]), shape=tuple(page.shape))
        return cells, True
    if page.nbytes > MAX_DECODED_BYTES:  # a small compressed file may declare a huge raster
        raise DemError(f"{p}: a {page.shape[0]:,} x {page.shape[1]:,} raster needs {page.nbytes / 1e9:.1f} GB "
                       f"decoded, more than the {MAX_DECODED_BYTES / 1e9:.1f} GB allowed; store it uncompressed "
                       "(e.g. gdal_translate -co COMPRESS=NONE) to have it memory-mapped")
    cells = page.asarray()
    cells.setflags(write=False)
    return cells, False


def read_geotiff(path: str | Path, *, memory_map: bool = True) -> GeoRaster:
    """Read a single-band projected GeoTIFF DEM (cells memory-mapped when the file's
    layout allows and ``memory_map``; see the module docstring)."""
    import tifffile

    p = str(path)
    log = logging.getLogger("tifffile")
    level = log.level
    log.setLevel(logging.CRITICAL)  # it logs a float64 GDAL_NODATA in float32 files as an error
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # tifffile warns about float64 GDAL_NODATA in float32 files
            with tifffile.TiffFile(p) as tif:
                page = tif.pages[0]
                if len(page.shape) != 2:
                    raise DemError(f"{p}: expected a single-band raster, got shape {tuple(page.shape)}")
                cells, mapped = _cells(tif, page, p, memory_map)
                geo = tif.geotiff_metadata or {}
                nodata_tag = page.tags.get("GDAL_NODATA")  # type: ignore[union-attr]
                nodata = float(str(nodata_tag.value).strip("\x00 ")) if nodata_tag is not None else None
    except DemError:
        raise
    except FileNotFoundError:
        raise DemError(f"{p}: no such file") from None
    except Exception as e:  # tifffile raises many kinds for bad files
        raise DemError(f"{p}: not a readable GeoTIFF ({type(e).__name__}: {e})") from None
    finally:
        log.setLevel(level)
    if not (np.issubdtype(cells.dtype, np.floating) or np.issubdtype(cells.dtype, np.integer)):
        raise DemError(f"{p}: expected real cell values, got {cells.dtype}")
    if min(cells.shape) < 2:
        raise DemError(f"{p}: a DEM needs at least 2x2 cells, got {cells.shape[0]}x{cells.shape[1]}")
    if "ModelPixelScale" not in geo or "ModelTiepoint" not in geo:
        raise DemError(f"{p}: no georeferencing (ModelPixelScale/ModelTiepoint)")
    sx, sy = geo["ModelPixelScale"][:2]
    i, j, _, tie_e, tie_n, _ = geo["ModelTiepoint"][:6]
    area = int(geo.get("GTRasterTypeGeoKey", 1)) == 1  # PixelIsArea: tiepoint at cell corner
    half = 0.5 if area else 0.0
    e0 = tie_e + (half - i) * sx
    n0 = tie_n - (half - j) * sy
    return GeoRaster(cells=cells, e0=float(e0), n0=float(n0), cell_e=float(sx),
                     cell_n=float(sy), crs=_crs_from_geokeys(geo, p), path=p, nodata=nodata,
                     memory_mapped=mapped)


def raster_center_home(r: GeoRaster) -> Home:
    """Home at the raster's central cell, on the ground."""
    nr, nc = r.cells.shape
    ci, cj = (nr - 1) // 2, (nc - 1) // 2
    e, n = r.cell_center_projected(np.array(cj), np.array(ci))
    lat, lon = r.to_geodetic(e, n)
    centre = float(nodata_as_nan(r.cells[ci, cj], r.nodata))
    return Home(lat=float(lat), lon=float(lon), alt=centre if math.isfinite(centre) else _nanmean(r))


def _nanmean(r: GeoRaster) -> float:
    """Mean of the finite cells, a block of rows at a time (no copy of the raster)."""
    total, count = 0.0, 0
    for r0 in range(0, r.cells.shape[0], 256):
        h = nodata_as_nan(r.cells[r0:r0 + 256], r.nodata)
        ok = np.isfinite(h)
        total += float(h[ok].sum())
        count += int(ok.sum())
    return total / count if count else 0.0


def place(r: GeoRaster, home: Home, *, nodata: str | float = "obstacle",
          outside: str | float = "obstacle") -> RasterTerrain:
    """The raster in the local ENU frame of ``home`` (heights relative to ``home.alt``)."""
    # Fit the affine map local (x, y) -> (col, row) at the origin by central differences
    # through the exact chain ENU -> geodetic -> projected (metre steps; error ~1e-9).
    step = 50.0
    xs = np.array([0.0, step, -step, 0.0, 0.0])
    ys = np.array([0.0, 0.0, 0.0, step, -step])
    lat, lon, _ = pymap3d.enu2geodetic(xs, ys, np.zeros(5), home.lat, home.lon, 0.0)
    e, n = r.from_geodetic(lat, lon)
    col = (e - r.e0) / r.cell_e
    row = (r.n0 - n) / r.cell_n
    dcol = ((col[1] - col[2]) / (2 * step), (col[3] - col[4]) / (2 * step))
    drow = ((row[1] - row[2]) / (2 * step), (row[3] - row[4]) / (2 * step))
    return RasterTerrain(cells=r.cells, datum_m=float(home.alt), nodata_value=r.nodata,
                         origin_cell=(float(col[0]), float(row[0])),
                         col_per_m=dcol, row_per_m=drow, cell_size_m=min(r.cell_e, r.cell_n),
                         nodata=nodata, outside=outside, source=r.path)


def terrain_from_table(ctx: Any, t: Any, base_dir: Path | None, home: Home | None) -> tuple[RasterTerrain, Home]:
    """Build the terrain of ``[terrain] dem = ...`` (called by missions.scenarios)."""
    rel = ctx.string(t["dem"], "terrain.dem")
    path = Path(rel) if Path(rel).is_absolute() or base_dir is None else base_dir / rel
    opts: dict[str, Any] = {}
    for key in ("nodata", "outside"):
        if key in t:
            v = t[key]
            if isinstance(v, str):
                if v not in ("obstacle", "clamp") or (key == "nodata" and v == "clamp"):
                    allowed = "'obstacle'" if key == "nodata" else "'obstacle', 'clamp'"
                    raise ctx.err(f"terrain.{key}", f"must be {allowed} or a height, got {v!r}")
                opts[key] = v
            else:
                opts[key] = ctx.num(v, f"terrain.{key}")
    try:
        raster = read_geotiff(path)
    except DemError as e:
        raise ctx.err("terrain.dem", str(e)) from None
    home = home or raster_center_home(raster)
    return place(raster, home, **opts), home
