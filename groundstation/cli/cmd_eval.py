"""``uavplan evaluate SCENARIO PATH.json`` and ``uavplan ahp``.

``evaluate`` recomputes the paper's cost and the path metrics of any path file (issue 3,
"Path files"), so a path planned elsewhere can be scored; ``--strict`` makes a path that
collides or misses the goal exit 1. ``ahp`` prints the AHP weights, lambda_max and the
consistency ratio of the paper's judgment matrix or of ``--matrix``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from groundstation.cli.app import JobFailed, UserError, app, emit_json
from planners.ahp import PAPER_MATRIX, ahp_weights, parse_matrix


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def evaluate_document(scenario_ref: str, path_file: Path, *, dense: bool | None = None) -> dict[str, Any]:
    """``pipeline.opening.evaluate_path_file`` (bad input -> UserError)."""
    from groundstation.pipeline import PipelineError
    from groundstation.pipeline.opening import evaluate_path_file

    try:
        return evaluate_path_file(scenario_ref, path_file, dense=dense)
    except PipelineError as e:
        raise UserError(str(e)) from None


@app.command("evaluate")
def evaluate_cmd(
    scenario: Annotated[str, typer.Argument(help="bundled scenario name or TOML file")],
    path: Annotated[Path, typer.Argument(help="path file (JSON, as printed by `plan --json`)")],
    json: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
    strict: Annotated[bool, typer.Option("--strict", help="exit 1 unless collision-free and reaching the goal")] = False,
    waypoint_only: Annotated[bool, typer.Option(
        "--waypoint-only", help="the paper's cost form: f2 and f5 on the waypoints only")] = False,
) -> None:
    """Recompute the paper's cost and the path metrics of a path file."""
    out = evaluate_document(scenario, path, dense=False if waypoint_only else None)
    if json:
        emit_json(out)
    else:
        m, c = out["metrics"], out["cost"]
        typer.echo(f"{out['path_file']} on {out['scenario']}"
                   + (f" (planner {out['planner']})" if out["planner"] else ""))
        if out["file_scenario"] and out["file_scenario"] != out["scenario"]:
            typer.echo(f"note: the file was planned on {out['file_scenario']!r}")
        typer.echo("cost    " + "  ".join(f"{k} {_fmt(v)}" for k, v in c.items()))
        keys = ("length", "min_clearance", "avg_clearance", "collision_free", "reaches_goal", "success")
        typer.echo("metrics " + "  ".join(f"{k} {_fmt(m[k])}" for k in keys))
        if not m["in_bounds"]:
            typer.echo("note: the path leaves the scenario's bounds")
        if out["stored_cost"] and not out["stored_cost_matches"]:
            diffs = ", ".join(f"{k} {_fmt(out['stored_cost'][k])} -> {_fmt(c[k])}"
                              for k in out["stored_cost_mismatch"])
            typer.echo(f"note: stored cost differs: {diffs}")
    if strict and not out["metrics"]["success"]:
        why = ((f"collides: {out['collision']}" if out.get("collision") else "collides")
               if not out["metrics"]["collision_free"] else "does not reach the goal")
        raise JobFailed(f"{path}: path {why}")


@app.command("ahp")
def ahp_cmd(
    matrix: Annotated[str | None, typer.Option(
        "--matrix", help='judgment matrix, rows by ";" entries by "," (fractions ok): "1,4,7;1/4,1,3;1/7,1/3,1"')] = None,
    json: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
) -> None:
    """AHP weights (principal eigenvector), lambda_max, CI, RI and CR of a judgment matrix."""
    try:
        a = PAPER_MATRIX if matrix is None else parse_matrix(matrix)
    except ValueError as e:
        raise UserError(f"--matrix: {e}") from None
    r = ahp_weights(a)
    if json:
        emit_json({"matrix": a.tolist(), **r.as_dict()})
        return
    typer.echo("weights    " + "  ".join(f"{w:.3f}" for w in r.weights))
    typer.echo(f"lambda_max {r.lambda_max:.3f}")
    typer.echo(f"CI         {r.ci:.4f}   RI {r.ri:.2f}")
    typer.echo(f"CR         {r.cr:.3f}   ({'consistent' if r.consistent else 'NOT consistent'}: limit 0.10)")
