"""Atomic file writes: a temporary file in the target's directory, then rename.

A failed or interrupted write leaves no partial file and keeps an existing one intact.
An existing target that is not a regular file (a directory, a character or block device
such as ``/dev/null``, a FIFO, a socket) is refused, never replaced: renaming over it
would destroy it (as root, ``--out /dev/null`` would replace the device with a file).
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path

NOT_REPLACED = "exists and is not a regular file; not replaced"


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_replaceable(path: str | os.PathLike[str]) -> None:
    """Raise :class:`OSError` (``EEXIST``, strerror :data:`NOT_REPLACED`) if ``path``
    exists and is not a regular file (a symlink is judged by what it points to)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISREG(st.st_mode):
        e = OSError(errno.EEXIST, NOT_REPLACED, os.fspath(path))
        e.kind = _kind(st.st_mode)  # type: ignore[attr-defined]
        raise e


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    target = Path(path)
    check_replaceable(target)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{target}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    try:
        # mkstemp makes 0600: keep an existing file's mode, else the usual 0666 & ~umask
        try:
            mode = os.stat(target).st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        check_replaceable(target)  # again: something may have appeared there meanwhile
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))
