"""Fleet planning: several vehicles on one scenario, deconflicted in space and time.

``plan_fleet(scenario, vehicles, params, rng=..., timing=...) -> FleetPlan``. Every
vehicle is first planned alone with a registered planner (its own start and goal on the
shared scenario; the straight line when nothing is in its way); then, in priority order, each later vehicle treats the earlier ones'
*time-parameterised* tracks as moving obstacles and picks the cheapest manoeuvre of its
own that keeps every pair at least ``min_separation_m + margin_m`` apart at every
sample, allowing each track to run up to ``timing_tolerance_s`` early or late.

The manoeuvres are an **altitude layer** (the solo path raised by ``k *
layer_spacing_m``: a vertical climb over the start, the path, a vertical descent onto
the goal) and a **launch delay** (``k * delay_step_s``). ``strategy`` orders them:

``layers`` (default)
    The lowest layer at the vehicle's own launch time whose track is apart *in space*
    from every earlier track (``apart_in_space``: at any time, not only at the same
    time); then the lowest conflict-free layer in time; delays only when no layer is
    free. Vehicles in different layers are apart *wherever they cross*, so a
    vehicle that runs late or early (gusts, a slow climb, a ground station that starts
    it a second late) still keeps its separation; a delay only separates them in time,
    which is exactly the quantity a real flight gets wrong. This is "prioritised planning"
    (Erdmann and Lozano-Perez 1987; Silver 2005, cooperative A*) restricted to a
    discrete set of manoeuvres, and the altitude-layer rule of thumb of UTM concepts
    (direction- or vehicle-dependent flight levels).
``delay``
    The solo path at the smallest conflict-free launch delay (path-velocity
    decomposition, Kant and Zucker 1986): no extra length, but separation relies on timing.
``earliest``
    Of all (layer, delay) pairs, the one that arrives first.

The track of a path (``timing``) is handed in by the caller: :mod:`planners` imports
nothing of ``sitl``, and the caller passes the verification issue's time
parameterisation of the path *as it is flown* (takeoff, items, landing), so that what is
deconflicted here is what verification simulates. A vehicle is on the ground at its
start until it launches and at its goal after it lands; both count.

Defaults (ours; the paper has a single vehicle):

min_separation_m
    :data:`MIN_SEPARATION_M` = 5 m between any two vehicles at any time: twice the 2 m
    waypoint acceptance radius (a vehicle may be anywhere inside it) plus 1 m for the
    airframes themselves (two 0.5 m quadrotors).
margin_m
    3 m added when planning: the verification issue accepts up to 2 m tracking error
    (its ``max_error_m``), plus up to 1 m between time samples.
timing_tolerance_s
    2 s either way: a launch command through a lossy link and the difference between a
    flight and the reference (the emulator's line following, started at the reference's
    departure, passed map1 crossings' waypoints 0.6 s early to 1.6 s late: ``bench fleet``'s offset).
layer_spacing_m
    10 m: above ``min_separation_m + margin_m`` (8 m) with 2 m to spare for climb overshoot.
delay_step_s, max_delay_s
    2 s steps up to 10 minutes (a full battery lasts 20).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from planners.result import PlanResult
from planners.scenario import Scenario, VehicleLimits

FloatArray = NDArray[np.float64]
Strategy = Literal["layers", "delay", "earliest"]
STRATEGIES: tuple[str, ...] = ("layers", "delay", "earliest")

#: Minimum separation between two vehicles (m), see the module docstring.
MIN_SEPARATION_M = 5.0

#: ``timing(path (n, 3), limits, dt) -> (N, 3)`` positions every ``dt`` from launch,
#: at rest at both ends (the path as flown).
Timing = Callable[[FloatArray, VehicleLimits, float], FloatArray]


@dataclass(frozen=True, kw_only=True)
class FleetVehicle:
    """One vehicle of a fleet: where it starts and goes, when it may launch, its limits."""

    name: str
    sysid: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    launch_s: float = 0.0
    limits: VehicleLimits | None = None  # None: the scenario's

    def __post_init__(self) -> None:
        if not 1 <= self.sysid <= 255:
            raise ValueError(f"vehicle {self.name!r}: sysid must be 1..255, got {self.sysid}")
        if not (math.isfinite(self.launch_s) and self.launch_s >= 0):
            raise ValueError(f"vehicle {self.name!r}: launch_s must be >= 0, got {self.launch_s}")
        for what in ("start", "goal"):
            p = getattr(self, what)
            if len(p) != 3 or not all(math.isfinite(c) for c in p):
                raise ValueError(f"vehicle {self.name!r}: {what} must be three finite numbers")


@dataclass(frozen=True, kw_only=True)
class FleetParams:
    """How a fleet is deconflicted (defaults and their reasons: module docstring).

    planner, planner_params
        The solo planner (None: ``ahapso`` on terrain, ``fpapf`` on obstacle fields) and
        its parameters (None: :data:`FLEET_BUDGET`, a smaller budget than a single plan's,
        so that 10 vehicles plan in seconds).
    fallback_planners
        Tried in turn, with their default parameters, for a vehicle the solo planner
        finds no exact path for (None: ``ahapso`` at its full budget on terrain,
        ``rrtstar-clearance`` on obstacle fields, where a potential field can oscillate
        in a narrow passage).
    dt
        Sample step of the tracks (s); 0.2 s is 1 m at cruise speed.
    order
        ``given``: file order is priority order; ``longest``: longest solo path first.
    apart_in_space
        ``layers`` (and ``earliest``) at the vehicle's own launch time: a layer is taken
        only if its track keeps the planned separation from every committed track *at
        any time*, so the two are apart wherever they cross however early or late either
        runs; only when no layer is free that way are the same-time candidates (layers
        and delays, within ``timing_tolerance_s``) tried. True by default: a real
        flight's timing drifts (gusts, a slow climb, a late start) by more than any fixed
        tolerance; on terrain the emulator once flew crossing routes 55 s ahead of the
        reference (map1, ``bench fleet``, before its guidance followed the legs).
    """

    min_separation_m: float = MIN_SEPARATION_M
    margin_m: float = 3.0
    timing_tolerance_s: float = 2.0
    strategy: Strategy = "layers"
    layer_spacing_m: float = 10.0
    max_layers: int = 12
    delay_step_s: float = 2.0
    max_delay_s: float = 600.0
    dt: float = 0.2
    order: Literal["given", "longest"] = "given"
    apart_in_space: bool = True
    planner: str | None = None
    planner_params: Any = None
    fallback_planners: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("min_separation_m", "layer_spacing_m", "delay_step_s", "dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        for name in ("margin_m", "timing_tolerance_s", "max_delay_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v}")
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}")
        if self.order not in ("given", "longest"):
            raise ValueError(f"order must be given or longest, got {self.order!r}")
        if not (isinstance(self.max_layers, int) and self.max_layers >= 1):
            raise ValueError(f"max_layers must be an integer >= 1, got {self.max_layers!r}")

    @property
    def planning_separation_m(self) -> float:
        return self.min_separation_m + self.margin_m


@dataclass(frozen=True, kw_only=True, eq=False)
class FleetMember:
    """One vehicle's deconflicted plan.

    path
        (n, 3) waypoints actually to fly (the solo path, raised to its layer).
    launch_s
        When it takes off: the vehicle's own launch time plus ``delay_s``.
    track
        (N, 3) its timed positions every ``dt`` from launch (the caller's ``timing``).
    """

    vehicle: FleetVehicle
    solo: PlanResult
    path: FloatArray
    layer: int
    layer_m: float
    delay_s: float
    launch_s: float
    track: FloatArray
    dt: float
    status: str  # exact | failed
    reason: str = ""

    @property
    def flight_time_s(self) -> float:
        return (len(self.track) - 1) * self.dt

    @property
    def arrival_s(self) -> float:
        return self.launch_s + self.flight_time_s

    @property
    def length_m(self) -> float:
        return path_length(self.path)

    @property
    def solo_length_m(self) -> float:
        return path_length(self.solo.path)


@dataclass(frozen=True, kw_only=True)
class Conflict:
    """Two vehicles closer than a separation: the first time it happens."""

    a: str
    b: str
    time_s: float
    distance_m: float
    position: tuple[float, float, float]

    def message(self, limit_m: float) -> str:
        x, y, z = self.position
        return (f"vehicles {self.a} and {self.b} come within {self.distance_m:.1f} m "
                f"(minimum {limit_m:g} m) at t={self.time_s:.1f} s near ({x:.1f}, {y:.1f}, {z:.1f}) m")


@dataclass(frozen=True, kw_only=True, eq=False)
class FleetPlan:
    """The fleet's plans and an honest status: ``exact`` when every vehicle has a path
    passing the geometric checks and no pair comes within ``planning_separation_m``."""

    members: tuple[FleetMember, ...]
    params: FleetParams
    status: str
    reason: str = ""
    min_separation_m: float = math.inf
    runtime_s: float = 0.0
    solo_runtime_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "exact"


# ----------------------------------------------------------------------------- geometry
def path_length(path: FloatArray) -> float:
    p = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def vehicle_scenario(scenario: Scenario, v: FleetVehicle) -> Scenario:
    """``scenario`` with ``v``'s start, goal and limits (what its solo planner sees)."""
    s, g = v.start, v.goal
    return dataclasses.replace(scenario, start=(float(s[0]), float(s[1]), float(s[2])),
                               goal=(float(g[0]), float(g[1]), float(g[2])),
                               vehicle=v.limits or scenario.vehicle, name=f"{scenario.name}/{v.name}")


def layered(path: FloatArray, height_m: float) -> FloatArray:
    """``path`` raised by ``height_m``: climb over its start, fly it raised, descend onto its goal."""
    p = np.asarray(path, dtype=float)
    if height_m == 0:
        return p.copy()
    up = p + np.array([0.0, 0.0, height_m])
    return np.concatenate([p[:1], up, p[-1:]], axis=0)


def geometric_reason(scenario: Scenario, path: FloatArray) -> str:
    """``""`` or why ``path`` fails alone: a collision, outside the bounds or the band."""
    from planners.geometry import first_collision

    hit = first_collision(scenario, path)
    if hit is not None:
        return f"leg {int(hit[0])} hits an obstacle"
    if not bool(np.all(scenario.bounds.contains(path))):
        return "leaves the scenario's bounds"
    band = scenario.altitude
    if band is not None and not band.above_ground:
        z = path[:, 2]
        if bool(np.any((z < band.min - 1e-6) | (z > band.max + 1e-6))):
            return f"leaves the altitude band {band.min:g}-{band.max:g} m"
    return ""


# ----------------------------------------------------------------------------- separation
def positions_at(tracks: Sequence[FloatArray], launches: Sequence[float], dt: float,
                 n_steps: int) -> FloatArray:
    """(v, n_steps, 3) positions of every vehicle on the common grid ``k * dt``: at its
    start before launch, along its track, at its goal after it lands."""
    k = np.arange(n_steps)
    out = np.empty((len(tracks), n_steps, 3))
    for i, (tr, launch) in enumerate(zip(tracks, launches, strict=True)):
        idx = np.clip(k - int(round(launch / dt)), 0, len(tr) - 1)
        out[i] = tr[idx]
    return out


def horizon_steps(tracks: Sequence[FloatArray], launches: Sequence[float], dt: float) -> int:
    return max((int(round(launch / dt)) + len(tr) for tr, launch in zip(tracks, launches, strict=True)),
               default=1)


def _tolerant_distance(cand: FloatArray, others: FloatArray, d0: FloatArray, near: NDArray[np.bool_],
                       shift: int) -> FloatArray:
    """``d0`` with, where ``near``, the least distance of ``cand[k]`` to ``others[j, k + s]``
    over ``|s| <= shift`` (the other vehicle up to ``shift`` samples early or late)."""
    if shift == 0 or not near.any():
        return d0
    j, k = np.nonzero(near)
    s = np.arange(-shift, shift + 1)
    idx = np.clip(k[:, None] + s[None, :], 0, others.shape[1] - 1)
    d = np.linalg.norm(others[j[:, None], idx] - cand[k][:, None, :], axis=-1).min(axis=1)
    out = d0.copy()
    out[j, k] = np.minimum(d0[j, k], d)
    return out


def pair_distances(positions: FloatArray, dt: float, tolerance_s: float = 0.0) -> FloatArray:
    """(v, v, K) distance between every pair at every sample (inf on the diagonal),
    with each track allowed ``tolerance_s`` of timing error."""
    n, K, _ = positions.shape
    out = np.full((n, n, K), np.inf)
    shift = int(math.ceil(tolerance_s / dt - 1e-9))
    for i in range(n):
        others = positions[i + 1:]
        if not len(others):
            continue
        d0 = np.linalg.norm(others - positions[i][None], axis=-1)
        d = _tolerant_distance(positions[i], others, d0, d0 < _near_bound(positions, dt, shift), shift)
        out[i, i + 1:] = d
        out[i + 1:, i] = d
    return out


def _near_bound(positions: FloatArray, dt: float, shift: int, base: float = 50.0) -> float:
    """Distances under this may shrink within ``shift`` samples of timing error."""
    if shift == 0:
        return -math.inf
    speed = float(np.linalg.norm(np.diff(positions, axis=1), axis=-1).max(initial=0.0)) / dt
    return base + 2 * speed * shift * dt


def first_conflict(names: Sequence[str], positions: FloatArray, dt: float, limit_m: float,
                   tolerance_s: float = 0.0) -> tuple[float, Conflict | None]:
    """(least pairwise distance, first pair closer than ``limit_m`` or None)."""
    if len(names) < 2:
        return math.inf, None
    d = pair_distances(positions, dt, tolerance_s)
    least = float(d.min())
    bad = d < limit_m
    if not bad.any():
        return least, None
    k = int(np.argmax(bad.any(axis=(0, 1))))
    i, j = (int(c) for c in np.argwhere(bad[:, :, k])[0])
    p = (positions[i, k] + positions[j, k]) / 2
    return least, Conflict(a=names[i], b=names[j], time_s=k * dt, distance_m=float(d[i, j, k]),
                           position=(float(p[0]), float(p[1]), float(p[2])))


# ----------------------------------------------------------------------------- planning
def _candidates(p: FleetParams, flight_s: Callable[[int], float]) -> list[tuple[int, float]]:
    """(layer, delay) pairs in the order the strategy tries them."""
    delays = np.arange(0.0, p.max_delay_s + 1e-9, p.delay_step_s)
    layers = range(p.max_layers)
    if p.strategy == "delay":
        return [(0, float(d)) for d in delays]
    if p.strategy == "layers":
        return [(k, 0.0) for k in layers] + [(k, float(d)) for d in delays[1:] for k in layers]
    pairs = [(k, float(d)) for k in layers for d in delays]
    return sorted(pairs, key=lambda kd: (kd[1] + flight_s(kd[0]), kd[0]))


_DEFAULT_LIMITS = VehicleLimits()


class _Airspace:
    """What a vehicle being planned must keep clear of: the committed tracks on one time
    grid long enough for any of its candidates, and the starts of the vehicles still
    waiting to be planned, until they can have launched and climbed clear (a later
    vehicle cannot step aside before it is planned; if it is delayed, its own planning
    checks its wait on the ground against the committed tracks)."""

    def __init__(self, committed: Sequence[FleetMember], waiting: Sequence[FleetVehicle], p: FleetParams,
                 longest_track: int, latest_launch_s: float) -> None:
        self.p = p
        self.need = p.planning_separation_m
        self.shift = int(math.ceil(p.timing_tolerance_s / p.dt - 1e-9))
        tracks = [m.track for m in committed]
        launches = [m.launch_s for m in committed]
        self.K = max(horizon_steps(tracks, launches, p.dt) if tracks else 1,
                     int(round(latest_launch_s / p.dt)) + longest_track) + self.shift + 1
        self.others = positions_at(tracks, launches, p.dt, self.K) if tracks else np.zeros((0, self.K, 3))
        self.waiting = np.array([w.start for w in waiting], dtype=float).reshape(-1, 3)
        # a waiting vehicle is on its start until it launches and climbs clear of it
        # (separation / climb rate, plus the timing tolerance and the 1.5 s smoothing)
        clear_s = np.array([self.need / (w.limits or _DEFAULT_LIMITS).climb_rate_mps + p.timing_tolerance_s + 3.0
                            for w in waiting])
        self.waiting_until = np.array([round((w.launch_s + c) / p.dt) for w, c in zip(waiting, clear_s, strict=True)],
                                      dtype=np.intp)
        speed = (float(np.linalg.norm(np.diff(self.others, axis=1), axis=-1).max(initial=0.0)) / p.dt
                 if tracks else 0.0)
        self.reach = 2 * max(speed, 15.0) * self.shift * p.dt  # how far a timing error can move a pair
        self._ends: dict[tuple[float, ...], FloatArray] = {}
        self._tracks = tracks
        self._trees: list[Any] | None = None

    def apart_in_space(self, track: FloatArray) -> bool:
        """Whether ``track`` keeps the planned separation from every point of every
        committed track, whenever either passes there (timing-independent)."""
        if not self._tracks:
            return True
        if self._trees is None:
            from scipy.spatial import cKDTree

            self._trees = [cKDTree(np.unique(np.round(t, 1), axis=0)) for t in self._tracks]
        for tree in self._trees:
            d, _ = tree.query(track, k=1, distance_upper_bound=self.need)
            if bool(np.isfinite(d).any()):
                return False
        return True

    def _least_to(self, point: FloatArray) -> FloatArray:
        """(K,) least distance of the committed vehicles to a fixed ``point``, timing
        error included (a window of ``2 shift + 1`` samples)."""
        key = tuple(np.round(point, 6))
        if key not in self._ends:
            d = (np.linalg.norm(self.others - point, axis=-1).min(axis=0) if len(self.others)
                 else np.full(self.K, np.inf))
            if self.shift:
                pad = np.concatenate([np.full(self.shift, d[0]), d, np.full(self.shift, d[-1])])
                win = np.lib.stride_tricks.sliding_window_view(pad, 2 * self.shift + 1)
                d = win.min(axis=1)
            self._ends[key] = d
        return self._ends[key]

    def clear(self, track: FloatArray, launch_s: float) -> bool:
        """Whether ``track`` launched at ``launch_s`` keeps the planned separation."""
        need = self.need
        k0 = int(round(launch_s / self.p.dt))
        k1 = k0 + len(track)
        if k1 > self.K:
            return False
        if len(self.waiting):
            k = np.arange(int(self.waiting_until.max(initial=0)) + 1)
            me = track[np.clip(k - k0, 0, len(track) - 1)]
            d = np.linalg.norm(me[:, None] - self.waiting[None], axis=-1)
            if bool((d < need)[k[:, None] <= self.waiting_until[None]].any()):
                return False
        # on the ground: at its start before launch, at its goal after landing
        if k0 and float(self._least_to(track[0])[:k0].min()) < need:
            return False
        if float(self._least_to(track[-1])[k1 - 1:].min()) < need:
            return False
        if not len(self.others):
            return True
        seg = self.others[:, k0:k1]
        d0 = np.linalg.norm(seg - track[None], axis=-1)
        if float(d0.min()) < need:
            return False
        if not self.shift:
            return True
        near = d0 < need + self.reach
        if not near.any():
            return True
        j, k = np.nonzero(near)
        s = np.arange(-self.shift, self.shift + 1)
        idx = np.clip(k0 + k[:, None] + s[None, :], 0, self.K - 1)
        d = np.linalg.norm(self.others[j[:, None], idx] - track[k][:, None, :], axis=-1)
        return bool(float(d.min()) >= need)


def _check_fleet(scenario: Scenario, vehicles: Sequence[FleetVehicle], p: FleetParams) -> None:
    names = [v.name for v in vehicles]
    if len(set(names)) != len(names):
        raise ValueError("vehicle names must be unique")
    ids = [v.sysid for v in vehicles]
    if len(set(ids)) != len(ids):
        raise ValueError("vehicle sysids must be unique")
    for what in ("start", "goal"):
        pts = np.array([getattr(v, what) for v in vehicles], dtype=float)
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.diag(np.full(len(pts), np.inf))
        if len(pts) > 1 and float(d.min()) < p.planning_separation_m:
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            raise ValueError(f"the {what}s of {names[i]} and {names[j]} are {d[i, j]:.1f} m apart, closer than "
                             f"the separation planned for ({p.planning_separation_m:g} m)")


def plan_fleet(scenario: Scenario, vehicles: Sequence[FleetVehicle], params: FleetParams | None = None, *,
               rng: np.random.Generator, timing: Timing) -> FleetPlan:
    """Plan every vehicle of ``vehicles`` on ``scenario`` and deconflict them (module docstring).

    Each vehicle's solo planner gets its own child of ``rng`` (``rng.spawn``), so the
    same generator repeats the plan. Invalid input (duplicate names or sysids, starts or
    goals closer than the planned separation) raises ``ValueError``; a vehicle that
    cannot be planned or deconflicted is a ``failed`` status naming it.
    """
    from planners.plan import plan

    p = params or FleetParams()
    if not vehicles:
        raise ValueError("a fleet needs at least one vehicle")
    _check_fleet(scenario, vehicles, p)
    t0 = time.perf_counter()
    planner = p.planner or ("ahapso" if scenario.kind == "terrain" else "fpapf")
    budget = p.planner_params if p.planner_params is not None else fleet_budget(planner)
    fallbacks = p.fallback_planners
    if fallbacks is None:
        fallbacks = ("ahapso",) if scenario.kind == "terrain" else ("rrtstar-clearance",)
    rngs = rng.spawn(len(vehicles))
    solos = []
    for v, r in zip(vehicles, rngs, strict=True):
        sc = vehicle_scenario(scenario, v)
        res = _straight(sc)
        if res is None:
            res = plan(sc, planner, params=budget, rng=r)
        for name in fallbacks:
            if res.success:
                break
            res = plan(sc, name, rng=r)
        solos.append(res)
    t_solo = time.perf_counter() - t0
    order = list(range(len(vehicles)))
    if p.order == "longest":
        order.sort(key=lambda i: -path_length(solos[i].path))
    committed: list[FleetMember] = []
    members: dict[int, FleetMember] = {}
    reasons: list[str] = []
    for n, i in enumerate(order):
        waiting = [vehicles[j] for j in order[n + 1:]]
        m = _deconflict(scenario, vehicles[i], solos[i], committed, waiting, p, timing)
        members[i] = m
        if m.status == "exact":
            committed.append(m)
        else:
            reasons.append(f"{vehicles[i].name}: {m.reason}")
    ordered = tuple(members[i] for i in range(len(vehicles)))
    ok = [m for m in ordered if m.status == "exact"]
    least = math.inf
    if len(ok) > 1:
        K = horizon_steps([m.track for m in ok], [m.launch_s for m in ok], p.dt)
        least, _ = first_conflict([m.vehicle.name for m in ok],
                                  positions_at([m.track for m in ok], [m.launch_s for m in ok], p.dt, K), p.dt,
                                  p.planning_separation_m)
    return FleetPlan(members=ordered, params=p, status="failed" if reasons else "exact",
                     reason="; ".join(reasons), min_separation_m=least, runtime_s=time.perf_counter() - t0,
                     solo_runtime_s=t_solo, extra={"planner": planner, "priority": [vehicles[i].name for i in order]})


def _straight(sc: Scenario) -> PlanResult | None:
    """The straight line start -> goal when it passes the geometric checks (nothing to
    plan: it is the shortest path), else None."""
    from planners.cost import cost_dict
    from planners.metrics import path_metrics

    path = np.array([sc.start, sc.goal], dtype=float)
    if geometric_reason(sc, path):
        return None
    return PlanResult(planner="straight", path=path, status="exact", cost=cost_dict(sc, path),
                      metrics=path_metrics(sc, path))


def _deconflict(scenario: Scenario, v: FleetVehicle, solo: PlanResult, committed: list[FleetMember],
                waiting: Sequence[FleetVehicle], p: FleetParams, timing: Timing) -> FleetMember:
    sc = vehicle_scenario(scenario, v)
    limits = v.limits or scenario.vehicle

    def failed(reason: str, track: FloatArray | None = None) -> FleetMember:
        tr = track if track is not None else np.asarray(solo.path[:1], dtype=float)
        return FleetMember(vehicle=v, solo=solo, path=np.asarray(solo.path, dtype=float), layer=0, layer_m=0.0,
                           delay_s=0.0, launch_s=v.launch_s, track=tr, dt=p.dt, status="failed", reason=reason)

    if not solo.success:
        return failed(f"no solo path ({solo.status}: {solo.reason})")
    paths: dict[int, FloatArray | None] = {}
    tracks: dict[int, FloatArray] = {}

    def layer(k: int) -> FloatArray | None:
        if k not in paths:
            path = layered(solo.path, k * p.layer_spacing_m)
            paths[k] = None if geometric_reason(sc, path) else path
            if paths[k] is not None:
                tracks[k] = np.asarray(timing(path, limits, p.dt), dtype=float)
        return paths[k]

    def flight_s(k: int) -> float:
        return (len(tracks[k]) - 1) * p.dt if layer(k) is not None else math.inf

    if layer(0) is None:
        return failed(f"the solo path fails alone: {geometric_reason(sc, np.asarray(solo.path, dtype=float))}")
    # the highest layer adds its climb and descent (a bound: the timing adds less)
    top = (p.max_layers - 1) * p.layer_spacing_m
    longest = len(tracks[0]) + int(math.ceil(top * (1 / limits.climb_rate_mps + 1 / limits.descent_rate_mps)
                                             / p.dt)) + int(math.ceil(10 / p.dt))
    air = _Airspace(committed, waiting, p, longest, v.launch_s + p.max_delay_s)
    if p.apart_in_space and p.strategy != "delay":  # layers apart wherever they cross, first
        for k in range(p.max_layers):
            path = layer(k)
            if (path is not None and len(tracks[k]) <= longest and air.apart_in_space(tracks[k])
                    and air.clear(tracks[k], v.launch_s)):
                return FleetMember(vehicle=v, solo=solo, path=path, layer=k, layer_m=k * p.layer_spacing_m,
                                   delay_s=0.0, launch_s=v.launch_s, track=tracks[k], dt=p.dt, status="exact")
    for k, delay in _candidates(p, flight_s):
        path = layer(k)
        if path is None:
            continue
        launch = v.launch_s + delay
        if len(tracks[k]) <= longest and air.clear(tracks[k], launch):
            return FleetMember(vehicle=v, solo=solo, path=path, layer=k, layer_m=k * p.layer_spacing_m,
                               delay_s=delay, launch_s=launch, track=tracks[k], dt=p.dt, status="exact")
    return failed(f"no conflict-free layer (of {p.max_layers}) or delay (up to {p.max_delay_s:g} s)")


#: The solo budget of a fleet plan, per planner (smaller than a single plan's default,
#: 300 iterations of 50: map1 crossings are found in 60 iterations of 30).
FLEET_BUDGETS: dict[str, dict[str, int]] = {"ahapso": {"pop_size": 30, "max_iter": 60}}


def fleet_budget(planner: str) -> Any:
    """The parameters a fleet's solo plans use with ``planner`` (None: the planner's defaults)."""
    from planners.plan import planner_info

    kw = FLEET_BUDGETS.get(planner)
    cls = planner_info(planner).params_type
    if not kw or cls is None:
        return None
    return cls(**kw)


def crossing_fleet(scenario: Scenario, n: int, *, margin_frac: float = 0.05) -> list[FleetVehicle]:
    """``n`` vehicles whose starts line the west edge and goals the east edge in reverse
    order, so that every path crosses every other (the issue's benchmark fleet).

    Heights: the scenario's start height above the ground, at both ends. An end inside
    an obstacle moves outwards to the edge (then north, then south) in 1 m steps
    until it is 5 m clear.
    """
    from planners.geometry import cylinder_clearance

    if n < 1:
        raise ValueError("n must be >= 1")
    b = scenario.bounds
    w = b.x[1] - b.x[0]
    h = b.y[1] - b.y[0]
    x0, x1 = b.x[0] + margin_frac * w, b.x[1] - margin_frac * w
    ys = np.linspace(b.y[0] + 0.1 * h, b.y[1] - 0.1 * h, n) if n > 1 else np.array([(b.y[0] + b.y[1]) / 2])
    agl = float(scenario.start[2] - scenario.terrain_height(scenario.start[0], scenario.start[1]))
    out = []
    for i in range(n):
        sx, sy, gx, gy = x0, float(ys[i]), x1, float(ys[n - 1 - i])
        ends = []
        for x, y, edge in ((sx, sy, b.x[0]), (gx, gy, b.x[1])):
            # outwards to the edge first (the ends stay in their line), then north / south
            xs = x + np.sign(edge - x) * np.arange(0.0, abs(edge - x), 1.0)
            ys_ = y + np.concatenate([[0.0], np.arange(1.0, 0.2 * h, 1.0), -np.arange(1.0, 0.2 * h, 1.0)])
            cand = np.concatenate([np.stack([xs, np.full(len(xs), y)], axis=1),
                                   np.stack([np.full(len(ys_), x), ys_], axis=1)])
            z = scenario.terrain_height(cand[:, 0], cand[:, 1]) + agl
            pts = np.column_stack([cand, z])
            ok = np.flatnonzero(cylinder_clearance(scenario, pts) > 5.0)
            q = pts[ok[0]] if ok.size else pts[0]
            ends.append((float(q[0]), float(q[1]), float(q[2])))
        out.append(FleetVehicle(name=f"uav{i + 1}", sysid=i + 1, start=ends[0], goal=ends[1]))
    return out


__all__ = [
    "Conflict", "FleetMember", "FleetParams", "FleetPlan", "FleetVehicle", "MIN_SEPARATION_M", "STRATEGIES",
    "Timing", "crossing_fleet", "first_conflict", "fleet_budget", "geometric_reason", "horizon_steps", "layered",
    "pair_distances", "path_length", "plan_fleet", "positions_at", "vehicle_scenario",
]
