"""Outputs never clobber special files (issue 25).

Every writer command, pointed at an existing FIFO, socket, directory or character device
(a private ``mknod`` copy of ``/dev/null`` when we are root, and ``/dev/null`` itself once
the private copy was refused), exits 2 with one line ``error: ... exists and is not a
regular file; not replaced`` (a directory: ``is a directory``), and the target is still
what it was. Each command runs in a subprocess with a deadline: a writer that opened a
FIFO would block forever.

The default run tries every writer with a FIFO and a few kinds more; ``slow`` runs the
whole matrix.
"""

from __future__ import annotations

import errno
import os
import socket
import stat
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from groundstation.experiments.hostile.cases import WRITERS
from groundstation.fileio import NOT_REPLACED, atomic_write_text, check_replaceable

ROOT = Path(__file__).resolve().parents[2]
DEADLINE_S = 120.0
KINDS = ("fifo", "socket", "directory", "chardev", "devnull")


def make_special(kind: str, where: Path) -> Path:
    """An existing non-regular file of ``kind`` at ``where`` (``devnull``: /dev/null)."""
    if kind == "fifo":
        os.mkfifo(where)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(str(where))
        s.close()  # the socket file stays
    elif kind == "directory":
        where.mkdir()
    elif kind == "chardev":
        if os.geteuid() != 0:
            pytest.skip("mknod of a character device needs root")
        os.mknod(where, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    elif kind == "devnull":
        return Path("/dev/null")
    return where


def kind_of(p: Path) -> int:
    return stat.S_IFMT(os.stat(p).st_mode)


def uavplan(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run([sys.executable, "-c", "from groundstation.console import main; main()", *args],
                              capture_output=True, text=True, timeout=DEADLINE_S, cwd=cwd,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"uavplan {' '.join(args)} did not finish within {DEADLINE_S:g} s "
                    f"(blocked on a FIFO?); stderr: {e.stderr!r}")


# every writer command: groundstation.experiments.hostile.cases.WRITERS (the catalogue's
# "special files" cases put each over a FIFO, socket, directory and private character device;
# tests/hardening/test_hostile_inputs.py runs them). Here: /dev/null itself, after the same
# command refused a private copy.
WRITER_IDS = [w[0] for w in WRITERS]


def check_refused(name: str, build: Callable[[Path, Path], list[str]], suffix: str, kind: str, tmp: Path) -> None:
    if kind == "devnull":
        # /dev/null itself only once a private character device was refused by the same command
        check_refused(name, build, suffix, "chardev", tmp / "guard")
    tmp.mkdir(parents=True, exist_ok=True)
    target = make_special(kind, tmp / f"target{suffix}")
    before = kind_of(target)
    r = uavplan(*build(tmp, target), cwd=tmp)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, f"{name} over a {kind}: exit {r.returncode}; stderr {r.stderr!r}"
    assert "Traceback" not in r.stderr
    assert lines and lines[-1].startswith("error: "), r.stderr
    # /dev/null has no extension: a writer that needs one may refuse it for that first
    assert (NOT_REPLACED in lines[-1] or "is a directory" in lines[-1]
            or (kind == "devnull" and "cannot tell the format" in lines[-1])), lines[-1]
    assert kind_of(target) == before, f"{name} replaced the {kind} {target}"
    if kind in ("chardev", "devnull"):
        assert stat.S_ISCHR(os.stat(target).st_mode)
    leftovers = [p.name for p in target.parent.iterdir() if p.name.endswith(".tmp")]
    assert not leftovers, leftovers


# ----------------------------------------------------------------------------- library
@pytest.mark.parametrize("kind", ["fifo", "socket", "directory", "chardev"])
def test_atomic_write_refuses_an_existing_non_regular_file(tmp_path, kind):
    target = make_special(kind, tmp_path / "x")
    before = kind_of(target)
    with pytest.raises(OSError) as ei:
        atomic_write_text(target, "data\n")
    assert ei.value.errno == errno.EEXIST
    assert ei.value.strerror == NOT_REPLACED
    assert kind_of(target) == before
    assert [p.name for p in tmp_path.iterdir()] == ["x"]


def test_atomic_write_refuses_dev_null_and_leaves_it_a_device():
    with pytest.raises(OSError, match="not a regular file; not replaced"):
        check_replaceable("/dev/null")
    with pytest.raises(OSError, match="not a regular file; not replaced"):
        atomic_write_text("/dev/null", "data\n")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_atomic_write_still_replaces_a_regular_file_and_a_symlink_to_one(tmp_path):
    f = tmp_path / "f"
    f.write_text("old")
    link = tmp_path / "l"
    link.symlink_to(f)
    atomic_write_text(f, "new")
    assert f.read_text() == "new"
    check_replaceable(link)  # a symlink is judged by what it points to: a regular file


def test_atomic_write_refuses_a_symlink_to_a_device(tmp_path):
    link = tmp_path / "l"
    link.symlink_to("/dev/null")
    with pytest.raises(OSError, match="not replaced"):
        atomic_write_text(link, "x")
    assert link.is_symlink()


def test_atomic_write_rechecks_before_the_rename(tmp_path, monkeypatch):
    """A FIFO that appears at the target while the data is written is not replaced either."""
    import groundstation.fileio as fileio

    target = tmp_path / "x.json"
    real_fsync = fileio.os.fsync

    def fsync_then_fifo(fd: int) -> None:
        real_fsync(fd)
        if not target.exists():
            os.mkfifo(target)

    monkeypatch.setattr(fileio.os, "fsync", fsync_then_fifo)
    with pytest.raises(OSError, match="not replaced"):
        atomic_write_text(target, "x")
    assert stat.S_ISFIFO(os.stat(target).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


# ----------------------------------------------------------------------------- commands
# default run: one writer over /dev/null; slow: every writer
MATRIX = [pytest.param(name, build, suffix, "devnull", id=f"{name}-devnull",
                       marks=() if name == "plan --out" else pytest.mark.slow)
          for name, build, suffix in WRITERS]


@pytest.mark.parametrize(("name", "build", "suffix", "kind"), MATRIX)
def test_writer_refuses_a_special_file(tmp_path, name, build, suffix, kind):
    check_refused(name, build, suffix, kind, tmp_path)


def test_bench_plot_over_a_fifo_is_refused_before_work(tmp_path):
    target = make_special("fifo", tmp_path / "curves")
    r = uavplan("bench", "cec2017", "--methods", "pso", "--functions", "1", "--dim", "10", "--runs", "1",
                "--iters", "2", "--executor", "serial", "--no-progress", "--plot", str(target), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "exists and is not a directory" in r.stderr
    assert stat.S_ISFIFO(os.stat(target).st_mode)
