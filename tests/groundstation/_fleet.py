"""Fleet plans for the fleet tests (test_fleet_app, test_fleet_plan_cli, and
tests/sitl/test_fleet_emulator): the open field they share, and a scenario file with a
fleet planned on it, written as a fleet plan."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from groundstation.pipeline import fleet as fl
from groundstation.pipeline.opening import load_scenario
from planners.fleet import FleetVehicle
from planners.scenario import Scenario

#: An open 200 m field: nothing in the way, so vehicles crossing at its centre at the
#: same speed meet there unless deconflicted.
FIELD = """name = "field"
kind = "obstacles"
bounds = { x = [0, 200], y = [0, 200], z = [0, 60] }
start = [10, 100, 10]
goal = [190, 100, 10]
home = { lat = 47.397742, lon = 8.545594, alt = 488.0 }
obstacles = [{ center = [100, 30], height = 20, radius = 3 }]
"""


def planned_fleet(d: Path, vehicles: Sequence[FleetVehicle], *, seed: int, scenario_text: str = FIELD,
                  name: str = "field", fleet_file: bool = False) -> tuple[Scenario, Path]:
    """``scenario_text`` written to ``d/<name>.toml``, ``vehicles`` planned on it with the
    default fleet parameters (``fleet_file``: through a fleet file ``d/fleet.toml``, as
    ``uavplan plan --fleet`` reads it) and the plan written to ``d/plan.json``."""
    scenario_path = d / f"{name}.toml"
    scenario_path.write_text(scenario_text)
    sc = load_scenario(scenario_path)
    if fleet_file:
        from missions.fleetfile import FleetSpec, dumps

        (d / "fleet.toml").write_text(dumps(FleetSpec(vehicles=tuple(vehicles))))
        spec = fl.load_fleet(d / "fleet.toml")
        vehicles, params = spec.vehicles, fl.fleet_params(spec)
    else:
        params = fl.fleet_params()
    plan = fl.run_fleet_plan(sc, tuple(vehicles), params, rng=np.random.default_rng(seed))
    assert plan.success, plan.reason
    out = d / "plan.json"
    fl.write_fleet_plan(out, fl.plan_document(plan, sc, scenario_ref=str(scenario_path), seed=seed))
    return sc, out
