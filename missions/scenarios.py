"""Scenario files: TOML in, a frozen :class:`planners.scenario.Scenario` out.

The TOML keys are the contract (issue 2); ``scenario_to_dict`` gives the same keys back,
so ``show --json`` output, TOML and the dataclass round-trip. Validation is strict:
unknown keys, wrong types, NaN/inf, negative sizes, start or goal out of bounds, inside
an obstacle or under the terrain all raise :class:`ScenarioError` with one line that
names the file, the key and the problem.

Bundled scenarios live in ``missions/data/*.toml`` and are addressable by name
(``map1``, ``env3``, ...) anywhere a file path is accepted.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from missions import limits
from planners.scenario import (
    AltitudeBand,
    Bounds,
    CostParams,
    Cylinder,
    Home,
    MovingObstacle,
    NoFlyZone,
    Prism,
    Radar,
    Scenario,
    TimedZone,
    VehicleLimits,
)
from planners.terrain import GridTerrain, Peak, PeakTerrain, RasterTerrain

DATA = "data"


class ScenarioError(ValueError):
    """A scenario file is malformed or describes an impossible problem."""


# --------------------------------------------------------------------------- helpers
class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, key: str, problem: str) -> ScenarioError:
        where = f"{self.source}: " if self.source else ""
        if not key.isprintable():  # a key with a newline or control character: quote it
            key = repr(key)
        return ScenarioError(f"{where}{key}: {problem}" if key else f"{where}{problem}")

    def table(self, v: Any, key: str) -> Mapping[str, Any]:
        if not isinstance(v, Mapping):
            raise self.err(key, f"expected a table, got {_tname(v)}")
        return v

    def keys(self, t: Mapping[str, Any], key: str, allowed: set[str], required: set[str]) -> None:
        for k in t:
            if k not in allowed:
                raise self.err(f"{key}.{k}" if key else k,
                               f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for k in sorted(required):
            if k not in t:
                raise self.err(f"{key}.{k}" if key else k, "missing")

    def num(self, v: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(key, f"expected a number, got {_tname(v)}")
        f = float(v)
        if not math.isfinite(f):
            raise self.err(key, f"must be finite, got {v}")
        if positive and f <= 0:
            raise self.err(key, f"must be > 0, got {v}")
        if nonneg and f < 0:
            raise self.err(key, f"must be >= 0, got {v}")
        return f

    def vec(self, v: Any, key: str, n: int) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            raise self.err(key, f"expected a list of {n} numbers, got {_short(v)}")
        return tuple(self.num(x, f"{key}[{i}]") for i, x in enumerate(v))

    def string(self, v: Any, key: str) -> str:
        if not isinstance(v, str):
            raise self.err(key, f"expected a string, got {_tname(v)}")
        return v

    def items(self, v: Any, key: str) -> list[Mapping[str, Any]]:
        if not isinstance(v, list):
            raise self.err(key, f"expected an array of tables, got {_tname(v)}")
        return [self.table(x, f"{key}[{i}]") for i, x in enumerate(v)]


def _tname(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a float", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) < 40 else s[:37] + "..."


def _dataclass_from(ctx: _Ctx, cls: type, t: Mapping[str, Any], key: str) -> Any:
    """Build a flat dataclass of numbers/bools/tuples from a table, checking each key."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    ctx.keys(t, key, set(fields), set())
    kw: dict[str, Any] = {}
    for k, v in t.items():
        default = fields[k].default
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise ctx.err(f"{key}.{k}", f"expected true or false, got {_tname(v)}")
            kw[k] = v
        elif isinstance(default, tuple):
            kw[k] = ctx.vec(v, f"{key}.{k}", len(default))
        else:
            kw[k] = ctx.num(v, f"{key}.{k}")
    try:
        return cls(**kw)
    except ValueError as e:
        raise ctx.err(key, str(e)) from None


# --------------------------------------------------------------------------- parsing
_TOP = {"name", "kind", "description", "bounds", "start", "goal", "home", "terrain", "obstacles",
        "radars", "moving_obstacles", "timed_zones", "altitude", "cost", "vehicle",
        "frame", "altitude_reference", "prisms", "no_fly_zones", "fleet"}


def scenario_from_dict(d: Mapping[str, Any], *, source: str = "",
                       base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML/JSON document and build the Scenario."""
    ctx = _Ctx(source)
    ctx.table(d, "")
    ctx.keys(d, "", _TOP, {"name", "kind", "bounds", "start", "goal"})
    if "fleet" in d:  # several vehicles (issue 23): checked here, read by missions.fleetfile
        from missions.fleetfile import scenario_fleet

        scenario_fleet(ctx, d)
    pre_terrain = None
    frame = d.get("frame", "local")
    if frame == "wgs84":  # lat/lon in, the local document out (missions.wgs84)
        d, pre_terrain = _from_wgs84(ctx, d, base_dir)
    elif frame != "local":
        raise ctx.err("frame", f"must be 'local' or 'wgs84', got {_short(frame)}")
    elif "altitude_reference" in d:
        raise ctx.err("altitude_reference", "applies to frame = 'wgs84' only")
    name = ctx.string(d["name"], "name")
    kind = ctx.string(d["kind"], "kind")
    if kind not in ("terrain", "obstacles"):
        raise ctx.err("kind", f"must be 'terrain' or 'obstacles', got {kind!r}")

    b = ctx.table(d["bounds"], "bounds")
    ctx.keys(b, "bounds", {"x", "y", "z"}, {"x", "y", "z"})
    lims = {}
    for ax in "xyz":
        lo, hi = ctx.vec(b[ax], f"bounds.{ax}", 2)
        if not lo < hi:
            raise ctx.err(f"bounds.{ax}", f"lower bound {lo} must be below upper bound {hi}")
        if max(abs(lo), abs(hi)) > limits.MAX_DISTANCE_FROM_HOME_M:
            raise ctx.err(f"bounds.{ax}", f"[{lo:g}, {hi:g}] reaches beyond the "
                          f"{limits.MAX_DISTANCE_FROM_HOME_M:g} m from home a scenario may span")
        lims[ax] = (lo, hi)
    bounds = Bounds(x=lims["x"], y=lims["y"], z=lims["z"])

    home: Home | None = None
    if "home" in d:
        h = ctx.table(d["home"], "home")
        ctx.keys(h, "home", {"lat", "lon", "alt"}, {"lat", "lon", "alt"})
        lat, lon, alt = (ctx.num(h[k], f"home.{k}") for k in ("lat", "lon", "alt"))
        if not -90 <= lat <= 90:
            raise ctx.err("home.lat", f"must be within [-90, 90], got {lat}")
        if not -180 <= lon <= 180:
            raise ctx.err("home.lon", f"must be within [-180, 180], got {lon}")
        home = Home(lat=lat, lon=lon, alt=alt)

    terrain = None
    if pre_terrain is not None:
        terrain = pre_terrain
    elif "terrain" in d:
        terrain, home = _terrain(ctx, ctx.table(d["terrain"], "terrain"), base_dir, home)
    if home is None:
        raise ctx.err("home", "missing (only a DEM scenario may leave it out: its raster's centre is used)")

    n_obstacles = sum(len(d[k]) for k in ("obstacles", "radars", "moving_obstacles", "timed_zones",
                                          "prisms", "no_fly_zones")
                      if isinstance(d.get(k), list))
    if n_obstacles > limits.MAX_OBSTACLES:  # before building any of them
        raise ctx.err("obstacles", f"{n_obstacles:,} obstacles, radars and moving obstacles, more than "
                      f"the {limits.MAX_OBSTACLES:,} a scenario may have")
    obstacles = []
    for i, o in enumerate(ctx.items(d.get("obstacles", []), "obstacles")):
        k = f"obstacles[{i}]"
        ctx.keys(o, k, {"center", "radius", "height"}, {"center", "radius", "height"})
        obstacles.append(Cylinder(center=ctx.vec(o["center"], f"{k}.center", 2),  # type: ignore[arg-type]
                                  radius=ctx.num(o["radius"], f"{k}.radius", positive=True),
                                  height=ctx.num(o["height"], f"{k}.height", positive=True)))
    radars = []
    for i, r in enumerate(ctx.items(d.get("radars", []), "radars")):
        k = f"radars[{i}]"
        ctx.keys(r, k, {"center", "radius"}, {"center", "radius"})
        radars.append(Radar(center=ctx.vec(r["center"], f"{k}.center", 3),  # type: ignore[arg-type]
                            radius=ctx.num(r["radius"], f"{k}.radius", positive=True)))
    moving = []
    mo_fields = {f.name for f in dataclasses.fields(MovingObstacle)}
    for i, m in enumerate(ctx.items(d.get("moving_obstacles", []), "moving_obstacles")):
        k = f"moving_obstacles[{i}]"
        ctx.keys(m, k, mo_fields, {"center", "semi_axes", "period_s", "radius"})
        kw: dict[str, Any] = {
            "center": ctx.vec(m["center"], f"{k}.center", 3),
            "semi_axes": ctx.vec(m["semi_axes"], f"{k}.semi_axes", 2),
            "period_s": ctx.num(m["period_s"], f"{k}.period_s", positive=True),
            "radius": ctx.num(m["radius"], f"{k}.radius", positive=True),
        }
        for f in ("phase", "vertical_amplitude", "phase_z"):
            if f in m:
                kw[f] = ctx.num(m[f], f"{k}.{f}")
        if "vertical_period_s" in m:
            kw["vertical_period_s"] = ctx.num(m["vertical_period_s"], f"{k}.vertical_period_s",
                                              positive=True)
        moving.append(MovingObstacle(**kw))

    zones = _timed_zones(ctx, d.get("timed_zones", []))
    prisms = tuple(_prism(ctx, p, f"prisms[{i}]") for i, p in enumerate(ctx.items(d.get("prisms", []), "prisms")))
    no_fly = tuple(_no_fly(ctx, z, f"no_fly_zones[{i}]")
                   for i, z in enumerate(ctx.items(d.get("no_fly_zones", []), "no_fly_zones")))
    _check_padding(ctx, prisms + no_fly)

    altitude = None
    if "altitude" in d:
        a = ctx.table(d["altitude"], "altitude")
        ctx.keys(a, "altitude", {"min", "max", "above_ground"}, {"min", "max"})
        amin, amax = ctx.num(a["min"], "altitude.min"), ctx.num(a["max"], "altitude.max")
        if not amin < amax:
            raise ctx.err("altitude", f"min {amin} must be below max {amax}")
        ag = a.get("above_ground", False)
        if not isinstance(ag, bool):
            raise ctx.err("altitude.above_ground", f"expected true or false, got {_tname(ag)}")
        altitude = AltitudeBand(min=amin, max=amax, above_ground=ag)

    cost = _dataclass_from(ctx, CostParams, ctx.table(d.get("cost", {}), "cost"), "cost")
    vehicle = _dataclass_from(ctx, VehicleLimits, ctx.table(d.get("vehicle", {}), "vehicle"), "vehicle")

    sc = Scenario(
        name=name, kind=kind, bounds=bounds,
        start=ctx.vec(d["start"], "start", 3),  # type: ignore[arg-type]
        goal=ctx.vec(d["goal"], "goal", 3),  # type: ignore[arg-type]
        home=home, description=ctx.string(d.get("description", ""), "description"),
        terrain=terrain, obstacles=tuple(obstacles), radars=tuple(radars),
        moving_obstacles=tuple(moving), timed_zones=zones, prisms=prisms, no_fly_zones=no_fly,
        altitude=altitude, cost=cost, vehicle=vehicle,
        source=source or None, fleet=d.get("fleet"),
    )
    _check_endpoints(ctx, sc)
    return sc


def _from_wgs84(ctx: _Ctx, d: Mapping[str, Any], base_dir: Path | None) -> tuple[dict[str, Any], Any]:
    """A ``frame = "wgs84"`` document as the local one, and its terrain (or None)."""
    from missions import wgs84

    home: Home | None = wgs84.home_of(ctx, d)
    terrain = None
    if "terrain" in d:
        terrain, home = _terrain(ctx, ctx.table(d["terrain"], "terrain"), base_dir, home)
    assert home is not None  # home_of always gives one
    ground = terrain.height if terrain is not None else None
    return wgs84.to_local(ctx, d, home, ground), terrain


def _rings(ctx: _Ctx, p: Mapping[str, Any], key: str) -> tuple[Any, Any]:
    """(exterior, holes) of a polygon table, checked to be a valid simple polygon."""
    from missions.geojson import polygon_problem
    from planners.prisms import MAX_RING_VERTICES

    def ring(v: Any, k: str) -> tuple[tuple[float, float], ...]:
        if not isinstance(v, list) or len(v) < 3:
            raise ctx.err(k, f"expected a list of at least 3 [x, y] vertices, got {_short(v)}")
        if len(v) > MAX_RING_VERTICES:
            raise ctx.err(k, f"{len(v):,} vertices, more than the {MAX_RING_VERTICES:,} a ring may have")
        pts = [ctx.vec(q, f"{k}[{i}]", 2) for i, q in enumerate(v)]
        if len(pts) > 3 and pts[0] == pts[-1]:  # a closed ring: drop the repeated vertex
            pts = pts[:-1]
        return tuple(pts)  # type: ignore[arg-type]

    ext = ring(p["vertices"], f"{key}.vertices")
    holes_v = p.get("holes", [])
    if not isinstance(holes_v, list):
        raise ctx.err(f"{key}.holes", f"expected a list of rings, got {_tname(holes_v)}")
    holes = tuple(ring(h, f"{key}.holes[{j}]") for j, h in enumerate(holes_v))
    why = polygon_problem(np.array(ext), [np.array(h) for h in holes])
    if why:
        raise ctx.err(f"{key}.vertices", why)
    return ext, holes


def _check_padding(ctx: _Ctx, shapes: tuple[Prism | NoFlyZone, ...]) -> None:
    """Solids x their longest ring within ``planners.prisms.MAX_PADDED_EDGES``."""
    from planners.prisms import MAX_PADDED_EDGES

    if not shapes:
        return
    longest = max(len(s.vertices) + sum(len(h) for h in s.holes) for s in shapes)
    if len(shapes) * longest > MAX_PADDED_EDGES:
        raise ctx.err("prisms", f"{len(shapes):,} prisms and zones with up to {longest:,} vertices each: "
                      f"more than the {MAX_PADDED_EDGES:,} padded edges allowed (simplify the footprints)")


def _name(ctx: _Ctx, p: Mapping[str, Any], key: str) -> str:
    return ctx.string(p.get("name", ""), f"{key}.name")


def _prism(ctx: _Ctx, p: Mapping[str, Any], key: str) -> Prism:
    """``{vertices = [[x, y], ...], holes = [...], height = h}`` or ``zmin``/``zmax``."""
    ctx.keys(p, key, {"vertices", "holes", "height", "zmin", "zmax", "name"}, {"vertices"})
    ext, holes = _rings(ctx, p, key)
    if "height" in p:
        if "zmin" in p or "zmax" in p:
            raise ctx.err(key, "give 'height' or 'zmin' and 'zmax', not both")
        zmin, zmax = 0.0, ctx.num(p["height"], f"{key}.height", positive=True)
    elif "zmax" in p:
        zmin = ctx.num(p.get("zmin", 0.0), f"{key}.zmin")
        zmax = ctx.num(p["zmax"], f"{key}.zmax")
    else:
        raise ctx.err(f"{key}.height", "missing (give 'height', or 'zmin' and 'zmax')")
    if not zmin < zmax:
        raise ctx.err(key, f"zmin {zmin:g} must be below zmax {zmax:g}")
    return Prism(vertices=ext, holes=holes, zmin=zmin, zmax=zmax, name=_name(ctx, p, key))


def _no_fly(ctx: _Ctx, z: Mapping[str, Any], key: str) -> NoFlyZone:
    """``{vertices = [[x, y], ...], zmin = lo, zmax = hi}`` (band optional: unbounded)."""
    ctx.keys(z, key, {"vertices", "holes", "zmin", "zmax", "name"}, {"vertices"})
    ext, holes = _rings(ctx, z, key)
    zmin = ctx.num(z["zmin"], f"{key}.zmin") if "zmin" in z else -math.inf
    zmax = ctx.num(z["zmax"], f"{key}.zmax") if "zmax" in z else math.inf
    if not zmin < zmax:
        raise ctx.err(key, f"zmin {zmin:g} must be below zmax {zmax:g}")
    return NoFlyZone(vertices=ext, holes=holes, zmin=zmin, zmax=zmax, name=_name(ctx, z, key))


def _timed_zones(ctx: _Ctx, v: Any) -> tuple[TimedZone, ...]:
    """``timed_zones = [{ kind = "radar", center = [x, y, z], radius = r, appear_s = t }, ...]``
    (cylinders: ``center = [x, y]`` or ``[x, y, 0]`` and ``height``; ``disappear_s``
    optional, default never)."""
    out = []
    for i, z in enumerate(ctx.items(v, "timed_zones")):
        k = f"timed_zones[{i}]"
        ctx.keys(z, k, {"kind", "center", "radius", "height", "appear_s", "disappear_s"},
                 {"kind", "center", "radius"})
        kind = ctx.string(z["kind"], f"{k}.kind")
        if kind not in ("cylinder", "radar"):
            raise ctx.err(f"{k}.kind", f"must be 'cylinder' or 'radar', got {kind!r}")
        c = z["center"]
        n = 2 if kind == "cylinder" and isinstance(c, list) and len(c) == 2 else 3
        center = ctx.vec(c, f"{k}.center", n) + ((0.0,) if n == 2 else ())
        kw: dict[str, Any] = {"kind": kind, "center": center,
                              "radius": ctx.num(z["radius"], f"{k}.radius", positive=True)}
        if kind == "cylinder":
            if "height" not in z:
                raise ctx.err(f"{k}.height", "missing (a cylinder needs its height)")
            kw["height"] = ctx.num(z["height"], f"{k}.height", positive=True)
        elif "height" in z:
            raise ctx.err(f"{k}.height", "a radar has no height (its sphere is centre and radius)")
        for f in ("appear_s", "disappear_s"):
            if f in z:
                kw[f] = ctx.num(z[f], f"{k}.{f}", nonneg=True)
        try:
            out.append(TimedZone(**kw))
        except ValueError as e:
            raise ctx.err(k, str(e)) from None
    return tuple(out)


def _terrain(ctx: _Ctx, t: Mapping[str, Any], base_dir: Path | None,
             home: Home | None) -> tuple[Any, Home | None]:
    ctx.keys(t, "terrain", {"peaks", "grid", "dem", "nodata", "outside"}, set())
    given = [k for k in ("peaks", "grid", "dem") if k in t]
    if len(given) != 1:
        raise ctx.err("terrain", "give exactly one of 'peaks', 'grid' or 'dem'")
    if "dem" not in t and ({"nodata", "outside"} & set(t)):
        raise ctx.err("terrain", "'nodata' and 'outside' apply to a 'dem' only")
    if "peaks" in t:
        peaks = []
        for i, p in enumerate(ctx.items(t["peaks"], "terrain.peaks")):
            k = f"terrain.peaks[{i}]"
            ctx.keys(p, k, {"center", "height", "spread"}, {"center", "height", "spread"})
            sp = ctx.vec(p["spread"], f"{k}.spread", 2)
            if min(sp) <= 0:
                raise ctx.err(f"{k}.spread", f"must be > 0, got {list(sp)}")
            peaks.append(Peak(center=ctx.vec(p["center"], f"{k}.center", 2),  # type: ignore[arg-type]
                              height=ctx.num(p["height"], f"{k}.height", nonneg=True),
                              spread=sp))  # type: ignore[arg-type]
        return PeakTerrain(peaks=tuple(peaks)), home
    if "grid" in t:
        g = ctx.table(t["grid"], "terrain.grid")
        ctx.keys(g, "terrain.grid", {"x0", "y0", "dx", "dy", "heights"}, {"x0", "y0", "dx", "dy", "heights"})
        rows = g["heights"]
        if not isinstance(rows, list) or not rows or not all(isinstance(r, list) for r in rows):
            raise ctx.err("terrain.grid.heights", "expected an array of rows of numbers")
        width = len(rows[0])
        hs = []
        for i, r in enumerate(rows):
            if len(r) != width:
                raise ctx.err(f"terrain.grid.heights[{i}]", f"row has {len(r)} values, expected {width}")
            hs.append([ctx.num(v, f"terrain.grid.heights[{i}][{j}]") for j, v in enumerate(r)])
        try:
            return GridTerrain(x0=ctx.num(g["x0"], "terrain.grid.x0"), y0=ctx.num(g["y0"], "terrain.grid.y0"),
                               dx=ctx.num(g["dx"], "terrain.grid.dx", positive=True),
                               dy=ctx.num(g["dy"], "terrain.grid.dy", positive=True),
                               heights=np.array(hs)), home
        except ValueError as e:
            raise ctx.err("terrain.grid", str(e)) from None
    from missions import dem

    return dem.terrain_from_table(ctx, t, base_dir, home)


def _check_endpoints(ctx: _Ctx, sc: Scenario) -> None:
    for key in ("start", "goal"):
        p = np.array(getattr(sc, key))
        if not bool(sc.bounds.contains(p)):
            raise ctx.err(key, f"{[float(v) for v in p]} is outside the bounds "
                          f"x={list(sc.bounds.x)} y={list(sc.bounds.y)} z={list(sc.bounds.z)}")
        ground = float(sc.terrain_height(p[0], p[1]))
        if not math.isfinite(ground):
            raise ctx.err(key, f"{[float(v) for v in p]} has no terrain under it")
        if p[2] < ground - 1e-9:
            raise ctx.err(key, f"{[float(v) for v in p]} is under the terrain (ground at {ground:.2f} m)")
        for i, o in enumerate(sc.obstacles):
            if math.dist(p[:2], o.center) <= o.radius and p[2] <= o.height:
                raise ctx.err(key, f"{[float(v) for v in p]} is inside obstacles[{i}]")
        if sc.prisms or sc.no_fly_zones:
            from planners.prisms import prism_set, solid_at

            inside = solid_at(sc, p, tol=0.0)
            if inside >= 0:
                ps = prism_set(sc)
                assert ps is not None
                where = (f"prisms[{inside}]" if inside < ps.n_prisms
                         else f"no_fly_zones[{inside - ps.n_prisms}]")
                raise ctx.err(key, f"{[float(v) for v in p]} is inside {where}")
        for i, r in enumerate(sc.radars):
            if math.dist(p, r.center) <= r.radius:
                raise ctx.err(key, f"{[float(v) for v in p]} is inside the detection sphere of radars[{i}]")
        if key == "start" and sc.moving_obstacles:
            c = sc.moving_positions(0.0)
            for i, (ci, ri) in enumerate(zip(c, sc.moving_radii, strict=True)):
                if math.dist(p, ci) <= ri:
                    raise ctx.err(key, f"{[float(v) for v in p]} is inside moving_obstacles[{i}] at t = 0")


# --------------------------------------------------------------------------- loading
def scenario_names() -> list[str]:
    """Names of the bundled scenarios."""
    root = resources.files("missions") / DATA
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def loads(text: str, *, source: str = "", base_dir: Path | None = None) -> Scenario:
    """Parse TOML text into a validated Scenario."""
    try:
        limits.check_nesting(text, "TOML", toml=True)
        doc = tomllib.loads(text)
    except limits.LimitError as e:
        raise _Ctx(source).err("", str(e)) from None
    except tomllib.TOMLDecodeError as e:
        raise _Ctx(source).err("", f"invalid TOML: {e}") from None
    except RecursionError:  # belt and braces: the depth check should have caught it
        raise _Ctx(source).err("", f"TOML nested more than {limits.MAX_NESTING_DEPTH} levels") from None
    return scenario_from_dict(doc, source=source, base_dir=base_dir)


def resolve(ref: str | Path) -> Path | None:
    """Path of a bundled scenario name, or None when ``ref`` is not a bundled name."""
    s = str(ref)
    if "/" not in s and not s.endswith(".toml") and s in scenario_names():
        return Path(str(resources.files("missions") / DATA / f"{s}.toml"))
    return None


def load_scenario(ref: str | Path) -> Scenario:
    """Load a bundled scenario by name (``map1``) or a TOML file by path."""
    bundled = resolve(ref)
    path = bundled or Path(ref)
    if bundled is None and not path.exists():
        names = ", ".join(scenario_names())
        raise ScenarioError(f"{ref}: no such file or bundled scenario (bundled: {names})")
    try:
        text = limits.read_input(path, str(ref))
    except limits.LimitError as e:
        raise ScenarioError(str(e)) from None
    return loads(text, source=str(ref) if bundled else str(path), base_dir=path.parent)


# --------------------------------------------------------------------------- writing
def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """The scenario with the TOML keys (for JSON output and TOML round trips)."""
    d: dict[str, Any] = {"name": sc.name, "kind": sc.kind}
    if sc.description:
        d["description"] = sc.description
    d["bounds"] = {"x": list(sc.bounds.x), "y": list(sc.bounds.y), "z": list(sc.bounds.z)}
    d["start"] = list(sc.start)
    d["goal"] = list(sc.goal)
    d["home"] = {"lat": sc.home.lat, "lon": sc.home.lon, "alt": sc.home.alt}
    if isinstance(sc.terrain, PeakTerrain):
        d["terrain"] = {"peaks": [{"center": list(p.center), "height": p.height,
                                   "spread": list(p.spread)} for p in sc.terrain.peaks]}
    elif isinstance(sc.terrain, GridTerrain):
        d["terrain"] = {"grid": {"x0": sc.terrain.x0, "y0": sc.terrain.y0, "dx": sc.terrain.dx,
                                 "dy": sc.terrain.dy, "heights": sc.terrain.heights.tolist()}}
    elif isinstance(sc.terrain, RasterTerrain):
        d["terrain"] = {"dem": sc.terrain.source, "nodata": sc.terrain.nodata,
                        "outside": sc.terrain.outside}
    if sc.obstacles:
        d["obstacles"] = [{"center": list(o.center), "radius": o.radius, "height": o.height}
                          for o in sc.obstacles]
    if sc.radars:
        d["radars"] = [{"center": list(r.center), "radius": r.radius} for r in sc.radars]
    if sc.prisms:
        d["prisms"] = [_polygon_dict(p) for p in sc.prisms]
    if sc.no_fly_zones:
        d["no_fly_zones"] = [_polygon_dict(z) for z in sc.no_fly_zones]
    if sc.moving_obstacles:
        d["moving_obstacles"] = [
            {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(m).items()}
            for m in sc.moving_obstacles]
    if sc.timed_zones:
        d["timed_zones"] = [_zone_dict(z) for z in sc.timed_zones]
    if sc.altitude is not None:
        d["altitude"] = {"min": sc.altitude.min, "max": sc.altitude.max}
        if sc.altitude.above_ground:
            d["altitude"]["above_ground"] = True
    d["cost"] = {k: (list(v) if isinstance(v, tuple) else v)
                 for k, v in dataclasses.asdict(sc.cost).items()}
    d["vehicle"] = dataclasses.asdict(sc.vehicle)
    if sc.fleet is not None:
        d["fleet"] = sc.fleet
    return d


def _zone_dict(z: TimedZone) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": z.kind, "center": list(z.center), "radius": z.radius}
    if z.kind == "cylinder":
        d["height"] = z.height
    d["appear_s"] = z.appear_s
    if math.isfinite(z.disappear_s):
        d["disappear_s"] = z.disappear_s
    return d


def _polygon_dict(p: Prism | NoFlyZone) -> dict[str, Any]:
    d: dict[str, Any] = {"name": p.name} if p.name else {}
    d["vertices"] = [list(v) for v in p.vertices]
    if p.holes:
        d["holes"] = [[list(v) for v in h] for h in p.holes]
    for k in ("zmin", "zmax"):  # an unbounded side of a zone's band is left out
        if math.isfinite(getattr(p, k)):
            d[k] = getattr(p, k)
    return d


def dumps(sc: Scenario) -> str:
    """TOML text of a scenario (``loads(dumps(s))`` gives the same scenario)."""
    import tomli_w

    return tomli_w.dumps(scenario_to_dict(sc))
