"""Every named resource limit in one place (the planners' ones re-exported from
:mod:`planners.limits`), and the one reader of input files.

Each limit is checked before the work it bounds starts and refused with one line
(:class:`LimitError`, a ``ValueError``; the CLI exits 2). The README's "Limits" section
lists them with their reasons.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from planners.limits import (
    MAX_DISTANCES_PER_EVALUATION,
    MAX_OBSTACLES,
    MAX_POPULATION,
    MAX_SAMPLES_PER_EVALUATION,
    MAX_WAYPOINTS,
    LimitError,
    check_count,
    check_work,
    obstacle_count,
)

#: Largest scenario, path or mission file read: 64 MiB (a 65,535-item mission in the
#: most verbose format, QGroundControl's ``.plan``, is about 20 MiB).
MAX_INPUT_BYTES = 64 * 2**20
#: Deepest nesting of arrays and tables in a JSON or TOML input. Our formats nest at most
#: 5 deep (a ``.plan``'s polygon vertices); Python's parsers recurse per level.
MAX_NESTING_DEPTH = 64
#: Items in one mission: MAVLink's MISSION_COUNT.count is a uint16.
MAX_MISSION_ITEMS = 65_535
#: Farthest a scenario's bounds or a mission's position may lie from home (horizontal, m),
#: and the highest altitude above home. 100 km is beyond the range of any multirotor and
#: of most long-range fixed-wing links; far enough from it the local ENU frame no longer
#: matches WGS84 (at 9e8 m latitude and longitude wrap around) and float32 altitudes lose
#: their centimetres (above 131 km a float32 step is 1.6 cm).
MAX_DISTANCE_FROM_HOME_M = 100_000.0
#: Highest altitude (m, any frame) a mission item may carry: MAVLink sends it as a float32,
#: whose step is at most 7.8 mm below 2^16 m (and 1.6 cm from 2^17 m).
MAX_ALTITUDE_M = 65_536.0
#: Local worker processes of an experiment: beyond a few per core they only cost memory
#: (each worker imports numpy and the planners, about 150 MB).
MAX_LOCAL_WORKERS = 64
#: Seconds to wait for a Dask scheduler to answer before saying it cannot be reached.
SCHEDULER_CONNECT_TIMEOUT_S = 10.0


def read_input(path: str | os.PathLike[str], what: str = "") -> str:
    """The UTF-8 text of ``path``, read only from a regular file of at most
    :data:`MAX_INPUT_BYTES` (a FIFO or ``/dev/zero`` would block or grow without end).

    Raises :class:`LimitError` naming the file (``what``: how to name it, default the path).
    """
    p = Path(path).expanduser()
    name = what or str(p)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise LimitError(f"{name}: cannot read: no such file") from None
    except OSError as e:
        raise LimitError(f"{name}: cannot read: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise LimitError(f"{name}: is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise LimitError(f"{name}: not a regular file (a device, FIFO or socket is not read)")
    if st.st_size > MAX_INPUT_BYTES:
        raise LimitError(f"{name}: {st.st_size:,} bytes, more than the {MAX_INPUT_BYTES:,} bytes a file may have")
    try:
        # O_NONBLOCK: should the file have been swapped for a FIFO since the stat, the
        # open does not wait for a writer
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise LimitError(f"{name}: cannot read: {e.strerror or e}") from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise LimitError(f"{name}: not a regular file (a device, FIFO or socket is not read)")
        data = f.read(MAX_INPUT_BYTES + 1)
    if len(data) > MAX_INPUT_BYTES:
        raise LimitError(f"{name}: more than the {MAX_INPUT_BYTES:,} bytes a file may have")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise LimitError(f"{name}: cannot read: not UTF-8 text (byte {e.start})") from None


_JSON_STRINGS = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_TOML_SKIPPED = re.compile(r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*')


def nesting_depth(text: str, *, toml: bool = False) -> int:
    """Deepest nesting of ``[`` / ``{`` in JSON (or TOML) text, outside strings and comments.

    Linear and vectorised (a regex drops strings and comments, a cumulative sum counts
    the brackets), so it costs little next to the parse it guards: 30 MB in about a
    second. For TOML, ``[[`` table headers count as two levels, which errs on the safe side.
    """
    import numpy as np

    bare = (_TOML_SKIPPED if toml else _JSON_STRINGS).sub("", text)
    b = np.frombuffer(bare.encode("utf-8", "replace"), dtype=np.uint8)
    opening = (b == 0x5B) | (b == 0x7B)
    closing = (b == 0x5D) | (b == 0x7D)
    idx = np.flatnonzero(opening | closing)  # brackets only: far fewer than characters
    if not idx.size:
        return 0
    step = np.where(opening[idx], 1, -1).astype(np.int32)
    return int(max(np.cumsum(step).max(), 0))


def check_nesting(text: str, name: str, *, toml: bool = False) -> None:
    """Refuse ``text`` nested deeper than :data:`MAX_NESTING_DEPTH` (LimitError)."""
    d = nesting_depth(text, toml=toml)
    if d > MAX_NESTING_DEPTH:
        raise LimitError(f"{name}: nested {d:,} deep, more than the {MAX_NESTING_DEPTH} levels allowed")


def check_workers(workers: int | None) -> None:
    """``--workers``: 1 to :data:`MAX_LOCAL_WORKERS` (None: the default)."""
    if workers is not None and not 1 <= workers <= MAX_LOCAL_WORKERS:
        raise LimitError(f"--workers {workers}: expected 1 to {MAX_LOCAL_WORKERS} local worker processes")


def check_scheduler(address: str) -> None:
    """``--scheduler``: a Dask scheduler address ``tcp://HOST:PORT`` (or ``tls://``)."""
    from urllib.parse import urlsplit

    bad = LimitError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    try:
        u = urlsplit(address)
        port = u.port
    except ValueError:
        raise bad from None
    if u.scheme not in ("tcp", "tls") or not u.hostname or port is None or not 1 <= port <= 65535 \
            or u.path not in ("", "/") or u.query or u.fragment:
        raise bad


__all__ = [
    "MAX_ALTITUDE_M", "MAX_DISTANCES_PER_EVALUATION", "MAX_DISTANCE_FROM_HOME_M", "MAX_INPUT_BYTES", "MAX_LOCAL_WORKERS", "MAX_MISSION_ITEMS",
    "MAX_NESTING_DEPTH", "MAX_OBSTACLES", "MAX_POPULATION", "MAX_SAMPLES_PER_EVALUATION", "MAX_WAYPOINTS",
    "SCHEDULER_CONNECT_TIMEOUT_S", "LimitError", "check_count", "check_nesting", "check_scheduler",
    "check_work", "check_workers", "nesting_depth", "obstacle_count", "read_input",
]
