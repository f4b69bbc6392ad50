"""``python -m groundstation.experiments.hostile [ID-FRAGMENT ...]``: every hostile case (or
those whose id holds a fragment), one line each, then the counts tried and mishandled;
``$HOSTILE_REPORT`` names a JSON file for the outcomes."""

from __future__ import annotations

import json
import os
import sys

from groundstation.experiments.hostile import CASES, HostileTask, run_task
from groundstation.fileio import atomic_write_text


def main(only: list[str]) -> int:
    tried = mishandled = 0
    report = []
    for case in CASES:
        if only and not any(s in case.id for s in only):
            continue
        r = run_task(HostileTask(case.id))
        tried += 1
        mishandled += not r["handled"]
        sys.stdout.write(f"{'ok  ' if r['handled'] else 'BAD '} {case.id:<60} exit {r['exit']:>5} "
                         f"{r['wall_s']:6.1f}s  "
                         f"{'; '.join(r['problems']) if r['problems'] else r['last_line'][:160]}\n")
        sys.stdout.flush()
        report.append(r)
    sys.stdout.write(f"tried {tried}, mishandled {mishandled}\n")
    if os.environ.get("HOSTILE_REPORT"):
        atomic_write_text(os.environ["HOSTILE_REPORT"], json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
