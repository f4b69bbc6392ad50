"""Several emulated vehicles behind one endpoint, in one simulated world (issue 23).

:class:`FleetEmulator` holds N :class:`~sitl.emulator.emulator.Emulator` vehicles, each
with its own system id, mission store, flight, telemetry, commands, parameters and
failsafes, and runs them on **one** loop and clock:

* one UDP socket (the shared endpoint) carries every vehicle: each vehicle has its own
  codec on it (its own sysid, sequence numbers, signing state) and answers the
  messages addressed to it, as a radio link to a swarm does; every vehicle's
  HEARTBEAT comes from that one port, so MAVProxy lists every vehicle (``vehicle N``)
  and QGroundControl shows them all;
* with ``port_per_vehicle`` each vehicle is also reachable alone on its own port
  (shared port + its index, from 1), for clients that take the first system they hear
  (MAVSDK's ``mavsdk_server`` connects to one system per connection);
* the vehicles advance in lockstep, one simulation step at a time, and after every step
  the fleet measures each pair's distance: a *separation loss* is a pair closer than
  ``separation_m`` (:data:`planners.fleet.MIN_SEPARATION_M`) while at least one of
  them is in the air, counted once per entry, as the world counts collisions.

Every vehicle keeps its own :class:`~sitl.emulator.world.World` of the scenario (the
same obstacles and zones; the world's clock starts when that vehicle first arms).
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planners.fleet import MIN_SEPARATION_M
from planners.scenario import Scenario
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.emulator import SIM_STEP_S, Emulator, EmulatorStatus
from sitl.emulator.endpoint import EndpointError, EndpointUrl, UdpEndpoint

#: Wall-clock seconds of simulation one tick may take: a fleet whose steps cost more than
#: its speed-up allows runs slower (counted in ``fell_behind``) rather than starving its
#: own telemetry (a ground station calls a link lost after 2 s of silence).
TICK_BUDGET_S = 0.1


class _Hub(asyncio.DatagramProtocol):
    """The shared socket: every datagram goes to every vehicle's endpoint on it."""

    def __init__(self, url: EndpointUrl) -> None:
        self.url = url
        self.members: list[_MemberEndpoint] = []
        self.transport: asyncio.DatagramTransport | None = None

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            if self.url.mode == "in":
                await loop.create_datagram_endpoint(lambda: self, local_addr=(self.url.host, self.url.port))
            else:
                await loop.create_datagram_endpoint(lambda: self, remote_addr=(self.url.host, self.url.port))
        except OSError as e:
            raise EndpointError(f"{self.url}: {e.strerror or e}") from None

    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[override]
        for m in self.members:
            m.datagram_received(data, addr)

    def error_received(self, exc: Exception) -> None:
        pass

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None


class _MemberEndpoint(UdpEndpoint):
    """One vehicle's endpoint on the shared socket: its own codec, peers and lossy shim;
    the socket is the hub's (closing the endpoint leaves the hub open)."""

    def __init__(self, hub: _Hub, **kw) -> None:
        super().__init__(hub.url, **kw)
        self.hub = hub

    async def open(self) -> None:
        self.transport = self.hub.transport
        self.hub.members.append(self)

    def close(self) -> None:
        if self in self.hub.members:
            self.hub.members.remove(self)
        self.transport = None


class _Member(Emulator):
    """A vehicle of the fleet: no loop of its own; the fleet steps and services it."""

    def attach(self, endpoint: UdpEndpoint) -> None:
        self.endpoints.append(endpoint)

    def service(self, now: float) -> None:
        """Everything of a tick but the simulation step (link, mission timers, telemetry)."""
        self._tick(now, 0.0)

    def step_sim(self, dt: float) -> None:
        v = self.vehicle
        v.step(dt)
        if self.world is not None:
            self.world.step(dt, v.pos, armed=v.armed, height_m=v.height_m)


@dataclass(frozen=True)
class FleetStatus:
    vehicles: tuple[EmulatorStatus, ...]
    sysids: tuple[int, ...]
    separation_m: float
    separation_losses: int
    least_separation_m: float  # least distance seen with a vehicle in the air
    addresses: tuple[str, ...]

    @property
    def collisions(self) -> int:
        return sum(s.collisions for s in self.vehicles)

    def line(self) -> str:
        armed = sum(s.armed for s in self.vehicles)
        least = f"{self.least_separation_m:.1f} m" if math.isfinite(self.least_separation_m) else "-"
        t = max((s.sim_time_s for s in self.vehicles), default=0.0)
        return (f"{len(self.vehicles)} vehicles, {armed} armed, least separation {least}, "
                f"losses {self.separation_losses}, collisions {self.collisions}, t={t:7.1f}s")


def fleet_configs(base: EmulatorConfig, n: int, *, launch_xy: Sequence[tuple[float, float]] | None = None,
                  spacing_m: float = 10.0) -> list[EmulatorConfig]:
    """``n`` configs from ``base``: sysids ``base.sysid`` upwards; launch points given, or
    ``spacing_m`` apart eastwards of ``base.launch_xy`` (10 m: above the 8 m a fleet plan
    keeps, so vehicles standing side by side are not a separation loss)."""
    if not 1 <= n <= 255 - base.sysid + 1:
        raise ValueError(f"vehicles must be 1..{255 - base.sysid + 1} from sysid {base.sysid}, got {n}")
    if launch_xy is not None and len(launch_xy) != n:
        raise ValueError(f"{len(launch_xy)} launch points for {n} vehicles")
    x0, y0 = base.launch_xy
    pts = launch_xy if launch_xy is not None else [(x0 + spacing_m * i, y0) for i in range(n)]
    return [replace(base, sysid=base.sysid + i, launch_xy=(float(p[0]), float(p[1]))) for i, p in enumerate(pts)]


def own_port_url(url: EndpointUrl, index: int) -> str:
    """Vehicle ``index``'s own endpoint (from 1): the shared one's port plus ``index``."""
    return f"udp{url.mode}:{url.host}:{url.port + index}"


class FleetEmulator:
    """N vehicles on one loop (module docstring); ``start``/``stop``/``status``/``check``
    like :class:`~sitl.emulator.emulator.Emulator`, so :func:`sitl.emulator.serve.serve`
    runs either."""

    def __init__(self, configs: Sequence[EmulatorConfig], endpoint: str = "udpout:127.0.0.1:14550", *,
                 port_per_vehicle: bool = False, rng: np.random.Generator | None = None,
                 scenario: Scenario | None = None, separation_m: float = MIN_SEPARATION_M) -> None:
        if not configs:
            raise ValueError("a fleet needs at least one vehicle")
        ids = [c.sysid for c in configs]
        if len(set(ids)) != len(ids):
            raise ValueError("vehicle sysids must be unique")
        if not (math.isfinite(separation_m) and separation_m > 0):
            raise ValueError("separation_m must be a positive number")
        self.url = EndpointUrl.parse(endpoint)
        if port_per_vehicle and (self.url.port == 0 or self.url.port + len(configs) > 65535):
            raise EndpointError(f"{self.url}: --port-per-vehicle needs a fixed port with {len(configs)} above it")
        self.port_per_vehicle = port_per_vehicle
        self.separation_m = separation_m
        rng = rng if rng is not None else np.random.default_rng(0)
        self._rngs = rng.spawn(len(configs))
        self.vehicles = [
            _Member(c, [own_port_url(self.url, i + 1) if port_per_vehicle else str(self.url)], rng=r,
                    scenario=scenario)
            for i, (c, r) in enumerate(zip(configs, self._rngs, strict=True))]
        self.hub = _Hub(self.url)
        self.separation_losses = 0
        self.least_separation_m = math.inf
        self.fell_behind = 0  # ticks whose simulation was cut short (see TICK_BUDGET_S)
        self._pairs = np.triu_indices(len(configs), 1)
        self._close = np.zeros(len(self._pairs[0]), dtype=bool)
        self._task: asyncio.Task | None = None
        self._sim_debt = 0.0
        #: ground stations the shared endpoint answers: a vehicle's own limit, plus one per
        #: vehicle (a ground station may talk to each vehicle over a connection of its own)
        self.max_peers = max(c.max_peers for c in configs) + len(configs)
        self.speedup = max(c.speedup for c in configs)
        self.tick_hz = max(c.tick_hz for c in configs)

    @property
    def sysids(self) -> tuple[int, ...]:
        return tuple(v.config.sysid for v in self.vehicles)

    def vehicle(self, sysid: int) -> Emulator:
        for v in self.vehicles:
            if v.config.sysid == sysid:
                return v
        raise KeyError(sysid)

    # -- lifecycle -------------------------------------------------------------------
    async def start(self) -> None:
        if self._task is not None:
            return
        try:
            await self.hub.open()
            for i, v in enumerate(self.vehicles):
                cfg = v.config
                r_shared, r_own = v._rng.spawn(2)
                ep = _MemberEndpoint(self.hub, sysid=cfg.sysid, compid=cfg.compid, on_message=v._on_message,
                                     signing_key=cfg.signing_key, link_id=0, drop=cfg.drop, duplicate=cfg.duplicate,
                                     reorder=cfg.reorder, rng=r_shared, max_peers=self.max_peers,
                                     hint=v.telemetry.heartbeat)
                await ep.open()
                v.attach(ep)
                if self.port_per_vehicle:
                    own = UdpEndpoint(EndpointUrl.parse(own_port_url(self.url, i + 1)), sysid=cfg.sysid,
                                      compid=cfg.compid, on_message=v._on_message, signing_key=cfg.signing_key,
                                      link_id=1, drop=cfg.drop, duplicate=cfg.duplicate, reorder=cfg.reorder,
                                      rng=r_own, max_peers=cfg.max_peers, hint=v.telemetry.heartbeat)
                    await own.open()
                    v.attach(own)
        except BaseException:
            self._close_all()
            raise
        self._task = asyncio.get_running_loop().create_task(self._run(), name="fleet-emulator")

    async def stop(self) -> None:
        task, self._task = self._task, None
        try:
            if task is not None:
                task.cancel()
                try:
                    await task
                except (asyncio.CancelledError, Exception):
                    pass
        finally:
            self._close_all()

    async def __aenter__(self) -> FleetEmulator:
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    def check(self) -> None:
        task = self._task
        if task is not None and task.done() and not task.cancelled():
            task.result()

    def _close_all(self) -> None:
        for v in self.vehicles:
            for ep in v.endpoints:
                ep.close()
            v.endpoints.clear()
        self.hub.close()

    @property
    def addresses(self) -> list[tuple[str, int]]:
        """The shared endpoint's local address, then (with port_per_vehicle) each vehicle's own."""
        out = []
        if self.hub.transport is not None:
            out.append(self.hub.transport.get_extra_info("sockname")[:2])
        if self.port_per_vehicle:
            out += [v.endpoints[1].local_address for v in self.vehicles if len(v.endpoints) > 1]
        return out

    def status(self) -> FleetStatus:
        sts = tuple(v.status() for v in self.vehicles)
        addrs = [f"udp{self.url.mode}:{h}:{p}" for h, p in self.addresses]
        return FleetStatus(vehicles=sts, sysids=self.sysids, separation_m=self.separation_m,
                           separation_losses=self.separation_losses, least_separation_m=self.least_separation_m,
                           addresses=tuple(addrs))

    # -- the loop --------------------------------------------------------------------
    async def _run(self) -> None:
        period = 1.0 / self.tick_hz
        last = time.monotonic()
        while True:
            await asyncio.sleep(period)
            now = time.monotonic()
            self._tick(now, now - last)
            last = now

    def _tick(self, now: float, wall_dt: float, budget_s: float = TICK_BUDGET_S) -> None:
        self._sim_debt += min(wall_dt, 0.5) * self.speedup
        t_end = time.perf_counter() + budget_s
        while self._sim_debt >= SIM_STEP_S:
            for v in self.vehicles:
                v.step_sim(SIM_STEP_S)
            self._measure()
            self._sim_debt -= SIM_STEP_S
            if time.perf_counter() > t_end:  # the CPU cannot keep the speed-up: fall behind
                self._sim_debt = 0.0
                self.fell_behind += 1
                break
        for v in self.vehicles:
            v.service(now)

    def _measure(self) -> None:
        """Count entries below the separation (pairs with a vehicle in the air)."""
        n = len(self.vehicles)
        if n < 2:
            return
        iu, ju = self._pairs
        pos = np.array([v.vehicle.pos for v in self.vehicles], dtype=float)
        flying = np.array([v.vehicle.armed and not v.vehicle.on_ground for v in self.vehicles])
        pair = flying[iu] | flying[ju]
        if not pair.any():
            self._close[:] = False
            return
        d = np.sqrt(((pos[iu] - pos[ju]) ** 2).sum(axis=1))
        self.least_separation_m = min(self.least_separation_m, float(d[pair].min()))
        close = pair & (d < self.separation_m)
        self.separation_losses += int((close & ~self._close).sum())
        self._close = close


@dataclass(frozen=True)
class OfflineFlight:
    """A fleet flown by :func:`fly_offline`: the final status, which vehicles completed
    their mission (landed and disarmed after MISSION_STATE_COMPLETE), and the simulated time."""

    status: FleetStatus
    completed: tuple[int, ...]
    sim_s: float


def fly_offline(fe: FleetEmulator, missions: Mapping[int, Sequence[Any]], launches: Mapping[int, float], *,
                max_s: float) -> OfflineFlight:
    """Fly ``missions`` (sysid -> mission items) on ``fe``'s vehicles without a link, each
    armed and started at its launch time (simulated seconds), as fast as the CPU allows:
    the benchmark's way to fly many vehicles for many minutes. The vehicles, their mission
    executors, flight model, worlds and the separation count are the emulator's; only
    the MAVLink transport is left out (the items go straight into each mission store, as
    a completed upload puts them)."""
    from missions.items import MissionType

    for v in fe.vehicles:
        items = tuple(missions.get(v.config.sysid, ()))
        v.missions._replace(int(MissionType.MISSION), items)  # what a completed upload does
    started: set[int] = set()
    done: set[int] = set()
    t = 0.0
    while t < max_s and len(done) < len(fe.vehicles):
        for v in fe.vehicles:
            sid = v.config.sysid
            if sid not in started and t >= launches.get(sid, 0.0) and v.missions.items():
                v.vehicle.arm()
                v.vehicle.start_mission(0)
                started.add(sid)
        for v in fe.vehicles:
            v.step_sim(SIM_STEP_S)
            v.vehicle.events.clear()
        fe._measure()
        t += SIM_STEP_S
        for v in fe.vehicles:
            sid = v.config.sysid
            if sid in started and sid not in done and not v.vehicle.armed:
                done.add(sid)
    complete = tuple(sorted(sid for sid in done if fe.vehicle(sid).missions.current
                            >= len(fe.vehicle(sid).missions.items()) - 1))
    return OfflineFlight(status=fe.status(), completed=complete, sim_s=t)


def fleet_emulator(base: EmulatorConfig, urls: Sequence[str], *, vehicles: int = 1, port_per_vehicle: bool = False,
                   fleet_text: str | None = None, rng: np.random.Generator | None = None,
                   scenario: Scenario | None = None) -> FleetEmulator:
    """The CLI's fleet: ``vehicles`` from ``base.sysid`` up, or one per entry of a fleet
    plan / fleet file (its sysid, on its launch point); one endpoint URL."""
    if len(urls) != 1:
        raise ValueError("a fleet of vehicles shares one endpoint: give one --connect or --listen")
    if fleet_text is not None:
        from missions.fleetfile import launch_points

        pts = launch_points(fleet_text)
        if vehicles not in (1, len(pts)):
            raise ValueError(f"--vehicles {vehicles} but the fleet has {len(pts)}")
        cfgs = [replace(base, sysid=sid, launch_xy=xy) for sid, xy in pts]
    else:
        cfgs = fleet_configs(base, vehicles)
    return FleetEmulator(cfgs, urls[0], port_per_vehicle=port_per_vehicle, rng=rng, scenario=scenario)


class FleetEmulatorThread:
    """A :class:`FleetEmulator` on its own event loop in a daemon thread (tests, benchmarks)."""

    def __init__(self, fleet: FleetEmulator) -> None:
        self.fleet = fleet
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._stop: asyncio.Event | None = None

    def start(self, timeout_s: float = 10.0) -> FleetEmulatorThread:
        self._thread = threading.Thread(target=lambda: asyncio.run(self._serve()), name="uavplan-fleet",
                                        daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TimeoutError("fleet emulator did not start")
        if self._error is not None:
            raise self._error
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        if self._thread is None:
            return
        if self._loop is not None and self._stop is not None and self._loop.is_running():
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout_s)
        self._thread = None

    def __enter__(self) -> FleetEmulatorThread:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def status(self) -> FleetStatus:
        return self.fleet.status()

    @property
    def addresses(self) -> list[tuple[str, int]]:
        return self.fleet.addresses

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        try:
            await self.fleet.start()
        except BaseException as e:
            self._error = e
            self._ready.set()
            return
        self._ready.set()
        try:
            await self._stop.wait()
        finally:
            await self.fleet.stop()


__all__ = ["FleetEmulator", "FleetEmulatorThread", "FleetStatus", "OfflineFlight", "fly_offline", "fleet_configs", "fleet_emulator", "own_port_url"]
