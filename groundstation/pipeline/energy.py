"""Flight time and energy of a whole mission, by phase (takeoff, climb, cruise, landing).

The time of each leg is :func:`groundstation.pipeline.checks.estimate_flight_s`'s (the
gate's battery check and the start question use it): the longer of its horizontal
distance at cruise speed and its climb or descent at the vehicle's rates. Energy is that
time at the battery model's power: :class:`BatteryModel`'s defaults are the built-in
emulator's pack (``sitl/emulator/telemetry.py``: a 4S LiPo of 5,000 mAh at 14.8 V
nominal, 15 A while armed; ``sitl/emulator/flight.py``: a full battery lasts 1,200 s
armed), so the estimate and the emulator's BATTERY_STATUS (``energy_consumed``) count
the same joules. A real multicopter draws roughly its hover power in every phase (within
about 10 % at a 5 m/s cruise); give its own model for another airframe.

Phases, from the polyline the vehicle flies (:func:`missions.convert.flown_path`):
``takeoff`` the vertical climb from the launch point to the takeoff altitude,
``landing`` the final descent to the ground, and between them ``climb`` (legs whose time
is set by the climb or descent rate) and ``cruise`` (legs set by the horizontal speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.pipeline.checks import MissionCheck, estimate_flight_s
from planners.scenario import VehicleLimits

PHASES = ("takeoff", "climb", "cruise", "landing")


@dataclass(frozen=True, kw_only=True)
class BatteryModel:
    """A battery and the power drawn from it in flight.

    capacity_wh
        74 Wh: 5,000 mAh at 14.8 V (4S nominal), the emulator's pack (its
        BATTERY_STATUS reports ``current_consumed`` out of 5,000 mAh and
        ``energy_consumed`` at 14.8 V).
    power_w
        222 W: 15 A at 14.8 V, the emulator's current while armed (SYS_STATUS
        ``current_battery`` = 1,500 cA). With ``capacity_wh`` a full battery lasts
        1,200 s, the gate's ``GateLimits.battery_endurance_s``.
    """

    capacity_wh: float = 74.0
    power_w: float = 222.0

    def __post_init__(self) -> None:
        for name in ("capacity_wh", "power_w"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")

    @property
    def endurance_s(self) -> float:
        """Seconds a full battery lasts at :attr:`power_w`."""
        return self.capacity_wh * 3600.0 / self.power_w

    def energy_wh(self, time_s: float) -> float:
        return self.power_w * time_s / 3600.0

    def percent(self, energy_wh: float) -> float:
        """``energy_wh`` as a percentage of a full battery."""
        return 100.0 * energy_wh / self.capacity_wh


@dataclass(frozen=True, kw_only=True)
class EnergyEstimate:
    """Time (s), energy (Wh) and share of a full battery (%) of a whole mission;
    ``phases`` maps each of :data:`PHASES` to (time s, energy Wh) (empty when the
    mission's legs are unknown, e.g. an unchecked mission file)."""

    time_s: float
    energy_wh: float
    battery_pct: float
    phases: dict[str, tuple[float, float]]

    def summary(self) -> str:
        """``1.1 min, 4.0 Wh (5.4% of a full battery)``."""
        if not math.isfinite(self.time_s):
            return "no estimate (the mission's legs are unknown)"
        return (f"{self.time_s / 60:.1f} min, {self.energy_wh:.1f} Wh "
                f"({self.battery_pct:.1f}% of a full battery)")

    def phase_text(self) -> str:
        """``takeoff 3 s, cruise 51 s, landing 10 s`` (phases under half a second left out;
        empty when the legs are unknown)."""
        return ", ".join(f"{k} {t:.0f} s" for k, (t, _) in self.phases.items() if t >= 0.5)

    def line(self) -> str:
        """``1.1 min, 4.0 Wh (5.4% of a full battery): takeoff 3 s, cruise 51 s, landing 10 s``:
        the words of the CLI and of the app's panels (both format the estimate only here)."""
        phases = self.phase_text() if math.isfinite(self.time_s) else ""
        return self.summary() + (": " + phases if phases else "")

    def as_dict(self) -> dict[str, object]:
        return {"time_s": self.time_s, "energy_wh": self.energy_wh, "battery_pct": self.battery_pct,
                "phases": {k: {"time_s": t, "energy_wh": e} for k, (t, e) in self.phases.items()}}


def leg_phases(points: np.ndarray, limits: VehicleLimits, *, speed_mps: float | None = None,
               takeoff: bool = True, landing: bool = True) -> list[tuple[str, float]]:
    """(phase, time s) of each leg of a polyline (m, 3): the first leg is the takeoff
    when ``takeoff``, the last the landing when ``landing``."""
    p = np.asarray(points, dtype=float)
    out: list[tuple[str, float]] = []
    n = len(p) - 1
    for i in range(n):
        t = estimate_flight_s(p[i:i + 2], limits, speed_mps=speed_mps)
        d = p[i + 1] - p[i]
        if i == 0 and takeoff:
            phase = "takeoff"
        elif i == n - 1 and landing:
            phase = "landing"
        else:
            horiz = float(np.hypot(d[0], d[1])) / (speed_mps or limits.cruise_speed_mps)
            phase = "cruise" if horiz >= t else "climb"
        out.append((phase, t))
    return out


def estimate_energy(points: np.ndarray, limits: VehicleLimits, battery: BatteryModel | None = None, *,
                    speed_mps: float | None = None, takeoff: bool = True,
                    landing: bool = True) -> EnergyEstimate:
    """Time, energy and battery share of flying ``points`` (m, 3), by phase."""
    bat = battery or BatteryModel()
    phases = {k: (0.0, 0.0) for k in PHASES}
    for phase, t in leg_phases(points, limits, speed_mps=speed_mps, takeoff=takeoff, landing=landing):
        t0, _ = phases[phase]
        phases[phase] = (t0 + t, bat.energy_wh(t0 + t))
    total = sum(t for t, _ in phases.values())
    e = bat.energy_wh(total)
    return EnergyEstimate(time_s=total, energy_wh=e, battery_pct=bat.percent(e), phases=phases)


def mission_energy(check: MissionCheck, battery: BatteryModel | None = None) -> EnergyEstimate:
    """The estimate of a checked mission: the polyline it flies on its scenario (launch,
    takeoff, waypoints, landing) at its cruise speed; without a scenario only the
    total, from :attr:`MissionCheck.estimate_s`."""
    from missions.convert import flown_path, position_items
    from missions.items import Cmd

    bat = battery or BatteryModel()
    sc, mission = check.scenario, check.mission
    if sc is None or not mission.items:
        t = check.estimate_s if math.isfinite(check.estimate_s) else math.nan
        e = bat.energy_wh(t)
        return EnergyEstimate(time_s=t, energy_wh=e, battery_pct=bat.percent(e), phases={})
    flown = flown_path(sc, mission)
    nav = position_items(mission)
    takeoff = bool(nav) and nav[0].command == Cmd.NAV_TAKEOFF
    landing = any(it.command == Cmd.NAV_LAND for it in mission.items)
    return estimate_energy(flown, sc.vehicle, bat, speed_mps=mission.cruise_speed_mps,
                           takeoff=takeoff, landing=landing)


__all__ = ["PHASES", "BatteryModel", "EnergyEstimate", "estimate_energy", "leg_phases", "mission_energy"]
