"""``--rerun FILE.rrd`` and ``--rerun-spawn`` for the commands (cheap to import: rerun is
imported only when a recording is asked for).

``with recording(path, spawn, name=...) as rec:`` yields a
:class:`~groundstation.rerun_log.recorder.Recorder` (or None when neither option is
given). The file is written to a temporary name next to the target and renamed when the
command ends -- also when it fails its goal (exit 1) or is interrupted, since that is
when a recording is most useful; a run that never started leaves no file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from groundstation.rerun_log.recorder import Recorder

RerunOpt = Annotated[Path | None, typer.Option(
    "--rerun", metavar="FILE.rrd", help="write a Rerun recording of the run (no viewer needed)")]
RerunSpawnOpt = Annotated[bool, typer.Option(
    "--rerun-spawn", help="also stream the recording to a Rerun viewer, spawned (when one is available)")]

APPLICATION_ID = "uavplan"


def check_path(path: Path | None) -> None:
    """Bad ``--rerun`` values as a :class:`~groundstation.cli.app.UserError` (before any work)."""
    from groundstation.cli.app import UserError

    if path is None:
        return
    from groundstation.fileio import check_replaceable

    if path.is_dir():
        raise UserError(f"--rerun {path}: is a directory")
    try:
        check_replaceable(path)  # a device, FIFO or socket there is never replaced
    except OSError as e:
        raise UserError(f"--rerun {path}: {e.strerror}") from None
    if path.suffix.lower() != ".rrd":
        raise UserError(f"--rerun {path}: expected a .rrd file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"--rerun {path}: directory {parent} does not exist")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def viewer_available() -> tuple[bool, str]:
    """Whether ``rerun.spawn`` can open a viewer here: (ok, why not)."""
    exe = shutil.which("rerun") or (str(Path(sys.executable).parent / "rerun")
                                    if (Path(sys.executable).parent / "rerun").exists() else None)
    if exe is None:
        return False, "no 'rerun' viewer executable on PATH"
    if sys.platform.startswith(("linux", "freebsd", "openbsd")) and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False, "no display (DISPLAY / WAYLAND_DISPLAY unset)"
    return True, ""


@contextlib.contextmanager
def recording(path: Path | None, spawn: bool = False, *, name: str = "") -> Iterator[Recorder | None]:
    """A recorder writing ``path`` and/or a spawned viewer, for the duration of the block."""
    if path is None and not spawn:
        yield None
        return
    check_path(path)
    import rerun as rr

    from groundstation.cli.app import UserError
    from groundstation.rerun_log.recorder import Recorder

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    sinks: list[object] = []
    tmp: str | None = None
    if path is not None:
        parent = path.parent if str(path.parent) else Path(".")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
        os.close(fd)
        sinks.append(rr.FileSink(tmp))
    if spawn:
        ok, why = viewer_available()
        if ok:
            try:
                rr.spawn(connect=False, recording=stream)
                sinks.append(rr.GrpcSink())
            except Exception as e:  # the viewer failed to start: the file still gets written
                typer.echo(f"warning: --rerun-spawn: could not start the viewer ({e})", err=True)
        else:
            typer.echo(f"warning: --rerun-spawn: no viewer available ({why})"
                       + (f"; recording to {path} only" if path is not None else ""), err=True)
    if not sinks:  # --rerun-spawn alone without a viewer: nothing to log to
        stream.disconnect()
        yield None
        return
    stream.set_sinks(*sinks)  # type: ignore[arg-type]
    if name:
        stream.send_recording_name(name)
    rec = Recorder(stream)
    keep = True
    try:
        yield rec
    except UserError:
        keep = False  # bad input: the run did not happen
        raise
    finally:
        stream.flush()
        stream.disconnect()
        if tmp is not None and path is not None:
            try:
                if keep:
                    from groundstation.fileio import check_replaceable

                    check_replaceable(path)  # something may have appeared there meanwhile
                    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp made it 0600
                    os.replace(tmp, path)
                else:
                    os.unlink(tmp)
            except OSError as e:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
                typer.echo(f"warning: --rerun {path}: {e.strerror or e}", err=True)

__all__ = ["RerunOpt", "RerunSpawnOpt", "check_path", "recording", "viewer_available"]
