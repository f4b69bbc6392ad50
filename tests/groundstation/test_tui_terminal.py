"""``uavplan run`` in a real (pseudo) terminal: it starts, draws the start screen, quits cleanly."""

from __future__ import annotations

import os
import re
import select
import shutil
import struct
import sys
import time
from pathlib import Path

import pytest

pty = pytest.importorskip("pty")
fcntl = pytest.importorskip("fcntl")
termios = pytest.importorskip("termios")

UAVPLAN = Path(sys.executable).parent / "uavplan"
ANSI = re.compile(rb"\x1b\[[0-9;?<>=]*[A-Za-z]")


def _set_size(fd: int, rows: int = 50, cols: int = 160) -> None:
    """The child's terminal size, set before the app starts: on the pty and in COLUMNS/LINES
    (Textual reads shutil.get_terminal_size, which under pytest fell back to 80x24, where
    the scenario screen folds its summary line away)."""
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
    os.environ["COLUMNS"], os.environ["LINES"] = str(cols), str(rows)


def run_in_terminal(argv: list[str], want: bytes, timeout_s: float = 30.0) -> tuple[float | None, int, str]:
    """Start ``argv`` on a 160x50 pty; seconds until ``want`` is on screen, exit code after ctrl+q, text."""
    t0 = time.perf_counter()
    pid, fd = pty.fork()
    if pid == 0:  # child: the size is set before the app starts, so it never reads 80x24 first
        _set_size(0)
        os.environ["TERM"] = "xterm-256color"
        os.execv(argv[0], argv)
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 50, 160, 0, 0))
    buf, seen = b"", None
    try:
        while time.perf_counter() - t0 < timeout_s and seen is None:
            if select.select([fd], [], [], 0.05)[0]:
                try:
                    buf += os.read(fd, 65536)
                except OSError:
                    break
                if want in ANSI.sub(b"", buf):
                    seen = time.perf_counter() - t0
        os.write(fd, b"\x11")  # ctrl+q
        t1 = time.perf_counter()
        while time.perf_counter() - t1 < 10:
            if select.select([fd], [], [], 0.1)[0]:
                try:
                    buf += os.read(fd, 65536)
                except OSError:
                    break
    finally:
        _, status = os.waitpid(pid, 0)
        os.close(fd)
    return seen, os.waitstatus_to_exitcode(status), ANSI.sub(b"", buf).decode(errors="replace")


@pytest.mark.skipif(not UAVPLAN.exists() or shutil.which("uname") is None, reason="needs the uavplan script")
def test_uavplan_run_without_scenario_starts_and_quits():
    seen, code, text = run_in_terminal([str(UAVPLAN), "run"], b"Choose a scenario")
    assert seen is not None, text[-2000:]
    assert code == 0 and "Traceback" not in text and "error:" not in text


def test_python_m_tui_opens_a_scenario():
    seen, code, text = run_in_terminal([sys.executable, "-m", "groundstation.tui", "env3"], b"env3 (obstacles)")
    assert seen is not None, text[-2000:]
    assert code == 0 and "Traceback" not in text


def test_lost_terminal_sighup_ends_the_app_cleanly(tmp_path):
    """A closed tmux/ssh session sends SIGHUP: the app exits (129) and says so on stderr,
    instead of spinning on a dead terminal."""
    import signal

    err_file = tmp_path / "stderr.txt"
    pid, fd = pty.fork()
    if pid == 0:  # child: the terminal is the pty, stderr a file (it outlives the terminal)
        _set_size(0)
        os.environ["TERM"] = "xterm-256color"
        e = os.open(str(err_file), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(e, 2)
        os.execv(sys.executable, [sys.executable, "-c", "from groundstation.console import main; main()",
                                  "run", "env1"])
    fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 50, 160, 0, 0))
    t0 = time.perf_counter()

    def screen() -> bytes:  # Textual draws on stderr (sys.__stderr__), here the file
        return ANSI.sub(b"", err_file.read_bytes()) if err_file.exists() else b""

    try:
        while time.perf_counter() - t0 < 60 and b"env1 (obstacles)" not in screen():
            if select.select([fd], [], [], 0.05)[0]:
                try:
                    os.read(fd, 65536)
                except OSError:
                    break
        assert b"env1 (obstacles)" in screen(), screen()[-2000:]
        os.kill(pid, signal.SIGHUP)
        t1 = time.perf_counter()
        done = 0
        while time.perf_counter() - t1 < 20:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if select.select([fd], [], [], 0.1)[0]:
                try:
                    os.read(fd, 65536)
                except OSError:
                    pass
        if not done:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail("the app still ran 20 s after SIGHUP")
    finally:
        os.close(fd)
    assert os.waitstatus_to_exitcode(status) == 129
    err = screen().decode(errors="replace")
    assert "terminal lost (SIGHUP)" in err and "failsafe" in err and "Traceback" not in err, err[-2000:]
