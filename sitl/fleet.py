"""Fleet verification: fly every vehicle of a fleet plan together, with disturbances.

``verify_fleet(vehicles, rng=...) -> FleetVerifyReport``, per vehicle, under its own
disturbance draws (one child of ``rng`` each):

1. its planned path is verified alone with every controller, exactly as
   :func:`sitl.verify.verify` (and so the gate) does: the vehicle's *executability*;
2. its path *as flown* (launch point, takeoff climb, items, landing:
   :func:`missions.convert.flown_path`), the polyline the fleet was deconflicted on, is
   flown with the controller that did best in 1 (the one the ground station trusts it
   to fly; the first controller when none did).

The flights of 2 are put on one clock (each shifted by its launch time, on the ground at
its start before, at its goal after) and every pair's distance is checked against
``min_separation_m``. The report gives the least pairwise separation flown, each
vehicle's executability and the first conflict (the earliest time two vehicles are
closer than the minimum).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planners.fleet import Conflict, first_conflict, horizon_steps, positions_at
from planners.scenario import Scenario, VehicleLimits
from sitl.controllers import CONTROLLERS
from sitl.dynamics import Disturbance
from sitl.trajectory import Reference, TrajectoryParams, time_parameterize
from sitl.verify import VerifyReport, verify

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True, eq=False)
class FlyingVehicle:
    """What verification needs of one vehicle: its scenario (its start and goal), the
    polyline it flies (launch point first, landing last) and when it launches."""

    name: str
    scenario: Scenario
    path: FloatArray
    flown: FloatArray
    launch_s: float


@dataclass(frozen=True, kw_only=True, eq=False)
class FleetVerifyReport:
    names: tuple[str, ...]
    reports: tuple[VerifyReport, ...] = field(repr=False)
    flights: tuple[VerifyReport, ...] = field(repr=False)
    launch_s: tuple[float, ...]
    min_separation_m: float
    least_separation_m: float
    conflict: Conflict | None
    dt: float

    @property
    def executable(self) -> tuple[bool, ...]:
        return tuple(r.executable for r in self.reports)

    @property
    def ok(self) -> bool:
        return all(self.executable) and self.conflict is None

    def to_dict(self) -> dict:
        c = self.conflict
        return {
            "ok": self.ok, "min_separation_m": self.min_separation_m,
            "least_separation_m": self.least_separation_m if math.isfinite(self.least_separation_m) else None,
            "first_conflict": None if c is None else {
                "a": c.a, "b": c.b, "time_s": c.time_s, "distance_m": c.distance_m, "position": list(c.position),
                "message": c.message(self.min_separation_m)},
            "vehicles": [{"name": n, "launch_s": t, **r.to_dict()}
                         for n, t, r in zip(self.names, self.launch_s, self.reports, strict=True)],
        }


def reference_of(flown: FloatArray, limits: VehicleLimits, dt: float,
                 params: TrajectoryParams | None = None) -> Reference:
    """The time parameterisation verification flies (one definition for planning and verification)."""
    return time_parameterize(flown, limits, dt, params)


def _flown_positions(report: VerifyReport, dt: float) -> FloatArray:
    """(N, 3) the flight of a one-controller report, resampled every ``dt`` from launch."""
    r = report.results[0]
    t = r.flight.t
    grid = np.arange(0.0, t[-1] + 1e-9, dt)
    return np.stack([np.interp(grid, t, r.flight.pos[:, j]) for j in range(3)], axis=-1)


def verify_fleet(vehicles: Sequence[FlyingVehicle], *, rng: np.random.Generator, min_separation_m: float,
                 controllers: tuple[str, ...] = CONTROLLERS, dt: float = 0.02, sep_dt: float = 0.1,
                 disturbance: Disturbance | None = None,
                 trajectory: TrajectoryParams | None = None) -> FleetVerifyReport:
    """Fly every vehicle (module docstring); ``sep_dt`` is the step of the separation check."""
    if not vehicles:
        raise ValueError("no vehicles to verify")
    reports, flights = [], []
    for v, r in zip(vehicles, rng.spawn(len(vehicles)), strict=True):
        alone, together = r.spawn(2)
        rep = verify(v.scenario, v.path, controllers=controllers, dt=dt, rng=alone, disturbance=disturbance,
                     trajectory=trajectory)
        reports.append(rep)
        flights.append(verify(v.scenario, v.flown, controllers=(rep.best or controllers[0],), dt=dt, rng=together,
                              disturbance=disturbance, trajectory=trajectory))
    tracks = [_flown_positions(f, sep_dt) for f in flights]
    launches = [v.launch_s for v in vehicles]
    K = horizon_steps(tracks, launches, sep_dt)
    least, conflict = first_conflict([v.name for v in vehicles], positions_at(tracks, launches, sep_dt, K), sep_dt,
                                     min_separation_m)
    return FleetVerifyReport(names=tuple(v.name for v in vehicles), reports=tuple(reports), flights=tuple(flights),
                             launch_s=tuple(launches),
                             min_separation_m=min_separation_m, least_separation_m=least, conflict=conflict,
                             dt=dt)


def format_fleet_report(rep: FleetVerifyReport) -> str:
    """The per-vehicle lines and the fleet's verdict (pure text)."""
    lines = [f"{'vehicle':<10} {'launch':>8} {'flight':>8}  verdict"]
    for n, t, r, f in zip(rep.names, rep.launch_s, rep.reports, rep.flights, strict=True):
        if r.executable:
            verdict = f"executable (best: {r.best})"
        else:
            first = min((x.violation for x in r.results if x.violation is not None), key=lambda v: v.time_s)
            verdict = f"NOT executable: {first.message}"
        lines.append(f"{n:<10} {t:>7.1f}s {f.reference.flight_time_s:>7.1f}s  {verdict}")
    least = rep.least_separation_m
    lines.append(f"least separation flown {least:.2f} m (minimum {rep.min_separation_m:g} m)"
                 if math.isfinite(least) else "least separation flown: one vehicle only")
    if rep.conflict is not None:
        lines.append("first conflict: " + rep.conflict.message(rep.min_separation_m))
    lines.append("verdict: " + ("every vehicle executable, separation kept" if rep.ok else
                                "NOT safe to fly together"))
    return "\n".join(lines)


__all__ = ["FleetVerifyReport", "FlyingVehicle", "format_fleet_report", "reference_of", "verify_fleet"]
