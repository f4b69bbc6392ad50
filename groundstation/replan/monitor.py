"""The in-flight loop: watch, predict, replan, gate, upload, continue; hold when stuck.

:class:`ReplanMonitor` runs beside :func:`groundstation.pipeline.vehicle.fly` on the same
connected :class:`groundstation.link.Vehicle`. Every message from the vehicle goes into
its :class:`~groundstation.replan.knowledge.Knowledge` (from inside the datagram callback,
so nothing is read before it arrives); every ``check_s`` (and at once when something new
is heard) the remaining route is timed and checked
(:mod:`groundstation.replan.predict`). A conflict with a known zone anywhere on the route,
or with traffic within the horizon, starts a replan
(:func:`groundstation.replan.replanner.replan`, in a child process,
:mod:`groundstation.replan.worker`, so the link's loop and the planner do not share an
interpreter lock) from the vehicle's position a lead time ahead; the new mission is uploaded with
the mission protocol and started from the lead point (MISSION_START from that item,
which is how our emulator and PX4 take a new current item in flight). No route within
the conflict's time: the vehicle is commanded to hold, and replanning retries from
where it holds.

Each replan is a :class:`ReplanRecord` (cause, timings on both clocks, the old and the
new route) in :attr:`ReplanMonitor.records`, and goes to ``on_record`` as it is made.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from groundstation.link.errors import LinkError
from groundstation.replan.knowledge import Knowledge
from groundstation.replan.predict import (
    Conflict,
    ReplanParams,
    conflict_to_act_on,
    first_conflict,
    timed_samples,
)
from groundstation.replan.replanner import Route, planner_budget_s, replan, route_of, static_part
from planners.scenario import Scenario

FloatArray = NDArray[np.float64]
#: How often the remaining route is checked without news (wall seconds): 10 Hz, the
#: rate of the vehicle's position reports.
CHECK_S = 0.1


#: Outcomes of a record whose new route the vehicle accepted ("shortened": a shorter route
#: clear now, :func:`groundstation.replan.replanner.shorten`, not a conflict's replan)
ROUTE_OUTCOMES = ("replanned", "resumed", "shortened")


@dataclass(frozen=True, kw_only=True, eq=False)
class ReplanRecord:
    """One replan: why, how long it took, what it replaced with what."""

    outcome: str  # "replanned" | "hold" | "resumed" | "shortened" | "failed"
    cause: str
    reason: str  # why no route was found ("" when one was)
    how: str  # "detour" | "goal" | ""
    reveal_wall_s: float  # the report that revealed the conflict
    reveal_sim_s: float
    detect_wall_s: float
    accepted_wall_s: float  # the vehicle accepted the new mission and its start (nan: none)
    accepted_sim_s: float
    plan_s: float
    gate_s: float
    upload_s: float
    old_route: FloatArray
    new_route: FloatArray | None
    #: what was known when the replan started (the map's known obstacles)
    known_zones: tuple[Any, ...] = ()  # groundstation.replan.knowledge.KnownZone
    known_tracks: tuple[Any, ...] = ()  # groundstation.replan.knowledge.Track
    conflict_point: tuple[float, float, float] | None = None  # where the old route met it

    @property
    def route_accepted(self) -> bool:
        """Whether the vehicle took ``new_route`` (a replan, a resumption, a shortening)."""
        return self.outcome in ROUTE_OUTCOMES

    @property
    def latency_wall_s(self) -> float:
        return self.accepted_wall_s - self.reveal_wall_s

    @property
    def latency_sim_s(self) -> float:
        return self.accepted_sim_s - self.reveal_sim_s

    def line(self) -> str:
        if self.outcome == "shortened":
            n = 0 if self.new_route is None else len(self.new_route)
            return (f"replan ({self.cause}): {self.how}, {n} waypoints, accepted in "
                    f"{self.accepted_wall_s - self.detect_wall_s:.2f} s (plan {self.plan_s:.2f} s, gate "
                    f"{self.gate_s:.2f} s, upload {self.upload_s:.2f} s)")
        if self.route_accepted:
            return (f"replan ({self.cause}): {self.how} of {0 if self.new_route is None else len(self.new_route)} waypoints, "
                    f"accepted {self.latency_wall_s:.2f} s after the report ({self.latency_sim_s:.1f} s "
                    f"vehicle time; plan {self.plan_s:.2f} s, gate {self.gate_s:.2f} s, upload "
                    f"{self.upload_s:.2f} s)")
        return f"replan ({self.cause}): {self.outcome}: {self.reason}"


class _NoClearLeg(Exception):
    pass


@dataclass(frozen=True)
class _NoOutcome:
    plan_s: float = 0.0
    gate_s: float = 0.0


_NO_OUTCOME = _NoOutcome()


class ReplanMonitor:
    """Replanning for one flight of ``mission`` over ``scenario`` (its static part only)."""

    def __init__(self, vehicle: Any, scenario: Scenario, mission: Any, *, params: ReplanParams | None = None,
                 rng: np.random.Generator, on_record: Callable[[ReplanRecord], None] | None = None,
                 process: bool = True) -> None:
        self.vehicle = vehicle
        #: plan in a child process (groundstation.replan.worker) rather than a thread of
        #: this one; until it is up, or if it fails, in a thread
        self.process = process
        self._worker: Any = None
        self.static = static_part(scenario)
        self.params = params or ReplanParams()
        self.rng = rng
        self.on_record = on_record
        self.knowledge = Knowledge(home=scenario.home, prediction=self.params.prediction)
        self.route: Route = route_of(self.static, mission)
        self.records: list[ReplanRecord] = []
        self.holding = False
        self._news = asyncio.Event()
        self._latency_s = self.params.expected_latency_s
        self._last_replan_sim = -float("inf")
        self._last_shorten_sim = -float("inf")
        self._detoured = False  # the route was changed round traffic (shortening looks for a shorter one)
        self._last_try_wall = -float("inf")
        self._hold_cause: Conflict | None = None
        self._uploading = False
        self._committing = False  # the new route's start is being sent (no brake now)
        self._brakes = 0  # holds ordered because a replan was not accepted in time
        self._arrived: dict[tuple[int, int], float] = {}  # (route, seq) -> vehicle time at a hold point
        #: item counts the vehicle may report for a while after an upload (MISSION_CURRENT
        #: comes at 1 Hz: the old count can follow the new mission's acceptance)
        self._recent: dict[int, float] = {}  # item count -> wall time until it is accepted

    @property
    def total(self) -> int:
        """Items of the mission the vehicle should hold now (for the flight's check); while
        an upload runs, whatever the vehicle reports (the old list or the new one)."""
        said = int(self.vehicle.telemetry.status.mission.total)
        if self._uploading or self._recent.get(said, -1.0) > time.monotonic():
            return said
        return len(self.route.mission.items)

    # -- message intake (the datagram callback) ----------------------------------------
    def _on_message(self, msg: Any) -> None:
        if self.knowledge.update(msg, time.monotonic()) is not None:
            self._news.set()

    # -- the loop ---------------------------------------------------------------------
    async def run(self, stop: asyncio.Event | None = None) -> None:
        """Monitor until cancelled (or ``stop`` is set)."""
        starting = asyncio.ensure_future(self._start_worker()) if self.process else None
        try:
            with self.vehicle.conn.handler(self._on_message):
                while stop is None or not stop.is_set():
                    with contextlib.suppress(asyncio.TimeoutError):
                        await asyncio.wait_for(self._news.wait(), CHECK_S)
                    self._news.clear()
                    await self.step()
        finally:
            if starting is not None:
                starting.cancel()
            worker, self._worker = self._worker, None
            if worker is not None:
                await asyncio.shield(asyncio.to_thread(worker.close))

    async def _start_worker(self) -> None:
        from groundstation.replan.worker import ReplanWorker, ReplanWorkerError

        worker = ReplanWorker()
        try:
            await asyncio.to_thread(worker.start, self.static)
        except ReplanWorkerError:
            return  # replans run in a thread of this process
        except asyncio.CancelledError:
            await asyncio.to_thread(worker.close)
            raise
        self._worker = worker

    async def _plan_off_loop(self, **kw: Any) -> Any:
        """:func:`replan` in the worker process, else in a thread."""
        from groundstation.replan.worker import ReplanWorkerError

        worker = self._worker
        if worker is not None and worker.running:
            try:
                return await asyncio.to_thread(worker.replan, **kw)
            except ReplanWorkerError:
                self._worker = None
        return await asyncio.to_thread(replan, **kw)

    def vehicle_state(self) -> tuple[FloatArray, float] | None:
        """The vehicle's local position extrapolated to now, and its clock now."""
        from missions.convert import geodetic_to_enu

        s = self.vehicle.telemetry.status
        if s.position is None:
            return None
        p = s.position
        pos = np.asarray(geodetic_to_enu(self.static.home, p.lat_deg, p.lon_deg, p.alt_amsl_m),
                         dtype=float).reshape(3)
        now = time.monotonic()
        age = max(now - s.t, 0.0) * self.knowledge.rate
        vel = np.array([p.ve_mps, p.vn_mps, -p.vd_mps])
        return pos + vel * min(age, 1.0), self.knowledge.sim_now(now)

    async def step(self) -> None:
        """One check (and, when due, one replan); public for tests."""
        s = self.vehicle.telemetry.status
        self.knowledge.forget_stale(time.monotonic(), self.params.track_timeout_s)
        if not s.armed or s.landed in ("on_ground", "landing"):
            return
        if not self.holding and (s.mode or "").lower() not in ("mission", "auto"):  # PX4, ArduPilot
            return
        state = self.vehicle_state()
        if state is None:
            return
        pos, now_sim = state
        remaining = self.route.remaining(s.mission.current, pos)
        if self.holding:
            if time.monotonic() - self._last_try_wall < self.params.retry_s:
                return
            await self._replan(pos, now_sim, remaining, self._hold_cause, resume=True)
            return
        holds = self.route.remaining_holds(s.mission.current)
        if 1 in holds:  # waiting at (or flying to) a hold point: what is left of the wait
            at = float(np.linalg.norm(remaining[1] - pos)) < self.static.vehicle.acceptance_radius_m + 0.5
            key = (id(self.route), s.mission.current)
            if at and key not in self._arrived:
                self._arrived[key] = now_sim
            if key in self._arrived:
                holds[1] = max(holds[1] - (now_sim - self._arrived[key]), 0.0)
        pts, tau = timed_samples(remaining, self.static.vehicle, spacing_m=self.params.spacing_m,
                                 horizon_s=math.inf, holds=holds)
        c = conflict_to_act_on(pts, tau, now_sim, self.knowledge, self.params)
        if c is None:
            if (self._detoured and self.params.shorten_s > 0 and not holds
                    and now_sim - self._last_shorten_sim >= self.params.shorten_s
                    and now_sim - self._last_replan_sim >= self.params.replan_interval_s):
                self._last_shorten_sim = now_sim
                await self._replan_body(pos, now_sim, remaining, None, resume=False, detect=time.monotonic(),
                                        shortening=True)
            return
        if now_sim - self._last_replan_sim < self.params.replan_interval_s:
            return
        await self._replan(pos, now_sim, remaining, c, resume=False)

    async def _replan(self, pos: FloatArray, now_sim: float, remaining: FloatArray, c: Conflict | None,
                      *, resume: bool) -> None:
        detect = time.monotonic()
        self._last_try_wall = detect
        watch = None
        if c is not None and c.what == "zone" and not resume and not self.holding:
            # a replan still running (or uploading) hold_before_s before a zone stops the
            # vehicle first: a slow or starved ground station must not fly on into it.
            # Not for traffic: a vehicle stopped on a moving obstacle's way is where it
            # is going (the flights showed it), flying on at least keeps moving
            due = detect + max(c.tau_s - self.params.hold_before_s, 0.0) / self.knowledge.rate
            watch = asyncio.ensure_future(self._brake_at(due, c, remaining))
        self._committing = False
        try:
            await self._replan_body(pos, now_sim, remaining, c, resume=resume, detect=detect)
        finally:
            if watch is not None:
                watch.cancel()

    async def _brake_at(self, due: float, c: Conflict, remaining: FloatArray) -> None:
        await asyncio.sleep(max(due - time.monotonic(), 0.0))
        if self._committing or self.holding:
            return
        with contextlib.suppress(LinkError):
            await self.vehicle.action.hold()
        if self._committing:  # the new route's start was sent meanwhile: it wins
            return
        self.holding, self._hold_cause = True, c
        nan = float("nan")
        self._brakes += 1
        self._record("hold", c.describe(), f"no new route accepted {self.params.hold_before_s:g} s before the "
                     "conflict: holding while it is computed", "", c.reveal_wall_s, c.reveal_sim_s, due, nan, nan,
                     _NO_OUTCOME, 0.0, remaining, None, c)

    async def _replan_body(self, pos: FloatArray, now_sim: float, remaining: FloatArray, c: Conflict | None,
                           *, resume: bool, detect: float, shortening: bool = False) -> None:
        lead_s = 0.0 if resume else max(self.params.lead_s, self._latency_s * self.knowledge.rate * 1.5)
        # the planner's budget on the vehicle's clock (what is left before the conflict)
        budget = planner_budget_s(c, self.params, self.knowledge.rate)
        params = self.params if budget == self.params.plan_budget_s else replace(self.params, plan_budget_s=budget)
        out = await self._plan_off_loop(
            static=self.static, knowledge=self.knowledge, now_sim=now_sim, vehicle_pos=pos, remaining=remaining,
            conflict=c, params=params, lead_s=lead_s, lands=self.route.lands, rng=self.rng.spawn(1)[0],
            shortening=shortening)
        if shortening and not out.ok:
            return  # the route flown stays: nothing shorter is clear now
        cause = c.describe() if c is not None else "shorter route" if shortening else "holding"
        reveal_w = c.reveal_wall_s if c is not None else detect
        reveal_s = c.reveal_sim_s if c is not None else now_sim
        nan = float("nan")
        if not out.ok or out.check is None:
            if not self.holding:
                with contextlib.suppress(LinkError):
                    await self.vehicle.action.hold()
                self.holding, self._hold_cause = True, c
                self._record("hold", cause, out.reason, "", reveal_w, reveal_s, detect, nan, nan, out, 0.0,
                             remaining, None, c)
            return
        t0 = time.monotonic()
        items = list(out.check.mission.items)
        self._uploading = True
        self._recent[len(self.route.mission.items)] = time.monotonic() + 5.0
        try:
            # the protocol's ACK first, the read-back once the vehicle flies it (below):
            # the vehicle turns away from the conflict a read-back's round trips sooner
            await self.vehicle.mission.upload(items, verify=False)
            self.route = route_of(self.static, out.check.mission)
            self._recent[len(items)] = time.monotonic() + 5.0
            first = out.first_seq if out.escape else self._first_clear_item(out.first_seq)
            if first is None:
                raise _NoClearLeg("no clear leg from where the vehicle is now to the new route")
            self._committing = True
            await self.vehicle.action.start_mission(first, len(items) - 1)
        except (LinkError, _NoClearLeg) as e:
            if not self.holding:
                with contextlib.suppress(LinkError):
                    await self.vehicle.action.hold()
                self.holding, self._hold_cause = True, c
            self._record("failed", cause, f"upload: {e}", out.how, reveal_w, reveal_s, detect, nan, nan, out,
                         time.monotonic() - t0, remaining, out.path, c)
            return
        finally:
            self._uploading = False
        accepted = time.monotonic()
        # the lead follows the latencies seen (a slow replan lengthens it, fast ones
        # shorten it again)
        self._latency_s = max(self.params.expected_latency_s, 0.5 * self._latency_s + 0.5 * (accepted - detect))
        if not shortening:  # a conflict right after a shortening is acted on at once
            self._last_replan_sim = now_sim
            # a route changed round traffic (not a wait) is what shortening looks at
            self._detoured = c is not None and c.what == "traffic" and not out.how.startswith("wait")
        self.holding, self._hold_cause = False, None
        self._record("shortened" if shortening else "resumed" if resume else "replanned", cause, "", out.how, reveal_w, reveal_s, detect,
                     accepted, self.knowledge.sim_now(accepted), out, accepted - t0, remaining, out.path, c)
        await self._read_back(items, cause, out, remaining, c)

    async def _read_back(self, items: list[Any], cause: str, out: Any, remaining: FloatArray,
                         c: Conflict | None) -> None:
        """The mission read back from the vehicle must be the one sent (an upload the
        vehicle did not take must not pass for one); if not, hold and replan."""
        from groundstation.link.mission import compare_missions

        t0 = time.monotonic()
        try:
            got = await self.vehicle.mission.download()
            diff = compare_missions(items, got)
        except LinkError as e:
            diff = f"the read-back failed: {e}"
        if diff is None:
            return
        with contextlib.suppress(LinkError):
            await self.vehicle.action.hold()
        self.holding, self._hold_cause = True, c
        nan = float("nan")
        self._record("failed", cause, f"read-back: {diff}", out.how, t0, nan, t0, nan, nan, out,
                     time.monotonic() - t0, remaining, out.path, c)

    def _first_clear_item(self, first_seq: int) -> int | None:
        """The first item from ``first_seq`` on that the vehicle, where it is now, reaches
        on a clear straight leg: a replan that took longer than its lead finds the vehicle
        past the lead point, and flying back to it may cross what the route went round."""
        from groundstation.replan.replanner import gate_scenario
        from planners.geometry import first_collision

        state = self.vehicle_state()
        if state is None:
            return first_seq
        pos, now_sim = state
        sc = gate_scenario(self.static, self.knowledge)
        for sq, pt in zip(self.route.seqs, self.route.points, strict=True):
            if sq < first_seq:
                continue
            leg = np.vstack([pos, pt])
            if first_collision(sc, leg) is not None:
                continue
            pts, tau = timed_samples(leg, self.static.vehicle, spacing_m=self.params.spacing_m,
                                     horizon_s=math.inf)
            if first_conflict(pts, tau, now_sim, self.knowledge, self.params, escaping=True) is None:
                return sq  # (a leg that leaves a margin the vehicle is in is clear)
        return None

    def _record(self, outcome: str, cause: str, reason: str, how: str, reveal_w: float, reveal_s: float,
                detect: float, acc_w: float, acc_s: float, out: Any, upload_s: float, old: FloatArray,
                new: FloatArray | None, conflict: Conflict | None = None) -> None:
        rec = ReplanRecord(outcome=outcome, cause=cause, reason=reason, how=how, reveal_wall_s=reveal_w,
                           reveal_sim_s=reveal_s, detect_wall_s=detect, accepted_wall_s=acc_w,
                           accepted_sim_s=acc_s, plan_s=out.plan_s, gate_s=out.gate_s, upload_s=upload_s,
                           old_route=old, new_route=new, known_zones=tuple(self.knowledge.zones.values()),
                           known_tracks=tuple(self.knowledge.tracks.values()),
                           conflict_point=conflict.point if conflict is not None else None)
        self.records.append(rec)
        if self.on_record is not None:
            self.on_record(rec)


def warm_up(scenario: Scenario) -> None:
    """Import and exercise the planner and the gate once before the flight (the first
    flyability check imports python-control: tens of seconds on a cold, busy machine)."""
    from groundstation.pipeline.checks import check_mission
    from missions.convert import path_to_mission
    from missions.mission import Mission
    from planners.plan import planner_info

    sc = static_part(scenario)
    planner_info("fpapf" if sc.kind == "obstacles" else "ahapso")
    a = np.array(sc.start, dtype=float)
    a[2] = max(a[2], 10.0)
    b = a + np.array([10.0, 0.0, 0.0])
    path = np.clip(np.vstack([a, b]), sc.bounds.lo, sc.bounds.hi)
    try:
        m: Mission = path_to_mission(sc, path)
        check_mission(m, scenario=sc, path=path, rng=np.random.default_rng(0), controllers=("elqr",))
    except Exception:  # a warm-up only: the real check reports its own errors
        pass


async def fly_replanning(vehicle: Any, check: Any, *, params: ReplanParams | None = None,
                         rng: np.random.Generator,
                         on_record: Callable[[ReplanRecord], None] | None = None,
                         **fly_options: Any) -> tuple[Any, ReplanMonitor]:
    """:func:`groundstation.pipeline.vehicle.fly` with a :class:`ReplanMonitor` beside it.

    ``check`` is the pipeline's check of the mission (its scenario is required: the
    static part is what the replanner plans on). Returns the flight report and the
    monitor (its records and knowledge). A failure of the monitor ends the flight's
    watch with that error (the vehicle keeps its last mission).
    """
    from groundstation.pipeline import vehicle as ops
    from groundstation.pipeline.errors import PipelineError

    if check.scenario is None:
        raise PipelineError("--replan needs the mission's scenario (a path file, or --scenario)")
    await asyncio.to_thread(warm_up, check.scenario)  # this process's part (the worker warms itself)
    mon = ReplanMonitor(vehicle, check.scenario, check.mission, params=params, rng=rng, on_record=on_record)
    task = asyncio.ensure_future(mon.run())
    flight = asyncio.ensure_future(ops.fly(vehicle, check, mission_total=lambda: mon.total, **fly_options))
    try:
        await asyncio.wait([task, flight], return_when=asyncio.FIRST_COMPLETED)
        if task.done() and not flight.done():
            flight.cancel()
            task.result()  # the monitor's error
        return await flight, mon
    finally:
        for t in (task, flight):
            t.cancel()
        for t in (task, flight):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
