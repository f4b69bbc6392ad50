"""CLI commands (filled by its issue)."""

import typing

import typer

from groundstation.cli.app import app, bench_app  # noqa: F401

# -- uavplan sitl (issue 9: the loopback vehicle emulator) ----------------------------

@app.command("sitl")
def sitl_command(
    connect: list[str] = typer.Option(
        None, "--connect", help="Send to a ground station: udpout:HOST:PORT (repeatable). "
        "Default udpout:127.0.0.1:14550 when no --listen is given either."),
    listen: list[str] = typer.Option(
        None, "--listen", help="Bind and answer whoever talks: udpin:HOST:PORT (repeatable)."),
    sysid: int = typer.Option(1, help="MAVLink system id of the vehicle."),
    autopilot: str = typer.Option("px4", help="px4 | ardupilot | generic (HEARTBEAT and modes)."),
    speedup: float = typer.Option(1.0, help="Simulated seconds per wall-clock second."),
    drop: float = typer.Option(0.0, help="Probability a datagram is lost (both directions)."),
    duplicate: float = typer.Option(0.0, help="Probability a datagram is delivered twice."),
    reorder: float = typer.Option(0.0, help="Probability a datagram is delayed past the next."),
    seed: int | None = typer.Option(None, help="Seed of the lossy link (reproducible losses)."),
    signing_key: str | None = typer.Option(
        None, envvar="UAVPLAN_SIGNING_KEY", show_envvar=True,
        help="MAVLink 2 signing key, 64 hex digits: unsigned or wrongly signed messages are refused."),
    home: str | None = typer.Option(None, help="LAT,LON,ALT of home (default: the scenario's "
                                    "or Zurich airfield)."),
    scenario: str | None = typer.Option(None, help="Scenario NAME or FILE: home, vehicle "
                                        "limits and terrain."),
    gcs_timeout: float = typer.Option(5.0, help="RTL after this many seconds without a "
                                      "ground-station heartbeat while flying."),
    fence_action: str = typer.Option("warn", help="On leaving the uploaded geofence: none | "
                                     "warn | rtl."),
    battery: float = typer.Option(100.0, help="Battery charge at power-on, percent."),
    arm_min_battery: float = typer.Option(15.0, help="Pre-arm check: arming is denied below this "
                                          "charge, percent (PX4 BAT_LOW_THR 15 %; 0: off)."),
    json_out: bool = typer.Option(False, "--json", help="Print the status as one JSON object "
                                  "per second on stdout instead of a status line."),
    vehicles: int = typer.Option(1, "--vehicles", help="Emulate N vehicles (sysids from --sysid up) "
                                 "behind the one endpoint, in one world."),
    port_per_vehicle: bool = typer.Option(False, "--port-per-vehicle", help="With --vehicles: each "
                                          "vehicle also on its own port (the endpoint's port + 1, + 2, ...)."),
    fleet: str | None = typer.Option(None, "--fleet", help="Fleet plan, fleet file or scenario with a [fleet] table: one vehicle per "
                                     "entry (its sysid) on its launch point."),
) -> None:
    """Run an emulated vehicle on loopback UDP until Ctrl-C (MAVLink 2, MAVSDK/QGC/MAVProxy)."""
    import asyncio
    import dataclasses
    import json
    import sys

    from groundstation.cli.app import UserError, make_rng
    from sitl.emulator import Emulator, EmulatorConfig, EndpointError, parse_home, parse_signing_key
    from sitl.emulator.config import config_for_scenario
    from sitl.emulator.serve import serve

    try:
        kw: dict = dict(sysid=sysid, autopilot=autopilot, speedup=speedup, drop=drop,
                        duplicate=duplicate, reorder=reorder, gcs_timeout_s=gcs_timeout,
                        fence_action=fence_action, battery=battery / 100.0,
                        arm_min_battery=arm_min_battery / 100.0)
        if signing_key:
            kw["signing_key"] = parse_signing_key(signing_key)
        if home:
            kw["home"] = parse_home(home)
        sc = None
        if scenario:
            from missions.scenarios import load_scenario

            sc = load_scenario(scenario)
            cfg = config_for_scenario(sc, **kw)
        else:
            cfg = EmulatorConfig(**kw)
        # a bare HOST:PORT gets the option's scheme
        urls = [f"udpout:{u}" if u.count(":") == 1 else u for u in connect or []]
        urls += [f"udpin:{u}" if u.count(":") == 1 else u for u in listen or []]
        emu: typing.Any  # an Emulator, or a FleetEmulator (same start/stop/status/check)
        if vehicles != 1 or port_per_vehicle or fleet:
            from sitl.emulator.fleet import fleet_emulator

            emu = fleet_emulator(cfg, urls or ["udpout:127.0.0.1:14550"], vehicles=vehicles,
                                 port_per_vehicle=port_per_vehicle, fleet_text=_read(fleet) if fleet else None,
                                 rng=make_rng(seed), scenario=sc)
        else:
            emu = Emulator(cfg, urls or ["udpout:127.0.0.1:14550"], rng=make_rng(seed), scenario=sc)
    except (ValueError, EndpointError) as e:  # ScenarioError is a ValueError
        raise UserError(str(e)) from None

    tty = sys.stderr.isatty()
    calls = [0]

    def show(status) -> None:
        if calls[0] == 0 and not json_out:
            ids = getattr(status, "sysids", (cfg.sysid,))
            typer.echo(f"sitl: sysid {', '.join(map(str, ids))} ({cfg.autopilot}) on "
                       f"{', '.join(status.addresses)}; Ctrl-C stops", err=True)
        if json_out:
            sys.stdout.write(json.dumps(dataclasses.asdict(status), separators=(",", ":")) + "\n")
            sys.stdout.flush()
        elif tty:
            sys.stderr.write("\r" + status.line() + "\x1b[K")
            sys.stderr.flush()
        elif calls[0] % 10 == 0:  # a log, not a terminal: every 10 s
            sys.stderr.write(status.line() + "\n")
            sys.stderr.flush()
        calls[0] += 1

    try:
        asyncio.run(serve(emu, on_status=show))
    except EndpointError as e:
        raise UserError(str(e)) from None
    except KeyboardInterrupt:
        pass
    if not json_out:
        typer.echo("\nsitl: stopped", err=True)


def _read(path: str) -> str:
    from groundstation.cli.app import UserError
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import read_text

    try:
        return read_text(path)
    except PipelineError as e:
        raise UserError(str(e)) from None


# -- uavplan upload / download / fly (issue 10: the ground-station link) ---------------
from groundstation.cli import vehicle_link as _link  # noqa: E402

_link.register(app)
