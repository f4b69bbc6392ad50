"""A fleet flown on the emulator keeps its planned timing: vehicles started at their
departure (groundstation.pipeline.fleet.departure_s) pass their waypoints when the
fleet plan's time parameterisation says (bench fleet's offset)."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.experiments.common import load
from groundstation.experiments.fleet import FleetBenchSettings, _run, time_offsets
from groundstation.pipeline import fleet as fl
from missions.fleetfile import PlannedVehicle
from planners.fleet import crossing_fleet
from planners.scenario import VehicleLimits
from sitl.trajectory import time_parameterize


def test_a_crossing_fleet_flies_on_its_planned_timing():
    sc = load("env3")
    row = _run(sc, 2, FleetBenchSettings(vehicles=(2,), scenarios=("env3",), runs=1), np.random.default_rng(1),
               fly=True)
    assert row["status"] == "exact" and row["completed"] == 2
    assert row["separation_losses"] == 0 and row["collisions"] == 0
    assert len(row["time_offsets_s"]) == 2 and row["time_offset_s"] < 1.5, row["time_offsets_s"]


def test_departure_is_when_the_recorded_timing_leaves_the_launch_point():
    sc = load("env3")
    plan = fl.run_fleet_plan(sc, tuple(crossing_fleet(sc, 2)), fl.fleet_params(), rng=np.random.default_rng(1))
    doc = fl.plan_document(plan, sc, scenario_ref="env3", seed=1)
    for v in doc.vehicles:
        # the 0.2 s plan step: the 1.5 s smoothing is 9 samples, at rest for 8 of them
        assert fl.departure_s(v) == pytest.approx(v.waypoint_times_s[0]) == pytest.approx(1.6)
    assert fl.departure_s(PlannedVehicle(name="x", sysid=1, waypoints=np.zeros((2, 3)), launch_s=0.0)) == 0.0


def test_time_offsets_sign():
    ref = time_parameterize(np.array([[0.0, 0, 0], [0, 0, 10], [50, 0, 10], [50, 0, 0]]), VehicleLimits(), 0.1)
    late = np.column_stack([ref.t + 1.0, ref.pos])  # the same flight, a second later
    assert time_offsets(ref, late, 0.0) == pytest.approx([1.0, 1.0], abs=0.11)
    assert time_offsets(ref, late, -2.0) == pytest.approx([-1.0, -1.0], abs=0.11)

