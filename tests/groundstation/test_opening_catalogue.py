"""The start screen's catalogue names each file by what it is (``opening.catalogue``)."""

import json

from groundstation.pipeline import opening
from missions.fleetfile import PLAN_KIND


def test_catalogue_names_fleet_plans_paths_missions_and_scenarios(tmp_path):
    fleet = tmp_path / "fleet.json"
    fleet.write_text(json.dumps({"kind": PLAN_KIND, "version": 1}))
    path = tmp_path / "path.json"
    path.write_text('{"waypoints": [[0, 0, 10], [5, 5, 10]]}')
    mission = tmp_path / "m.waypoints"
    mission.write_text("QGC WPL 110\n")
    got = {e.ref: e.kind for e in opening.catalogue([str(fleet), str(path), str(mission), "env3"])}
    assert got[str(fleet)] == "fleet plan"
    assert got[str(path)] == "path"
    assert got[str(mission)] == "mission"
    assert got["env3"] == "scenario"
    entry = next(e for e in opening.catalogue([str(fleet)]) if e.ref == str(fleet))
    assert entry.description.startswith("fleet plan file from the command line")
