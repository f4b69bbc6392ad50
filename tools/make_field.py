"""Write a seeded random cylinder field at Env 3's density as a scenario file (issue 22).

    python tools/make_field.py 1000 --seed 0 --out field1000.toml

The field is ``missions.random_field.random_field`` (Env 3's radii and heights on a
square of ``200 sqrt(n / 12)`` m, start and goal in opposite corners); the file is the
bundled scenario format (``missions.scenarios.dumps``), written atomically, and plans with
``uavplan plan field1000.toml --planner fpapf``. Bad input: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, help="number of cylinders")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    ap.add_argument("--out", required=True, help="scenario file to write (.toml)")
    ap.add_argument("--name", default=None, help="scenario name (default fieldN)")
    ap.add_argument("--min-gap", type=float, default=1.0, help="least gap between cylinders (m)")
    args = ap.parse_args(argv)
    from groundstation.fileio import atomic_write_text
    from missions.random_field import random_field
    from missions.scenarios import dumps

    try:
        sc = random_field(args.n, rng=np.random.default_rng(args.seed), min_gap_m=args.min_gap, name=args.name)
        atomic_write_text(args.out, dumps(sc))
    except (ValueError, OSError) as e:
        sys.stderr.write(f"make_field: {e}\n")
        return 2
    sys.stderr.write(f"{args.out}: {args.n} cylinders on {sc.bounds.x[1]:g} m x {sc.bounds.y[1]:g} m, "
                     f"start {list(sc.start)}, goal {list(sc.goal)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
