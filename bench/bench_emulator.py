"""Emulator capacity: how much faster than real time the vehicle can fly, and how fast
the vehicle-side mission protocol turns items around (no sockets: the link's own time is
``bench_link``'s business).

* flight: a 4-waypoint mission at the emulator's fixed 20 ms step, LQR + motion model
  (the default) against the kinematic stand-in; the figure is the largest ``--speedup``
  one core could sustain with nothing else to do (sim seconds per CPU second).
* protocol: a 500-item upload through ``MissionServer`` driven directly (items per second).
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mav

import bench
from missions.items import MissionItem
from missions.mavlink import item_to_message
from sitl.emulator.config import DEFAULT_HOME, EmulatorConfig
from sitl.emulator.emulator import SIM_STEP_S
from sitl.emulator.flight import KinematicModel, Vehicle
from sitl.emulator.mission import MissionServer

ENC = mav.MAVLink(None)


def _mission(n: int = 5) -> tuple[MissionItem, ...]:
    items = [MissionItem(seq=0, command=22, x=DEFAULT_HOME.lat, y=DEFAULT_HOME.lon, z=15.0)]
    for i in range(1, n):
        items.append(MissionItem(seq=i, command=16, x=DEFAULT_HOME.lat + 4e-4 * i,
                                 y=DEFAULT_HOME.lon + 3e-4 * (i % 2), z=15.0 + i))
    items.append(MissionItem(seq=n, command=21, x=items[-1].x, y=items[-1].y, z=0.0))
    return tuple(items)


def _fly(model) -> tuple[float, float]:
    """(simulated seconds, CPU seconds) of one mission from arming to touchdown."""
    missions = MissionServer()
    missions.stores[0] = _mission()
    missions.generation += 1
    v = Vehicle(EmulatorConfig(), missions, model=model)
    v.arm()
    v.start_mission()
    t0 = time.process_time()
    while v.armed and v.t < 600:
        v.step(SIM_STEP_S)
        v.events.clear()
    return v.t, time.process_time() - t0


def _upload(n: int) -> float:
    items = [MissionItem(seq=i, command=16, x=DEFAULT_HOME.lat + 1e-6 * i, y=DEFAULT_HOME.lon,
                         z=10.0) for i in range(n)]
    msgs = [item_to_message(it, target=(1, 1)) for it in items]
    count = ENC.mission_count_encode(1, 1, n, 0)
    s = MissionServer()
    t0 = time.perf_counter()
    s.handle(count, src=(255, 190), now=0.0)
    for m in msgs:
        s.handle(m, src=(255, 190), now=0.0)
    dt = time.perf_counter() - t0
    assert len(s.items()) == n
    return dt


def run() -> list[bench.Row]:
    rows = []
    sim_k, cpu_k = min((_fly(KinematicModel()) for _ in range(3)), key=lambda r: r[1])
    sim_c, cpu_c = min((_fly(None) for _ in range(3)), key=lambda r: r[1])
    rows.append(bench.Row(bench="emulator", name="flight speed-up, LQR + motion model",
                          value=sim_c / cpu_c, unit="x", baseline=sim_k / cpu_k,
                          baseline_name="kinematic model",
                          target=">= 20x (so --speedup 20 leaves the link most of a core)",
                          note=f"{sim_c:.0f} s mission in {cpu_c:.2f} s CPU at {SIM_STEP_S * 1e3:.0f} ms steps"))
    n = 500
    t = bench.best_time(lambda: _upload(n), repeat=5)
    rows.append(bench.Row(bench="emulator", name=f"MissionServer {n}-item upload (no sockets)",
                          value=n / t, unit="items/s", baseline=None, target="",
                          note=f"{t * 1e3:.1f} ms for {n} items"))
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)
