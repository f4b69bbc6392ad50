"""Files and Ctrl-C: every write is temporary file + rename; an interrupt during an
export, a plan, a bench or an upload leaves no partial file and a consistent vehicle.

Ctrl-C is simulated two ways: ``KeyboardInterrupt`` raised inside the write itself
(in-process, through the real entry point), and SIGINT sent to a ``uavplan`` process.
"""

from __future__ import annotations

import contextlib
import io
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

import groundstation.fileio
from groundstation.fileio import atomic_write_text
from missions import pathfile, wpl
from missions.mission import Mission

emulator = pytest.importorskip("sitl.emulator")
ROOT = Path(__file__).resolve().parents[2]


def run_main(args: list[str]) -> tuple[int, str, str]:
    from groundstation.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    code: object = 0
    with mock.patch.object(sys, "argv", ["uavplan", *args]), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        try:
            main()
        except SystemExit as e:
            code = e.code
    return (code if isinstance(code, int) else 1), out.getvalue(), err.getvalue()


def interrupt(*_a: object, **_k: object) -> None:
    raise KeyboardInterrupt


# ----------------------------------------------------------------------------- in-process
def test_interrupted_atomic_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    f = tmp_path / "m.plan"
    f.write_text("old\n")
    monkeypatch.setattr(groundstation.fileio.os, "fsync", interrupt)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(f, "new " * 100_000)
    assert f.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["m.plan"]


def test_interrupted_rename_leaves_no_temporary(tmp_path, monkeypatch):
    f = tmp_path / "m.plan"
    monkeypatch.setattr(groundstation.fileio.os, "replace", interrupt)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(f, "new\n")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("ext", ["plan", "waypoints", "kml"])
@pytest.mark.parametrize("existing", [False, True])
def test_ctrl_c_during_export_write(tmp_path, monkeypatch, ext, existing):
    src = tmp_path / "p.json"
    src.write_text(pathfile.dumps({"scenario": "env1", "waypoints": [[8, 12, 10], [100, 150, 30], [185, 125, 15]]}))
    out = tmp_path / f"m.{ext}"
    if existing:
        out.write_text("OLD\n")
    monkeypatch.setattr(groundstation.fileio.os, "fsync", interrupt)
    code, _, err = run_main(["export", str(src), "--out", str(out)])
    assert code == 130, err
    assert "Traceback" not in err
    assert (out.read_text() == "OLD\n") if existing else not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({"p.json", out.name} if existing else {"p.json"})


def test_no_command_writes_a_file_directly():
    """Every file the CLI writes goes through groundstation.fileio (or the atomic
    recorder / the append-only batch results file)."""
    allowed = {"groundstation/fileio.py", "groundstation/experiments/batch.py"}
    pattern = re.compile(r"\.write_text\(|\.write_bytes\(|open\([^)]*['\"][wax]b?['\"]|savefig\((?!buf)")
    offenders = []
    for f in sorted((ROOT / "groundstation").rglob("*.py")):
        rel = f.relative_to(ROOT).as_posix()
        if rel in allowed:
            continue
        for n, line in enumerate(f.read_text().splitlines(), 1):
            if pattern.search(line) and not line.lstrip().startswith("#"):
                offenders.append(f"{rel}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)


# ----------------------------------------------------------------------------- SIGINT
def start(*args: str, **kw) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", "from groundstation.console import main; main()", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def ctrl_c(p: subprocess.Popen[str], after_s: float) -> tuple[int, str, str]:
    time.sleep(after_s)
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail("the process did not stop after SIGINT")
    return p.returncode, out, err


def wait_for_line(p: subprocess.Popen[str], needle: str, deadline_s: float = 60.0) -> str:
    """Read the process's stderr until a line holds ``needle`` (the event, not a fixed pause)."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(p.stderr, selectors.EVENT_READ)
    seen: list[str] = []
    t_end = time.monotonic() + deadline_s
    while time.monotonic() < t_end:
        if sel.select(timeout=0.5):
            line = p.stderr.readline()
            if not line:
                break
            seen.append(line)
            if needle in line:
                return line
    p.kill()
    pytest.fail(f"no {needle!r} line within {deadline_s:g} s; stderr: {''.join(seen)!r}")


def test_sigint_during_plan_leaves_no_path_file(tmp_path):
    out = tmp_path / "p.json"
    p = start("plan", "map1", "--planner", "ahapso", "--seed", "1", "--iters", "100000", "--out", str(out))
    wait_for_line(p, "planning: ahapso on map1")  # the command has started planning
    code, _, err = ctrl_c(p, 0.5)
    assert code == 130, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_sigint_during_bench_leaves_no_json(tmp_path):
    out = tmp_path / "rel.json"
    p = start("bench", "reliability", "--trials", "1000", "--settings", "loss-20", "--json", str(out),
              "--no-progress")
    code, _, err = ctrl_c(p, 3.5)
    assert code == 130, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_sigint_during_upload_leaves_old_or_complete_new_mission(tmp_path):
    home = emulator.DEFAULT_HOME
    rng = np.random.default_rng(9)
    from groundstation.experiments.reliability import random_mission

    old = random_mission(rng, 5, (home.lat, home.lon))
    new = random_mission(rng, 400, (home.lat, home.lon))
    f = tmp_path / "new.waypoints"
    f.write_text(wpl.dumps(Mission(home=(home.lat, home.lon, home.alt), items=tuple(new))))
    thread = emulator.EmulatorThread(emulator.EmulatorConfig(drop=0.1), ["udpin:127.0.0.1:0"],
                                     rng=np.random.default_rng(0)).start()
    try:
        from missions.mission import renumber

        thread.call(thread.emulator.missions._replace, 0, renumber(old))
        port = thread.addresses[0][1]
        # --force: 400 random items are a 4-hour flight, which the gate's battery check refuses
        p = start("upload", str(f), "--connect", f"udpout:127.0.0.1:{port}", "--force")
        # interrupt once the transfer is under way
        t_end = time.monotonic() + 20
        while not thread.call(lambda: thread.emulator.missions.uploading) and time.monotonic() < t_end:
            time.sleep(0.02)
        assert thread.call(lambda: thread.emulator.missions.uploading), "the upload never started"
        code, _, err = ctrl_c(p, 0.3)
        assert code == 130, err
        assert "Traceback" not in err
        from groundstation.link.mission import compare_missions

        # the vehicle times the abandoned transfer out itself: wait for that, with a deadline
        t_end = time.monotonic() + 30
        while thread.call(lambda: thread.emulator.missions.uploading) and time.monotonic() < t_end:
            time.sleep(0.05)
        held = list(thread.call(thread.emulator.missions.items))
        assert compare_missions(old, held) is None or compare_missions(new, held) is None
        assert not thread.call(lambda: thread.emulator.missions.uploading)
    finally:
        thread.stop()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["new.waypoints"]
