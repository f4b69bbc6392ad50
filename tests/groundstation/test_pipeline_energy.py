"""Flight time and energy by phase (groundstation.pipeline.energy): the same time model as
the gate's estimate, the same battery as the built-in emulator."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from groundstation.pipeline import GateLimits, MissionCheck, build, check_mission, opening
from groundstation.pipeline.energy import PHASES, BatteryModel, estimate_energy, mission_energy
from planners.scenario import VehicleLimits


def test_battery_model_is_the_emulators_and_the_gates():
    from sitl.emulator import flight, telemetry
    from sitl.emulator.config import EmulatorConfig

    bat = BatteryModel()
    assert bat.endurance_s == pytest.approx(flight._BATTERY_FLIGHT_S)
    assert bat.endurance_s == pytest.approx(GateLimits().battery_endurance_s)
    # the emulator's BATTERY_STATUS: energy_consumed (hJ) of a fully used pack is the model's capacity
    v = SimpleNamespace(battery=0.0, armed=True)  # what the builders read of the vehicle
    tb = telemetry.TelemetryBuilder(EmulatorConfig(), v)
    msg = tb.battery_status()
    assert msg.energy_consumed * 100 / 3600 == pytest.approx(bat.capacity_wh, rel=1e-3)
    current_a = tb.sys_status().current_battery / 100
    assert current_a * 14.8 == pytest.approx(bat.power_w)
    with pytest.raises(ValueError, match="power_w"):
        BatteryModel(power_w=0.0)


def test_phases_of_a_polyline_and_their_sum():
    lim = VehicleLimits()  # 5 m/s cruise, 3 m/s up, 1.5 m/s down
    pts = np.array([[0, 0, 0], [0, 0, 30], [100, 0, 30], [110, 0, 90], [300, 0, 90], [300, 0, 0]], dtype=float)
    est = estimate_energy(pts, lim)
    t = {k: v[0] for k, v in est.phases.items()}
    assert tuple(est.phases) == PHASES
    assert t == pytest.approx({"takeoff": 10.0, "climb": 20.0, "cruise": 20.0 + 38.0, "landing": 60.0})
    assert est.time_s == pytest.approx(sum(t.values()))
    assert est.energy_wh == pytest.approx(222.0 * est.time_s / 3600)
    assert est.battery_pct == pytest.approx(100 * est.time_s / 1200)
    no_ends = estimate_energy(pts, lim, takeoff=False, landing=False)
    assert no_ends.phases["takeoff"][0] == no_ends.phases["landing"][0] == 0.0
    assert no_ends.time_s == pytest.approx(est.time_s)


def test_a_checked_mission_agrees_with_the_gates_estimate():
    sc = opening.load_scenario("map1")
    path = np.array([sc.start, [150.0, 600.0, 300.0], [500.0, 850.0, 320.0], sc.goal])
    mission = build.build_mission(sc, path, build.BuildOptions()).mission
    chk = check_mission(mission, scenario=sc, rng=np.random.default_rng(0), controllers=("pid",))
    est = mission_energy(chk)
    assert est.time_s == pytest.approx(chk.estimate_s)
    # map1's goal is high: the landing descent at 1.5 m/s is the longest phase
    assert est.phases["landing"][0] == max(t for t, _ in est.phases.values()) > 300
    assert est.phases["takeoff"][0] > 0 and est.phases["cruise"][0] > 0
    unchecked = mission_energy(MissionCheck(mission=mission, scenario=None, estimate_s=600.0))
    assert unchecked.phases == {} and unchecked.energy_wh == pytest.approx(37.0)
