"""Geofence (mission_type FENCE) and rally points (RALLY) from a scenario.

Inclusion: the scenario's horizontal bounds as a polygon of four vertices, or the
circle around them. Exclusion: one circle per cylinder obstacle. A fence circle is an
infinitely tall column, while a cylinder has a height; a path that flies *over* a
cylinder would breach its exclusion circle, so cylinders the path passes over (its
horizontal projection comes within the circle) get no circle and are listed in
:attr:`FenceResult.overflown`.

Prisms (buildings) and no-fly zones get one exclusion polygon each (their exterior
ring, ``NAV_FENCE_POLYGON_VERTEX_EXCLUSION``, ``param1`` = the vertex count; a courtyard
is excluded with its building, as a fence polygon has no holes), by the same rule:
footprints the path's ground track meets (it flies over a building, or over or under a
zone's band) are left out and listed in :attr:`FenceResult.overflown_polygons`, indices
into ``planners.prisms.prism_set`` (prisms first, then zones). The footprint is widened
by ``margin_m`` (shapely's mitred buffer, which contains the round one).

Items use frame GLOBAL (0) as QGroundControl and MAVSDK write fences; rally points
use GLOBAL_RELATIVE_ALT (3), altitude above the mission's home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from missions.convert import enu_to_geodetic
from missions.items import Cmd, Frame, MissionItem, MissionType
from missions.mission import renumber
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class FenceOptions:
    """What goes into the fence.

    inclusion
        "polygon" (the bounds' four corners, counter-clockwise), "circle" (centred on
        the bounds, through their corners, so no in-bounds path breaches it) or
        "none".
    margin_m
        Added to each cylinder's radius for its exclusion circle: 0 m (the fence is
        the obstacle itself; the planners keep their own clearance).
    exclusions
        Write exclusion circles for the cylinders (True).
    """

    inclusion: Literal["polygon", "circle", "none"] = "polygon"
    margin_m: float = 0.0
    exclusions: bool = True

    def __post_init__(self) -> None:
        if self.inclusion not in ("polygon", "circle", "none"):
            raise ValueError(f"inclusion must be polygon, circle or none, got {self.inclusion!r}")
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0):
            raise ValueError("margin_m must be a finite number >= 0")


@dataclass(frozen=True, kw_only=True)
class FenceResult:
    """Fence items (seq 0..n-1) and the indices of cylinders (and of prisms and zones)
    left out as overflown."""

    items: tuple[MissionItem, ...]
    overflown: tuple[int, ...] = field(default=())
    overflown_polygons: tuple[int, ...] = field(default=())


def _segment_point_distance_2d(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Horizontal distance from points c (k, 2) to the nearest of legs a->b (m, 2): (k,)."""
    d = b - a                                            # (m, 2)
    dd = np.maximum(np.einsum("md,md->m", d, d), 1e-12)
    t = np.clip(np.einsum("kmd,md->km", c[:, None, :] - a[None], d) / dd, 0.0, 1.0)
    nearest = a[None] + t[..., None] * d[None]           # (k, m, 2)
    return np.min(np.linalg.norm(c[:, None, :] - nearest, axis=-1), axis=1)


def overflown_cylinders(scenario: Scenario, path: ArrayLike,
                        margin_m: float = 0.0) -> NDArray[np.bool_]:
    """Boolean (n_cylinders,): the path's ground track comes within radius + margin."""
    centers, radii, _ = scenario.cylinder_arrays
    p = np.asarray(path, dtype=float)[:, :2]
    if len(radii) == 0 or len(p) == 0:
        return np.zeros(len(radii), dtype=bool)
    a, b = (p[:-1], p[1:]) if len(p) > 1 else (p, p)
    return _segment_point_distance_2d(a, b, centers) < radii + margin_m


def overflown_polygons(scenario: Scenario, path: ArrayLike, margin_m: float = 0.0) -> NDArray[np.bool_]:
    """Boolean (n_prisms + n_zones,): the path's ground track meets the footprint (within
    ``margin_m``)."""
    import shapely

    from planners.prisms import prism_set

    ps = prism_set(scenario)
    p = np.asarray(path, dtype=float)[:, :2]
    if ps is None or len(p) == 0:
        return np.zeros(0 if ps is None else len(ps), dtype=bool)
    track = shapely.LineString(p) if len(p) > 1 and np.ptp(p, axis=0).any() else shapely.Point(p[0])
    near: NDArray[np.bool_] = np.asarray(shapely.dwithin(track, ps.polygons, margin_m), dtype=bool)
    return near


def _polygon_exclusions(scenario: Scenario, keep: NDArray[np.bool_], margin_m: float) -> list[MissionItem]:
    import shapely

    from planners.prisms import prism_set

    ps = prism_set(scenario)
    if ps is None:
        return []
    out: list[MissionItem] = []
    for i in np.flatnonzero(keep):
        poly = ps.polygons[i]
        if margin_m > 0:
            poly = shapely.buffer(poly, margin_m, join_style="mitre", mitre_limit=10.0)
        ring = np.asarray(poly.exterior.coords, dtype=float)[:-1]
        lat, lon, _ = enu_to_geodetic(scenario.home, np.column_stack([ring, np.zeros(len(ring))]))
        out += [MissionItem(seq=0, command=Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, frame=Frame.GLOBAL,
                            param1=float(len(ring)), x=float(la), y=float(lo), mission_type=MissionType.FENCE)
                for la, lo in zip(lat, lon, strict=True)]
    return out


def fence_items(scenario: Scenario, *, path: ArrayLike | None = None,
                options: FenceOptions | None = None) -> FenceResult:
    """FENCE items for ``scenario``; with ``path``, cylinders it overflies are skipped."""
    opt = options or FenceOptions()
    home = scenario.home
    out: list[MissionItem] = []
    (x0, x1), (y0, y1) = scenario.bounds.x, scenario.bounds.y
    if opt.inclusion == "polygon":
        corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        lat, lon, _ = enu_to_geodetic(home, corners)
        out += [MissionItem(seq=0, command=Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            frame=Frame.GLOBAL, param1=4.0, x=float(la), y=float(lo),
                            mission_type=MissionType.FENCE) for la, lo in zip(lat, lon, strict=True)]
    elif opt.inclusion == "circle":
        lat, lon, _ = enu_to_geodetic(home, [(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        out.append(MissionItem(seq=0, command=Cmd.NAV_FENCE_CIRCLE_INCLUSION,
                               frame=Frame.GLOBAL, param1=math.hypot(x1 - x0, y1 - y0) / 2,
                               x=float(lat), y=float(lon), mission_type=MissionType.FENCE))
    skipped: tuple[int, ...] = ()
    centers, radii, _ = scenario.cylinder_arrays
    if opt.exclusions and len(radii):
        keep = np.ones(len(radii), dtype=bool)
        if path is not None:
            over = overflown_cylinders(scenario, path, opt.margin_m)
            keep = ~over
            skipped = tuple(int(i) for i in np.flatnonzero(over))
        pts = np.column_stack([centers, np.zeros(len(radii))])
        lat, lon, _ = enu_to_geodetic(home, pts)
        out += [MissionItem(seq=0, command=Cmd.NAV_FENCE_CIRCLE_EXCLUSION, frame=Frame.GLOBAL,
                            param1=float(radii[i] + opt.margin_m), x=float(lat[i]),
                            y=float(lon[i]), mission_type=MissionType.FENCE)
                for i in np.flatnonzero(keep)]
    skipped_polys: tuple[int, ...] = ()
    n_polys = len(scenario.prisms) + len(scenario.no_fly_zones)
    if opt.exclusions and n_polys:
        keep_p = np.ones(n_polys, dtype=bool)
        if path is not None:
            over_p = overflown_polygons(scenario, path, opt.margin_m)
            keep_p = ~over_p
            skipped_polys = tuple(int(i) for i in np.flatnonzero(over_p))
        out += _polygon_exclusions(scenario, keep_p, opt.margin_m)
    return FenceResult(items=renumber(out), overflown=skipped, overflown_polygons=skipped_polys)


def rally_items(scenario: Scenario, points: ArrayLike, *,
                home_local: ArrayLike) -> tuple[MissionItem, ...]:
    """RALLY items at local ``points`` (k, 3); altitudes relative to ``home_local``."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    lat, lon, _ = enu_to_geodetic(scenario.home, p)
    rel = p[:, 2] - float(np.asarray(home_local, dtype=float)[2])
    return tuple(MissionItem(seq=k, command=Cmd.NAV_RALLY_POINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                             x=float(lat[k]), y=float(lon[k]), z=float(rel[k]),
                             mission_type=MissionType.RALLY) for k in range(len(p)))


__all__ = ["FenceOptions", "FenceResult", "fence_items", "overflown_cylinders", "overflown_polygons",
           "rally_items"]
