"""``uavplan bench reliability --hostile``: the catalogue of issue 25 run from the product,
one row per theme with the cases tried, handled and mishandled (a tiny subset here; the
whole catalogue is tests/hardening/test_hostile_inputs.py's slow run)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

import groundstation.cli  # noqa: F401  (registers the commands)
import groundstation.experiments.hostile as hs
from groundstation.cli.app import app
from groundstation.experiments.hostile import cases as catalogue
from groundstation.experiments.hostile.runner import Case


def test_every_theme_of_the_issue_has_cases_and_every_case_a_theme():
    themes = {c.theme for c in hs.CASES}
    assert themes == set(hs.THEMES)
    assert len(hs.CASES) >= 300


def test_bench_hostile_rows_count_tried_handled_and_mishandled(tmp_path, monkeypatch):
    # one real command, one real probe (a vehicle at 0 % refuses to arm), and a planted
    # case that is mishandled on purpose: the row must count it and the command exit 1
    planted = Case("planted: a probe that finds a problem", lambda t: [], 0, theme="battery",
                   probe=lambda t: ["planted problem"])
    monkeypatch.setattr(catalogue, "CASES", [*catalogue.CASES, planted])
    monkeypatch.setattr(hs, "CASES", catalogue.CASES)
    out = tmp_path / "h.json"
    r = CliRunner().invoke(app, ["bench", "reliability", "--hostile", "--no-progress", "--json", str(out),
                                 "--cases", "--pop 0,arm at 0% battery,planted"])
    assert r.exit_code == 1, r.output
    assert "1 hostile input(s) mishandled" in r.stderr
    doc = json.loads(out.read_text())["hostile"]
    rows = {row["theme"]: row for row in doc["table"]}
    assert list(rows) == ["exit codes/limits", "battery"]  # the issue's order
    assert (rows["exit codes/limits"]["tried"], rows["exit codes/limits"]["handled"]) == (1, 1)
    assert (rows["battery"]["tried"], rows["battery"]["handled"], rows["battery"]["mishandled"]) == (2, 1, 1)
    assert rows["battery"]["first_mishandled"].startswith("planted: a probe that finds a problem: planted problem")
    by_id = {c["id"]: c for c in doc["cases"]}
    assert by_id["--pop 0"]["exit"] == 2 and by_id["--pop 0"]["handled"]
    assert "battery" in r.stdout and "mishandled" in r.stdout and "all" in r.stdout


@pytest.mark.parametrize(("argv", "frag"), [
    (["--hostile", "--themes", "weather"], "unknown theme 'weather'"),
    (["--hostile", "--cases", "no such case id"], "no case matches"),
    (["--themes", "battery"], "go with --hostile"),
])
def test_bench_hostile_bad_input_is_one_line(argv, frag):
    r = CliRunner().invoke(app, ["bench", "reliability", "--no-progress", *argv])
    assert r.exit_code == 2, r.output
    assert frag in r.stderr and "\n" not in r.stderr.strip()


def test_the_sample_is_the_default_test_runs():
    picked = hs.select(None, None, fast_only=True)
    assert picked and all(c.fast for c in picked) and len(picked) == sum(c.fast for c in hs.CASES)
