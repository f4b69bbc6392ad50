"""The ``uavplan`` console script.

The CLI's imports take a few tenths of a second; Ctrl-C during them must end in the same one
line and exit code 130 as Ctrl-C later (``groundstation.cli.app.main``), not a traceback.
"""

from __future__ import annotations

import sys
import warnings

#: numpy's floating-point RuntimeWarnings ("overflow encountered in multiply", ...).
FLOAT_WARNINGS = r"(overflow|underflow|invalid value|divide by zero) encountered"


def quiet_float_warnings() -> None:
    """Silence numpy's floating-point warnings in the programs (CLI, TUI), not the library.

    Absurd but well-formed input (a waypoint at 1e200 m, a peak 1e-200 m wide) makes numpy
    warn on its way to the inf or NaN that the commands then report ("cost inf"); the
    warnings only add multi-line stack noise to a one-line answer, and in the TUI they
    would write over the screen. Library users and the tests still see them.
    """
    warnings.filterwarnings("ignore", message=FLOAT_WARNINGS, category=RuntimeWarning)


#: One BLAS thread unless the user says otherwise (set before numpy loads). The planners'
#: matrix products are small (a swarm's waypoints times a leg's sample weights); OpenBLAS's
#: worker threads spin for them on the other core, and on a loaded 2-core machine a 30-waypoint
#: plan took 31-38 s with its default threads against 8.6 s with one. Parallel work goes
#: through processes (Dask workers inherit this), not BLAS threads. ``bench`` does the same.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Default every variable of :data:`BLAS_THREAD_VARS` to 1; a value already set stays."""
    import os

    for var in BLAS_THREAD_VARS:
        os.environ.setdefault(var, "1")


def main() -> None:
    one_blas_thread()  # first: numpy reads these when it loads
    try:
        from groundstation.cli.app import main as run
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    run()


if __name__ == "__main__":
    main()
