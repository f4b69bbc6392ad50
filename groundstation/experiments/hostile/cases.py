"""The hostile cases of issue 25 (run and judged by :mod:`.runner`), grouped by theme.

Every group is a list of :class:`~groundstation.experiments.hostile.runner.Case` with its
``theme`` (one of :data:`THEMES`, the issue's headings); ``CASES`` is all of them. Cases
marked ``fast`` are the default test run's sample; ``tests/hardening`` runs them all
(``-m slow``) and ``uavplan bench reliability --hostile`` counts them per theme.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Callable
from pathlib import Path

from groundstation.experiments.hostile.runner import Case
from groundstation.fileio import atomic_write_bytes, atomic_write_text

HOME = (47.397742, 8.545594, 488.0)
SCEN_HEAD = ('name = "h"\nkind = "obstacles"\nbounds = {{ x = [0, {b}], y = [0, {b}], z = [0, 100] }}\n'
             'start = [8, 12, 10]\ngoal = [185, 125, 15]\n'
             'home = {{ lat = 47.397742, lon = 8.545594, alt = 488.0 }}\n')


# ----------------------------------------------------------------------------- files
def scenario(tmp: Path, *, bounds: float = 200, obstacles: int = 1, extra: str = "", name: str = "s.toml") -> Path:
    f = tmp / name
    obs = ",\n".join(f"  {{ center = [{20 + (i % 300) * 0.5}, {150 + (i // 300) * 0.01}], radius = 0.1, height = 5 }}"
                     for i in range(obstacles))
    atomic_write_text(f, SCEN_HEAD.format(b=bounds) + extra + (f"obstacles = [\n{obs}\n]\n" if obstacles else ""))
    return f


def wpl_file(tmp: Path, n: int, name: str = "m.waypoints") -> Path:
    lat, lon, alt = HOME
    rows = [f"0\t1\t0\t16\t0\t0\t0\t0\t{lat}\t{lon}\t{alt}\t1"]
    rows += [f"{i}\t0\t3\t16\t0\t0\t0\t0\t{lat + 1e-6 * (i % 1000):.8f}\t{lon:.8f}\t20\t1" for i in range(1, n + 1)]
    f = tmp / name
    atomic_write_text(f, "QGC WPL 110\n" + "\n".join(rows) + "\n")
    return f


def path_file(tmp: Path, n: int, *, scenario_ref: str = "env1", far: float = 0.0, name: str = "p.json") -> Path:
    pts = [[8.0 + (177.0 * i) / max(n - 1, 1), 12.0 + (113.0 * i) / max(n - 1, 1), 20.0] for i in range(n)]
    if far:
        pts[len(pts) // 2] = [far, far, 20.0]
    f = tmp / name
    atomic_write_text(f, json.dumps({"scenario": scenario_ref, "waypoints": pts}))
    return f


def deep_json(tmp: Path, depth: int, name: str = "deep.plan") -> Path:
    f = tmp / name
    atomic_write_text(f, '{"fileType": "Plan", "mission": ' + "[" * depth + "]" * depth + "}")
    return f


def deep_toml(tmp: Path, depth: int, name: str = "deep.toml", *, tables: bool = False) -> Path:
    f = tmp / name
    body = ("x = " + "{a = " * depth + "1" + "}" * depth) if tables else ("x = " + "[" * depth + "]" * depth)
    atomic_write_text(f, SCEN_HEAD.format(b=200) + body + "\n")
    return f


def sparse(tmp: Path, size: int, name: str) -> Path:
    f = atomic_write_bytes(tmp / name, b"")
    os.truncate(f, size)  # a hole: no disk used
    return f


def fifo(tmp: Path, name: str) -> Path:
    f = tmp / name
    os.mkfifo(f)
    return f


def still_fifo(name: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        assert stat.S_ISFIFO(os.stat(tmp / name).st_mode), f"{name} is no longer a FIFO"
    return check


def no_file(name: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        assert not (tmp / name).exists(), f"{name} was written"
    return check


# ----------------------------------------------------------------------------- inputs
# (command template, where the file goes): {f} is the hostile file
READERS: list[tuple[str, Callable[[str], list[str]]]] = [
    ("scenario check", lambda f: ["scenario", "check", f]),
    ("scenario show", lambda f: ["scenario", "show", f]),
    ("plan", lambda f: ["plan", f, "--planner", "fpapf", "--seed", "0"]),
    ("evaluate path", lambda f: ["evaluate", "env1", f]),
    ("evaluate scenario", lambda f: ["evaluate", f, "p.json"]),
    ("import", lambda f: ["import", f]),
    ("export", lambda f: ["export", f, "--format", "plan", "--out", "out.plan"]),
    ("verify", lambda f: ["verify", f, "--controller", "pid", "--seed", "0"]),
    # these first ask whether the file is a fleet plan: that look must not block either
    ("upload", lambda f: ["upload", f, "--connect", "udpout:127.0.0.1:9", "--timeout", "1"]),
    ("fly", lambda f: ["fly", f, "--connect", "udpout:127.0.0.1:9", "--timeout", "1"]),
]


def _made(p: Path, data: bytes | None) -> Path:
    """``p`` as a directory (``data`` None) or a file holding ``data``."""
    if data is None:
        p.mkdir()
    else:
        atomic_write_bytes(p, data)
    return p


def _reader_cases() -> list[Case]:
    out = []
    specials: list[tuple[str, Callable[[Path, str], Path], str, str]] = [
        ("/dev/zero", lambda t, ext: Path("/dev/zero"), "not a regular file", ""),
        ("FIFO without writer", lambda t, ext: fifo(t, f"in{ext}"), "not a regular file", "in"),
        ("1 GB file", lambda t, ext: sparse(t, 2**30, f"big{ext}"), "bytes, more than", ""),
        ("directory", lambda t, ext: _made(t / f"d{ext}", None), "is a directory", ""),
        ("missing file", lambda t, ext: t / f"none{ext}", "no such file", ""),
        ("binary garbage", lambda t, ext: _made(t / f"g{ext}", os.urandom(4096)), "", ""),
    ]
    for rname, argv in READERS:
        ext = {"scenario check": ".toml", "scenario show": ".toml", "plan": ".toml", "evaluate scenario": ".toml",
               "import": ".waypoints", "upload": ".waypoints"}.get(rname, ".json")
        for sname, mk, frag, keep in specials:
            def make(tmp: Path, mk=mk, ext=ext, argv=argv) -> list[str]:
                path_file(tmp, 3)
                return argv(str(mk(tmp, ext)))
            check = still_fifo(f"in{ext}") if keep else None
            if rname == "export":
                check = no_file("out.plan")
            fast = (rname, sname) in {("scenario check", "/dev/zero"), ("import", "FIFO without writer")}
            out.append(Case(f"read {sname} as {rname}", make, 2, frag, check, fast))
    return out


# ----------------------------------------------------------------------------- sizes
def _size_cases() -> list[Case]:
    c = []
    c.append(Case("70,001-item .waypoints: import", lambda t: ["import", str(wpl_file(t, 70_001))], 2,
                  "65,535"))
    c.append(Case("70,001-item .waypoints: evaluate against a scenario",
                  lambda t: ["import", str(wpl_file(t, 70_001)), "--scenario", "env1"], 2, "65,535"))
    c.append(Case("65,535-item .waypoints (home + 65,534): import is fine",
                  lambda t: ["import", str(wpl_file(t, 65_534)), "--json"], 0))
    c.append(Case("70,001-item .waypoints: upload refused before connecting",
                  lambda t: ["upload", str(wpl_file(t, 70_001)), "--connect", "udpout:127.0.0.1:9", "--timeout", "1"],
                  2, "65,535"))
    c.append(Case("100,000 obstacles: scenario check",
                  lambda t: ["scenario", "check", str(scenario(t, obstacles=100_000))], 2, "obstacles"))
    c.append(Case("100,000 obstacles: plan",
                  lambda t: ["plan", str(scenario(t, obstacles=100_000)), "--planner", "fpapf", "--seed", "0"],
                  2, "obstacles"))
    c.append(Case("100,000 obstacles: sitl --scenario",
                  lambda t: ["sitl", "--scenario", str(scenario(t, obstacles=100_000)), "--listen",
                             "udpin:127.0.0.1:0"], 2, "obstacles"))
    c.append(Case("1,000 obstacles: scenario check is fine",
                  lambda t: ["scenario", "check", str(scenario(t, obstacles=1000))], 0))
    for b in ("1e9", "1e7", "1e300"):
        c.append(Case(f"bounds of {b} m: plan fpapf",
                      lambda t, b=b: ["plan", str(scenario(t, bounds=float(b))), "--planner", "fpapf", "--seed", "0"],
                      2, ""))
        c.append(Case(f"bounds of {b} m: plan ahapso",
                      lambda t, b=b: ["plan", str(scenario(t, bounds=float(b))), "--planner", "ahapso", "--seed", "0",
                                      "--iters", "2", "--pop", "4"], (0, 1, 2), ""))
    for n in (1_000_000, 200_000):
        for cmd in ("evaluate", "verify", "export", "plot"):
            def make(t: Path, n=n, cmd=cmd) -> list[str]:
                p = str(path_file(t, n))
                return {"evaluate": ["evaluate", "env1", p], "verify": ["verify", p, "--controller", "pid"],
                        "export": ["export", p, "--format", "plan", "--out", "o.plan"],
                        "plot": ["verify", p, "--controller", "pid", "--plot", "o.png"]}[cmd]
            c.append(Case(f"path of {n:,} waypoints: {cmd}", make, 2, "waypoints",
                          no_file("o.plan") if cmd == "export" else None, ))
    c.append(Case("--pop 1000000000", lambda t: ["plan", "map1", "--planner", "ahapso", "--pop", "1000000000"],
                  2, "--pop", fast=True))
    c.append(Case("--pop 1000000000 pso", lambda t: ["plan", "map1", "--planner", "pso", "--pop", "1000000000"],
                  2, "--pop"))
    c.append(Case("--pop 0", lambda t: ["plan", "map1", "--planner", "ahapso", "--pop", "0"], 2, ""))
    c.append(Case("--pop -5", lambda t: ["plan", "map1", "--planner", "ahapso", "--pop", "-5"], 2, ""))
    c.append(Case("--waypoints 100000000", lambda t: ["plan", "map1", "--planner", "ahapso", "--waypoints", "100000000"],
                  2, "--waypoints"))
    c.append(Case("--waypoints 100000000 fpapf",
                  lambda t: ["plan", "env1", "--planner", "fpapf", "--waypoints", "100000000"], 2, ""))
    c.append(Case("--pop 100000 --waypoints 1000: samples per evaluation",
                  lambda t: ["plan", "map1", "--planner", "ahapso", "--pop", "100000", "--waypoints", "1000"],
                  2, "samples"))
    # fpapf stops when it converges: a huge step budget is not a hazard there
    c.append(Case("--iters 10**12 fpapf", lambda t: ["plan", "env1", "--planner", "fpapf", "--iters", str(10**12),
                                                     "--seed", "0"], (0, 1), ""))
    c.append(Case("bench terrain --pop 1000000000",
                  lambda t: ["bench", "terrain", "--pop", "1000000000", "--runs", "1", "--executor", "serial"], 2, "--pop"))
    c.append(Case("bench cec2017 --pop 1000000000",
                  lambda t: ["bench", "cec2017", "--pop", "1000000000", "--runs", "1", "--executor", "serial",
                             "--no-progress"], 2, "pop"))
    return c


# ----------------------------------------------------------------------------- executors
def _executor_cases() -> list[Case]:
    c = []
    benches = {
        "terrain": ["bench", "terrain", "--scenarios", "map1", "--planners", "pso", "--runs", "2", "--iters", "2"],
        "cec2017": ["bench", "cec2017", "--methods", "pso", "--functions", "1", "--dim", "10", "--runs", "2",
                    "--iters", "2", "--no-progress"],
        "obstacles": ["bench", "obstacles", "--scenarios", "env1", "--planners", "tapf", "--runs", "2",
                      "--no-progress"],
        "reliability": ["bench", "reliability", "--trials", "2", "--settings", "loss-0", "--no-progress"],
    }
    for b, base in benches.items():
        for w in ("100000", "0", "-1"):
            c.append(Case(f"bench {b} --workers {w}",
                          lambda t, base=base, w=w: [*base, "--executor", "local", "--workers", w], 2, "--workers",
                          fast=(b, w) == ("cec2017", "0")))
        for sch in ("tcp://127.0.0.1:1", "not a url", "http://127.0.0.1:8786", "tcp://", "tcp://127.0.0.1:99999"):
            c.append(Case(f"bench {b} --scheduler {sch!r}",
                          lambda t, base=base, sch=sch: [*base, "--executor", "dask", "--scheduler", sch], 2,
                          "--scheduler", fast=(b, sch) == ("cec2017", "not a url")))
    return c


# ----------------------------------------------------------------------------- nesting
def _nesting_cases() -> list[Case]:
    c = []
    for depth in (100_000, 5_000, 200):
        c.append(Case(f".plan nested {depth} deep: import", lambda t, d=depth: ["import", str(deep_json(t, d))], 2,
                      "", fast=depth == 100_000))
        c.append(Case(f"path file nested {depth} deep: evaluate",
                      lambda t, d=depth: ["evaluate", "env1", str(deep_json(t, d, "deep.json"))], 2, ""))
        c.append(Case(f"path file nested {depth} deep: export",
                      lambda t, d=depth: ["export", str(deep_json(t, d, "deep.json")), "--out", "o.plan"], 2, "",
                      no_file("o.plan")))
        for tables in (False, True):
            kind = "inline tables" if tables else "arrays"
            c.append(Case(f"TOML {kind} nested {depth} deep: scenario check",
                          lambda t, d=depth, tb=tables: ["scenario", "check", str(deep_toml(t, d, tables=tb))], 2, "",
))
            c.append(Case(f"TOML {kind} nested {depth} deep: sitl --scenario",
                          lambda t, d=depth, tb=tables: ["sitl", "--scenario", str(deep_toml(t, d, tables=tb)),
                                                         "--listen", "udpin:127.0.0.1:0"], 2, "",
                          fast=(depth, tables) == (100_000, True)))
            c.append(Case(f"TOML {kind} nested {depth} deep: plan",
                          lambda t, d=depth, tb=tables: ["plan", str(deep_toml(t, d, tables=tb)), "--planner",
                                                         "fpapf"], 2, ""))
    return c


# ----------------------------------------------------------------------------- missions
def _far_path(tmp: Path, xy: float, z: float = 20.0, name: str = "far.json") -> Path:
    f = tmp / name
    atomic_write_text(f, json.dumps({"scenario": "env1", "waypoints": [[8, 12, 10], [xy, xy, z], [185, 125, 15]]}))
    return f


def _mission_cases() -> list[Case]:
    c = []
    for xy, frag in ((9e8, "from home"), (2e5, "from home"), (1e300, "")):
        for fmt in ("plan", "waypoints", "kml"):
            c.append(Case(f"export a waypoint {xy:g} m away as .{fmt}",
                          lambda t, xy=xy, fmt=fmt: ["export", str(_far_path(t, xy)), "--out", f"o.{fmt}"], 2, frag,
                          no_file(f"o.{fmt}"), fast=(xy, fmt) == (9e8, "plan")))
        c.append(Case(f"upload a waypoint {xy:g} m away", lambda t, xy=xy: [
            "upload", str(_far_path(t, xy)), "--connect", "udpout:127.0.0.1:9", "--timeout", "1"], 2, frag))
    for z in (7e4, 1e7):
        c.append(Case(f"export altitude {z:g} m", lambda t, z=z: ["export", str(_far_path(t, 50, z)), "--out", "o.plan"],
                      2, "", no_file("o.plan")))
        def mk(t: Path, z=z) -> list[str]:
            lat, lon, _ = HOME
            f = t / "alt.waypoints"
            atomic_write_text(f, f"QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t{lat}\t{lon}\t488\t1\n"
                         f"1\t0\t3\t16\t0\t0\t0\t0\t{lat}\t{lon}\t{z}\t1\n")
            return ["import", str(f)]
        c.append(Case(f"import an item at altitude {z:g} m", mk, 2, "centimetre"))
    c.append(Case("export a 9,000-waypoint path is fine",
                  lambda t: ["export", str(path_file(t, 9000)), "--out", "o.waypoints"], (0, 1)))
    c.append(Case("evaluate a 9,000-waypoint path is fine",
                  lambda t: ["evaluate", "env1", str(path_file(t, 9000))], (0, 1)))
    c.append(Case("verify a 2,000-waypoint path is fine",
                  lambda t: ["verify", str(path_file(t, 2000)), "--controller", "pid", "--seed", "0"], (0, 1)))
    return c


# ----------------------------------------------------------------------------- terminal
PAYLOADS = {"osc52": "\x1b]52;c;ZXZpbA==\x07", "csi": "\x1b[2J\x1b[31m", "c1": "\x9b31m", "dcs": "\x1bP1$r\x1b\\",
            "bel-cr": "\x07\r", "bidi": "\u202e"}


def _toml_escape(s: str) -> str:
    return "".join(ch if ch.isprintable() and ch not in '"\\' else f"\\u{ord(ch):04x}" for ch in s)


def _injection_cases() -> list[Case]:
    c = []
    for name, pay in PAYLOADS.items():
        extra = f'description = "d{_toml_escape(pay)}"\n'
        def scen(t: Path, pay=pay, extra=extra) -> str:
            f = scenario(t, extra=extra)
            atomic_write_text(f, f.read_text().replace('name = "h"', f'name = "h{_toml_escape(pay)}"'))
            return str(f)
        c.append(Case(f"{name} in a scenario name: scenario check", lambda t, s=scen: ["scenario", "check", s(t)], 0,
                      fast=name == "osc52"))
        c.append(Case(f"{name} in a scenario name: scenario show", lambda t, s=scen: ["scenario", "show", s(t)], 0))
        c.append(Case(f"{name} in a scenario name: plan", lambda t, s=scen: ["plan", s(t), "--planner", "fpapf",
                                                                             "--seed", "0"], (0, 1)))
        c.append(Case(f"{name} in a scenario name with an error: scenario check",
                      lambda t, s=scen: ["scenario", "check", s(t).replace("s.toml", "s.toml"), "/nonexistent" + "x"],
                      2))
        def fname(t: Path, pay=pay) -> list[str]:
            f = wpl_file(t, 2, name=f"m{pay}.waypoints".replace("/", "_"))
            return ["import", str(f)]
        c.append(Case(f"{name} in a file name: import", fname, 0))
    return c


# ----------------------------------------------------------------------------- reach
#: (label, latitude and longitude offsets from HOME in degrees): all beyond 100 km but one
FAR = [("2 deg north (222 km)", 2.0, 0.0), ("3 deg east (226 km)", 0.0, 3.0), ("1 deg SW (136 km)", -1.0, -1.0),
       ("0.95 deg north (106 km)", 0.95, 0.0), ("170 deg east", 0.0, 170.0), ("the antipode", -94.795484, 180.0)]


def mission_file(tmp: Path, fmt: str, dlat: float, dlon: float, *, n: int = 3, at: int = 1,
                 rally: bool = False) -> Path:
    """A ``.waypoints`` or ``.plan`` with ``n`` items near HOME, item ``at`` moved by
    (dlat, dlon) degrees (or, with ``rally``, one rally point there)."""
    from missions import qgcplan, wpl
    from missions.items import Cmd, Frame, MissionItem, MissionType
    from missions.mission import Mission

    lat0, lon0, alt0 = HOME

    def at_(i: int, far: bool) -> tuple[float, float]:
        lat, lon = lat0 + 1e-4 * i + (dlat if far else 0.0), lon0 + (dlon if far else 0.0)
        return max(-90.0, min(90.0, lat)), (lon + 180.0) % 360.0 - 180.0

    items = tuple(MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                              x=at_(i, i == at and not rally)[0], y=at_(i, i == at and not rally)[1], z=20.0)
                  for i in range(n))
    pts = (MissionItem(seq=0, command=Cmd.NAV_RALLY_POINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=at_(0, True)[0],
                       y=at_(0, True)[1], z=30.0, mission_type=MissionType.RALLY),) if rally else ()
    m = Mission(home=HOME, items=items, rally=pts)
    f = tmp / f"far.{fmt}"
    atomic_write_text(f, wpl.dumps(m) if fmt == "waypoints" else qgcplan.dumps(m))
    return f


def _reach_cases() -> list[Case]:
    c = []
    cmds: list[tuple[str, Callable[[str], list[str]]]] = [
        ("import", lambda f: ["import", f]),
        ("import --scenario", lambda f: ["import", f, "--scenario", "env1"]),
        ("upload", lambda f: ["upload", f, "--connect", "udpout:127.0.0.1:9", "--timeout", "1"]),
        ("fly", lambda f: ["fly", f, "--connect", "udpout:127.0.0.1:9", "--timeout", "1"]),
    ]
    for label, dlat, dlon in FAR:
        for fmt in ("waypoints", "plan"):
            for cname, argv in cmds:
                if cname == "fly" and label != FAR[0][0]:
                    continue
                c.append(Case(f"{fmt} item {label} from home: {cname}",
                              lambda t, fmt=fmt, dlat=dlat, dlon=dlon, argv=argv:
                              argv(str(mission_file(t, fmt, dlat, dlon))), 2, "km from home",
                              fast=(label, fmt, cname) == (FAR[0][0], "plan", "import")))
    for fmt in ("waypoints", "plan"):
        c.append(Case(f"{fmt} item 0.85 deg north (95 km): import is fine",
                      lambda t, fmt=fmt: ["import", str(mission_file(t, fmt, 0.85, 0.0))], 0))
        c.append(Case(f"{fmt} 500 items, item 400 2 deg north: import",
                      lambda t, fmt=fmt: ["import", str(mission_file(t, fmt, 2.0, 0.0, n=500, at=400))], 2,
                      "mission item 400"))
        c.append(Case(f"{fmt} first item 2 deg north: import",
                      lambda t, fmt=fmt: ["import", str(mission_file(t, fmt, 2.0, 0.0, at=0))], 2, "mission item 0"))
    for cname, argv in (cmds[0], cmds[2]):
        c.append(Case(f"plan rally point 2 deg north: {cname}",
                      lambda t, argv=argv: argv(str(mission_file(t, "plan", 2.0, 0.0, rally=True))), 2,
                      "rally item 0"))
    return c


# ----------------------------------------------------------------------------- special files
# (name, argv builder(tmp, target), suffix the target needs): every command that writes a file
WRITERS: list[tuple[str, Callable[[Path, Path], list[str]], str]] = [
    ("plan --out", lambda t, x: ["plan", "env1", "--planner", "fpapf", "--seed", "0", "--out", str(x)], ".json"),
    ("plan --plot", lambda t, x: ["plan", "env1", "--planner", "fpapf", "--seed", "0", "--plot", str(x)], ".png"),
    ("plan --rerun", lambda t, x: ["plan", "env1", "--planner", "fpapf", "--seed", "0", "--rerun", str(x)], ".rrd"),
    ("export --out", lambda t, x: ["export", str(path_file(t, 3)), "--format", "plan", "--out", str(x)], ".plan"),
    ("import --out", lambda t, x: ["import", str(wpl_file(t, 2)), "--scenario", "env1", "--out", str(x)], ".json"),
    ("download --out", lambda t, x: ["download", "--connect", "udpout:127.0.0.1:9", "--timeout", "1",
                                     "--out", str(x)], ".waypoints"),
    ("verify --plot", lambda t, x: ["verify", str(path_file(t, 3)), "--controller", "pid", "--seed", "0",
                                    "--plot", str(x)], ".png"),
    ("verify --rerun", lambda t, x: ["verify", str(path_file(t, 3)), "--controller", "pid", "--seed", "0",
                                     "--rerun", str(x)], ".rrd"),
    ("bench reliability --json", lambda t, x: ["bench", "reliability", "--trials", "1", "--settings", "loss-0",
                                               "--executor", "serial", "--no-progress", "--json", str(x)], ".json"),
    ("bench tracking --json", lambda t, x: ["bench", "tracking", "--runs", "1", "--json", str(x)], ".json"),
    ("bench terrain --json", lambda t, x: ["bench", "terrain", "--scenarios", "map1", "--planners", "pso",
                                           "--runs", "1", "--iters", "2", "--executor", "serial",
                                           "--json", str(x)], ".json"),
    ("bench obstacles --json", lambda t, x: ["bench", "obstacles", "--scenarios", "env1", "--planners", "tapf",
                                             "--runs", "1", "--executor", "serial", "--no-progress",
                                             "--json", str(x)], ".json"),
    ("bench cec2017 --json", lambda t, x: ["bench", "cec2017", "--methods", "pso", "--functions", "1", "--dim", "10",
                                           "--runs", "1", "--iters", "2", "--executor", "serial",
                                           "--no-progress", "--json", str(x)], ".json"),
    ("bench cec2017 --runs-file", lambda t, x: ["bench", "cec2017", "--methods", "pso", "--functions", "1",
                                                "--dim", "10", "--runs", "1", "--iters", "2",
                                                "--executor", "serial", "--no-progress",
                                                "--runs-file", str(x)], ".jsonl"),
]
#: Non-regular targets a writer meets; ``chardev`` (a private mknod copy of /dev/null)
#: needs root. /dev/null itself is tried by tests/hardening/test_special_files.py only,
#: after the same command refused the private copy.
SPECIAL_KINDS = ("fifo", "socket", "directory", "chardev")
_WRITERS_FAST = {("plan --out", "chardev"), ("export --out", "socket"), ("import --out", "fifo"),
                 ("download --out", "directory"), ("bench cec2017 --runs-file", "fifo")}


def make_special(kind: str, where: Path) -> Path:
    """An existing non-regular file of ``kind`` at ``where``."""
    import socket

    if kind == "fifo":
        os.mkfifo(where)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(str(where))
        s.close()  # the socket file stays
    elif kind == "directory":
        where.mkdir()
    elif kind == "chardev":
        os.mknod(where, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    else:
        raise ValueError(f"unknown kind {kind!r}")
    return where


def still_what_it_was(name: str, kind: str) -> Callable[[Path], None]:
    """The target is still a ``kind`` and no temporary file was left beside it."""
    want = {"fifo": stat.S_ISFIFO, "socket": stat.S_ISSOCK, "directory": stat.S_ISDIR, "chardev": stat.S_ISCHR}[kind]

    def check(tmp: Path) -> None:
        assert want(os.stat(tmp / name).st_mode), f"{name} is no longer a {kind}"
        leftovers = [p.name for p in tmp.iterdir() if p.name.endswith(".tmp")]
        assert not leftovers, f"temporary files left: {leftovers}"
    return check


def _writer_cases() -> list[Case]:
    from groundstation.fileio import NOT_REPLACED

    kinds = SPECIAL_KINDS if os.geteuid() == 0 else SPECIAL_KINDS[:-1]
    out = []
    for name, build, suffix in WRITERS:
        for kind in kinds:
            def make(tmp: Path, build=build, kind=kind, suffix=suffix) -> list[str]:
                return build(tmp, make_special(kind, tmp / f"target{suffix}"))
            frag = ("is a directory", NOT_REPLACED) if kind == "directory" else NOT_REPLACED
            out.append(Case(f"{name} over a {kind}", make, 2, frag, still_what_it_was(f"target{suffix}", kind),
                            (name, kind) in _WRITERS_FAST, theme="special files"))
    return out


# ----------------------------------------------------------------------------- themes
#: The issue's headings, in its order: the rows of ``bench reliability --hostile``.
THEMES = ("special files", "exit codes/limits", "memory/hangs", "mission capacity", "terminal injection",
          "misleading outcomes", "battery", "amplification")
#: Reading from these never ends or never fits: bounded memory and time is the point.
_HANG_INPUTS = ("/dev/zero", "FIFO without writer", "1 GB file")
#: Where the outcome used to mislead (blaming the runs file, accepting --workers 0).
_MISLEADING = ("bench cec2017 --scheduler 'tcp://127.0.0.1:1'", "bench cec2017 --workers 0")


def _theme_of(c: Case) -> str:
    if c.id in _MISLEADING:
        return "misleading outcomes"
    if c.id.startswith("read "):
        return "memory/hangs" if any(f"read {h} " in c.id for h in _HANG_INPUTS) else "exit codes/limits"
    if "-item .waypoints" in c.id:
        return "mission capacity"
    if c.id in ("--pop 0", "--pop -5"):
        return "exit codes/limits"
    return "memory/hangs"


def _themed(cases: list[Case], theme: str | Callable[[Case], str]) -> list[Case]:
    from dataclasses import replace

    return [replace(c, theme=theme if isinstance(theme, str) else theme(c)) for c in cases]


def all_cases() -> list[Case]:
    from groundstation.experiments.hostile.probes import probe_cases

    return [*_writer_cases(), *_themed(_reader_cases(), _theme_of), *_themed(_size_cases(), _theme_of),
            *_themed(_executor_cases(), lambda c: _theme_of(c) if c.id in _MISLEADING else "exit codes/limits"),
            *_themed(_nesting_cases(), "exit codes/limits"), *_themed(_mission_cases(), "mission capacity"),
            *_themed(_injection_cases(), "terminal injection"), *_themed(_reach_cases(), "mission capacity"),
            *probe_cases()]


def case_by_id(case_id: str) -> Case:
    for c in CASES:
        if c.id == case_id:
            return c
    raise KeyError(case_id)


CASES: list[Case] = all_cases()
