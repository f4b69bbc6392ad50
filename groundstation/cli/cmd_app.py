"""``uavplan run`` (alias ``tui``): the operator's terminal app; ``uavplan demo`` (lead).

``run [SCENARIO|FILE] [--connect URL] [--rerun FILE.rrd]`` opens the Textual app
(:mod:`groundstation.tui`). Without ``--connect`` the app starts the built-in emulator
for the open scenario when the operator connects. ``--rerun`` records the session
(scenes, every plan's iterations and result, verifications, uploaded missions and the
vehicle's telemetry) with :mod:`groundstation.rerun_log`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import UserError, app, bench_app  # noqa: F401
from groundstation.rerun_log.cli import RerunOpt, RerunSpawnOpt, check_path, recording


def _check_refs(refs: list[str]) -> None:
    from missions.scenarios import scenario_names

    names = set(scenario_names())
    for r in refs:
        if r in names:
            continue
        path = Path(r).expanduser()
        if not path.exists():
            raise UserError(f"{r}: no such file or bundled scenario (bundled: {', '.join(sorted(names))})")
        if path.is_dir():
            raise UserError(f"{r}: is a directory")
        if path.suffix.lower() == ".toml":  # a scenario: validate before the app starts
            from missions.scenarios import ScenarioError, load_scenario

            try:
                load_scenario(path)
            except ScenarioError as e:
                raise UserError(str(e)) from None


def run_app(
    refs: Annotated[list[str] | None, typer.Argument(
        metavar="[SCENARIO|FILE]...",
        help="bundled scenario name, scenario .toml, path file .json or mission file (.waypoints, .plan)")] = None,
    connect: Annotated[str | None, typer.Option(
        "--connect", help="vehicle URL (udpin:HOST:PORT, udpout:..., tcp:...); default: the built-in emulator")] = None,
    rerun: RerunOpt = None,
    rerun_spawn: RerunSpawnOpt = False,
    speedup: Annotated[float, typer.Option(
        "--speedup", help="built-in emulator: simulated seconds per wall-clock second")] = 1.0,
    seed: Annotated[int, typer.Option("--seed", help="seed of the built-in emulator's disturbances")] = 0,
) -> None:
    """Open the terminal app: plan, verify, export, upload, fly and watch."""
    refs = list(refs or [])
    _check_refs(refs)
    if not speedup > 0:
        raise UserError("--speedup must be > 0")
    check_path(rerun)
    from groundstation.tui.app import UavplanApp

    with recording(rerun, rerun_spawn, name="uavplan run") as rec:
        tui = UavplanApp(refs, connect=connect, recorder=rec, speedup=speedup, seed=seed)
        try:
            tui.run()
        finally:
            tui.session._stop_emulator()  # the app closes it on unmount; this covers a crash
    if tui.hangup:  # the terminal is gone; stderr may still reach a log
        import sys

        sys.stderr.write("uavplan run: terminal lost (SIGHUP): exited; the vehicle, if flying, is left "
                         "to its own failsafe (RTL on link loss)\n")
        raise typer.Exit(129)


app.command("run")(run_app)
app.command("tui", help="Alias of `run`.")(run_app)
