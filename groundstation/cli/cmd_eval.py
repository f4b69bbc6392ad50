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
from missions.pathfile import PathFileError, loads
from missions.scenarios import ScenarioError, load_scenario
from planners.ahp import PAPER_MATRIX, ahp_weights, parse_matrix
from planners.cost import cost_dict
from planners.metrics import path_metrics

#: Relative tolerance when comparing a file's stored cost with the recomputed one.
STORED_RTOL = 1e-6


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def _same(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return math.isclose(a, b, rel_tol=STORED_RTOL, abs_tol=1e-9)


def evaluate_document(scenario_ref: str, path_file: Path, *, dense: bool | None = None) -> dict[str, Any]:
    """Load scenario and path file, recompute cost and metrics (bad input -> UserError)."""
    try:
        sc = load_scenario(scenario_ref)
    except ScenarioError as e:
        raise UserError(str(e)) from None
    try:
        text = path_file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"{path_file}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    try:
        doc = loads(text)
    except PathFileError as e:
        raise UserError(f"{path_file}: {e}") from None
    c = cost_dict(sc, doc.waypoints, dense=dense)
    m = path_metrics(sc, doc.waypoints)
    stored = {k: v for k, v in doc.cost.items() if k in c}
    mismatch = sorted(k for k, v in stored.items() if not _same(v, c[k]))
    return {
        "scenario": sc.name,
        "path_file": str(path_file),
        "file_scenario": doc.scenario,
        "planner": doc.planner,
        "status": doc.status,
        "cost": c,
        "metrics": m,
        "stored_cost": stored,
        "stored_cost_matches": not mismatch,
        "stored_cost_mismatch": mismatch,
    }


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
        why = "collides" if not out["metrics"]["collision_free"] else "does not reach the goal"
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
