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

**One world clock.** All vehicles run on one simulated time: every simulation step
advances every vehicle by the same :data:`~sitl.emulator.emulator.SIM_STEP_S`, and the
world's clock (``world_s``: moving obstacles, timed zones) is the fleet's, started when
the *first* vehicle arms. Each vehicle judges its own collisions in a
:class:`~sitl.emulator.world.World` of the scenario (the same obstacles and zones), set
to that clock before every step, so a vehicle launched later meets a moving obstacle
where the earlier ones see it, not where it was when they armed.

The vehicles are plain :class:`~sitl.emulator.emulator.Emulator` objects that never run
a loop of their own: the fleet (a :class:`~sitl.emulator.emulator.SimLoop`) opens their
endpoints with :meth:`~sitl.emulator.emulator.Emulator.endpoint_options` and
``attach``, steps them with ``step_sim`` and services their links with ``service``.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planners.fleet import MIN_SEPARATION_M
from planners.scenario import Scenario
from sitl.emulator.config import EmulatorConfig
from sitl.emulator.emulator import SIM_STEP_S, Emulator, EmulatorStatus, LoopThread, SimLoop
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


@dataclass(frozen=True)
class FleetStatus:
    vehicles: tuple[EmulatorStatus, ...]
    sysids: tuple[int, ...]
    separation_m: float
    separation_losses: int
    least_separation_m: float  # least distance seen with a vehicle in the air
    addresses: tuple[str, ...]
    world_s: float = 0.0  # the fleet's world clock: simulated seconds since the first vehicle armed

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


class FleetEmulator(SimLoop):
    """N vehicles on one loop and one clock (module docstring); ``start``/``stop``/
    ``status``/``check`` are :class:`~sitl.emulator.emulator.SimLoop`'s, as the
    :class:`~sitl.emulator.emulator.Emulator`'s, so :func:`sitl.emulator.serve.serve`
    runs either."""

    loop_name = "fleet-emulator"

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
            Emulator(c, [own_port_url(self.url, i + 1) if port_per_vehicle else str(self.url)], rng=r,
                     scenario=scenario)
            for i, (c, r) in enumerate(zip(configs, self._rngs, strict=True))]
        self.hub = _Hub(self.url)
        self.separation_losses = 0
        self.least_separation_m = math.inf
        self.fell_behind = 0  # ticks whose simulation was cut short (see TICK_BUDGET_S)
        self._pairs = np.triu_indices(len(configs), 1)
        self._closing = np.zeros(len(self._pairs[0]), dtype=bool)
        self._sim_debt = 0.0
        self.world_s = 0.0  # the one world clock (module docstring)
        self.world_started = False
        #: ground stations the shared endpoint answers: a vehicle's own limit, plus one per
        #: vehicle (a ground station may talk to each vehicle over a connection of its own)
        self.max_peers = max(c.max_peers for c in configs) + len(configs)
        self.speedup = max(c.speedup for c in configs)
        self._tick_hz = max(c.tick_hz for c in configs)

    @property
    def tick_hz(self) -> float:
        return self._tick_hz

    @property
    def sysids(self) -> tuple[int, ...]:
        return tuple(v.config.sysid for v in self.vehicles)

    def vehicle(self, sysid: int) -> Emulator:
        for v in self.vehicles:
            if v.config.sysid == sysid:
                return v
        raise KeyError(sysid)

    # -- lifecycle (SimLoop) -----------------------------------------------------------
    async def _open(self) -> None:
        await self.hub.open()
        for i, (v, rng) in enumerate(zip(self.vehicles, self._rngs, strict=True)):
            r_shared, r_own = rng.spawn(2)
            ep = _MemberEndpoint(self.hub, **v.endpoint_options(link_id=0, rng=r_shared, max_peers=self.max_peers))
            await ep.open()
            v.attach(ep)
            if self.port_per_vehicle:
                own = UdpEndpoint(EndpointUrl.parse(own_port_url(self.url, i + 1)),
                                  **v.endpoint_options(link_id=1, rng=r_own))
                await own.open()
                v.attach(own)

    def _close(self) -> None:
        for v in self.vehicles:
            v.close_endpoints()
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
                           addresses=tuple(addrs), world_s=self.world_s)

    # -- the loop --------------------------------------------------------------------
    def _tick(self, now: float, wall_dt: float, budget_s: float = TICK_BUDGET_S) -> None:
        self._sim_debt += min(wall_dt, 0.5) * self.speedup
        t_end = time.perf_counter() + budget_s
        while self._sim_debt >= SIM_STEP_S:
            self.step(SIM_STEP_S)
            self._sim_debt -= SIM_STEP_S
            if time.perf_counter() > t_end:  # the CPU cannot keep the speed-up: fall behind
                self._sim_debt = 0.0
                self.fell_behind += 1
                break
        for v in self.vehicles:
            v.service(now)

    def step(self, dt: float = SIM_STEP_S) -> None:
        """One step of the fleet on its one clock: every vehicle (and its world, at the
        fleet's world time) by ``dt``, then the separation count. No link servicing."""
        if not self.world_started and any(v.vehicle.armed for v in self.vehicles):
            self.world_started = True
        world_s = self.world_s if self.world_started else None
        for v in self.vehicles:
            v.step_sim(dt, world_s=world_s)
        if self.world_started:
            self.world_s += dt
        self._measure()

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
            self._closing[:] = False
            return
        d = np.sqrt(((pos[iu] - pos[ju]) ** 2).sum(axis=1))
        self.least_separation_m = min(self.least_separation_m, float(d[pair].min()))
        close = pair & (d < self.separation_m)
        self.separation_losses += int((close & ~self._closing).sum())
        self._closing = close


@dataclass(frozen=True, eq=False)
class OfflineFlight:
    """A fleet flown by :func:`fly_offline`: the final status, which vehicles completed
    their mission (landed and disarmed after MISSION_STATE_COMPLETE), the simulated time,
    and each vehicle's flight (sysid -> (k, 4) rows of seconds since its start and its
    local position, every ``track_dt_s`` from its start until it disarmed)."""

    status: FleetStatus
    completed: tuple[int, ...]
    sim_s: float
    tracks: dict[int, np.ndarray] = field(default_factory=dict)


def fly_offline(fe: FleetEmulator, missions: Mapping[int, Sequence[Any]], launches: Mapping[int, float], *,
                max_s: float, track_dt_s: float = 0.2) -> OfflineFlight:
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
    started: dict[int, float] = {}
    done: set[int] = set()
    rows: dict[int, list[tuple[float, float, float, float]]] = {v.config.sysid: [] for v in fe.vehicles}
    every = max(1, int(round(track_dt_s / SIM_STEP_S)))
    t, k = 0.0, 0
    while t < max_s and len(done) < len(fe.vehicles):
        for v in fe.vehicles:
            sid = v.config.sysid
            if sid not in started and t >= launches.get(sid, 0.0) - 1e-9 and v.missions.items():
                v.vehicle.arm()
                v.vehicle.start_mission(0)
                started[sid] = t
        fe.step(SIM_STEP_S)
        for v in fe.vehicles:
            v.vehicle.events.clear()
        t += SIM_STEP_S
        k += 1
        for v in fe.vehicles:
            sid = v.config.sysid
            if sid in started and sid not in done:
                if k % every == 0 or not v.vehicle.armed:
                    p = v.vehicle.pos
                    rows[sid].append((t - started[sid], float(p[0]), float(p[1]), float(p[2])))
                if not v.vehicle.armed:
                    done.add(sid)
    complete = tuple(sorted(sid for sid in done if fe.vehicle(sid).missions.current
                            >= len(fe.vehicle(sid).missions.items()) - 1))
    tracks = {sid: np.array(r, dtype=float).reshape(-1, 4) for sid, r in rows.items()}
    return OfflineFlight(status=fe.status(), completed=complete, sim_s=t, tracks=tracks)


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


class FleetEmulatorThread(LoopThread):
    """A :class:`FleetEmulator` on its own event loop in a daemon thread (tests, benchmarks):
    :class:`~sitl.emulator.emulator.LoopThread`."""

    start_timeout_s = 10.0

    def __init__(self, fleet: FleetEmulator) -> None:
        self.fleet = fleet
        super().__init__(fleet, name="uavplan-fleet")

    def status(self) -> FleetStatus:
        return self.fleet.status()


__all__ = ["FleetEmulator", "FleetEmulatorThread", "FleetStatus", "OfflineFlight", "fly_offline", "fleet_configs", "fleet_emulator", "own_port_url"]
