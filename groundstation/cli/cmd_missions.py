"""``uavplan export`` (path file -> mission file) and ``uavplan import`` (mission file -> items).

``export PATH.json --format wpl|plan|kml --out FILE`` turns a planned path into a
MAVLink mission (``missions.convert``), optionally simplified first
(``--simplify TOL``, ``missions.simplify``), with a geofence from the scenario in the
formats that carry one (``.plan``, ``.kml``), and writes it atomically.
``import FILE`` reads a ``.waypoints`` or ``.plan`` file back into mission items and,
with ``--scenario``, into a path in the scenario's local frame (``--out PATH.json``
writes it as a path file for ``evaluate`` / ``verify``).

Exit codes: 0 written / read; 2 bad input (unreadable or malformed file, unknown
scenario, bad option, unwritable output) with one ``error: ...`` line.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import app, emit_json, fail
from groundstation.textsafe import printable
from missions import formats
from missions.convert import (
    MissionOptions,
    geodetic_to_enu,
)
from missions.items import Cmd, MissionItem
from missions.mission import Mission
from planners.scenario import Scenario


class FormatName(StrEnum):
    wpl = "wpl"
    plan = "plan"
    kml = "kml"


class EndName(StrEnum):
    land = "land"
    rtl = "rtl"


class FrameChoice(StrEnum):
    relative = "relative"
    amsl = "amsl"
    terrain = "terrain"


def _scenario(ref: str) -> Scenario:
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import load_scenario

    try:
        return load_scenario(ref)
    except PipelineError as e:
        fail(str(e))


def command_name(command: int) -> str:
    try:
        return Cmd(command).name
    except ValueError:
        return str(int(command))


def item_json(it: MissionItem) -> dict[str, Any]:
    return {"seq": it.seq, "command": int(it.command), "name": command_name(it.command),
            "frame": int(it.frame), "current": it.current, "autocontinue": it.autocontinue,
            "params": [it.param1, it.param2, it.param3, it.param4],
            "x": it.x, "y": it.y, "z": it.z, "mission_type": int(it.mission_type)}


# -- export -----------------------------------------------------------------------------
def export_mission(path_file: Path, *, fmt: str, scenario_ref: str | None,
                   options: MissionOptions, simplify: float | None, fence: bool | None,
                   rally: bool, min_clearance: float = 0.0) -> tuple[str, Mission, dict[str, Any]]:
    """Text of the mission file and a summary (``groundstation.pipeline.build``; bad input
    -> one-line exit 2). The path's status is recomputed against its scenario."""
    from groundstation.pipeline import PipelineError, build, opening

    try:
        op = opening.open_path_file(path_file, scenario=scenario_ref)
        opts = build.BuildOptions(mission=options, simplify_m=simplify, min_clearance_m=min_clearance,
                                  fence=fence, rally=rally)
        assert op.path is not None  # a path file always holds one
        built = build.build_mission(op.scenario, op.path, opts, fmt=fmt, source=str(path_file))
        text = build.export_text(built, fmt, op.scenario)
    except PipelineError as e:
        fail(str(e))
    summary = {"format": fmt, **built.summary}
    r = op.result
    if r is not None and r.status != "exact":  # recomputed: the file's own status is not trusted
        summary["warnings"] = [f"the path's status on {op.scenario.name} is '{r.status}' ({r.reason})",
                               *summary["warnings"]]
    return text, built.mission, summary


@app.command("export")
def export_cmd(
    path: Annotated[Path, typer.Argument(help="path file (JSON, as printed by `plan --json`)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="mission file to write")],
    fmt: Annotated[FormatName | None, typer.Option(
        "--format", "-f", help="wpl (.waypoints), plan (QGC .plan) or kml; default: from --out")] = None,
    scenario: Annotated[str | None, typer.Option(
        "--scenario", help="scenario name or TOML file (default: the one the path file names)")] = None,
    end: Annotated[EndName, typer.Option("--end", help="end action")] = EndName.land,
    simplify: Annotated[float | None, typer.Option(
        "--simplify", metavar="TOL", help="drop waypoints within TOL metres while every leg stays clear")] = None,
    min_clearance: Annotated[float, typer.Option(
        "--min-clearance", help="with --simplify: obstacle clearance (m) every new leg keeps")] = 0.0,
    frame: Annotated[FrameChoice, typer.Option(
        "--frame", help="altitude frame of the items")] = FrameChoice.relative,
    speed: Annotated[float | None, typer.Option(
        "--speed", help="DO_CHANGE_SPEED m/s (default: the scenario's cruise speed; 0: none)")] = None,
    acceptance_radius: Annotated[float | None, typer.Option(
        "--acceptance-radius", help="waypoint acceptance radius m (default: the vehicle's)")] = None,
    hold: Annotated[float, typer.Option("--hold", help="hold time at each waypoint, s")] = 0.0,
    int_frames: Annotated[bool, typer.Option(
        "--int-frames/--no-int-frames",
        help="frame numbers 6/5/11 (MISSION_ITEM_INT) or 3/0/10 as QGC and Mission Planner write")] = True,
    fence: Annotated[bool | None, typer.Option(
        "--fence/--no-fence", help="geofence from the scenario (default: on for plan/kml)")] = None,
    rally: Annotated[bool, typer.Option("--rally", help="rally points at launch and goal")] = False,
    json: Annotated[bool, typer.Option("--json", help="JSON summary on stdout")] = False,
) -> None:
    """Export a planned path as a MAVLink mission file (.waypoints, .plan or .kml)."""
    from groundstation.pipeline import PipelineError, build

    try:
        name = build.export_format(out, fmt.value if fmt else None)
        options = build.mission_options(frame=frame.value, end=end.value, speed_mps=speed,
                                        acceptance_radius_m=acceptance_radius, hold_s=hold,
                                        int_frames=int_frames)
        target = build.output_target(out)
    except PipelineError as e:
        fail(str(e))
    text, _, summary = export_mission(path, fmt=name, scenario_ref=scenario, options=options,
                                      simplify=simplify, fence=fence, rally=rally,
                                      min_clearance=min_clearance)
    try:
        build.write_output(target, text)
    except PipelineError as e:
        fail(str(e))
    summary["out"] = str(out)
    if json:
        emit_json(summary)
        return
    for w in summary["warnings"]:
        typer.echo(f"warning: {printable(w)}", err=True)
    typer.echo(printable(build.export_line(out, name, summary), newlines=True))


# -- import -----------------------------------------------------------------------------
def _is_kml(file: Path, fmt: Any) -> bool:
    try:
        return formats.format_for(file, fmt.value if fmt is not None else None) == "kml"
    except ValueError:  # no known extension: import_mission looks at the content
        return False


def _write_path(file: Path, out: Path | None, scenario: str, path: Any, name: str, what: str) -> None:
    """``--out``: the imported path as a path file naming ``scenario`` as given."""
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import write_imported_path

    if out is None:
        return
    try:
        write_imported_path(path, out, scenario, name, what, str(file))
    except PipelineError as e:
        fail(str(e))


def _echo_path(sc: Scenario | None, path: Any, out: Path | None) -> None:
    if sc is not None and path is not None:
        typer.echo(f"path in {printable(sc.name)}: {len(path)} waypoints")
        if out is not None:
            typer.echo(f"wrote {printable(out)}")


def _import_kml(file: Path, scenario: str | None, out: Path | None, json: bool) -> None:
    """``uavplan import`` of a KML: the (lat, lon, alt AMSL) line, and the path with --scenario."""
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import read_kml_line

    try:
        geo = read_kml_line(file)
    except PipelineError as e:
        fail(str(e))
    sc = _scenario(scenario) if scenario else None
    path = None
    if sc is not None:
        path = geodetic_to_enu(sc.home, geo[:, 0], geo[:, 1], geo[:, 2])
        _write_path(file, out, scenario or sc.name, path, "kml", "points on the path line")
    if json:
        emit_json({"file": str(file), "format": "kml", "home": None, "items": [], "fence": [], "rally": [],
                   "line": geo.tolist(), "path": None if path is None else path.tolist(),
                   "scenario": None if sc is None else sc.name})
        return
    typer.echo(f"{printable(file)} (kml): a path line of {len(geo)} points, no mission items (KML has none)")
    for la, lo, al in geo:
        typer.echo(f"  {la:.8f} {lo:.8f} {al:9.2f} m AMSL")
    _echo_path(sc, path, out)


def _import_geojson(file: Path, out: Path | None, height_property: str, home_alt: float,
                    json: bool) -> None:
    """``uavplan import city.geojson --out city.toml``: buildings and no-fly zones."""
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import import_geojson

    if out is None:
        fail("--out: a GeoJSON import writes a scenario; name its .toml file")
    try:
        sc, target = import_geojson(file, out, height_property=height_property, home_alt_m=home_alt)
    except PipelineError as e:
        fail(str(e))
    if json:
        emit_json({"file": str(file), "format": "geojson", "scenario": str(target),
                   "prisms": len(sc.prisms), "no_fly_zones": len(sc.no_fly_zones)})
        return
    typer.echo(f"{printable(file)} (geojson): {len(sc.prisms)} buildings, {len(sc.no_fly_zones)} "
               f"no-fly zones; wrote {printable(target)}")


def import_mission(file: Path, fmt: str | None) -> tuple[str, Mission]:
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import read_mission

    try:
        return read_mission(file, fmt)
    except PipelineError as e:
        fail(str(e))


@app.command("import")
def import_cmd(
    file: Annotated[Path, typer.Argument(help=".waypoints, .plan or .kml file")],
    fmt: Annotated[FormatName | None, typer.Option(
        "--format", "-f", help="wpl, plan or kml (default: from the extension or content)")] = None,
    scenario: Annotated[str | None, typer.Option(
        "--scenario", help="scenario whose local frame the path is given in")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="write the path as a path file (needs --scenario)")] = None,
    json: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
    height_property: Annotated[str, typer.Option(
        "--height-property", help=".geojson: the buildings' height property (m above ground)")] = "height",
    home_alt: Annotated[float, typer.Option(
        "--home-alt", help=".geojson: ground elevation at the start, m AMSL")] = 0.0,
) -> None:
    """Read a mission file back into mission items (and a path with --scenario).

    A ``.kml`` carries no MAVLink items: its path line becomes the path (every vertex, the
    takeoff and landing points included). A ``.geojson`` of buildings (Polygon or
    MultiPolygon with a height) and no-fly zones (``layer = "no_fly"``) becomes a WGS84
    scenario (``--out city.toml``)."""
    if file.suffix.lower() == ".geojson":
        _import_geojson(file, out, height_property, home_alt, json)
        return
    if out is not None and scenario is None:
        fail("--out needs --scenario (the path is written in a scenario's local frame)")
    if out is not None:
        from groundstation.fileio import check_replaceable

        try:
            check_replaceable(out)  # before reading anything: never replaced
        except OSError as e:
            fail(f"{out}: cannot write: {e.strerror}")
    if _is_kml(file, fmt):
        _import_kml(file, scenario, out, json)
        return
    name, mission = import_mission(file, fmt.value if fmt else None)
    sc = _scenario(scenario) if scenario else None
    path = None
    if sc is not None:
        from groundstation.pipeline import PipelineError
        from groundstation.pipeline.opening import mission_path

        try:
            path = mission_path(sc, mission, str(file))
        except PipelineError as e:
            fail(str(e))
        _write_path(file, out, scenario or sc.name, path, name, "position items")
    if json:
        emit_json({"file": str(file), "format": name,
                   "home": {"lat": mission.home[0], "lon": mission.home[1],
                            "alt": mission.home[2]},
                   "items": [item_json(it) for it in mission.items],
                   "fence": [item_json(it) for it in mission.fence],
                   "rally": [item_json(it) for it in mission.rally],
                   "path": None if path is None else path.tolist(),
                   "scenario": None if sc is None else sc.name})
        return
    lat, lon, alt = mission.home
    typer.echo(f"{printable(file)} ({name}): home {lat:.8f}, {lon:.8f}, {alt:.2f} m AMSL; "
               f"{len(mission.items)} mission items, {len(mission.fence)} fence, "
               f"{len(mission.rally)} rally")
    for it in mission.items + mission.fence + mission.rally:
        typer.echo(f"  {int(it.mission_type)}:{it.seq:3d} {command_name(it.command):<34} "
                   f"frame {int(it.frame):2d}  {it.x:.8f} {it.y:.8f} {it.z:9.2f}  "
                   f"p {it.param1:g} {it.param2:g} {it.param3:g} {it.param4:g}")
    _echo_path(sc, path, out)
