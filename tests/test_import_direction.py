"""Imports run one way: planners <- missions <- sitl <- groundstation.

``planners`` imports nothing of ours but itself; ``missions`` may import ``planners``;
``sitl`` may import ``missions`` and ``planners``; ``groundstation`` may import everything
and nothing imports it. Every module is parsed with ``ast`` (no import is executed), so an
import inside a function, a ``TYPE_CHECKING`` block or a ``try`` counts as well.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: package -> the packages of ours it may import (itself included)
ALLOWED = {
    "planners": {"planners"},
    "missions": {"missions", "planners"},
    "sitl": {"sitl", "missions", "planners"},
    "groundstation": {"groundstation", "sitl", "missions", "planners"},
}
OURS = frozenset(ALLOWED) | {"bench", "tools", "tests"}

#: Known violations waiting for their fix elsewhere, as (file, imported package): each
#: with the reason and who fixes it. An entry that no longer matches fails the test, so
#: the list only shrinks.
KNOWN: dict[tuple[str, str], str] = {}


def imported_packages(path: Path) -> list[tuple[int, str]]:
    """(line, top-level package) of every absolute import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module.split(".")[0]))
    return out


def violations(root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(file, line, package) of every import under ``root`` that runs the wrong way."""
    found = []
    for package, allowed in ALLOWED.items():
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            for line, top in imported_packages(path):
                if top in OURS and top not in allowed:
                    found.append((rel, line, top))
    return found


def test_imports_run_one_way():
    bad = [(f, n, p) for f, n, p in violations() if (f, p) not in KNOWN]
    assert not bad, "imports against planners <- missions <- sitl <- groundstation:\n" + "\n".join(
        f"  {f}:{n} imports {p}" for f, n, p in bad)


def test_known_violations_are_still_there():
    seen = {(f, p) for f, _, p in violations()}
    gone = [k for k in KNOWN if k not in seen]
    assert not gone, f"fixed, take them off KNOWN: {gone}"


@pytest.mark.parametrize("source, top", [
    ("import groundstation.link\n", "groundstation"),
    ("def f():\n    from sitl.emulator import Emulator\n", "sitl"),
    ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import missions.items as m\n",
     "missions"),
    ("from . import sibling\n", None),  # relative: stays inside its package
])
def test_the_parser_sees_every_kind_of_import(tmp_path, source, top):
    f = tmp_path / "m.py"
    f.write_text(source)
    tops = {p for _, p in imported_packages(f)}
    assert (top in tops) if top else tops <= {"typing"}


def test_a_wrong_way_import_is_named_by_file_and_line(tmp_path):
    (tmp_path / "planners").mkdir()
    (tmp_path / "planners" / "x.py").write_text("import numpy\nimport planners.cost\n"
                                                "def f():\n    from missions import items\n")
    (tmp_path / "sitl").mkdir()
    (tmp_path / "sitl" / "y.py").write_text("from groundstation.link import fly\n")
    assert violations(tmp_path) == [("planners/x.py", 4, "missions"),
                                    ("sitl/y.py", 1, "groundstation")]
