"""``uavplan scenario list|show|check``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from groundstation.cli.app import UserError, emit_json, scenario_app
from groundstation.textsafe import printable
from missions.scenarios import (
    ScenarioError,
    dumps,
    load_scenario,
    scenario_names,
    scenario_to_dict,
)
from planners.scenario import Scenario


def load_or_fail(ref: str | Path) -> Scenario:
    """Load a scenario for a CLI command; bad files become ``error: ...`` exit 2."""
    try:
        return load_scenario(ref)
    except ScenarioError as e:
        raise UserError(str(e)) from None


def summary(sc: Scenario) -> str:
    parts = [f"{printable(sc.name)} ({sc.kind})"]
    if sc.terrain is not None:
        parts.append(f"{len(sc.terrain.peaks)} peaks" if hasattr(sc.terrain, "peaks")
                     else "DEM terrain" if hasattr(sc.terrain, "source") else "gridded terrain")
    if sc.obstacles:
        parts.append(f"{len(sc.obstacles)} cylinders")
    if sc.radars:
        parts.append(f"{len(sc.radars)} radars")
    if sc.moving_obstacles:
        parts.append(f"{len(sc.moving_obstacles)} moving obstacles")
    parts.append(f"start {list(sc.start)} -> goal {list(sc.goal)}")
    return ", ".join(parts)


@scenario_app.command("list")
def list_cmd(json: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False) -> None:
    """List the bundled scenarios."""
    names = scenario_names()
    if json:
        emit_json([{"name": n, "summary": summary(load_scenario(n)),
                    "description": load_scenario(n).description} for n in names])
        return
    for n in names:
        typer.echo(f"{n:<6} {summary(load_scenario(n))}")


@scenario_app.command("show")
def show_cmd(scenario: Annotated[str, typer.Argument(help="bundled name or TOML file")],
             json: Annotated[bool, typer.Option("--json", help="JSON on stdout (TOML keys)")] = False) -> None:
    """Print the resolved scenario (TOML, or JSON with the same keys)."""
    sc = load_or_fail(scenario)
    if json:
        emit_json(scenario_to_dict(sc))
    else:
        typer.echo(printable(dumps(sc), newlines=True), nl=False)


@scenario_app.command("check")
def check_cmd(files: Annotated[list[str], typer.Argument(help="scenario files or names")],
              json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Validate scenario files: exit 2 with one line per bad file."""
    results = []
    bad = 0
    for f in files:
        try:
            sc = load_scenario(f)
            results.append({"file": f, "ok": True, "summary": summary(sc)})
            if not json:
                typer.echo(f"ok: {printable(f)}: {summary(sc)}")
        except ScenarioError as e:
            bad += 1
            results.append({"file": f, "ok": False, "error": str(e)})
            typer.echo(f"error: {printable(e)}", err=True)  # stderr: stdout stays pure JSON
    if json:
        emit_json(results)
    if bad:
        raise typer.Exit(2)
