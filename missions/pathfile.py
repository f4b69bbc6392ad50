"""Planned-path JSON documents (issue 3, "Path files"): pure ``dumps`` / ``loads``.

The document is what ``uavplan plan --json`` prints and ``uavplan evaluate`` reads::

    {
      "scenario": "map1",            # name or file of the scenario
      "planner": "ahapso",
      "seed": 1,                     # int or null
      "status": "exact",             # exact | approximate | failed
      "reason": "",                  # why not exact (may be omitted)
      "waypoints": [[x, y, z], ...], # local ENU metres, at least 2
      "cost": {"f1": ..., "f2": ..., "f3": ..., "f4": ..., "f5": ..., "total": ...},
      "metrics": {"length": ..., "min_clearance": ..., "avg_clearance": ...,
                  "collision_free": true, ...},
      "runtime_s": 1.23,
      "nfev": 15000
    }

Non-finite floats are written as ``null`` (JSON has no infinity): in ``cost`` a
``null`` reads back as ``+inf`` (the only non-finite value a cost takes); elsewhere it
reads back as ``None``. Only ``waypoints`` is required, so a path from another tool
can be scored; unknown keys are rejected (they are usually typos). Coordinates are
written with ``repr`` precision (17 significant digits).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from missions.limits import MAX_WAYPOINTS, LimitError, check_nesting
from planners.result import PlanResult

STATUSES = ("exact", "approximate", "failed")
KEYS = ("scenario", "planner", "seed", "status", "reason", "waypoints", "cost", "metrics",
        "runtime_s", "nfev")


class PathFileError(ValueError):
    """A path document is malformed; the message names the field."""


@dataclass(frozen=True, kw_only=True, eq=False)
class PathDoc:
    """A parsed path document (see the module docstring for the fields)."""

    waypoints: NDArray[np.float64]
    scenario: str = ""
    planner: str = ""
    seed: int | None = None
    status: str = "approximate"
    reason: str = ""
    cost: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    runtime_s: float | None = None
    nfev: int | None = None

    def to_document(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "planner": self.planner, "seed": self.seed,
                "status": self.status, "reason": self.reason,
                "waypoints": self.waypoints.tolist(), "cost": dict(self.cost),
                "metrics": dict(self.metrics), "runtime_s": self.runtime_s, "nfev": self.nfev}


def _plain(o: Any) -> Any:
    """Numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (int, np.integer)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, np.ndarray):
        return _plain(o.tolist())
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    return o


def path_document(result: PlanResult, *, scenario: str, seed: int | None) -> dict[str, Any]:
    """The JSON-ready document of a plan result (numpy values converted, inf -> None)."""
    doc = {
        "scenario": scenario,
        "planner": result.planner,
        "seed": seed,
        "status": result.status,
        "reason": result.reason,
        "waypoints": np.asarray(result.path, dtype=float).tolist(),
        "cost": dict(result.cost),
        "metrics": dict(result.metrics),
        "runtime_s": result.runtime_s,
        "nfev": result.nfev,
    }
    return _plain(doc)


def dumps(doc: dict[str, Any] | PathDoc) -> str:
    """JSON text of a document (or :class:`PathDoc`), indented, ending with a newline."""
    if isinstance(doc, PathDoc):
        doc = doc.to_document()
    return json.dumps(_plain(doc), indent=2, allow_nan=False) + "\n"


# ------------------------------------------------------------------------------- loads
def _key(k: str) -> str:
    """A key as it goes into a one-line message (quoted when it holds control characters)."""
    return k if k.isprintable() else repr(k)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _waypoints(v: Any) -> NDArray[np.float64]:
    if not isinstance(v, list):
        raise PathFileError(f"waypoints: expected a list of [x, y, z], got {type(v).__name__}")
    if len(v) < 2:
        raise PathFileError(f"waypoints: need at least 2 waypoints, got {len(v)}")
    if len(v) > MAX_WAYPOINTS:  # before converting any: memory and work grow with them
        raise PathFileError(f"waypoints: {len(v):,} waypoints, more than the {MAX_WAYPOINTS:,} a path may have")
    for i, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 3:
            raise PathFileError(f"waypoints[{i}]: expected [x, y, z], got {json.dumps(p)[:40]}")
        for j, c in enumerate(p):
            if not _is_num(c) or not math.isfinite(c):
                raise PathFileError(f"waypoints[{i}][{j}]: expected a finite number, got {json.dumps(c)}")
    w = np.array(v, dtype=float)
    w.setflags(write=False)
    return w


def _opt_str(d: dict[str, Any], key: str, default: str) -> str:
    v = d.get(key, default)
    if v is None:
        return default
    if not isinstance(v, str):
        raise PathFileError(f"{key}: expected a string, got {json.dumps(v)}")
    return v


def _opt_int(d: dict[str, Any], key: str) -> int | None:
    v = d.get(key)
    if v is None:
        return None
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not isinstance(v, int) or isinstance(v, bool):
        raise PathFileError(f"{key}: expected an integer or null, got {json.dumps(v)}")
    return v


def _cost(v: Any) -> dict[str, float]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise PathFileError(f"cost: expected an object, got {type(v).__name__}")
    out = {}
    for k, x in v.items():
        if x is None:
            out[k] = math.inf
        elif _is_num(x) and not math.isnan(x):
            out[k] = float(x)
        else:
            raise PathFileError(f"cost.{_key(k)}: expected a number or null, got {json.dumps(x)}")
    return out


def _metrics(v: Any) -> dict[str, Any]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise PathFileError(f"metrics: expected an object, got {type(v).__name__}")
    for k, x in v.items():
        if isinstance(x, float) and math.isnan(x):
            raise PathFileError(f"metrics.{_key(k)}: NaN is not allowed")
        if k == "collision_free" and not isinstance(x, bool):
            raise PathFileError(f"metrics.collision_free: expected true or false, got {json.dumps(x)}")
        if k in ("length", "min_clearance", "avg_clearance") and x is not None and not _is_num(x):
            raise PathFileError(f"metrics.{_key(k)}: expected a number or null, got {json.dumps(x)}")
    return dict(v)


def from_document(d: Any) -> PathDoc:
    """Validate a decoded JSON document into a :class:`PathDoc` (raises PathFileError)."""
    if not isinstance(d, dict):
        raise PathFileError(f"path file: expected a JSON object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(KEYS))
    if unknown:
        raise PathFileError(f"{_key(unknown[0])}: unknown key (known: {', '.join(KEYS)})")
    if "waypoints" not in d:
        raise PathFileError("waypoints: missing (the only required key)")
    status = _opt_str(d, "status", "approximate")
    if status not in STATUSES:
        raise PathFileError(f"status: expected one of {', '.join(STATUSES)}, got {status!r}")
    runtime = d.get("runtime_s")
    if runtime is not None and (not _is_num(runtime) or not runtime >= 0 or math.isinf(runtime)):
        raise PathFileError(f"runtime_s: expected a non-negative number or null, got {json.dumps(runtime)}")
    nfev = _opt_int(d, "nfev")
    if nfev is not None and nfev < 0:
        raise PathFileError(f"nfev: expected a non-negative integer, got {nfev}")
    return PathDoc(
        waypoints=_waypoints(d["waypoints"]),
        scenario=_opt_str(d, "scenario", ""),
        planner=_opt_str(d, "planner", ""),
        seed=_opt_int(d, "seed"),
        status=status,
        reason=_opt_str(d, "reason", ""),
        cost=_cost(d.get("cost")),
        metrics=_metrics(d.get("metrics")),
        runtime_s=None if runtime is None else float(runtime),
        nfev=nfev,
    )


def loads(text: str) -> PathDoc:
    """Parse a path document (JSON text); malformed input raises :class:`PathFileError`."""
    try:
        check_nesting(text, "path file")
        d = json.loads(text)
    except LimitError as e:
        raise PathFileError(str(e)) from None
    except json.JSONDecodeError as e:
        raise PathFileError(f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    except RecursionError:
        raise PathFileError("not valid JSON: nested too deeply") from None
    return from_document(d)


__all__ = ["KEYS", "PathDoc", "PathFileError", "STATUSES", "dumps", "from_document",
           "loads", "path_document"]
