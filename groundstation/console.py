"""The ``uavplan`` console script.

The CLI's imports take a few tenths of a second; Ctrl-C during them must end in the same one
line and exit code 130 as Ctrl-C later (``groundstation.cli.app.main``), not a traceback.
"""

from __future__ import annotations

import sys


def main() -> None:
    try:
        from groundstation.cli.app import main as run
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    run()


if __name__ == "__main__":
    main()
