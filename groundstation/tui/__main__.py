"""``python -m groundstation.tui [SCENARIO|FILE]... [--connect URL] [--speedup X] [--seed N]``.

The same app as ``uavplan run`` without loading every CLI command first (the ``uavplan``
entry point imports all command modules, some of which import scipy), so it starts in
about half the time. ``--rerun`` is only on ``uavplan run``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m groundstation.tui", description=__doc__.splitlines()[0])
    ap.add_argument("refs", nargs="*", metavar="SCENARIO|FILE")
    ap.add_argument("--connect", default=None, help="vehicle URL (default: the built-in emulator)")
    ap.add_argument("--speedup", type=float, default=1.0, help="built-in emulator speed-up")
    ap.add_argument("--seed", type=int, default=0, help="seed of the built-in emulator")
    a = ap.parse_args(argv)
    from missions.scenarios import scenario_names

    names = set(scenario_names())
    for r in a.refs:
        if r not in names and not Path(r).expanduser().exists():
            print(f"error: {r}: no such file or bundled scenario (bundled: {', '.join(sorted(names))})",
                  file=sys.stderr)
            return 2
    if not a.speedup > 0:
        print("error: --speedup must be > 0", file=sys.stderr)
        return 2
    from groundstation.console import quiet_float_warnings
    from groundstation.tui.app import UavplanApp

    quiet_float_warnings()
    tui = UavplanApp(a.refs, connect=a.connect, speedup=a.speedup, seed=a.seed)
    try:
        tui.run()
    finally:
        tui.session._stop_emulator()
    return 0


if __name__ == "__main__":
    sys.exit(main())
