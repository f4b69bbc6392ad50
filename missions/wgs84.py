"""Scenarios written in WGS84: lat/lon positions, altitudes AMSL or above ground.

A scenario file with ``frame = "wgs84"`` gives every horizontal position as
``[lat, lon]`` (degrees, WGS84) and every altitude in ``altitude_reference`` (``"amsl"``,
metres above mean sea level, the default; or ``"agl"``, metres above the ground).
:func:`to_local` turns such a document into the local ENU document the planners use
(the same keys, metres), so one validator checks both. Conversion is
:func:`missions.convert.geodetic_to_enu`, the exporter's inverse (pymap3d on the WGS84
ellipsoid horizontally; altitude is not bent by the curvature: ``z = alt - home.alt``),
so a planned path exported to a mission lands on the lat/lon it was planned at.

Keys in the WGS84 form (local form in ``missions.scenarios``)::

    frame = "wgs84"
    altitude_reference = "agl"            # or "amsl" (default)
    home = {lat, lon, alt}                # optional: the bounds' centre at 0 m AMSL
    bounds = {lat = [s, n], lon = [w, e], alt = [lo, hi]}
    start = [lat, lon, alt]  goal = [lat, lon, alt]
    obstacles = [{center = [lat, lon], radius, height}]          # height above ground
    prisms = [{vertices = [[lat, lon], ...], holes = [...], height}]  # or zmin, zmax
    no_fly_zones = [{vertices = [[lat, lon], ...], zmin, zmax}]    # band optional
    radars = [{center = [lat, lon, alt], radius}]

Choices where the data is silent:

* Above-ground altitudes are taken over the terrain under the point (flat ground
  ``z = 0`` without terrain); a prism's ``height`` (and AGL ``zmin``/``zmax``) over the
  lowest ground under its vertices for the bottom and the highest for the top, so the
  solid covers the building on a slope; the bounds' lower altitude over the lowest and
  the upper over the highest ground of a 65 x 65 grid over the box.
* The bounds' lat/lon box becomes the smallest local box holding its corners and edge
  midpoints (at city scale the box's edges bend by millimetres).
* Moving obstacles and timed zones have local-frame motion parameters and are refused
  in the WGS84 form. The ``terrain`` table passes through as it is: a DEM is placed by
  its own CRS; analytic peaks and grids stay in local metres around home.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from missions.convert import geodetic_to_enu
from planners.scenario import Home

FRAMES = ("local", "wgs84")
_BOUNDS_GRID = 65
REFERENCES = ("amsl", "agl")
_LOCAL_ONLY = ("moving_obstacles", "timed_zones")

Ground = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _latlon(ctx: Any, v: Any, key: str) -> tuple[float, float]:
    lat, lon = ctx.vec(v, key, 2)
    if not -90 <= lat <= 90:
        raise ctx.err(key, f"latitude {lat} is outside [-90, 90]")
    if not -180 <= lon <= 180:
        raise ctx.err(key, f"longitude {lon} is outside [-180, 180]")
    return lat, lon


def _ring(ctx: Any, v: Any, key: str) -> np.ndarray:
    if not isinstance(v, list) or len(v) < 3:
        raise ctx.err(key, "expected a list of at least 3 [lat, lon] vertices")
    return np.array([_latlon(ctx, p, f"{key}[{i}]") for i, p in enumerate(v)])


class _Frame:
    """The local frame of one document: home and the ground for AGL altitudes."""

    def __init__(self, ctx: Any, home: Home, agl: bool, ground: Ground | None) -> None:
        self.ctx, self.home, self.agl, self.ground_fn = ctx, home, agl, ground

    def xy(self, ll: np.ndarray) -> np.ndarray:
        ll = np.atleast_2d(ll)
        return geodetic_to_enu(self.home, ll[:, 0], ll[:, 1], np.full(len(ll), self.home.alt))[:, :2]

    def ground(self, xy: np.ndarray) -> np.ndarray:
        if self.ground_fn is None:
            return np.zeros(len(xy))
        return np.asarray(self.ground_fn(xy[:, 0], xy[:, 1]), dtype=float)

    def z(self, alt: float, xy: np.ndarray, pick: Callable[[np.ndarray], float] = np.min) -> float:
        """Local z of an altitude in the document's reference over the points ``xy``."""
        if not self.agl:
            return alt - self.home.alt
        g = self.ground(xy)
        if not np.isfinite(g).all():
            return alt + float(pick(g[np.isfinite(g)])) if np.isfinite(g).any() else alt
        return alt + float(pick(g))

    def point(self, v: Any, key: str) -> list[float]:
        lat, lon, alt = self.ctx.vec(v, key, 3)
        _latlon(self.ctx, [lat, lon], key)
        xy = self.xy(np.array([lat, lon]))
        return [float(xy[0, 0]), float(xy[0, 1]), self.z(alt, xy)]


def home_of(ctx: Any, d: Mapping[str, Any]) -> Home:
    """The document's home, or the centre of its bounds at 0 m AMSL."""
    if "home" in d:
        h = ctx.table(d["home"], "home")
        ctx.keys(h, "home", {"lat", "lon", "alt"}, {"lat", "lon", "alt"})
        lat, lon = _latlon(ctx, [h["lat"], h["lon"]], "home")
        return Home(lat=lat, lon=lon, alt=ctx.num(h["alt"], "home.alt"))
    b = ctx.table(d.get("bounds"), "bounds")
    lat = ctx.vec(b.get("lat"), "bounds.lat", 2)
    lon = ctx.vec(b.get("lon"), "bounds.lon", 2)
    return Home(lat=sum(lat) / 2, lon=sum(lon) / 2, alt=0.0)


def reference(ctx: Any, d: Mapping[str, Any]) -> str:
    ref = d.get("altitude_reference", "amsl")
    if ref not in REFERENCES:
        raise ctx.err("altitude_reference", f"must be 'amsl' or 'agl', got {ref!r}")
    return str(ref)


def to_local(ctx: Any, d: Mapping[str, Any], home: Home, ground: Ground | None) -> dict[str, Any]:
    """The local-frame document of a WGS84 one (``frame`` and ``altitude_reference``
    consumed; ``terrain``, ``altitude``, ``cost``, ``vehicle`` passed through)."""
    for k in _LOCAL_ONLY:
        if k in d:
            raise ctx.err(k, "not supported in a wgs84 scenario (their motion is in local metres)")
    f = _Frame(ctx, home, reference(ctx, d) == "agl", ground)
    out: dict[str, Any] = {k: v for k, v in d.items() if k not in ("frame", "altitude_reference")}
    out["home"] = {"lat": home.lat, "lon": home.lon, "alt": home.alt}
    out["bounds"] = _bounds(ctx, f, ctx.table(d["bounds"], "bounds"))
    for k in ("start", "goal"):
        out[k] = f.point(d[k], k)
    if "obstacles" in d:
        out["obstacles"] = [_cylinder(ctx, f, o, f"obstacles[{i}]")
                            for i, o in enumerate(ctx.items(d["obstacles"], "obstacles"))]
    if "radars" in d:
        out["radars"] = [{**r, "center": f.point(r.get("center"), f"radars[{i}].center")}
                         for i, r in enumerate(ctx.items(d["radars"], "radars"))]
    for key in ("prisms", "no_fly_zones"):
        if key in d:
            out[key] = [_polygon(ctx, f, p, f"{key}[{i}]", prism=key == "prisms")
                        for i, p in enumerate(ctx.items(d[key], key))]
    return out


def _bounds(ctx: Any, f: _Frame, b: Mapping[str, Any]) -> dict[str, list[float]]:
    ctx.keys(b, "bounds", {"lat", "lon", "alt"}, {"lat", "lon", "alt"})
    (s, n), (w, e) = ctx.vec(b["lat"], "bounds.lat", 2), ctx.vec(b["lon"], "bounds.lon", 2)
    for key, lo, hi in (("bounds.lat", s, n), ("bounds.lon", w, e)):
        if not lo < hi:
            raise ctx.err(key, f"lower bound {lo} must be below upper bound {hi}")
    _latlon(ctx, [s, w], "bounds")
    _latlon(ctx, [n, e], "bounds")
    lat = np.array([s, s, s, (s + n) / 2, n, n, n, (s + n) / 2])
    lon = np.array([w, (w + e) / 2, e, e, e, (w + e) / 2, w, w])
    xy = f.xy(np.column_stack([lat, lon]))
    lo_alt, hi_alt = ctx.vec(b["alt"], "bounds.alt", 2)
    x0, x1, y0, y1 = (float(xy[:, 0].min()), float(xy[:, 0].max()),
                      float(xy[:, 1].min()), float(xy[:, 1].max()))
    gx, gy = np.meshgrid(np.linspace(x0, x1, _BOUNDS_GRID), np.linspace(y0, y1, _BOUNDS_GRID))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    return {"x": [x0, x1], "y": [y0, y1],
            "z": [f.z(lo_alt, grid, np.min), f.z(hi_alt, grid, np.max)]}


def _cylinder(ctx: Any, f: _Frame, o: Mapping[str, Any], key: str) -> dict[str, Any]:
    xy = f.xy(np.array(_latlon(ctx, o.get("center"), f"{key}.center")))
    out = {**o, "center": [float(xy[0, 0]), float(xy[0, 1])]}
    if "height" in o:  # above the ground under the centre (a cylinder stands on z = 0)
        out["height"] = ctx.num(o["height"], f"{key}.height", positive=True) + float(
            max(f.ground(xy)[0], 0.0) if f.ground_fn is not None else 0.0)
    return out


def _polygon(ctx: Any, f: _Frame, p: Mapping[str, Any], key: str, *, prism: bool) -> dict[str, Any]:
    out = dict(p)
    ring = _ring(ctx, p.get("vertices"), f"{key}.vertices")
    xy = f.xy(ring)
    out["vertices"] = xy.tolist()
    if "holes" in p:
        if not isinstance(p["holes"], list):
            raise ctx.err(f"{key}.holes", "expected a list of rings")
        out["holes"] = [f.xy(_ring(ctx, h, f"{key}.holes[{j}]")).tolist()
                        for j, h in enumerate(p["holes"])]
    g = f.ground(xy)
    g = g[np.isfinite(g)] if np.isfinite(g).any() else np.zeros(1)
    if prism and "height" in p:  # a building's height is above the ground
        out.pop("height")
        base = float(g.min())
        out["zmin"] = base if base != 0.0 else 0.0
        out["zmax"] = float(g.max()) + ctx.num(p["height"], f"{key}.height", positive=True)
        if "zmin" in p or "zmax" in p:
            raise ctx.err(key, "give 'height' or 'zmin' and 'zmax', not both")
        return out
    for k, pick in (("zmin", np.min), ("zmax", np.max)):
        if k in p:
            out[k] = f.z(ctx.num(p[k], f"{key}.{k}"), xy, pick)
    return out


__all__ = ["FRAMES", "REFERENCES", "home_of", "reference", "to_local"]
