"""QGC WPL 110 ``.waypoints`` files (Mission Planner, QGroundControl, MAVProxy).

One header line ``QGC WPL 110``, then one tab-separated row per item::

    INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE

Row 0 is the home position as Mission Planner writes it (command 16, frame 0 = AMSL,
current 1); the mission items follow from index 1. Latitude and longitude are written
with at least 8 decimals (1 mm; pymavlink's own ``mavwp.save`` keeps 6, about 10 cm),
and with all the digits of the float when 8 do not read back exactly, so a file gives
the very same MISSION_ITEM_INT integers as the mission it came from; other numbers
with 6 decimals; NaN parameters as ``nan``, which pymavlink and MAVProxy read.

Pure functions: :func:`dumps` and :func:`loads`; errors are
:class:`~missions.mission.MissionFileError` naming the line and column.
"""

from __future__ import annotations

import math

from missions.items import GLOBAL_FRAMES, MissionItem, MissionType, wire_problem
from missions.mission import Mission, MissionFileError, check_reach

HEADER = "QGC WPL 110"
COLUMNS = ("INDEX", "CURRENT", "FRAME", "COMMAND", "P1", "P2", "P3", "P4",
           "LAT", "LON", "ALT", "AUTOCONTINUE")
_INT_COLUMNS = frozenset({0, 1, 2, 3, 11})


def _num(v: float, decimals: int) -> str:
    if math.isnan(v):
        return "nan"
    s = f"{v:.{decimals}f}"
    return "0." + "0" * decimals if s == "-0." + "0" * decimals else s


def _deg(v: float) -> str:
    """Latitude/longitude: at least 8 decimals, more when needed to read back exactly."""
    s = _num(v, 8)
    if math.isnan(v) or float(s) == v:
        return s
    r = repr(float(v))
    return r if "e" not in r and len(r.partition(".")[2]) > 8 else s


def _row(it: MissionItem) -> str:
    cells = [str(int(it.seq)), str(int(it.current)), str(int(it.frame)), str(int(it.command)),
             _num(it.param1, 6), _num(it.param2, 6), _num(it.param3, 6), _num(it.param4, 6),
             _deg(it.x), _deg(it.y), _num(it.z, 6), str(int(it.autocontinue))]
    return "\t".join(cells)


def dumps(mission: Mission) -> str:
    """The ``.waypoints`` text of ``mission`` (home row 0, then its items).

    A ``.waypoints`` file holds MISSION items only; fence and rally items are not
    written (use a ``.plan`` file for those).
    """
    rows = [HEADER] + [_row(it) for it in mission.with_home_item()]
    return "\n".join(rows) + "\n"


def _parse_row(cells: list[str], lineno: int) -> dict[str, float | int]:
    if len(cells) != len(COLUMNS):
        raise MissionFileError(f"line {lineno}: expected {len(COLUMNS)} tab-separated "
                               f"fields ({' '.join(COLUMNS)}), got {len(cells)}")
    out: dict[str, float | int] = {}
    for col, (name, text) in enumerate(zip(COLUMNS, cells, strict=True)):
        where = f"line {lineno}, column {col + 1} ({name})"
        if col in _INT_COLUMNS:
            try:
                out[name] = int(text)
            except ValueError:
                raise MissionFileError(f"{where}: {text!r} is not an integer") from None
            if out[name] < 0:
                raise MissionFileError(f"{where}: {text!r} must not be negative")
        else:
            try:
                out[name] = float(text)
            except ValueError:
                raise MissionFileError(f"{where}: {text!r} is not a number") from None
            if math.isinf(out[name]):
                raise MissionFileError(f"{where}: {text!r} is not finite")
    for name in ("CURRENT", "AUTOCONTINUE"):
        if out[name] not in (0, 1):
            col = COLUMNS.index(name) + 1
            raise MissionFileError(f"line {lineno}, column {col} ({name}): must be 0 or 1, "
                                   f"got {out[name]}")
    if out["FRAME"] in GLOBAL_FRAMES:
        for name, lim in (("LAT", 90.0), ("LON", 180.0)):
            v = out[name]
            if not (math.isfinite(v) and abs(v) <= lim):
                col = COLUMNS.index(name) + 1
                raise MissionFileError(f"line {lineno}, column {col} ({name}): {v} is not a "
                                       f"{'latitude' if name == 'LAT' else 'longitude'}")
    return out


def loads(text: str) -> Mission:
    """Parse ``.waypoints`` text: row 0 becomes ``Mission.home``, the rest its items."""
    lines = text.lstrip("\ufeff").splitlines()
    if not lines or lines[0].strip() != HEADER:
        first = lines[0].strip() if lines else ""
        raise MissionFileError(f"line 1: expected header {HEADER!r}, got {first[:40]!r}")
    rows: list[tuple[int, dict[str, float | int]]] = []
    for lineno, line in enumerate(lines[1:], start=2):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        rows.append((lineno, _parse_row(s.split("\t") if "\t" in s else s.split(), lineno)))
    if not rows:
        raise MissionFileError("line 2: no home row (row 0) after the header")
    for expected, (lineno, r) in enumerate(rows):
        if r["INDEX"] != expected:
            raise MissionFileError(f"line {lineno}, column 1 (INDEX): expected {expected}, "
                                   f"got {r['INDEX']}")
    lineno, h = rows[0]
    if not all(math.isfinite(float(h[k])) for k in ("LAT", "LON", "ALT")):
        raise MissionFileError(f"line {lineno}: home row needs finite LAT, LON, ALT")
    items = tuple(MissionItem(
        seq=int(r["INDEX"]) - 1, current=int(r["CURRENT"]), frame=int(r["FRAME"]),
        command=int(r["COMMAND"]), param1=float(r["P1"]), param2=float(r["P2"]),
        param3=float(r["P3"]), param4=float(r["P4"]), x=float(r["LAT"]), y=float(r["LON"]),
        z=float(r["ALT"]), autocontinue=int(r["AUTOCONTINUE"]),
        mission_type=MissionType.MISSION) for _, r in rows[1:])
    for (lineno, _), it in zip(rows[1:], items, strict=True):
        problem = wire_problem(it)
        if problem is not None:
            raise MissionFileError(f"line {lineno}: {problem}")
    return check_reach(Mission(home=(float(h["LAT"]), float(h["LON"]), float(h["ALT"])), items=items),
                       lines=[lineno for lineno, _ in rows[1:]])


__all__ = ["HEADER", "dumps", "loads"]
