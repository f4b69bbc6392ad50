"""The emulated vehicle on the network: endpoints + mission server + commands + flight.

``Emulator`` is asyncio (``await emu.start()`` / ``await emu.stop()`` or ``async with``);
:class:`EmulatorThread` runs one on its own event loop in a thread for synchronous callers
(TUI, demo, tests). Stopping closes every socket and ends the thread: nothing is left behind.

The lifecycle lives in :class:`SimLoop` and :class:`LoopThread`, which
:class:`sitl.emulator.fleet.FleetEmulator` shares; a fleet drives its vehicles through
the emulator's public steps (:meth:`Emulator.step_sim`, :meth:`Emulator.service`,
:meth:`Emulator.endpoint_options`, :meth:`Emulator.attach`) instead of a loop of their own.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.convert import enu_to_geodetic
from missions.items import MissionItem
from planners.scenario import Scenario
from sitl.emulator.commands import CommandHandler
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.endpoint import EndpointError, EndpointUrl, UdpEndpoint
from sitl.emulator.flight import FlightModel, Vehicle
from sitl.emulator.mission import MissionServer, Outgoing
from sitl.emulator.modes import decode_custom_mode
from sitl.emulator.params import ParamServer
from sitl.emulator.telemetry import TelemetryBuilder, TelemetryScheduler
from sitl.emulator.world import World, WorldParams

#: Fixed simulation step (the controller is designed for one sample time).
SIM_STEP_S = 0.02


@dataclass(frozen=True)
class EmulatorStatus:
    """A snapshot for status lines and tests."""

    armed: bool
    mode: str
    landed_state: int
    mission_seq: int
    mission_count: int
    position_enu: tuple[float, float, float]
    lat: float
    lon: float
    alt_m: float
    speed_mps: float
    battery: float
    sim_time_s: float
    gcs_seen: bool
    received: int
    rejected: int
    addresses: tuple[str, ...]
    collisions: int = 0  # the world's count (sitl.emulator.world): solids touched
    violations: int = 0  # clearance below the world's clearance_m, or inside a radar
    world_s: float = 0.0  # the world's clock: simulated seconds since first armed

    def line(self) -> str:
        e, n, u = self.position_enu
        return (f"{'ARMED' if self.armed else 'disarmed'} {self.mode:<8} "
                f"item {self.mission_seq}/{self.mission_count} "
                f"E{e:+8.1f} N{n:+8.1f} U{u:6.1f} m  {self.speed_mps:4.1f} m/s  "
                f"batt {100 * self.battery:3.0f}%  t={self.sim_time_s:7.1f}s  "
                f"rx {self.received} rej {self.rejected}")


def _last_point(height: Any) -> Any:
    """``height(x, y)`` remembering its last scalar point: one simulation step asks the
    ground under the same position several times (ground, height, on-ground), and a
    terrain of peaks costs about 0.1 ms a point. Same answers, fewer evaluations."""
    last: list[Any] = [None, None]

    def ground(x: Any, y: Any) -> Any:
        if np.ndim(x) or np.ndim(y):
            return height(x, y)
        key = (float(x), float(y))
        if key != last[0]:
            last[0], last[1] = key, height(x, y)
        return last[1]

    return ground


class SimLoop:
    """The lifecycle an :class:`Emulator` and a fleet of them share.

    ``await start()`` opens the endpoints (:meth:`_open`; on failure everything opened is
    closed again by :meth:`_close` and the error raised) and runs :meth:`_tick` every
    ``1 / tick_hz`` wall seconds on the running loop; ``await stop()`` (or ``async with``)
    ends the loop and closes every endpoint; :meth:`check` re-raises what ended the loop.
    """

    _task: asyncio.Task | None = None
    loop_name = "emulator"  # the asyncio task's name

    @property
    def tick_hz(self) -> float:
        raise NotImplementedError

    async def _open(self) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        raise NotImplementedError

    def _tick(self, now: float, wall_dt: float) -> None:
        """One turn of the loop at ``now`` (time.monotonic()), ``wall_dt`` after the last."""
        raise NotImplementedError

    async def start(self) -> None:
        """Open every endpoint (EndpointError if one cannot be opened) and start the loop."""
        if self._task is not None:
            return
        try:
            await self._open()
        except BaseException:
            self._close()
            raise
        self._task = asyncio.get_running_loop().create_task(self._run(), name=self.loop_name)

    async def stop(self) -> None:
        """Stop the loop and close every endpoint (a crash of the loop is :meth:`check`'s
        to report, not stop's)."""
        task, self._task = self._task, None
        try:
            if task is not None:
                task.cancel()
                try:
                    await task
                except (asyncio.CancelledError, Exception):
                    pass
        finally:
            self._close()

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    @property
    def running(self) -> bool:
        return self._task is not None and not self._task.done()

    def check(self) -> None:
        """Re-raise the exception that ended the simulation loop, if one did (a bug)."""
        task = self._task
        if task is not None and task.done() and not task.cancelled():
            task.result()

    async def _run(self) -> None:
        period = 1.0 / self.tick_hz
        last = time.monotonic()
        while True:
            await asyncio.sleep(period)
            now = time.monotonic()
            self._tick(now, now - last)
            last = now


class Emulator(SimLoop):
    """One vehicle speaking MAVLink 2 on one or more UDP endpoints.

    Parameters
    ----------
    config
        Vehicle settings (sysid, autopilot, speedup, lossy link, signing, home, ...).
    endpoints
        URLs such as ``udpout:127.0.0.1:14550`` or ``udpin:127.0.0.1:0`` (port 0: any free
        port; read :attr:`addresses` after ``start``).
    rng
        Generator of the lossy-link shim (one child per endpoint and direction); default
        ``np.random.default_rng(0)``, so that a run without one is still reproducible.
    scenario
        Optional scenario whose terrain is the ground (landing, terrain-relative frames).
        Its home, start and vehicle limits go into the config: see
        :func:`sitl.emulator.config.config_for_scenario`.
    model
        Flight model (default: the kinematic point mass in :mod:`sitl.emulator.flight`).
    """

    def __init__(self, config: EmulatorConfig | None = None,
                 endpoints: Sequence[str] = ("udpout:127.0.0.1:14550",), *,
                 rng: np.random.Generator | None = None, scenario: Scenario | None = None,
                 model: FlightModel | None = None, world: WorldParams | None = None) -> None:
        self.config = config or EmulatorConfig()
        if not endpoints:
            raise EndpointError("at least one endpoint is needed")
        self.urls = [EndpointUrl.parse(u) for u in endpoints]
        self._rng = rng if rng is not None else np.random.default_rng(0)
        cfg = self.config
        self.missions = MissionServer(item_timeout_s=cfg.item_timeout_s,
                                      item_retries=cfg.item_retries, max_items=cfg.max_items,
                                      reject_item=cfg.reject_item, on_statustext=self._queue_text,
                                      home_item=self._home_item if cfg.autopilot == "ardupilot" else None)
        terrain = (_last_point(scenario.terrain_height) if scenario is not None and scenario.terrain
                   else None)
        self.vehicle = Vehicle(cfg, self.missions, model=model, terrain_height=terrain)
        #: the scenario's truth: moving obstacles, timed zones, collisions (issue 21)
        self.world = World(scenario, self.vehicle.datum, world) if scenario is not None else None
        self.scheduler = TelemetryScheduler()
        self.telemetry = TelemetryBuilder(cfg, self.vehicle)
        self.commands = CommandHandler(sysid=cfg.sysid, compid=cfg.compid,
                                       autopilot=cfg.autopilot, vehicle=self.vehicle,
                                       telemetry=self.telemetry, scheduler=self.scheduler)
        self.params = ParamServer(self.vehicle, sysid=cfg.sysid, compid=cfg.compid,
                                  autopilot=cfg.autopilot)
        self.endpoints: list[UdpEndpoint] = []
        self._texts: list[tuple[int, str]] = []
        self._last_gcs: float | None = None
        self._failsafe_sent = False
        self._sim_debt = 0.0

    # -- lifecycle (SimLoop) -----------------------------------------------------------
    @property
    def tick_hz(self) -> float:
        return self.config.tick_hz

    async def _open(self) -> None:
        """Open every endpoint (EndpointError if one cannot be opened)."""
        for i, (url, rng) in enumerate(zip(self.urls, self._rng.spawn(len(self.urls)), strict=True)):
            ep = UdpEndpoint(url, **self.endpoint_options(link_id=i, rng=rng))
            await ep.open()
            self.attach(ep)

    def _close(self) -> None:
        self.close_endpoints()

    # -- what a loop that holds several vehicles needs (sitl.emulator.fleet) -------------
    def endpoint_options(self, *, link_id: int, rng: np.random.Generator,
                         max_peers: int | None = None) -> dict[str, Any]:
        """Keyword arguments of an endpoint that carries this vehicle: its ids, signing,
        lossy shim (drawing from ``rng``), message handler and heartbeat hint."""
        cfg = self.config
        return dict(sysid=cfg.sysid, compid=cfg.compid, on_message=self.handle_message,
                    signing_key=cfg.signing_key, link_id=link_id, drop=cfg.drop, duplicate=cfg.duplicate,
                    reorder=cfg.reorder, rng=rng, max_peers=cfg.max_peers if max_peers is None else max_peers,
                    hint=self.telemetry.heartbeat)

    def attach(self, endpoint: UdpEndpoint) -> None:
        """Carry this vehicle's traffic on an open ``endpoint`` too (closed by ``stop``)."""
        self.endpoints.append(endpoint)

    def close_endpoints(self) -> None:
        """Close and forget every endpoint (what ``stop`` does after the loop)."""
        for ep in self.endpoints:
            ep.close()
        self.endpoints.clear()

    @property
    def addresses(self) -> list[tuple[str, int]]:
        """Local (host, port) of each endpoint, in the order given."""
        return [ep.local_address for ep in self.endpoints]

    def status(self) -> EmulatorStatus:
        v = self.vehicle
        lat, lon, alt = v.geodetic()
        return EmulatorStatus(
            armed=v.armed, mode=v.mode.value, landed_state=v.landed_state,
            mission_seq=self.missions.current, mission_count=len(self.missions.items()),
            position_enu=(float(v.pos[0]), float(v.pos[1]), float(v.pos[2])), lat=lat, lon=lon, alt_m=alt,
            speed_mps=float(np.hypot(v.vel[0], v.vel[1])), battery=v.battery,
            sim_time_s=v.t, gcs_seen=self._last_gcs is not None,
            received=sum(ep.received for ep in self.endpoints),
            rejected=sum(ep.rejected for ep in self.endpoints),
            addresses=tuple(f"udp{ep.url.mode}:{h}:{p}" for ep, (h, p)
                            in zip(self.endpoints, self.addresses, strict=True)),
            collisions=self.world.collisions if self.world else 0,
            violations=self.world.violations if self.world else 0,
            world_s=self.world.t if self.world else 0.0)

    # -- the loop --------------------------------------------------------------------
    def _tick(self, now: float, wall_dt: float) -> None:
        """One turn of the loop: the simulation steps ``wall_dt`` of wall time asks for,
        then :meth:`service`."""
        # fixed steps; a stalled loop (suspended process) does not replay the lost time
        self._sim_debt += min(wall_dt, 0.5) * self.config.speedup
        while self._sim_debt >= SIM_STEP_S:
            self.step_sim(SIM_STEP_S)
            self._sim_debt -= SIM_STEP_S
        self.service(now)

    def step_sim(self, dt: float, *, world_s: float | None = None) -> None:
        """One simulation step of the vehicle, then of its world. ``world_s``: the clock
        of a world shared with other vehicles (a fleet's), which this vehicle's world
        takes before the step; None: the world keeps its own (from this vehicle's arming)."""
        v, world = self.vehicle, self.world
        v.step(dt)
        if world is not None:
            if world_s is not None:
                world.t, world.started = world_s, True
            world.step(dt, v.pos, armed=v.armed, height_m=v.height_m, terrain_contact=v.terrain_contact)

    def service(self, now: float) -> None:
        """Everything of a tick but the simulation: the link-loss failsafe, mission
        protocol timers, endpoints, events, telemetry and the world's publications."""
        self._check_gcs(now)
        self._dispatch(self.missions.poll(now))
        for ep in self.endpoints:
            ep.poll(now)
        self._send_events()
        for msg_id in self.scheduler.due(now):
            self._broadcast(self.telemetry.build(msg_id))
        if self.world is not None:
            for msg in self.world.due(now):
                self._broadcast(msg)

    def _check_gcs(self, now: float) -> None:
        if self._last_gcs is None:
            return
        if now - self._last_gcs > self.vehicle.config.gcs_timeout_s:  # a parameter
            if not self._failsafe_sent and self.vehicle.armed and not self.vehicle.on_ground:
                self.vehicle.failsafe("ground station link lost")
                self._failsafe_sent = True
        else:
            self._failsafe_sent = False

    def _send_events(self) -> None:
        for ev in self.vehicle.events:
            if ev.kind == "text":
                self._texts.append((ev.severity, ev.text))
            elif ev.kind == "reached":
                self._broadcast(mav.MAVLink_mission_item_reached_message(ev.seq))
            elif ev.kind == "current":
                self._broadcast(self.telemetry.mission_current())
        self.vehicle.events.clear()
        for severity, text in self._texts:
            self._broadcast(self.telemetry.statustext(severity, text))
        self._texts.clear()

    def _queue_text(self, severity: int, text: str) -> None:
        self._texts.append((severity, text))

    def _home_item(self) -> MissionItem:
        """ArduPilot's MISSION item 0: the home position (NAV_WAYPOINT, AMSL, as it reports)."""
        lat, lon, alt = (float(c) for c in enu_to_geodetic(self.vehicle.datum, self.vehicle.launch))
        return MissionItem(seq=0, command=mav.MAV_CMD_NAV_WAYPOINT, frame=mav.MAV_FRAME_GLOBAL,
                           x=round(lat, 7), y=round(lon, 7), z=alt)

    # -- messages in -----------------------------------------------------------------
    def handle_message(self, ep: UdpEndpoint, msg: mav.MAVLink_message) -> None:
        """A message that arrived on endpoint ``ep`` (replies go back on it)."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        now = time.monotonic()
        if kind == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS:
                self._last_gcs = now
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._dispatch(self.commands.handle(msg, src=src, link=ep))
        elif kind.startswith("MISSION_"):
            if (getattr(msg, "target_system", 0) in (0, self.config.sysid)
                    and getattr(msg, "target_component", 0) in (0, self.config.compid)):
                self._dispatch(self.missions.handle(msg, src=src, link=ep, now=now))
        elif kind.startswith("PARAM_"):
            self._dispatch(self.params.handle(msg, link=ep))
        elif kind == "SET_MODE" and msg.target_system == self.config.sysid:
            # deprecated message form of DO_SET_MODE (older ground stations); no ACK exists
            mode = decode_custom_mode(self.config.autopilot, msg.custom_mode)
            if mode is not None and msg.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self.vehicle.set_mode(mode)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            ep.send(mav.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))
        if self._texts:
            self._send_events()

    def _dispatch(self, out: list[Outgoing]) -> None:
        """Replies go back on the endpoint they answer; ``link=None`` goes to every one."""
        for o in out:
            if isinstance(o.link, UdpEndpoint) and o.link in self.endpoints:
                o.link.send(o.msg)
            else:
                self._broadcast(o.msg)

    def _broadcast(self, msg: mav.MAVLink_message) -> None:
        for ep in self.endpoints:
            ep.send(msg)


class LoopThread:
    """A :class:`SimLoop` on its own event loop in a daemon thread.

    ``start()`` returns once every endpoint is open (re-raising EndpointError in the caller);
    ``stop()`` closes the sockets, ends the loop and joins the thread.
    """

    start_timeout_s = 5.0

    def __init__(self, sim: Any, *, name: str) -> None:
        self.sim = sim
        self._name = name
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop: asyncio.Event | None = None

    def start(self, timeout_s: float | None = None) -> Self:
        timeout_s = self.start_timeout_s if timeout_s is None else timeout_s
        if self._thread is not None:
            return self
        self._thread = threading.Thread(target=self._main, name=self._name, daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TimeoutError(f"{self._name} did not start")
        if self._error is not None:
            self._thread.join(timeout_s)
            self._thread = None
            raise self._error
        return self

    def stop(self, timeout_s: float | None = None) -> None:
        timeout_s = self.start_timeout_s if timeout_s is None else timeout_s
        thread, loop = self._thread, self._loop
        if thread is None:
            return
        if loop is not None and self._stop is not None and loop.is_running():
            loop.call_soon_threadsafe(self._stop.set)
        thread.join(timeout_s)
        self._thread = None

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def addresses(self) -> list[tuple[str, int]]:
        return self.sim.addresses

    def status(self) -> Any:
        return self.sim.status()

    def call(self, fn, *args):
        """Run ``fn(*args)`` on the loop and return its result (thread-safe)."""
        assert self._loop is not None

        async def run():
            return fn(*args)

        return asyncio.run_coroutine_threadsafe(run(), self._loop).result(5.0)

    def _main(self) -> None:
        asyncio.run(self._serve())

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        try:
            await self.sim.start()
        except BaseException as e:  # handed to start() in the caller's thread
            self._error = e
            self._ready.set()
            return
        self._ready.set()
        try:
            await self._stop.wait()
        finally:
            await self.sim.stop()


class EmulatorThread(LoopThread):
    """An :class:`Emulator` on its own event loop in a daemon thread (:class:`LoopThread`)."""

    def __init__(self, config: EmulatorConfig | None = None,
                 endpoints: Sequence[str] = ("udpout:127.0.0.1:14550",), *,
                 rng: np.random.Generator | None = None, scenario: Scenario | None = None,
                 model: FlightModel | None = None) -> None:
        self.emulator = Emulator(config, endpoints, rng=rng, scenario=scenario, model=model)
        super().__init__(self.emulator, name="uavplan-emulator")

    def status(self) -> EmulatorStatus:
        return self.emulator.status()
