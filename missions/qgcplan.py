"""QGroundControl ``.plan`` files (JSON): mission, geofence and rally points.

Layout (QGC's "Plan File Format", version 1)::

    {"fileType": "Plan", "version": 1, "groundStation": "uavplan",
     "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                 "cruiseSpeed": 5, "hoverSpeed": 5,
                 "plannedHomePosition": [lat, lon, alt_amsl],
                 "items": [{"type": "SimpleItem", "command": 22, "frame": 6,
                            "params": [p1, p2, p3, p4, lat, lon, alt],  # NaN -> null
                            "autoContinue": true, "doJumpId": 1}, ...]},
     "geoFence": {"version": 2,
                  "polygons": [{"inclusion": true, "polygon": [[lat, lon], ...], "version": 1}],
                  "circles": [{"inclusion": false, "circle": {"center": [lat, lon],
                                                             "radius": r}, "version": 1}]},
     "rallyPoints": {"version": 2, "points": [[lat, lon, alt_rel], ...]}}

Fence items are read back in frame GLOBAL (0) and rally points in
GLOBAL_RELATIVE_ALT (3), as MAVSDK's importer does.
"""

from __future__ import annotations

import json
import math
from typing import Any

from missions.items import Cmd, Frame, MissionItem, MissionType, wire_problem
from missions.limits import LimitError, check_nesting
from missions.mission import Mission, MissionFileError, check_reach, renumber

_POLY = {Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
         Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
_CIRCLE = {Cmd.NAV_FENCE_CIRCLE_INCLUSION: True, Cmd.NAV_FENCE_CIRCLE_EXCLUSION: False}


def _f(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


# -- dumps --------------------------------------------------------------------------
def _item_json(it: MissionItem) -> dict[str, Any]:
    return {"autoContinue": bool(it.autocontinue), "command": int(it.command),
            "doJumpId": int(it.seq) + 1, "frame": int(it.frame),
            "params": [_f(it.param1), _f(it.param2), _f(it.param3), _f(it.param4),
                       _f(it.x), _f(it.y), _f(it.z)],
            "type": "SimpleItem"}


def _fence_json(fence: tuple[MissionItem, ...]) -> dict[str, Any]:
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []
    i = 0
    while i < len(fence):
        it = fence[i]
        if it.command in _POLY:
            n = int(it.param1)
            verts = fence[i:i + n]
            if n < 3 or len(verts) != n or any(v.command != it.command for v in verts):
                raise ValueError(f"fence item {i}: polygon of {n} vertices is incomplete")
            polygons.append({"inclusion": _POLY[Cmd(it.command)],
                             "polygon": [[v.x, v.y] for v in verts], "version": 1})
            i += n
        elif it.command in _CIRCLE:
            circles.append({"circle": {"center": [it.x, it.y], "radius": it.param1},
                            "inclusion": _CIRCLE[Cmd(it.command)], "version": 1})
            i += 1
        else:
            raise ValueError(f"fence item {i}: command {it.command} is not a fence command")
    return {"circles": circles, "polygons": polygons, "version": 2}


def dumps(mission: Mission, *, ground_station: str = "uavplan") -> str:
    """The ``.plan`` JSON text of ``mission`` (indent 4, keys sorted, as QGC writes)."""
    doc = {
        "fileType": "Plan",
        "geoFence": _fence_json(mission.fence),
        "groundStation": ground_station,
        "mission": {
            "cruiseSpeed": mission.cruise_speed_mps,
            "firmwareType": int(mission.firmware_type),
            "hoverSpeed": mission.hover_speed_mps,
            "items": [_item_json(it) for it in mission.items],
            "plannedHomePosition": list(mission.home),
            "vehicleType": int(mission.vehicle_type),
            "version": 2,
        },
        "rallyPoints": {"points": [[r.x, r.y, r.z] for r in mission.rally], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"


# -- loads --------------------------------------------------------------------------
def _err(field: str, msg: str) -> MissionFileError:
    return MissionFileError(f"{field}: {msg}")


def _get(obj: dict[str, Any], key: str, where: str, kinds: tuple[type, ...],
         *, required: bool = True) -> Any:
    field = f"{where}.{key}" if where else key
    if key not in obj:
        if required:
            raise _err(field, "missing")
        return None
    v = obj[key]
    if isinstance(v, bool) and bool not in kinds:
        raise _err(field, f"expected {'/'.join(k.__name__ for k in kinds)}, got {v!r}")
    if not isinstance(v, kinds):
        raise _err(field, f"expected {'/'.join(k.__name__ for k in kinds)}, "
                          f"got {type(v).__name__}")
    return v


def _number(v: Any, field: str, *, null_ok: bool = False) -> float:
    if v is None and null_ok:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(field, f"expected a finite number{' or null' if null_ok else ''}, got {v!r}")
    return float(v)


def _latlon(pair: Any, field: str, n: int = 2) -> list[float]:
    if not isinstance(pair, list) or len(pair) != n:
        raise _err(field, f"expected [lat, lon{', alt' if n == 3 else ''}]")
    vals = [_number(v, f"{field}[{k}]") for k, v in enumerate(pair)]
    if abs(vals[0]) > 90 or abs(vals[1]) > 180:
        raise _err(field, f"{vals[:2]} is not a latitude/longitude")
    return vals


def _version(obj: dict[str, Any], where: str, expected: int) -> None:
    v = _get(obj, "version", where, (int,))
    if v != expected:
        raise _err(f"{where}.version" if where else "version",
                   f"expected {expected}, got {v}")


def _mission_item(j: Any, where: str, seq: int) -> MissionItem:
    if not isinstance(j, dict):
        raise _err(where, "expected an object")
    kind = _get(j, "type", where, (str,))
    if kind != "SimpleItem":
        raise _err(f"{where}.type", f"only SimpleItem is supported, got {kind!r}")
    command = _get(j, "command", where, (int,))
    frame = _get(j, "frame", where, (int,))
    auto = _get(j, "autoContinue", where, (bool,))
    _get(j, "doJumpId", where, (int,), required=False)
    params = _get(j, "params", where, (list,))
    if len(params) != 7:
        raise _err(f"{where}.params", f"expected 7 values, got {len(params)}")
    p = [_number(v, f"{where}.params[{k}]", null_ok=True) for k, v in enumerate(params)]
    item = MissionItem(seq=seq, command=command, frame=frame, autocontinue=int(auto),
                       param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                       x=0.0 if math.isnan(p[4]) else p[4], y=0.0 if math.isnan(p[5]) else p[5],
                       z=0.0 if math.isnan(p[6]) else p[6], mission_type=MissionType.MISSION)
    return _sendable(item, where)


def _sendable(item: MissionItem, where: str) -> MissionItem:
    problem = wire_problem(item)
    if problem is not None:
        raise _err(where, problem)
    return item


def _fence_items(gf: dict[str, Any]) -> tuple[MissionItem, ...]:
    _version(gf, "geoFence", 2)
    out: list[MissionItem] = []
    for k, poly in enumerate(_get(gf, "polygons", "geoFence", (list,), required=False) or []):
        where = f"geoFence.polygons[{k}]"
        if not isinstance(poly, dict):
            raise _err(where, "expected an object")
        inc = _get(poly, "inclusion", where, (bool,), required=False)
        verts = _get(poly, "polygon", where, (list,))
        if len(verts) < 3:
            raise _err(f"{where}.polygon", f"needs at least 3 vertices, got {len(verts)}")
        cmd = (Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION if inc is False
               else Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION)
        for i, v in enumerate(verts):
            lat, lon = _latlon(v, f"{where}.polygon[{i}]")
            out.append(MissionItem(seq=0, command=cmd, frame=Frame.GLOBAL,
                                   param1=float(len(verts)), x=lat, y=lon,
                                   mission_type=MissionType.FENCE))
    for k, c in enumerate(_get(gf, "circles", "geoFence", (list,), required=False) or []):
        where = f"geoFence.circles[{k}]"
        if not isinstance(c, dict):
            raise _err(where, "expected an object")
        inc = _get(c, "inclusion", where, (bool,))
        circle = _get(c, "circle", where, (dict,))
        lat, lon = _latlon(_get(circle, "center", f"{where}.circle", (list,)),
                           f"{where}.circle.center")
        r = _number(_get(circle, "radius", f"{where}.circle", (int, float)),
                    f"{where}.circle.radius")
        if r <= 0:
            raise _err(f"{where}.circle.radius", f"must be > 0, got {r}")
        out.append(_sendable(MissionItem(seq=0, command=Cmd.NAV_FENCE_CIRCLE_INCLUSION if inc
                                         else Cmd.NAV_FENCE_CIRCLE_EXCLUSION, frame=Frame.GLOBAL,
                                         param1=r, x=lat, y=lon, mission_type=MissionType.FENCE),
                             f"{where}.circle"))
    return renumber(out)


def _rally_items(rp: dict[str, Any]) -> tuple[MissionItem, ...]:
    _version(rp, "rallyPoints", 2)
    pts = _get(rp, "points", "rallyPoints", (list,), required=False) or []
    return tuple(_sendable(MissionItem(seq=k, command=Cmd.NAV_RALLY_POINT,
                                       frame=Frame.GLOBAL_RELATIVE_ALT, x=lat, y=lon, z=alt,
                                       mission_type=MissionType.RALLY), f"rallyPoints.points[{k}]")
                 for k, (lat, lon, alt) in
                 enumerate(_latlon(p, f"rallyPoints.points[{k}]", 3) for k, p in enumerate(pts)))


def loads(text: str) -> Mission:
    """Parse ``.plan`` JSON text; errors name the JSON line/column or field path."""
    try:
        check_nesting(text, ".plan")
        doc = json.loads(text)
    except LimitError as e:
        raise MissionFileError(str(e)) from None
    except json.JSONDecodeError as e:
        raise MissionFileError(f"line {e.lineno}, column {e.colno}: invalid JSON: {e.msg}") \
            from None
    except RecursionError:
        raise MissionFileError(".plan: nested too deeply") from None
    if not isinstance(doc, dict):
        raise _err("(top level)", "expected a JSON object")
    if _get(doc, "fileType", "", (str,)) != "Plan":
        raise _err("fileType", f"expected 'Plan', got {doc['fileType']!r}")
    _version(doc, "", 1)
    m = _get(doc, "mission", "", (dict,))
    _version(m, "mission", 2)
    home = _latlon(_get(m, "plannedHomePosition", "mission", (list,)),
                   "mission.plannedHomePosition", 3)
    items = tuple(_mission_item(j, f"mission.items[{k}]", k)
                  for k, j in enumerate(_get(m, "items", "mission", (list,))))
    gf = _get(doc, "geoFence", "", (dict,), required=False)
    rp = _get(doc, "rallyPoints", "", (dict,), required=False)
    opt: dict[str, Any] = {}
    for key, name in (("cruiseSpeed", "cruise_speed_mps"), ("hoverSpeed", "hover_speed_mps")):
        v = _get(m, key, "mission", (int, float), required=False)
        if v is not None:
            opt[name] = _number(v, f"mission.{key}")
    for key, name in (("firmwareType", "firmware_type"), ("vehicleType", "vehicle_type")):
        v = _get(m, key, "mission", (int,), required=False)
        if v is not None:
            opt[name] = v
    return check_reach(Mission(home=(home[0], home[1], home[2]), items=items,
                               fence=_fence_items(gf) if gf is not None else (),
                               rally=_rally_items(rp) if rp is not None else (), **opt))


__all__ = ["dumps", "loads"]
