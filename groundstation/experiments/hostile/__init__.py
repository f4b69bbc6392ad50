"""Hostile inputs of issue 25 as an experiment: the catalogue, its runner, the table.

:mod:`.cases` holds the catalogue (``CASES``: every case with its theme, one of
:data:`THEMES`), :mod:`.runner` runs one case (``uavplan`` in a subprocess under
``RLIMIT_AS`` and a deadline) and judges it, :mod:`.probes` the cases that need a vehicle
(two ground stations, battery, amplification). ``tests/hardening`` runs every case (the
default test run a ``fast`` sample); ``uavplan bench reliability --hostile`` runs them
through :func:`run_hostile` and prints one row per theme: cases tried, handled,
mishandled.

``python -m groundstation.experiments.hostile [ID-FRAGMENT ...]`` runs the catalogue (or
the cases whose id holds a fragment) and prints one line per case and the counts.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.experiments.batch import Progress
from groundstation.experiments.errors import ExperimentInputError
from groundstation.experiments.hostile.cases import CASES, THEMES, case_by_id
from groundstation.experiments.hostile.runner import Case, Outcome, judge, run_case, run_uavplan


@dataclass(frozen=True)
class HostileTask:
    """One case by id (picklable, for ``groundstation.experiments.batch.run_tasks``)."""

    key: str


def run_task(task: HostileTask) -> dict[str, Any]:
    """Worker entry point: run the case in a fresh temporary directory."""
    case = case_by_id(task.key)
    with tempfile.TemporaryDirectory(prefix="uavplan-hostile-") as d:
        o, bad = run_case(case, Path(d))
    last = (o.stderr.strip().splitlines() or [""])[-1][:200]
    return {"id": case.id, "theme": case.theme, "exit": o.code, "wall_s": round(o.wall_s, 3),
            "handled": not bad, "problems": bad, "last_line": last}


def select(themes: tuple[str, ...] | None = None, ids: tuple[str, ...] | None = None,
           fast_only: bool = False) -> list[Case]:
    """The cases of ``themes`` (None: all) whose id holds one of ``ids`` (None: any)."""
    for t in themes or ():
        if t not in THEMES:
            raise ExperimentInputError(f"--hostile: unknown theme {t!r}; choose from {', '.join(THEMES)}")
    out = [c for c in CASES if (themes is None or c.theme in themes)
           and (ids is None or any(i in c.id for i in ids)) and (c.fast or not fast_only)]
    if not out:
        raise ExperimentInputError("--hostile: no case matches")
    return out


def summarize(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per theme (the issue's order): tried, handled, mishandled, the first problem."""
    rows = []
    for theme in THEMES:
        rs = [r for r in results if r["theme"] == theme]
        if not rs:
            continue
        bad = [r for r in rs if not r["handled"]]
        rows.append({"theme": theme, "tried": len(rs), "handled": len(rs) - len(bad), "mishandled": len(bad),
                     "wall_s": round(sum(r["wall_s"] for r in rs), 1),
                     "first_mishandled": f"{bad[0]['id']}: {'; '.join(bad[0]['problems'])}"[:200] if bad else ""})
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """Plain-text hostile-input table (fixed width)."""
    head = f"{'hostile input':<20} {'tried':>6} {'handled':>8} {'mishandled':>10} {'wall s':>8}  first mishandled"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['theme']:<20} {r['tried']:>6} {r['handled']:>8} {r['mishandled']:>10} "
                     f"{r['wall_s']:>8.1f}  {r['first_mishandled']}")
    tot = [sum(r[k] for r in rows) for k in ("tried", "handled", "mishandled")]
    lines.append(f"{'all':<20} {tot[0]:>6} {tot[1]:>8} {tot[2]:>10}")
    return "\n".join(lines)


def run_hostile(cases: list[Case], *, executor: str = "serial", workers: int | None = None,
                scheduler: str | None = None, progress: Progress | None = None) -> dict[str, Any]:
    """Run ``cases``; the table and every case's outcome, as ``bench reliability --hostile``
    writes them. A mishandled case is a row's count, not an exception; a case whose run
    crashed (the runner itself) counts as mishandled too."""
    from groundstation.experiments.batch import run_tasks

    try:
        results = run_tasks([HostileTask(c.id) for c in cases], run_task, executor=executor, workers=workers,
                            scheduler=scheduler, progress=progress, label="hostile cases")
    except ValueError as e:
        raise ExperimentInputError(str(e)) from None
    theme = {c.id: c.theme for c in cases}
    out = [r.value if r.ok else {"id": r.key, "theme": theme[r.key], "exit": None, "wall_s": r.runtime_s,
                                 "handled": False, "problems": [f"crashed: {r.error}"], "last_line": ""}
           for r in results]
    return {"themes": [t for t in THEMES if any(c.theme == t for c in cases)], "table": summarize(out),
            "cases": out}


__all__ = ["CASES", "THEMES", "Case", "HostileTask", "Outcome", "format_table", "judge", "run_case", "run_hostile",
           "run_task", "run_uavplan", "select", "summarize"]
