"""Terminal injection (issue 25): strings from files and the network reach the terminal
with their control characters escaped (``groundstation.textsafe.printable``).

The payloads: OSC 52 (writes the clipboard), OSC 0 (window title), CSI (cursor, colour,
erase), DCS, C1 CSI (U+009B), BEL, backspace, carriage return, a bidi override.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import sys
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import pytest

from groundstation.textsafe import is_printable, printable

PAYLOADS = {
    "osc52": "\x1b]52;c;ZWNobyBwd25lZA==\x07",
    "osc-title": "\x1b]0;owned\x1b\\",
    "csi": "\x1b[2J\x1b[H\x1b[31m",
    "dcs": "\x1bP1$r0m\x1b\\",
    "c1-csi": "\x9b31m",
    "bel-bs-cr": "\x07\x08\r",
    "bidi": "\u202egnp.exe",
    "nul-del": "\x00\x7f",
}
RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202e]")


@pytest.mark.parametrize("name", PAYLOADS)
def test_printable_escapes_every_control_character(name):
    s = "a" + PAYLOADS[name] + "b"
    out = printable(s)
    assert not RAW.search(out), repr(out)
    assert out.startswith("a") and out.endswith("b")
    assert "\\u" in out  # visible, not dropped: the operator sees something is there


def test_printable_keeps_text_tabs_and_newlines_where_allowed():
    assert printable("Map 1 — Gipfel ⛰ 10 m") == "Map 1 — Gipfel ⛰ 10 m"
    assert printable("a\tb") == "a\tb"
    assert printable("a\nb") == "a\\nb"
    assert printable("a\nb", newlines=True) == "a\nb"
    assert printable("a\tb", tabs=False) == "a\\tb"
    assert is_printable("plain") and not is_printable("\x1b")


def test_printable_escapes_are_toml_and_json_escapes():
    import tomllib

    out = printable('name = "x\x9by"', newlines=True)
    assert tomllib.loads(out)["name"] == "x\x9by"
    assert json.loads('"' + printable("x\x85y") + '"') == "x\x85y"


# ----------------------------------------------------------------------------- CLI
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


def toml_escape(s: str) -> str:
    return "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in s)


def hostile_scenario(tmp: Path, payload: str, *, bad: bool = False, fname: str = "s.toml") -> Path:
    f = tmp / fname
    f.write_text(
        f'name = "evil{toml_escape(payload)}"\ndescription = "d{toml_escape(payload)}"\nkind = "obstacles"\n'
        'bounds = { x = [0, 200], y = [0, 200], z = [0, 100] }\nstart = [8, 12, 10]\n'
        f'goal = [{"500" if bad else "185"}, 125, 15]\n'
        'home = { lat = 47.397742, lon = 8.545594, alt = 488.0 }\n'
        'obstacles = [ { center = [70, 50], radius = 4, height = 60 } ]\n', encoding="utf-8")
    return f


def assert_clean(code: int, out: str, err: str) -> None:
    assert "Traceback" not in err
    assert not RAW.search(out), repr(out)
    assert not RAW.search(err), repr(err)


@pytest.mark.parametrize("payload", list(PAYLOADS), ids=list(PAYLOADS))
def test_scenario_check_and_show_escape_name_and_description(tmp_path, payload):
    f = hostile_scenario(tmp_path, PAYLOADS[payload])
    code, out, err = run_main(["scenario", "check", str(f)])
    assert code == 0, err
    assert_clean(code, out, err)
    assert "evil\\u" in out
    code, out, err = run_main(["scenario", "show", str(f)])
    assert code == 0, err
    assert_clean(code, out, err)
    # the escaped TOML is still the scenario's TOML
    import tomllib

    assert tomllib.loads(out)["name"].startswith("evil")


def test_scenario_error_naming_a_hostile_name_is_escaped(tmp_path):
    f = hostile_scenario(tmp_path, PAYLOADS["osc52"], bad=True)  # goal outside the bounds
    code, out, err = run_main(["scenario", "check", str(f)])
    assert code == 2
    assert_clean(code, out, err)
    assert err.startswith("error: ")


def test_hostile_file_name_is_escaped_in_errors(tmp_path):
    f = tmp_path / "x\x1b]52;c;cHduZWQ=\x07.toml"
    f.write_text("not toml [[[")
    code, out, err = run_main(["scenario", "check", str(f)])
    assert code == 2
    assert_clean(code, out, err)
    code, out, err = run_main(["import", str(f.with_suffix(".waypoints"))])
    assert code == 2
    assert_clean(code, out, err)


def test_plan_escapes_the_scenario_name(tmp_path):
    f = hostile_scenario(tmp_path, PAYLOADS["osc52"] + PAYLOADS["c1-csi"])
    code, out, err = run_main(["plan", str(f), "--planner", "fpapf", "--seed", "0"])
    assert code in (0, 1), err
    assert_clean(code, out, err)
    assert "evil\\u001b]52" in out


def test_import_escapes_the_file_name(tmp_path):
    f = tmp_path / "m\x1b[2J\x9b.waypoints"
    f.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488\t1\n"
                 "1\t0\t3\t16\t0\t0\t0\t0\t47.3978\t8.5457\t20\t1\n")
    code, out, err = run_main(["import", str(f)])
    assert code == 0, err
    assert_clean(code, out, err)
    assert "\\u001b[2J\\u009b" in out


# ----------------------------------------------------------------------------- the app's text
def test_app_scenario_summary_and_vehicle_panel_escape(tmp_path):
    from groundstation.tui import formatting as fm
    from missions.scenarios import load_scenario

    sc = load_scenario(hostile_scenario(tmp_path, PAYLOADS["osc52"]))
    assert not RAW.search(fm.scenario_summary(sc))
    status = SimpleNamespace(link_ok=True, battery=None, position=None,
                             mission=SimpleNamespace(total=0, current=0, reached=-1),
                             mode="AUTO\x1b[5m", armed=False, landed="\x9bon ground",
                             last_text="PreArm: \x1b]52;c;ZXZpbA==\x07 check")
    for label, value in fm.vehicle_lines(status, connected=True):
        assert not RAW.search(value), (label, value)


async def test_app_notifications_are_escaped():
    from groundstation.tui.app import UavplanApp

    app = UavplanApp(open_first=False)
    seen: list[str] = []
    async with app.run_test() as pilot:
        with mock.patch("textual.app.App.notify", lambda self, m, *a, **k: seen.append(m)):
            app.notify("opened evil\x1b]52;c;ZXZpbA==\x07 \x9b2J")
        await pilot.pause()
    assert seen and not RAW.search(seen[0]), seen


def test_fly_status_line_escapes_what_the_vehicle_sent():
    """fly's status line is ``printable(format_status(...))`` (vehicle_link's ``show``); a
    vehicle-sent mode or landed state cannot reach the terminal raw."""
    from groundstation.link.flight import format_status

    src = (Path(__file__).resolve().parents[2] / "groundstation/cli/vehicle_link.py").read_text()
    assert "printable(format_status(" in src
    status = SimpleNamespace(mission=SimpleNamespace(current=0), position=None, battery=None,
                             mode="AUTO\x1b]52;c;ZXZpbA==\x07", armed=True, landed="\x9b2J", link_ok=True)
    line = printable(format_status(status, 3))
    assert not RAW.search(line), line
