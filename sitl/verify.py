"""Executability verdict: fly a planned path with each controller and check the flight.

``verify(scenario, path, rng=...) -> VerifyReport``: one reference trajectory (the
path timed within the vehicle limits), one simulated flight per controller with the
same disturbance sequence (common random numbers, so the rows compare controllers and
not noise draws), the paper's tracking table per controller, and a verdict.

A flight is *executable* when, at every sample, the flown trajectory

* keeps clearance ``> min_clearance_m`` from the scenario's solids (terrain, cylinders,
  moving obstacles at the flown times; :func:`planners.geometry.obstacle_clearance`),
* stays above the ground (obstacle fields; ``ground_tolerance_m``),
* stays within ``max_error_m`` of the reference,
* stays within the speed, climb and descent limits (times ``speed_margin``) and the
  acceleration limit (times ``accel_margin``),
* does not hold the actuator at its limit for ``max_saturation_s`` or longer,
* (optionally) stays under ``max_jerk_mps3``;

otherwise the verdict names the first violation in time (time, position, which limit,
value, threshold). The path is executable when at least one of the chosen controllers
flies it (the paper: "can be tracked ... when an appropriate control strategy is used").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners.scenario import Scenario
from sitl.controllers import CONTROLLERS, make_controller
from sitl.dynamics import ActuatorLimits, Disturbance
from sitl.simulate import FlightResult, simulate
from sitl.trajectory import Reference, TrajectoryParams, time_parameterize

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class Thresholds:
    """Limits of the verdict (ours; the paper gives no thresholds).

    min_clearance_m
        Flown clearance must stay above this: 0 m (no contact).
    max_error_m
        Largest tracking error: ``None`` = the vehicle's acceptance radius (2 m with
        PX4 defaults): beyond it the vehicle is no longer flying the mission it would
        be given.
    speed_margin
        Peak speed, climb and descent rate may exceed the vehicle limits by 10 %
        (1.1): controller overshoot on a reference that is within the limits.
    accel_margin
        Peak acceleration of the flown trajectory may exceed ``max_accel_mps2`` by
        50 % (1.5): gust rejection on top of a reference that uses 70-100 % of it.
    max_saturation_s
        Holding the actuator (tilt or thrust) at its limit for 0.5 s or longer means
        the vehicle cannot do what the path asks.
    max_jerk_mps3
        Optional jerk limit (``None``: reported, not checked; finite-difference jerk
        depends on ``dt``).
    ground_tolerance_m
        On obstacle fields (flat ground, which :func:`obstacle_clearance` leaves out)
        the flown trajectory may not go more than 0.2 m below the ground. The
        simulator has no ground reaction, so a take-off from ``z = 0`` dips a few
        centimetres under downward gusts; a real vehicle would rest on its legs.
    """

    min_clearance_m: float = 0.0
    max_error_m: float | None = None
    speed_margin: float = 1.1
    accel_margin: float = 1.5
    max_saturation_s: float = 0.5
    max_jerk_mps3: float | None = None
    ground_tolerance_m: float = 0.2

    def __post_init__(self) -> None:
        if not math.isfinite(self.min_clearance_m):
            raise ValueError("min_clearance_m must be finite")
        if self.max_error_m is not None and not self.max_error_m > 0:
            raise ValueError("max_error_m must be > 0 or None")
        for k in ("speed_margin", "accel_margin", "max_saturation_s"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise ValueError(f"{k} must be > 0")
        if self.max_jerk_mps3 is not None and not self.max_jerk_mps3 > 0:
            raise ValueError("max_jerk_mps3 must be > 0 or None")
        if not (math.isfinite(self.ground_tolerance_m) and self.ground_tolerance_m >= 0):
            raise ValueError("ground_tolerance_m must be >= 0")


@dataclass(frozen=True, kw_only=True)
class Violation:
    """The first limit a flight breaks."""

    limit: str  # clearance | ground | tracking_error | speed | climb_rate | descent_rate | acceleration | saturation | jerk
    time_s: float
    position: tuple[float, float, float]
    value: float
    threshold: float
    unit: str

    @property
    def message(self) -> str:
        x, y, z = self.position
        rel = {"clearance": "<=", "ground": "<"}.get(self.limit, ">")
        return (f"{self.limit} {self.value:.3g} {self.unit} {rel} {self.threshold:.3g} {self.unit} "
                f"at t={self.time_s:.2f} s, ({x:.1f}, {y:.1f}, {z:.1f})")


@dataclass(frozen=True, kw_only=True, eq=False)
class ControllerVerdict:
    controller: str
    executable: bool
    violation: Violation | None
    metrics: dict[str, float]
    flight: FlightResult = field(repr=False)


@dataclass(frozen=True, kw_only=True, eq=False)
class VerifyReport:
    """Per-controller tables and verdicts for one path on one scenario."""

    scenario: str
    reference: Reference = field(repr=False)
    results: tuple[ControllerVerdict, ...]
    thresholds: Thresholds
    planned_min_clearance_m: float
    dt: float
    #: the path (n, 3) that was verified: a verdict belongs to this path and no other
    waypoints: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def executable(self) -> bool:
        return any(r.executable for r in self.results)

    @property
    def best(self) -> str | None:
        """Executable controller with the lowest RMSE (``None`` if none flies it)."""
        ok = [r for r in self.results if r.executable]
        return min(ok, key=lambda r: r.metrics["rmse_m"]).controller if ok else None

    def __getitem__(self, controller: str) -> ControllerVerdict:
        for r in self.results:
            if r.controller == controller:
                return r
        raise KeyError(controller)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no time series)."""
        return {
            "scenario": self.scenario,
            "executable": self.executable,
            "best": self.best,
            "dt": self.dt,
            "flight_time_s": self.reference.flight_time_s,
            "planned_min_clearance_m": self.planned_min_clearance_m,
            "thresholds": asdict(self.thresholds),
            "controllers": {
                r.controller: {
                    "executable": r.executable,
                    "violation": (None if r.violation is None
                                  else {**asdict(r.violation), "message": r.violation.message}),
                    "metrics": r.metrics,
                } for r in self.results
            },
        }


# ----------------------------------------------------------------------------- checks
def _first(mask: NDArray[np.bool_]) -> int | None:
    i = int(np.argmax(mask)) if mask.size else 0
    return i if mask.size and mask[i] else None


def _saturated_run_end(sat: NDArray[np.bool_], steps: int) -> int | None:
    """First index where ``sat`` has been true for ``steps`` consecutive samples."""
    if steps <= 1:
        return _first(sat)
    c = np.cumsum(np.concatenate([[0], sat.astype(np.int64)]))
    run_ok = c[steps:] - c[:-steps] == steps  # window [i, i+steps) all saturated
    i = _first(run_ok)
    return None if i is None else i + steps - 1


def check_flight(flight: FlightResult, th: Thresholds, veh_limits: Any,
                 act: ActuatorLimits, height_above_ground: FloatArray | None = None) -> Violation | None:
    """The first violation of ``th`` in ``flight`` (``None``: executable).

    ``height_above_ground`` (N,) enables the ground check (obstacle fields).
    """
    v = flight.vel
    a = flight.accel[:-1]
    u = flight.u[:-1]
    max_err = th.max_error_m if th.max_error_m is not None else veh_limits.acceptance_radius_m
    speed = np.linalg.norm(v, axis=1)
    acc = np.linalg.norm(a, axis=1)
    checks: list[tuple[str, NDArray[np.float64], float, str, bool]] = [
        ("tracking_error", flight.error, max_err, "m", True),
        ("speed", speed, veh_limits.max_speed_mps * th.speed_margin, "m/s", True),
        ("climb_rate", v[:, 2], veh_limits.climb_rate_mps * th.speed_margin, "m/s", True),
        ("descent_rate", -v[:, 2], veh_limits.descent_rate_mps * th.speed_margin, "m/s", True),
        ("acceleration", acc, veh_limits.max_accel_mps2 * th.accel_margin, "m/s^2", True),
    ]
    if flight.clearance is not None:
        checks.append(("clearance", flight.clearance, th.min_clearance_m, "m", False))
    found: list[tuple[int, Violation]] = []
    if height_above_ground is not None:
        i = _first(height_above_ground < -th.ground_tolerance_m)
        if i is not None:
            found.append((i, _violation(flight, "ground", i, float(height_above_ground[i]),
                                        -th.ground_tolerance_m, "m")))
    if th.max_jerk_mps3 is not None and len(a) > 1:
        jerk = np.concatenate([[0.0], np.linalg.norm(np.diff(a, axis=0), axis=1) / flight.reference.dt])
        checks.append(("jerk", jerk, th.max_jerk_mps3, "m/s^3", True))
    for name, values, limit, unit, above in checks:
        i = _first(values > limit) if above else _first(values <= limit)
        if i is not None:
            found.append((i, _violation(flight, name, i, float(values[i]), limit, unit)))
    # actuator saturation: tilt limit horizontally, thrust limits vertically
    tol = 1 - 1e-9
    sat = (np.hypot(u[:, 0], u[:, 1]) >= act.horizontal_mps2 * tol) | (u[:, 2] >= act.up_mps2 * tol) \
        | (u[:, 2] <= -act.down_mps2 * tol)
    steps = max(1, int(math.ceil(th.max_saturation_s / flight.reference.dt - 1e-9)))
    i = _saturated_run_end(sat, steps)
    if i is not None:
        found.append((i, _violation(flight, "saturation", i, steps * flight.reference.dt,
                                    th.max_saturation_s, "s")))
    if not found:
        return None
    return min(found, key=lambda f: f[0])[1]


def _violation(flight: FlightResult, name: str, i: int, value: float, limit: float, unit: str) -> Violation:
    p = flight.pos[i]
    return Violation(limit=name, time_s=float(flight.t[i]), position=(float(p[0]), float(p[1]), float(p[2])),
                     value=value, threshold=float(limit), unit=unit)


def _clone(rng: np.random.Generator) -> np.random.Generator:
    """An independent generator in the same state (same draws, rng untouched)."""
    bg = type(rng.bit_generator)()
    bg.state = rng.bit_generator.state
    return np.random.Generator(bg)


# ----------------------------------------------------------------------------- verify
def verify(scenario: Scenario, path: ArrayLike, *, controllers: tuple[str, ...] = CONTROLLERS,
           dt: float = 0.02, rng: np.random.Generator, thresholds: Thresholds | None = None,
           disturbance: Disturbance | None = None,
           trajectory: TrajectoryParams | None = None) -> VerifyReport:
    """Fly ``path`` (n, 3) on ``scenario`` with each controller and give the verdict.

    Every controller sees the same disturbance draws (one child of ``rng``, cloned per
    controller), so the same ``rng`` state gives the same report.
    """
    if not controllers:
        raise ValueError("need at least one controller")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"unknown controller {c!r}; choose from {', '.join(CONTROLLERS)}")
    th = thresholds or Thresholds()
    if th.max_error_m is None:
        th = replace(th, max_error_m=scenario.vehicle.acceptance_radius_m)
    veh = scenario.vehicle
    act = ActuatorLimits.from_vehicle(veh)
    ref = time_parameterize(path, veh, dt, trajectory)
    from planners.geometry import obstacle_clearance

    planned = float(np.min(obstacle_clearance(scenario, ref.pos, times=ref.t)))
    base = rng.spawn(1)[0]
    results = []
    for name in controllers:
        ctrl = make_controller(name, veh, ref.dt, limits=act)
        flight = simulate(ref, ctrl, vehicle=veh, disturbance=disturbance, rng=_clone(base),
                          scenario=scenario, limits=act)
        agl = None
        if scenario.terrain is None:  # obstacle_clearance leaves the flat ground out
            agl = flight.pos[:, 2] - scenario.terrain_height(flight.pos[:, 0], flight.pos[:, 1])
        viol = check_flight(flight, th, veh, act, agl)
        results.append(ControllerVerdict(controller=name, executable=viol is None, violation=viol,
                                         metrics=flight.metrics, flight=flight))
    return VerifyReport(scenario=scenario.name, reference=ref, results=tuple(results), thresholds=th,
                        planned_min_clearance_m=planned, dt=ref.dt,
                        waypoints=np.array(path, dtype=float))


# ----------------------------------------------------------------------------- formatting
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("rmse_m", "RMSE", "{:.4g}"),
    ("max_error_m", "Max Error", "{:.4g}"),
    ("final_error_m", "Final Error", "{:.4g}"),
    ("mean_jerk_mps3", "Mean Jerk", "{:.4g}"),
    ("max_jerk_mps3", "Max Jerk", "{:.4g}"),
    ("peak_speed_mps", "Peak v", "{:.3g}"),
    ("peak_accel_mps2", "Peak a", "{:.3g}"),
    ("peak_climb_mps", "Peak climb", "{:.3g}"),
    ("min_clearance_m", "Min clear", "{:.3g}"),
)


def format_table(rows: list[tuple[str, dict[str, float]]],
                 columns: tuple[tuple[str, str, str], ...] = TABLE_COLUMNS) -> str:
    """Plain-text table: one row per (label, metrics)."""
    head = ["Controller"] + [c[1] for c in columns]
    body = [[label] + [(fmt.format(m[k]) if k in m and m[k] == m[k] else "-") for k, _, fmt in columns]
            for label, m in rows]
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    lines = ["  ".join(s.ljust(w) if i == 0 else s.rjust(w) for i, (s, w) in enumerate(zip(r, widths, strict=True)))
             for r in [head] + body]
    return "\n".join(lines)


def format_report(report: VerifyReport) -> str:
    """The table and the verdict lines of a report (pure text)."""
    out = [f"scenario {report.scenario}: planned flight time {report.reference.flight_time_s:.1f} s, "
           f"dt {report.dt:g} s, planned min clearance {report.planned_min_clearance_m:.2f} m",
           format_table([(r.controller.upper(), r.metrics) for r in report.results]), ""]
    for r in report.results:
        out.append(f"{r.controller.upper():<5} " + ("executable" if r.executable
                                                     else f"NOT executable: {r.violation.message}"))  # type: ignore[union-attr]
    out.append("verdict: " + (f"executable (best: {report.best})" if report.executable else "not executable"))
    return "\n".join(out)


__all__ = [
    "ControllerVerdict", "TABLE_COLUMNS", "Thresholds", "VerifyReport", "Violation", "check_flight",
    "format_report", "format_table", "verify",
]
