"""``uavplan upload``, ``start``, ``download`` and ``fly``: the vehicle on the command line.

Thin over :mod:`groundstation.pipeline`: a path file (``.json`` from ``uavplan plan``) is
built into a mission (fence on; ``--rally``, ``--simplify``, ``--end``, ``--frame``,
``--speed`` as for ``export``); a mission file (``.waypoints``, ``.plan``) is taken as it
is and checked against ``--scenario`` when given ("unchecked: no scenario" otherwise).
The pipeline's gate runs before the upload and again before arming; a refusal names the
first reason and exits 1, ``--force`` overrides it. Exit codes: 0 done, 1 refused or the
link or the vehicle failed the job, 2 bad input, 130 ``fly`` stopped by Ctrl-C (the
vehicle left in RTL or hold).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import JobFailed, UserError, emit_json, make_rng
from groundstation.link.errors import ConnectionUrlError, LinkError, SigningError
from groundstation.link.signing import ENV_VAR, SigningKey, resolve_key
from groundstation.link.telemetry import VehicleStatus
from groundstation.pipeline import PipelineError, Refused
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording
from groundstation.textsafe import printable

ConnectOpt = Annotated[str, typer.Option("--connect", help="udpin:HOST:PORT, udpout:HOST:PORT, "
                                         "tcp:HOST:PORT, tcpin:HOST:PORT or serial:DEV:BAUD")]
KeyOpt = Annotated[str | None, typer.Option(
    "--signing-key", help=f"MAVLink 2 signing key, 64 hex digits (or ${ENV_VAR}); never logged")]
JsonOpt = Annotated[bool, typer.Option("--json", help="JSON summary on stdout")]
TimeoutOpt = Annotated[float, typer.Option("--timeout", min=0.001, max=1e6,
                                           help="seconds to wait for the vehicle's heartbeat")]
ForceOpt = Annotated[bool, typer.Option("--force", help="go ahead although the pre-flight gate refuses")]
ScenarioOpt = Annotated[str | None, typer.Option(
    "--scenario", help="scenario to check the mission against (default: the one a path file names)")]
SeedOpt = Annotated[int, typer.Option("--seed", help="seed of the flyability simulation (disturbances)")]
RallyOpt = Annotated[bool, typer.Option("--rally", help="path files: rally points at launch and goal")]
FenceOpt = Annotated[bool, typer.Option("--fence/--no-fence", help="path files: geofence from the scenario")]
SimplifyOpt = Annotated[float | None, typer.Option(
    "--simplify", metavar="TOL", help="path files: drop waypoints within TOL m while every leg stays clear")]
EndOpt = Annotated[str, typer.Option("--end", help="path files: end action, land or rtl")]
FrameOpt = Annotated[str, typer.Option("--frame", help="path files: relative, amsl or terrain")]
SpeedOpt = Annotated[float | None, typer.Option(
    "--speed", help="path files: DO_CHANGE_SPEED m/s (default: the scenario's cruise speed; 0: none)")]
LaunchTolOpt = Annotated[float, typer.Option(
    "--launch-tolerance", help="m the vehicle may stand from the mission's launch point")]
EnduranceOpt = Annotated[float, typer.Option(
    "--endurance", help="s a full battery flies (the gate's battery check)")]


@dataclass(frozen=True, kw_only=True)
class Source:
    """What was loaded and checked: the pipeline's mission check and how it was made."""

    check: Any  # groundstation.pipeline.MissionCheck
    kind: str  # "mission" | "path"

    @property
    def mission(self) -> Any:
        return self.check.mission

    @property
    def scenario(self) -> Any:
        return self.check.scenario


def load_source(path: Path, *, scenario: str | None, seed: int, rally: bool = False, fence: bool = True,
                simplify: float | None = None, end: str = "land", frame: str = "relative",
                speed: float | None = None, force: bool = False) -> Source:
    """Open a path or mission file and check it (bad input: UserError).

    A path file that names another scenario than ``--scenario`` is refused naming both
    (the pipeline's words); with ``--force`` it is checked against ``--scenario``.
    """
    from groundstation.pipeline import build, check_mission, opening

    try:
        kind = opening.file_kind(path)
        if kind == "path":
            if scenario is None:
                op = opening.open_path_file(path)
            else:
                given = opening.load_scenario(scenario)
                try:
                    op = opening.open_path_file(path, against=given)
                except PipelineError as e:
                    if not force:
                        raise
                    op = opening.open_path_file(path, scenario=scenario)  # other bad input raises again
                    typer.echo(f"warning: checked against {given.name} (--force) despite: {e}", err=True)
            opts = build.BuildOptions(mission=build.mission_options(frame=frame, end=end, speed_mps=speed),
                                      simplify_m=simplify, fence=fence, rally=rally)
            assert op.path is not None  # a path file always holds one
            built = build.build_mission(op.scenario, op.path, opts, source=str(path))
            chk = check_mission(built.mission, scenario=op.scenario, path=built.path, rng=make_rng(seed),
                                source=str(path))
        else:
            op = opening.open_mission_file(path, scenario=scenario)
            sc = op.scenario if op.checked_against != "none" else None
            chk = check_mission(op.mission, scenario=sc, rng=make_rng(seed), source=str(path))
    except PipelineError as e:
        raise UserError(str(e)) from None
    return Source(check=chk, kind=kind if kind == "path" else "mission")


def _limits(launch_tolerance: float, endurance: float) -> Any:
    from groundstation.pipeline import GateLimits

    try:
        return GateLimits(launch_tolerance_m=launch_tolerance, battery_endurance_s=endurance)
    except ValueError as e:
        raise UserError(str(e)) from None


def _precheck(file: Path, src: Source, force: bool) -> None:
    """The mission's own reasons refuse before any vehicle is reached (same words as the
    gate gives later)."""
    from groundstation.pipeline import gate

    v = gate(src.check, stage="upload", force=force)
    if not v.allowed:
        raise JobFailed(f"{file}: {v.refusal()}; --force goes ahead anyway")


def _estimate(src: Source) -> Any:
    """The mission's flight time and energy (takeoff, climb, cruise, landing), as the app
    shows them before upload (``groundstation.pipeline.energy``)."""
    from groundstation.pipeline.energy import mission_energy

    return mission_energy(src.check)


def _warn_forced(file: Path, verdict: Any) -> None:
    """A forced verdict and the unchecked note (a mission of no known scenario) as warnings."""
    if verdict.stage == "upload" or not verdict.forced:
        for note in verdict.notes:
            typer.echo(f"warning: {file}: {note}", err=True)
    if verdict.forced and verdict.allowed:
        typer.echo(f"warning: {file}: {verdict.stage} forced (--force) despite: {verdict.reason}", err=True)


def _key(signing_key: str | None) -> SigningKey | None:
    try:
        return resolve_key(signing_key)
    except SigningError as e:
        raise UserError(str(e)) from None


def _run(file: Path, coro_fn: Callable[[], Any]) -> Any:
    """Run a coroutine; link errors and refusals become one-line errors with their exit code."""
    try:
        return asyncio.run(coro_fn())
    except ConnectionUrlError as e:
        raise UserError(str(e)) from None
    except Refused as e:
        hint = "" if e.verdict.forced else "; --force goes ahead anyway"  # forced: no override lifts it
        raise JobFailed(f"{file}: {e.verdict.refusal()}{hint}") from None
    except LinkError as e:
        raise JobFailed(str(e)) from None


def _progress(enabled: bool) -> Callable[[str, int, int], None] | None:
    if not enabled:
        return None
    last = [0.0]

    def show(phase: str, done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] > 0.2 or done == total:
            last[0] = now
            sys.stderr.write(f"\r{phase} {done}/{total}\x1b[K")
            sys.stderr.flush()
    return show


# -- commands ---------------------------------------------------------------------------
def upload_cmd(
    file: Annotated[Path, typer.Argument(help="mission (.waypoints, .plan) or path file (.json)")],
    connect: ConnectOpt,
    signing_key: KeyOpt = None,
    no_verify: Annotated[bool, typer.Option("--no-verify", help="skip the read-back comparison")] = False,
    force: ForceOpt = False,
    scenario: ScenarioOpt = None,
    seed: SeedOpt = 0,
    rally: RallyOpt = False,
    fence: FenceOpt = True,
    simplify: SimplifyOpt = None,
    end: EndOpt = "land",
    frame: FrameOpt = "relative",
    speed: SpeedOpt = None,
    launch_tolerance: LaunchTolOpt = 5.0,
    endurance: EnduranceOpt = 1200.0,
    timeout: TimeoutOpt = 5.0,
    json: JsonOpt = False,
) -> None:
    """Upload a mission (with fence and rally) through the pre-flight gate, verified by read-back.
    A fleet plan: every vehicle's mission to it (by sysid), through the fleet gate."""
    from groundstation.link.mission_protocol import type_name
    from groundstation.link.vehicle import Vehicle
    from groundstation.pipeline import vehicle as ops
    from groundstation.pipeline.fleet import is_fleet_plan_file

    key = _key(signing_key)
    limits = _limits(launch_tolerance, endurance)
    if is_fleet_plan_file(file):
        from groundstation.cli.fleet_cli import link_fleet

        return link_fleet(file, connect=connect, fly=False, force=force, no_verify=no_verify, seed=seed,
                          limits=limits, speedup=1.0, timeout=timeout, max_flight=None, json=json, signing_key=key)
    src = load_source(file, scenario=scenario, seed=seed, rally=rally, fence=fence, simplify=simplify,
                      end=end, frame=frame, speed=speed, force=force)
    _precheck(file, src, force)
    estimate = _estimate(src)

    async def go() -> Any:
        async with await Vehicle.connect(connect, signing_key=key, timeout_s=timeout) as v:
            if not json:  # once a vehicle answers: a bad option or no vehicle stays one line
                typer.echo(f"upload: estimate {estimate.line()}", err=True)
            return await ops.upload(v, src.check, force=force, limits=limits, verify=not no_verify,
                                    progress=_progress(not json and sys.stderr.isatty()))

    up = _run(file, go)
    if sys.stderr.isatty() and not json:
        sys.stderr.write("\n")
    _warn_forced(file, up.verdict)
    if json:
        emit_json({"file": str(file), "kind": src.kind, "checked": src.check.checked,
                   "forced": up.verdict.forced, "refused": up.verdict.reason,
                   "notes": list(up.verdict.notes), "estimate": estimate.as_dict(),
                   "uploads": [asdict(r) for r in up.reports]})
        return
    for r in up.reports:
        how = "verified by read-back" if r.verified else "not verified (--no-verify)"
        typer.echo(f"uploaded {r.count} {type_name(r.mission_type)} items in {r.upload_s:.2f} s, "
                   f"{how}; {r.retries} resends")


def download_cmd(
    connect: ConnectOpt,
    out: Annotated[Path, typer.Option("--out", help="file to write (.waypoints or .plan)")],
    signing_key: KeyOpt = None,
    timeout: TimeoutOpt = 5.0,
    json: JsonOpt = False,
) -> None:
    """Download the vehicle's mission, fence and rally points into a mission file."""
    from groundstation.link.errors import MissionAckError
    from groundstation.link.vehicle import Vehicle
    from groundstation.pipeline.build import output_target, write_output
    from missions import formats
    from missions.items import MissionType
    from missions.mission import Mission

    key = _key(signing_key)
    try:
        fmt = formats.format_for(out)
        if fmt not in formats.READABLE:
            raise PipelineError(f"{out}: download writes {', '.join(formats.READABLE)} files, not {fmt}")
        output_target(out)
    except (ValueError, PipelineError) as e:
        raise UserError(str(e)) from None

    async def go() -> tuple[Any, dict[str, int]]:
        async with await Vehicle.connect(connect, signing_key=key, timeout_s=timeout) as v:
            lists: dict[int, list[Any]] = {}
            for mtype in (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY):
                try:
                    lists[mtype] = await v.mission.download(mission_type=mtype)
                except MissionAckError:
                    if mtype == MissionType.MISSION:
                        raise
                    lists[mtype] = []  # the vehicle has no fence / rally support
            home = await _home(v)
        mission = Mission(home=home, items=tuple(lists[MissionType.MISSION]),
                          fence=tuple(lists[MissionType.FENCE]), rally=tuple(lists[MissionType.RALLY]))
        return mission, {"mission": len(mission.items), "fence": len(mission.fence),
                         "rally": len(mission.rally)}

    mission, counts = _run(out, go)
    try:
        write_output(out, formats.dumps(mission, fmt))
    except PipelineError as e:
        raise UserError(str(e)) from None
    if json:
        emit_json({"out": str(out), "format": fmt, "home": list(mission.home), **counts})
    else:
        typer.echo(f"downloaded {counts['mission']} mission, {counts['fence']} fence, "
                   f"{counts['rally']} rally items to {out}")


async def _home(v: Any) -> tuple[float, float, float]:
    """HOME_POSITION (asked for with REQUEST_MESSAGE), else the current position."""
    from pymavlink.dialects.v20 import common as mavlink

    with v.conn.subscribe(("HOME_POSITION",)) as sub:
        with contextlib.suppress(LinkError):
            await v.action.long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        m = await sub.get(1.0)
    if m is not None:
        return (m.latitude / 1e7, m.longitude / 1e7, m.altitude / 1000.0)
    p = v.telemetry.status.position
    return (p.lat_deg, p.lon_deg, p.alt_amsl_m) if p is not None else (0.0, 0.0, 0.0)


def fly_cmd(
    file: Annotated[Path, typer.Argument(help="mission (.waypoints, .plan) or path file (.json)")],
    connect: Annotated[str | None, typer.Option(
        "--connect", help="vehicle URL; without it a built-in emulator is started")] = None,
    signing_key: KeyOpt = None,
    no_verify: Annotated[bool, typer.Option("--no-verify", help="skip the read-back comparison")] = False,
    force: ForceOpt = False,
    scenario: ScenarioOpt = None,
    seed: SeedOpt = 0,
    rally: RallyOpt = False,
    fence: FenceOpt = True,
    simplify: SimplifyOpt = None,
    end: EndOpt = "land",
    frame: FrameOpt = "relative",
    speed: SpeedOpt = None,
    launch_tolerance: LaunchTolOpt = 5.0,
    endurance: EnduranceOpt = 1200.0,
    speedup: Annotated[float, typer.Option("--speedup", help="built-in emulator: simulated "
                                           "seconds per second")] = 1.0,
    safe: Annotated[str, typer.Option("--safe", help="what Ctrl-C leaves the vehicle doing: "
                                      "rtl or hold")] = "rtl",
    timeout: TimeoutOpt = 5.0,
    max_flight: Annotated[float | None, typer.Option(
        "--max-flight", min=0.001, help="stop watching after this many seconds (the vehicle flies on; "
        "exit 1); default: until landed")] = None,
    json: JsonOpt = False,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
    replan: Annotated[bool, typer.Option(
        "--replan", help="replan in flight around traffic (ADSB_VEHICLE) and pop-up zones the vehicle "
        "reports (groundstation.replan)")] = False,
    horizon: Annotated[float, typer.Option("--horizon", min=0.1, max=1e4,
                                           help="--replan: seconds ahead traffic conflicts are acted on")] = 12.0,
    margin: Annotated[float, typer.Option("--margin", min=0.0, max=1e4,
                                          help="--replan: metres kept from known zones and traffic")] = 3.0,
    traffic_margin: Annotated[str, typer.Option(
        "--traffic-margin", help="--replan: shape of a track's grown margin: cylinder (horizontal and "
        "vertical apart) | sphere")] = "cylinder",
) -> None:
    """Upload, arm, start and follow a mission until landed, through the pre-flight gate.
    A fleet plan: every vehicle, each started at its launch time (divided by --speedup)."""
    from groundstation.pipeline.fleet import is_fleet_plan_file

    if is_fleet_plan_file(file):
        from groundstation.cli.fleet_cli import link_fleet

        return link_fleet(file, connect=connect, fly=True, force=force, no_verify=no_verify, seed=seed,
                          limits=_limits(launch_tolerance, endurance), speedup=speedup, timeout=timeout,
                          max_flight=max_flight, json=json, signing_key=_key(signing_key))
    _fly(file, connect=connect, signing_key=signing_key, no_verify=no_verify, force=force,
         scenario=scenario, seed=seed, build={"rally": rally, "fence": fence, "simplify": simplify,
                                               "end": end, "frame": frame, "speed": speed},
         limits=_limits(launch_tolerance, endurance), speedup=speedup, safe=safe, timeout=timeout,
         max_flight=max_flight, json=json, rerun=rerun, rerun_spawn=rerun_spawn, upload=True,
         replan=_replan_params(horizon, margin, traffic_margin) if replan else None)


def _replan_params(horizon: float, margin: float, traffic_margin: str = "cylinder") -> Any:
    from groundstation.replan.predict import ReplanParams

    try:
        return ReplanParams(horizon_s=horizon, margin_m=margin, traffic_margin=traffic_margin)
    except ValueError as e:
        raise UserError(str(e)) from None


def start_cmd(
    file: Annotated[Path, typer.Argument(help="the mission (.waypoints, .plan) or path file (.json) "
                                        "that should be aboard")],
    connect: ConnectOpt,
    signing_key: KeyOpt = None,
    force: ForceOpt = False,
    scenario: ScenarioOpt = None,
    seed: SeedOpt = 0,
    rally: RallyOpt = False,
    fence: FenceOpt = True,
    simplify: SimplifyOpt = None,
    end: EndOpt = "land",
    frame: FrameOpt = "relative",
    speed: SpeedOpt = None,
    launch_tolerance: LaunchTolOpt = 5.0,
    endurance: EnduranceOpt = 1200.0,
    safe: Annotated[str, typer.Option("--safe", help="what Ctrl-C leaves the vehicle doing: "
                                      "rtl or hold")] = "rtl",
    timeout: TimeoutOpt = 5.0,
    max_flight: Annotated[float | None, typer.Option(
        "--max-flight", min=0.001, help="stop watching after this many seconds")] = None,
    json: JsonOpt = False,
) -> None:
    """Arm and start the mission aboard (it must equal FILE's, read back) and follow it."""
    _fly(file, connect=connect, signing_key=signing_key, no_verify=False, force=force,
         scenario=scenario, seed=seed, build={"rally": rally, "fence": fence, "simplify": simplify,
                                               "end": end, "frame": frame, "speed": speed},
         limits=_limits(launch_tolerance, endurance), speedup=1.0, safe=safe, timeout=timeout,
         max_flight=max_flight, json=json, rerun=None, rerun_spawn=False, upload=False)


def _fly(file: Path, *, connect: str | None, signing_key: str | None, no_verify: bool, force: bool,
         scenario: str | None, seed: int, build: dict[str, Any], limits: Any, speedup: float, safe: str,
         timeout: float, max_flight: float | None, json: bool, rerun: Any, rerun_spawn: bool,
         upload: bool, replan: Any = None) -> None:
    from groundstation.link.flight import format_status
    from groundstation.link.vehicle import Vehicle
    from groundstation.pipeline import vehicle as ops

    if safe not in ("rtl", "hold"):
        raise UserError(f"--safe must be rtl or hold, not {safe!r}")
    if not speedup > 0:
        raise UserError("--speedup must be > 0")
    check_path(rerun)
    key = _key(signing_key)
    src = load_source(file, scenario=scenario, seed=seed, force=force, **build)
    _precheck(file, src, force)
    estimate = _estimate(src)
    extra: list[Callable[[VehicleStatus], None]] = []
    tty = sys.stderr.isatty()
    total = len(src.mission.items)
    last = [0.0]
    verdicts: list[Any] = []
    replans: list[Any] = []
    replan_hooks: list[Callable[[Any], None]] = []  # the Rerun recording's, when recording

    def show(s: VehicleStatus) -> None:
        for cb in extra:
            cb(s)
        if json:
            return
        now = time.monotonic()
        if now - last[0] < (0.2 if tty else 2.0):
            return
        last[0] = now
        line = printable(format_status(s, total))  # STATUSTEXT from the vehicle: escaped
        sys.stderr.write(f"\r{line}\x1b[K" if tty else line + "\n")
        sys.stderr.flush()

    def on_verdict(v: Any) -> None:
        verdicts.append(v)
        _warn_forced(file, v)

    async def go() -> Any:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(signal.SIGINT, stop.set)
        async with contextlib.AsyncExitStack() as stack:
            if connect is None:
                url: str = await stack.enter_async_context(ops.builtin_emulator(
                    src.scenario, src.mission, speedup=speedup,
                    signing_key=key.secret if key is not None else None))
                if not json:
                    typer.echo(f"fly: built-in emulator on {url} (speedup {speedup:g})", err=True)
            else:
                url = connect
            v = await Vehicle.connect(url, signing_key=key, timeout_s=timeout)
            stack.push_async_callback(v.close)
            if not json:
                what = f"uploading {total} items" if upload else f"checking the {total} items aboard"
                typer.echo(f"fly: vehicle {v.system_id} found; {what}", err=True)
                typer.echo(f"fly: estimate {estimate.line()}", err=True)
            if replan is not None:  # in-flight replanning beside the flight (issue 21)
                from groundstation.replan.monitor import fly_replanning

                def on_record(r: Any) -> None:
                    replans.append(r)
                    for hook in replan_hooks:
                        hook(r)
                    typer.echo(f"\nfly: {printable(r.line())}", err=True)

                rep, _ = await fly_replanning(
                    v, src.check, params=replan, rng=make_rng(seed), on_record=on_record,
                    force=force, limits=limits, verify=not no_verify, upload_mission=upload, on_status=show,
                    stop=stop, safe_mode=safe, timeout_s=max_flight, on_verdict=on_verdict)
                return rep
            return await ops.fly(v, src.check, force=force, limits=limits, verify=not no_verify,
                                 upload_mission=upload, on_status=show, stop=stop, safe_mode=safe,
                                 timeout_s=max_flight, on_verdict=on_verdict)

    with recording(rerun, rerun_spawn, name=f"fly {file.name}") as rec:
        link_log = None
        if rec is not None:  # the scene, the mission, then telemetry as it comes
            if src.scenario is not None:
                rec.log_scene(src.scenario)
            rec.log_mission(src.mission, scenario=src.scenario)
            link_log = rec.link_listener(scenario=src.scenario, home=src.mission.home)
            if replan is not None:  # each replan: cause, timings, both routes, what was known
                from groundstation.rerun_log.replan import ReplanLogger

                replan_hooks.append(ReplanLogger(rec.stream, root=src.scenario.name if src.scenario else ""))
            extra.append(link_log)
        try:
            rep = _run(file, go)
        finally:
            if link_log is not None:
                link_log.close()
        if link_log is not None:
            link_log.note(f"fly: {rep.outcome}: {rep.message}")
    if not json:
        sys.stderr.write("\n" if tty else "")
    if json:
        d = asdict(rep)
        d.update(file=str(file), kind=src.kind, forced=any(v.forced for v in verdicts),
                 notes=list(src.check.notes), estimate=estimate.as_dict())
        if replan is not None:
            d["replans"] = [{"outcome": r.outcome, "cause": r.cause, "reason": r.reason, "how": r.how,
                             "latency_wall_s": r.latency_wall_s, "latency_sim_s": r.latency_sim_s,
                             "new_route": None if r.new_route is None else r.new_route.tolist()}
                            for r in replans]
        emit_json(d)
    else:
        typer.echo(f"fly: {rep.message}" + (" (built-in emulator stopped)" if connect is None
                                             and rep.outcome == "stopped" else ""))
    if rep.outcome == "stopped":
        raise typer.Exit(130)
    if rep.outcome != "landed":
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``upload``, ``start``, ``download`` and ``fly`` to the command tree."""
    app.command("upload")(upload_cmd)
    app.command("start")(start_cmd)
    app.command("download")(download_cmd)
    app.command("fly")(fly_cmd)
