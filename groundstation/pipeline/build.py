"""Path -> mission: simplify, mission items, geofence, rally points; and the export file.

:func:`build_mission` is what ``uavplan export``, ``upload``/``fly`` of a path file, the
app's export and upload, and the demo all call, with one :class:`BuildOptions`; so the
same path with the same options gives the same mission and the same file everywhere.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.pipeline.errors import PipelineError
from missions.convert import MissionOptions
from missions.mission import Mission
from planners.scenario import Scenario


@dataclass(frozen=True, kw_only=True)
class BuildOptions:
    """How a path becomes a mission.

    mission
        Frame, end action, speed, acceptance radius, hold (:class:`MissionOptions`).
    simplify_m
        Drop waypoints within this many metres while every leg stays clear (None: keep all).
    min_clearance_m
        With ``simplify_m``: the obstacle clearance every new leg keeps.
    fence
        A geofence from the scenario (None: on for the formats that carry one, and for
        uploads).
    rally
        Rally points over the launch point and the goal.
    """

    mission: MissionOptions = field(default_factory=MissionOptions)
    simplify_m: float | None = None
    min_clearance_m: float = 0.0
    fence: bool | None = None
    rally: bool = False

    def __post_init__(self) -> None:
        if self.min_clearance_m and self.simplify_m is None:
            raise PipelineError("--min-clearance only applies with --simplify")


def mission_options(*, frame: str = "relative", end: str = "land", speed_mps: float | None = None,
                    acceptance_radius_m: float | None = None, hold_s: float = 0.0,
                    int_frames: bool = True) -> MissionOptions:
    """:class:`MissionOptions` with bad values as a :class:`PipelineError`."""
    try:
        return MissionOptions(frame=frame, end=end, speed_mps=speed_mps,  # type: ignore[arg-type]
                              acceptance_radius_m=acceptance_radius_m, hold_s=hold_s,
                              int_frames=int_frames)
    except ValueError as e:
        raise PipelineError(str(e)) from None


@dataclass(frozen=True, kw_only=True, eq=False)
class Built:
    """The mission of a path, the path it flies (after simplifying) and what was done."""

    mission: Mission
    path: np.ndarray
    summary: dict[str, Any]
    warnings: tuple[str, ...] = ()


def build_mission(scenario: Scenario, path: np.ndarray, options: BuildOptions | None = None, *,
                  fmt: str | None = None, source: str = "") -> Built:
    """The mission flying ``path`` on ``scenario`` (``fmt``: the file format it is for,
    which decides the default of ``options.fence``; None: an upload, fence on)."""
    from missions.convert import flown_path, launch_point, path_to_mission
    from missions.fence import FenceOptions, fence_items, rally_items
    from missions.simplify import simplify_path
    from planners.geometry import first_collision

    opt = options or BuildOptions()
    original = np.asarray(path, dtype=float)
    p = original
    where = f"{source}: " if source else ""
    summary: dict[str, Any] = {"scenario": scenario.name, "waypoints_in": len(p)}
    warnings: list[str] = []
    hit = first_collision(scenario, p) if p.ndim == 2 and len(p) >= 2 else None
    if hit is not None:
        warnings.append(f"the path collides on leg {hit[0]} near "
                        f"({hit[1][0]:.1f}, {hit[1][1]:.1f}, {hit[1][2]:.1f})")
    if opt.simplify_m is not None:
        try:
            res = simplify_path(scenario, p, opt.simplify_m, clearance_m=opt.min_clearance_m)
        except ValueError as e:
            raise PipelineError(f"--simplify: {e}") from None
        p = res.path
        summary["simplify"] = {"tolerance_m": opt.simplify_m, "waypoints_before": res.n_before,
                               "waypoints_after": res.n_after, "max_deviation_m": res.max_deviation_m,
                               "collision_free": res.collision_free}
    try:
        mission = path_to_mission(scenario, p, opt.mission)
        # items of the unsimplified path: only built when simplifying changed the path
        n_full = (len(path_to_mission(scenario, original, opt.mission).items) if p is not original
                  else len(mission.items))
    except ValueError as e:  # e.g. a waypoint no MISSION_ITEM_INT can carry
        raise PipelineError(f"{where}{e}") from None
    if hit is None:
        flown = flown_path(scenario, mission)
        flown_hit = first_collision(scenario, flown)
        if flown_hit is not None:
            leg, q = flown_hit
            what = ("the takeoff climb" if leg == 0 else
                    "the landing descent" if leg == len(flown) - 2 and opt.mission.end == "land"
                    else f"leg {leg}")
            warnings.append(f"the mission collides on {what} near ({q[0]:.1f}, {q[1]:.1f}, {q[2]:.1f})")
    want_fence = (fmt != "wpl") if opt.fence is None else opt.fence
    if want_fence and fmt == "wpl":
        raise PipelineError("--fence: a .waypoints file holds mission items only; use --format plan")
    if opt.rally and fmt == "wpl":
        raise PipelineError("--rally: a .waypoints file holds mission items only; use --format plan")
    if want_fence:
        fr = fence_items(scenario, path=p, options=FenceOptions())
        mission = replace(mission, fence=fr.items)
        if fr.overflown:
            summary["fence_overflown_cylinders"] = list(fr.overflown)
    if opt.rally:
        # rally points over the launch point and the goal, at the path's altitudes there
        mission = replace(mission, rally=rally_items(scenario, p[[0, -1]],
                                                     home_local=launch_point(scenario, p)))
    summary.update({"waypoints_out": len(p), "items_before": n_full, "items": len(mission.items),
                    "fence_items": len(mission.fence), "rally_items": len(mission.rally),
                    "frame": opt.mission.frame, "end": opt.mission.end, "home": list(mission.home),
                    "warnings": warnings})
    return Built(mission=mission, path=p, summary=summary, warnings=tuple(warnings))


# ----------------------------------------------------------------------------- export
def export_format(out: str | Path, fmt: str | None = None) -> str:
    """``wpl``, ``plan`` or ``kml`` from ``fmt`` or the file's extension."""
    from missions import formats

    try:
        return formats.format_for(out, fmt)
    except ValueError as e:
        raise PipelineError(str(e)) from None


def export_text(built: Built, fmt: str, scenario: Scenario) -> str:
    """The file text of a built mission in ``fmt``."""
    from missions import formats

    try:
        return formats.dumps(built.mission, fmt, scenario=scenario)
    except ValueError as e:
        raise PipelineError(str(e)) from None


def output_target(out: str | Path) -> Path:
    """The absolute path an output goes to; refuses what must not be replaced.

    An existing directory, device, FIFO or socket is refused (writing atomically would
    replace it with a regular file: as root, ``--out /dev/null`` would destroy it), and so
    is a directory that does not exist.
    """
    target = Path(out).expanduser()
    target = target if target.is_absolute() else Path(os.getcwd()) / target
    try:
        st = target.stat()
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise PipelineError(f"{target}: {e.strerror or e}") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise PipelineError(f"{target}: is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise PipelineError(f"{target}: exists and is not a regular file; not replaced")
    if not target.parent.is_dir():
        raise PipelineError(f"{target}: directory {target.parent} does not exist")
    return target


def write_output(out: str | Path, data: str | bytes) -> Path:
    """Write atomically (temporary file, then rename) after :func:`output_target`'s checks."""
    from groundstation.fileio import atomic_write_bytes

    target = output_target(out)
    try:
        atomic_write_bytes(target, data.encode("utf-8") if isinstance(data, str) else data)
    except OSError as e:
        raise PipelineError(f"{target}: cannot write: {e.strerror or e}") from None
    return target


@dataclass(frozen=True, kw_only=True, eq=False)
class Exported:
    """An export: the file written, its format, the mission and the build summary."""

    path: Path
    fmt: str
    built: Built
    replaced: bool

    def line(self) -> str:
        return export_line(self.path, self.fmt, self.built.summary, replaced=self.replaced)


def export_line(out: str | Path, fmt: str, summary: dict[str, Any], *, replaced: bool = False) -> str:
    """The one line an export reports (the CLI and the app): items, fence, rally, simplification."""
    simp = summary.get("simplify")
    extra = ""
    if simp:
        extra = (f"; simplified {simp['waypoints_before']} -> {simp['waypoints_after']} "
                 f"waypoints, {summary['items_before']} -> {summary['items']} items "
                 f"(max deviation {simp['max_deviation_m']:.2f} m)")
    return (f"{'replaced' if replaced else 'wrote'} {out} ({fmt}): {summary['items']} mission "
            f"items, {summary['fence_items']} fence, {summary['rally_items']} rally{extra}")


def export(scenario: Scenario, path: np.ndarray, out: str | Path, options: BuildOptions | None = None, *,
           fmt: str | None = None, overwrite: bool = True, source: str = "") -> Exported:
    """Build the mission of ``path`` and write it to ``out`` (format from ``fmt`` or the
    extension). With ``overwrite=False`` an existing file is refused (the front-end asks
    first, then calls again with ``overwrite=True``)."""
    name = export_format(out, fmt)
    target = output_target(out)
    existed = target.exists()
    if existed and not overwrite:
        raise PipelineError(f"{target}: exists; not replaced")
    built = build_mission(scenario, path, options, fmt=name, source=source)
    write_output(target, export_text(built, name, scenario))
    return Exported(path=target, fmt=name, built=built, replaced=existed)


def default_export_name(scenario: Scenario, planner: str, ext: str = ".waypoints") -> str:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in planner)
    return f"{scenario.name}_{safe}{ext}"
