"""The unsafe cases of issue 19, defined once for every front-end's tests.

Each ``case_*`` function writes the files it needs into a directory and returns an
:class:`UnsafeCase`: the files, the scenario they are checked against, what the vehicle
must be told (where it stands), and ``reason``, a short exact substring of the one gate's
refusal text (``groundstation.pipeline.checks``). The API tests, the CLI tests and the
app's Pilot tests all refuse each case with that fragment; if a front-end grows words
of its own, its test fails.

The paths are hand-made (no planner runs) and were checked once with the pipeline:

* ``colliding``: env3, legs 0 and 1 clear, leg 2 (10 -> 15 m high) cuts cylinders 6, 10
  and 11 (1-based; the diagonal the scenario's description names);
* ``band``: spso (band 100-200 m above ground): from the start, 150 m above ground,
  climbing to about 250 m above ground; inside the bounds, clear of terrain and threats,
  flyable;
* ``unflyable``: env3, clear of every cylinder, no altitude band: six 1 m legs that
  climb 30 m and descend again, each at the full climb or descent rate; every
  controller overshoots a rate limit (PID also leaves the acceptance radius), so
  ``sitl.verify`` finds no controller that flies it (seed 0; also seeds 0-7);
* ``away``: a flyable env3 path; the vehicle stands 1 km east of its launch point;
* ``other_scenario``: a map1 path file opened (checked) against env3;
* ``nothing_aboard``: a flyable env3 path; start with nothing uploaded (no override:
  ``Verdict.final``);
* ``stale``: two flyable env3 paths A and B from the same launch point with the same
  number of items; A is checked and uploaded, B is started (or: the check of A is
  gated with B aboard).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: A short env3 path any controller flies (launch at (10, 10), the scenario's start).
SAFE_ENV3 = [[10.0, 10.0, 10.0], [10.0, 30.0, 12.0], [25.0, 40.0, 12.0]]
#: Another one from the same launch point, with as many waypoints (and so mission items).
SAFE_ENV3_B = [[10.0, 10.0, 10.0], [10.0, 30.0, 12.0], [30.0, 30.0, 12.0]]
#: env3: legs 0 and 1 clear, leg 2 along the diagonal through cylinders 6, 10 and 11 (1-based).
COLLIDING_ENV3 = [[10.0, 10.0, 10.0], [10.0, 20.0, 10.0], [20.0, 20.0, 10.0], [190.0, 190.0, 15.0]]
#: env3: a vertical zig-zag (1 m apart, 5 <-> 35 m) at the full climb and descent rates.
UNFLYABLE_ENV3 = [[20.0, 20.0, 5.0]] + [[20.0 + i, 20.0, 5.0 + (30.0 if i % 2 else 0.0)] for i in range(1, 7)]
#: A map1 path that would also be clear and inside the bounds of env3.
MAP1_PATH = [[10.0, 10.0, 10.0], [10.0, 30.0, 12.0], [25.0, 40.0, 12.0]]
#: How far east of the launch point the vehicle stands in ``away`` (m).
AWAY_M = 1000.0


@dataclass(frozen=True, kw_only=True)
class UnsafeCase:
    """One unsafe case: files, scenario, where the vehicle stands, the refusal fragment.

    name
        The case's name (a test id).
    files
        The file(s): ``files[0]`` is the one checked (and, for ``stale``, uploaded);
        ``stale`` has ``files[1]``, the one started.
    scenario
        The scenario (bundled name) the file is checked against; for ``other_scenario``
        the one it is opened against, not the one it names.
    reason
        A short exact substring of the gate's refusal (or of the one-line input error,
        ``other_scenario``).
    stage
        Where the refusal comes: ``upload`` (the mission itself, the vehicle), ``start``
        (what is aboard) or ``open`` (bad input: the path belongs to another scenario).
    launch_offset_m
        The vehicle's launch point, east/north of the mission's (m): the emulator's
        ``launch_xy`` is the mission's plus this.
    overridable
        Whether an explicit override (``force=True``, ``--force``) makes sense.
    """

    name: str
    files: tuple[Path, ...]
    scenario: str
    reason: str
    stage: str = "upload"
    launch_offset_m: tuple[float, float] = (0.0, 0.0)
    overridable: bool = True
    waypoints: tuple[np.ndarray, ...] = field(default=())


def write_path(directory: Path, name: str, scenario: str, waypoints: list[list[float]],
               planner: str = "hand") -> Path:
    """A path file as ``uavplan plan --out`` writes it (scenario, planner, waypoints)."""
    f = Path(directory) / name
    f.write_text(json.dumps({"scenario": scenario, "planner": planner, "waypoints": waypoints}))
    return f


def _case(name: str, directory: Path, scenario: str, wps: list[list[list[float]]], reason: str,
          *, file_scenario: str | None = None, **kw: object) -> UnsafeCase:
    files = tuple(write_path(directory, f"{name}{'_' + 'ab'[i] if len(wps) > 1 else ''}.json",
                             file_scenario or scenario, w) for i, w in enumerate(wps))
    return UnsafeCase(name=name, files=files, scenario=scenario, reason=reason,
                      waypoints=tuple(np.asarray(w, dtype=float) for w in wps), **kw)  # type: ignore[arg-type]


def case_colliding(directory: Path) -> UnsafeCase:
    return _case("colliding", directory, "env3", [COLLIDING_ENV3], "leg 2 hits an obstacle")


def case_band(directory: Path) -> UnsafeCase:
    from missions.scenarios import load_scenario

    s = np.asarray(load_scenario("spso").start, dtype=float)
    wps = [s.tolist(), (s + [100.0, 0.0, 100.0]).tolist(), (s + [200.0, 0.0, 100.0]).tolist()]
    return _case("band", directory, "spso", [wps], "leg 0 leaves the altitude band 100-200 m above ground")


def case_unflyable(directory: Path) -> UnsafeCase:
    return _case("unflyable", directory, "env3", [UNFLYABLE_ENV3], "path is not executable (PID: ")


def case_away(directory: Path) -> UnsafeCase:
    # the gate measures on a sphere, the emulator places the vehicle on WGS84: 997 m
    return _case("away", directory, "env3", [SAFE_ENV3], " m from the mission's launch point (limit 5 m)",
                 launch_offset_m=(AWAY_M, 0.0))


def case_other_scenario(directory: Path) -> UnsafeCase:
    return _case("other_scenario", directory, "env3", [MAP1_PATH], "the path is for scenario map1, not env3",
                 file_scenario="map1", stage="open")


def case_nothing_aboard(directory: Path) -> UnsafeCase:
    # forcing a start with nothing aboard cannot fly anything: the test says what happens
    return _case("nothing_aboard", directory, "env3", [SAFE_ENV3], "no mission aboard: upload it first",
                 stage="start", overridable=False)


def case_stale(directory: Path) -> UnsafeCase:
    return _case("stale", directory, "env3", [SAFE_ENV3, SAFE_ENV3_B],
                 "the mission aboard is not the one checked (item ", stage="start")


#: Every case, by name (the order of the issue).
CASES = {"colliding": case_colliding, "band": case_band, "unflyable": case_unflyable, "away": case_away,
         "other_scenario": case_other_scenario, "nothing_aboard": case_nothing_aboard, "stale": case_stale}


def emulator_config(case: UnsafeCase, *, speedup: float = 10.0, file_index: int = 0):
    """The emulator for a case: the scenario's world, the vehicle on the launch point of
    ``case.files[file_index]`` plus ``case.launch_offset_m``."""
    from missions.scenarios import load_scenario
    from sitl.emulator.config import config_for_scenario

    sc = load_scenario(case.scenario)
    x, y = case.waypoints[file_index][0][:2]
    dx, dy = case.launch_offset_m
    # item timeout 1 s as the app's built-in emulator (it shares the test's process)
    return config_for_scenario(sc, launch_xy=(float(x + dx), float(y + dy)), speedup=speedup,
                               item_timeout_s=1.0)
