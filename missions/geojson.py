"""GeoJSON (RFC 7946) buildings and no-fly zones in, a WGS84 scenario document out.

``loads(text, options)`` reads a FeatureCollection of Polygon / MultiPolygon features and
returns the scenario document (``frame = "wgs84"``, ``altitude_reference = "agl"``, see
``missions.wgs84``) that ``uavplan import city.geojson --out city.toml`` writes. Pure:
no file is opened here (the pipeline reads with ``missions.limits.read_input``).

Layers: a feature whose ``layer_property`` (default ``"layer"``) is one of
:data:`NO_FLY_LAYERS` is a no-fly zone (band from its ``zmin``/``zmax`` properties, metres
above ground, each optional); every other feature is a building whose height (metres
above ground) is its ``height_property`` (default ``"height"``, OpenStreetMap's key; a
number or a numeric string such as ``"12.5"`` or ``"12.5 m"``) and whose base is its
``min_height`` (OpenStreetMap's key for a raised part, default 0). A MultiPolygon gives
one prism (or zone) per part, all with the feature's name.

Every problem is one line naming the feature: not a FeatureCollection, a geometry that
is not a (Multi)Polygon, an open ring (RFC 7946 3.1.6: the first and last positions are
equal), fewer than four positions, a self-intersecting or otherwise invalid polygon
(shapely's ``is_valid_reason``), a missing or non-positive height, a non-WGS84 ``crs``.

Defaults where the data is silent (all options of :class:`ImportOptions`):

* bounds: the features' extent widened by ``margin_m`` = 50 m (room to fly round the
  outermost buildings), from the ground to ``ceiling_m`` = 120 m above it (the common
  limit of open-category drone flight: EU 2019/947 and FAA Part 107's 400 ft) or
  10 m above the tallest building, whichever is higher;
* start and goal: the south-west and north-east corners of the features' extent, half
  the margin outside it, at ``cruise_alt_m`` = 20 m above ground (below most city
  roofs, so a plan must go round the buildings); give ``start``/``goal`` to choose;
* home: the start's position on the ground at ``home_alt_m`` = 0 m AMSL (set it to the
  site's ground elevation so that AMSL mission altitudes are right).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from missions import limits

#: Values of the layer property that make a feature a no-fly zone.
NO_FLY_LAYERS = ("no_fly", "no-fly", "nofly", "no_fly_zone", "no-fly-zone", "nfz")
_CRS84 = ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84", "EPSG:4326",
          "urn:ogc:def:crs:EPSG::4326")
_NUMBER = re.compile(r"^\s*([+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)\s*(m)?\s*$")


class GeoJSONError(ValueError):
    """A GeoJSON input that cannot be a city (one line, naming the feature)."""


@dataclass(frozen=True, kw_only=True)
class ImportOptions:
    """How features become a scenario (see the module docstring for the defaults)."""

    name: str = "city"
    height_property: str = "height"
    base_property: str = "min_height"
    layer_property: str = "layer"
    name_property: str = "name"
    margin_m: float = 50.0
    ceiling_m: float = 120.0
    cruise_alt_m: float = 20.0
    home_alt_m: float = 0.0
    start: tuple[float, float, float] | None = None  # lat, lon, m above ground
    goal: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for k in ("margin_m", "ceiling_m", "cruise_alt_m"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{k} must be a finite number >= 0, got {v}")


def polygon_problem(exterior: np.ndarray, holes: Sequence[np.ndarray] = ()) -> str:
    """``""`` when the rings (k, 2) make a valid polygon with an area, else why not."""
    import shapely

    try:
        poly = shapely.Polygon(exterior, holes=list(holes) or None)
    except (ValueError, shapely.errors.GEOSException) as e:
        return f"not a polygon ({e})"
    if not shapely.is_valid(poly):
        reason = shapely.is_valid_reason(poly)
        m = re.match(r"^(.*?)\[([-0-9.eE+]+) ([-0-9.eE+]+)\]$", reason)
        if m:
            what = m.group(1).strip().lower()
            what = "self-intersecting" if "self-intersection" in what else what
            return f"{what} near ({float(m.group(2)):.7g}, {float(m.group(3)):.7g})"
        return reason.lower()
    if not poly.area > 0:
        return "has no area (its vertices are collinear)"
    return ""


def _height(v: Any) -> float | None:
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        m = _NUMBER.match(v)
        return float(m.group(1)) if m else None
    return None


def _where(i: int, props: Mapping[str, Any], opt: ImportOptions) -> str:
    name = props.get(opt.name_property)
    return f"features[{i}] ({str(name)[:40]!r})" if isinstance(name, str) and name else f"features[{i}]"


def _ring(where: str, ring: Any, j: int) -> np.ndarray:
    label = "exterior ring" if j == 0 else f"hole {j}"
    if not isinstance(ring, list) or not all(isinstance(p, list) and len(p) in (2, 3) for p in ring):
        raise GeoJSONError(f"{where}: {label} is not a list of [lon, lat] positions")
    pts = []
    for p in ring:
        if not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p):
            raise GeoJSONError(f"{where}: {label} has a position that is not finite numbers: {p!r:.40}")
        pts.append((float(p[0]), float(p[1])))
    if len(pts) > 0 and pts[0] != pts[-1]:
        raise GeoJSONError(f"{where}: {label} is open (its last position must repeat the first, "
                           "RFC 7946 3.1.6)")
    if len(pts) < 4:
        raise GeoJSONError(f"{where}: {label} has {len(pts)} positions, a closed ring needs at least 4")
    a = np.array(pts[:-1])
    if not ((-180 <= a[:, 0]) & (a[:, 0] <= 180) & (-90 <= a[:, 1]) & (a[:, 1] <= 90)).all():
        raise GeoJSONError(f"{where}: {label} has a position outside lon [-180, 180], lat [-90, 90]")
    return a


def _polygons(where: str, geom: Any) -> list[list[np.ndarray]]:
    """The (lon, lat) rings of each polygon of a Polygon or MultiPolygon geometry."""
    if not isinstance(geom, Mapping):
        raise GeoJSONError(f"{where}: no geometry")
    kind = geom.get("type")
    coords = geom.get("coordinates")
    if kind == "Polygon":
        parts = [coords]
    elif kind == "MultiPolygon" and isinstance(coords, list):
        parts = coords
    else:
        raise GeoJSONError(f"{where}: geometry {str(kind)[:30]!r} is not a Polygon or MultiPolygon")
    out = []
    for k, part in enumerate(parts):
        w = where if len(parts) == 1 else f"{where} part {k}"
        if not isinstance(part, list) or not part:
            raise GeoJSONError(f"{w}: a polygon needs at least its exterior ring")
        rings = [_ring(w, r, j) for j, r in enumerate(part)]
        if sum(len(r) for r in rings) > 10_000:
            raise GeoJSONError(f"{w}: more than 10,000 vertices")
        why = polygon_problem(rings[0], rings[1:])
        if why:
            raise GeoJSONError(f"{w}: polygon is not valid: {why} (lon, lat)")
        out.append(rings)
    return out


def _features(doc: Any) -> list[Mapping[str, Any]]:
    if not isinstance(doc, Mapping):
        raise GeoJSONError("not a GeoJSON object (expected a FeatureCollection)")
    crs = doc.get("crs")
    if crs is not None:  # RFC 7946 dropped 'crs'; the 2008 form may name another CRS
        name = crs.get("properties", {}).get("name") if isinstance(crs, Mapping) else None
        if name not in _CRS84:
            raise GeoJSONError(f"crs {str(name)[:60]!r} is not WGS84 longitude/latitude (RFC 7946 4)")
    if doc.get("type") == "Feature":
        return [doc]
    if doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        raise GeoJSONError(f"type {str(doc.get('type'))[:30]!r}: expected a FeatureCollection")
    feats = doc["features"]
    if len(feats) > limits.MAX_OBSTACLES:
        raise GeoJSONError(f"{len(feats):,} features, more than the {limits.MAX_OBSTACLES:,} "
                           "obstacles a scenario may have")
    for i, f in enumerate(feats):
        if not isinstance(f, Mapping) or f.get("type") != "Feature":
            raise GeoJSONError(f"features[{i}]: not a Feature")
    return feats


def layers(doc: Any, opt: ImportOptions) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(prisms, no-fly zones) of a parsed GeoJSON document as WGS84 scenario tables."""
    prisms: list[dict[str, Any]] = []
    zones: list[dict[str, Any]] = []
    for i, f in enumerate(_features(doc)):
        props = f.get("properties") or {}
        if not isinstance(props, Mapping):
            raise GeoJSONError(f"features[{i}]: properties is not an object")
        where = _where(i, props, opt)
        name = props.get(opt.name_property)
        base: dict[str, Any] = {"name": str(name)[:200]} if isinstance(name, str) and name else {}
        parts = _polygons(where, f.get("geometry"))
        is_zone = str(props.get(opt.layer_property, "")).lower() in NO_FLY_LAYERS
        if is_zone:
            for k in ("zmin", "zmax"):
                if k in props:
                    v = _height(props[k])
                    if v is None or not math.isfinite(v):
                        raise GeoJSONError(f"{where}: {k} {props[k]!r:.30} is not a number of metres")
                    base[k] = v
            if "zmin" in base and "zmax" in base and not base["zmin"] < base["zmax"]:
                raise GeoJSONError(f"{where}: zmin {base['zmin']:g} must be below zmax {base['zmax']:g}")
        else:
            if opt.height_property not in props:
                raise GeoJSONError(f"{where}: no {opt.height_property!r} property "
                                   "(the building's height; --height-property names another)")
            h = _height(props[opt.height_property])
            if h is None or not math.isfinite(h) or h <= 0:
                raise GeoJSONError(f"{where}: {opt.height_property} {props[opt.height_property]!r:.30} "
                                   "is not a positive number of metres")
            lo = _height(props.get(opt.base_property, 0)) if opt.base_property in props else 0.0
            if lo is None or not (math.isfinite(lo) and 0 <= lo < h):
                raise GeoJSONError(f"{where}: {opt.base_property} {props[opt.base_property]!r:.30} must be "
                                   f"a number of metres from 0 to below the height {h:g}")
            base.update({"height": h} if lo == 0 else {"zmin": lo, "zmax": h})
        for rings in parts:
            t = dict(base, vertices=_latlon(rings[0]))
            if len(rings) > 1:
                t["holes"] = [_latlon(r) for r in rings[1:]]
            (zones if is_zone else prisms).append(t)
    if not prisms and not zones:
        raise GeoJSONError("no features: nothing to import")
    return prisms, zones


def _latlon(ring: np.ndarray) -> list[list[float]]:
    return [[float(lat), float(lon)] for lon, lat in ring]


def scenario_document(doc: Any, opt: ImportOptions) -> dict[str, Any]:
    """The WGS84 scenario document (TOML keys of ``missions.scenarios``) of a city."""
    import pymap3d

    prisms, zones = layers(doc, opt)
    allv = np.array([v for t in (*prisms, *zones) for v in t["vertices"]])
    s, w = allv.min(axis=0)
    n, e = allv.max(axis=0)
    lat0, lon0 = (s + n) / 2, (w + e) / 2

    def offset(lat: float, lon: float, de: float, dn: float) -> list[float]:
        la, lo, _ = pymap3d.enu2geodetic(de, dn, 0.0, lat, lon, 0.0)
        return [float(la), float(lo)]

    m = opt.margin_m
    south_west = offset(s, w, -m, -m)
    north_east = offset(n, e, m, m)
    start = list(opt.start) if opt.start else [*offset(s, w, -m / 2, -m / 2), opt.cruise_alt_m]
    goal = list(opt.goal) if opt.goal else [*offset(n, e, m / 2, m / 2), opt.cruise_alt_m]
    tallest = max((t.get("height", t.get("zmax", 0.0)) for t in prisms), default=0.0)
    top = max(opt.ceiling_m, tallest + 10.0, start[2] + 10.0, goal[2] + 10.0)
    out: dict[str, Any] = {
        "name": opt.name, "kind": "obstacles",
        "description": f"{len(prisms)} buildings and {len(zones)} no-fly zones imported from GeoJSON "
                       f"around ({lat0:.5f}, {lon0:.5f})",
        "frame": "wgs84", "altitude_reference": "agl",
        "home": {"lat": start[0], "lon": start[1], "alt": opt.home_alt_m},
        "bounds": {"lat": [min(south_west[0], start[0], goal[0]), max(north_east[0], start[0], goal[0])],
                   "lon": [min(south_west[1], start[1], goal[1]), max(north_east[1], start[1], goal[1])],
                   "alt": [0.0, float(top)]},
        "start": start, "goal": goal,
    }
    if prisms:
        out["prisms"] = prisms
    if zones:
        out["no_fly_zones"] = zones
    return out


def loads(text: str, opt: ImportOptions | None = None) -> dict[str, Any]:
    """The WGS84 scenario document of GeoJSON ``text`` (GeoJSONError: one line)."""
    try:
        limits.check_nesting(text, "JSON")
        doc = json.loads(text)
    except limits.LimitError as e:
        raise GeoJSONError(str(e)) from None
    except (json.JSONDecodeError, RecursionError) as e:
        raise GeoJSONError(f"invalid JSON: {e}") from None
    return scenario_document(doc, opt or ImportOptions())


__all__ = ["GeoJSONError", "ImportOptions", "NO_FLY_LAYERS", "layers", "loads", "polygon_problem",
           "scenario_document"]
