"""Upload, start, fly and command a vehicle, every step through the gate.

Coroutines over one :class:`groundstation.link.Vehicle`: :func:`upload` (the gate at
``upload``, then fence, rally and mission, each verified by read-back), :func:`start`
(the mission read back from the vehicle, the gate at ``start``, then arm and start),
:func:`fly` (both, then follow the flight until landed) and :func:`command` (RTL, land,
hold, resume). A refusal raises :class:`~groundstation.pipeline.errors.Refused`, whose
verdict names the reason; ``force=True`` is the operator's explicit override.

:class:`VehicleSession` is the app's long-lived link (connect to a URL, or start the
built-in emulator for the scenario on screen); :func:`builtin_emulator` is the CLI's
one-shot emulator. Both place the emulated vehicle on the mission's launch point.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.pipeline.checks import GateLimits, MissionCheck, VehicleFacts, Verdict, gate
from groundstation.pipeline.errors import Refused
from planners.scenario import Home, Scenario

Progress = Callable[[str, int, int], None]
#: How long to wait for the vehicle's first position before the gate judges it (s): a
#: PX4 or ArduPilot vehicle streams GLOBAL_POSITION_INT at >= 1 Hz once connected.
POSITION_WAIT_S = 3.0


async def vehicle_facts(vehicle: Any, wait_s: float = POSITION_WAIT_S) -> VehicleFacts:
    """The vehicle's position, landed state, battery (waiting up to ``wait_s`` for them)."""
    t_end = time.monotonic() + wait_s
    while time.monotonic() < t_end:
        s = vehicle.telemetry.status
        if s.position is not None and s.battery is not None and s.landed != "unknown":
            break
        await asyncio.sleep(0.05)
    return VehicleFacts.from_status(vehicle.telemetry.status)


async def mission_aboard(vehicle: Any) -> list[Any]:
    """The MISSION list the vehicle holds now (read back over the mission protocol)."""
    return list(await vehicle.mission.download())


@dataclass(frozen=True, kw_only=True)
class Uploaded:
    verdict: Verdict
    reports: list[Any]


async def upload(vehicle: Any, check: MissionCheck, *, force: bool = False,
                 limits: GateLimits | None = None, verify: bool = True,
                 progress: Progress | None = None) -> Uploaded:
    """Gate at ``upload``, then fence, rally and mission (fence first, as QGC does)."""
    from missions.items import MissionType

    verdict = gate(check, stage="upload", vehicle=await vehicle_facts(vehicle), limits=limits, force=force)
    if not verdict.allowed:
        raise Refused(verdict)
    m = check.mission
    reports = []
    for mtype, items in ((MissionType.FENCE, m.fence), (MissionType.RALLY, m.rally),
                         (MissionType.MISSION, m.items)):
        if items:
            reports.append(await vehicle.mission.upload(list(items), mission_type=mtype, verify=verify,
                                                        progress=progress))
    return Uploaded(verdict=verdict, reports=reports)


async def start_verdict(vehicle: Any, check: MissionCheck, *, force: bool = False,
                        limits: GateLimits | None = None) -> Verdict:
    """The gate at ``start``: the mission read back from the vehicle, its state now."""
    from groundstation.link.errors import LinkError

    try:
        aboard: list[Any] | None = await mission_aboard(vehicle)
    except LinkError:
        aboard = None
    return gate(check, stage="start", vehicle=await vehicle_facts(vehicle), aboard=aboard,
                limits=limits, force=force)


async def start(vehicle: Any, check: MissionCheck, *, force: bool = False,
                limits: GateLimits | None = None) -> Verdict:
    """Gate at ``start``, then arm and start the mission from its first item."""
    verdict = await start_verdict(vehicle, check, force=force, limits=limits)
    if not verdict.allowed:
        raise Refused(verdict)
    vehicle.telemetry.reset_progress()
    if not vehicle.telemetry.status.armed:
        await vehicle.action.arm()
    await vehicle.action.start_mission(0, max(len(check.mission.items) - 1, 0))
    return verdict


async def fly(vehicle: Any, check: MissionCheck, *, force: bool = False, limits: GateLimits | None = None,
              verify: bool = True, upload_mission: bool = True, progress: Progress | None = None,
              on_status: Any = None, stop: asyncio.Event | None = None, safe_mode: str = "rtl",
              timeout_s: float | None = None, on_verdict: Callable[[Verdict], None] | None = None,
              mission_total: Callable[[], int] | None = None,
              vehicle_timeout_s: float | None = None) -> Any:
    """Upload (gated), gate again before arming, fly and follow until landed.

    Returns the link's :class:`groundstation.link.flight.FlightReport`; ``on_verdict``
    sees each verdict (upload, start) as it is given; ``mission_total`` is the item
    count the vehicle should hold when a replanner changes it in flight;
    ``timeout_s`` is wall seconds, ``vehicle_timeout_s`` seconds of the vehicle's own
    clock (see :func:`groundstation.link.flight.fly`).
    """
    from dataclasses import replace

    from groundstation.link.flight import fly as follow

    sent = None
    if upload_mission:
        up = await upload(vehicle, check, force=force, limits=limits, verify=verify, progress=progress)
        if on_verdict is not None:
            on_verdict(up.verdict)
        sent = up.reports[-1] if up.reports else None  # the MISSION list's report

    async def gate_start() -> None:
        v = await start_verdict(vehicle, check, force=force, limits=limits)
        if on_verdict is not None:
            on_verdict(v)
        if not v.allowed:
            raise Refused(v)

    rep = await follow(vehicle, check.mission.items, verify=verify, on_status=on_status, stop=stop,
                       safe_mode=safe_mode, timeout_s=timeout_s, upload=False, before_arm=gate_start,
                       mission_total=mission_total, vehicle_timeout_s=vehicle_timeout_s)
    return replace(rep, upload=sent)


COMMANDS = ("rtl", "land", "hold", "resume", "jump")


async def command(vehicle: Any, what: str, seq: int | None = None) -> str:
    """An in-flight command; returns what the vehicle does now (for a notice).

    ``hold`` pauses the mission where the vehicle is (the hold/loiter mode, as QGC's
    Pause), ``resume`` continues it from the current item (the mission mode), ``jump``
    makes item ``seq`` (the operator's index) current with MAV_CMD_DO_SET_MISSION_CURRENT.
    """
    if what == "jump":
        from pymavlink.dialects.v20 import common as mavlink

        if seq is None or seq < 0:
            raise ValueError("jump needs a mission item index >= 0")
        await vehicle.action.long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, seq + vehicle.conn.mission_seq_offset)
        return f"mission item {seq} is current"
    if what == "rtl":
        await vehicle.action.return_to_launch()
        return "returning to launch"
    if what == "land":
        await vehicle.action.land()
        return "landing"
    if what == "hold":
        await vehicle.action.hold()
        return "holding position"
    if what == "resume":
        await vehicle.action.set_mode("mission")
        return "mission resumed"
    raise ValueError(f"unknown command {what!r}; choose from {', '.join(COMMANDS)}")


# ----------------------------------------------------------------------------- emulator
#: The built-in emulator re-requests a missing mission item after 1 s, not the protocol's
#: 250 ms: it runs in the ground station's own process, so a busy moment of the app (a
#: check, a redraw on a loaded machine) delays the answer without any link being at fault.
BUILTIN_ITEM_TIMEOUT_S = 1.0


def emulator_config(scenario: Scenario | None, mission: Any = None, **overrides: Any) -> Any:
    """The built-in emulator's config: the scenario's world with the vehicle standing on
    the mission's launch point (its home); without a scenario, at the mission's home."""
    from missions.convert import geodetic_to_enu
    from sitl.emulator import EmulatorConfig
    from sitl.emulator.config import config_for_scenario

    overrides.setdefault("item_timeout_s", BUILTIN_ITEM_TIMEOUT_S)

    if scenario is None:
        if mission is not None:
            lat, lon, alt = mission.home
            overrides.setdefault("home", Home(lat=lat, lon=lon, alt=alt))
        return EmulatorConfig(**overrides)
    if mission is not None:
        lat, lon, alt = mission.home
        xy = geodetic_to_enu(scenario.home, lat, lon, alt).reshape(3)
        if np.all(np.isfinite(xy)):
            overrides.setdefault("launch_xy", (float(xy[0]), float(xy[1])))
    return config_for_scenario(scenario, **overrides)


@contextlib.asynccontextmanager
async def builtin_emulator(scenario: Scenario | None, mission: Any, *, speedup: float = 1.0,
                           signing_key: bytes | None = None, seed: int = 0) -> AsyncIterator[str]:
    """An in-process emulator on a free loopback port; yields the URL to reach it."""
    from sitl.emulator import Emulator

    cfg = emulator_config(scenario, mission, speedup=speedup, signing_key=signing_key)
    emu = Emulator(cfg, ["udpin:127.0.0.1:0"], rng=np.random.default_rng(seed), scenario=scenario)
    await emu.start()
    try:
        yield f"udpout:127.0.0.1:{emu.addresses[0][1]}"
    finally:
        await emu.stop()


class VehicleSession:
    """The app's vehicle: one link (to ``url``, or to a built-in emulator for the scenario
    on screen), the last checked and uploaded mission, every action through the gate.

    Coroutines run on the app's asyncio loop (MAVLink I/O is not thread work); link
    errors propagate as :class:`groundstation.link.LinkError`, refusals as
    :class:`Refused`.
    """

    def __init__(self, *, url: str | None = None, speedup: float = 1.0, seed: int = 0,
                 connect_timeout_s: float = 5.0, limits: GateLimits | None = None) -> None:
        self.requested_url = url
        self.speedup = speedup
        self.seed = seed
        self.connect_timeout_s = connect_timeout_s
        self.limits = limits or GateLimits()
        self.url = url or ""
        self.vehicle: Any = None  # groundstation.link.Vehicle
        self.emulator: Any = None  # sitl.emulator.EmulatorThread
        self.emulator_scenario: str | None = None
        self.scenario: Scenario | None = None
        self.uploaded: MissionCheck | None = None  # what the last upload sent
        self._listeners: list[Callable[[Any], None]] = []
        #: the console's state model (groundstation.console_state), fed every message of the link
        self.console: Any = None
        self._console_feed: Any = None

    # -- state ------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.vehicle is not None

    @property
    def status(self) -> Any:
        return self.vehicle.telemetry.status if self.vehicle is not None else None

    @property
    def mission_total(self) -> int:
        return len(self.uploaded.mission.items) if self.uploaded is not None else 0

    @property
    def armed(self) -> bool:
        s = self.status
        return bool(s is not None and s.armed)

    def add_listener(self, fn: Callable[[Any], None]) -> None:
        """``fn(VehicleStatus)`` on every telemetry update (kept across reconnects)."""
        self._listeners.append(fn)

    def local_position(self, scenario: Scenario | None = None) -> np.ndarray | None:
        """The vehicle's position in the scenario's local ENU frame (m), if known."""
        from missions.convert import geodetic_to_enu

        sc = scenario or self.scenario
        s = self.status
        if sc is None or s is None or s.position is None:
            return None
        p = s.position
        return np.asarray(geodetic_to_enu(sc.home, p.lat_deg, p.lon_deg, p.alt_amsl_m), dtype=float).reshape(3)

    # -- lifecycle --------------------------------------------------------------------
    async def connect(self, scenario: Scenario) -> str:
        """Connect (starting or restarting the emulator for ``scenario`` when there is no URL)."""
        from groundstation.link import Vehicle

        if self.connected and (self.requested_url or self.emulator_scenario == scenario.name):
            self.scenario = scenario
            return self.url
        await self.close()
        self.scenario = scenario
        if self.requested_url is None:
            # imports and socket setup off the UI loop: the app keeps drawing meanwhile
            await asyncio.to_thread(self._start_emulator, scenario)
        try:
            self.vehicle = await Vehicle.connect(self.url, timeout_s=self.connect_timeout_s)
        except BaseException:
            self._stop_emulator()
            raise
        for fn in self._listeners:
            self.vehicle.telemetry.add_listener(fn)
        self._start_console(scenario)
        return self.url

    def _start_console(self, scenario: Scenario) -> None:
        from groundstation.console_state import ConsoleState

        conn = self.vehicle.conn
        self.console = ConsoleState(scenario, seq_offset=conn.mission_seq_offset)
        self._console_feed = conn.handler(self.console.feed)
        self._console_feed.__enter__()

    def _start_emulator(self, scenario: Scenario) -> None:
        from sitl.emulator import EmulatorThread

        cfg = emulator_config(scenario, None, speedup=self.speedup)
        emu = EmulatorThread(cfg, ["udpin:127.0.0.1:0"], scenario=scenario,
                             rng=np.random.default_rng(self.seed)).start()
        self.emulator, self.emulator_scenario = emu, scenario.name
        self.url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"

    def _stop_emulator(self) -> None:
        if self.emulator is not None:
            self.emulator.stop()
        self.emulator, self.emulator_scenario = None, None

    async def close(self) -> None:
        v, self.vehicle = self.vehicle, None
        if self._console_feed is not None:
            self._console_feed.__exit__(None, None, None)
            self._console_feed = None
        if self.console is not None:
            self.console.connected = False
        if v is not None:
            await v.close()
        self._stop_emulator()
        self.uploaded = None
        if self.requested_url is None:
            self.url = ""

    # -- actions ----------------------------------------------------------------------
    def _need(self) -> Any:
        if self.vehicle is None:
            from groundstation.link.errors import LinkError

            raise LinkError("not connected (press c to connect)")
        return self.vehicle

    async def upload_verdict(self, check: MissionCheck) -> Verdict:
        """What the gate says to uploading ``check`` now (no upload)."""
        v = self._need()
        return gate(check, stage="upload", vehicle=await vehicle_facts(v), limits=self.limits)

    async def upload(self, check: MissionCheck, *, force: bool = False,
                     progress: Progress | None = None) -> Uploaded:
        up = await upload(self._need(), check, force=force, limits=self.limits, progress=progress)
        self.uploaded = check
        if self.console is not None:
            self.console.set_mission(check.mission)
        return up

    def _to_start(self) -> MissionCheck:
        """The check of what was uploaded from here; without an upload an empty one, which
        the gate answers with "no mission aboard" or "not checked and uploaded from here"."""
        from missions.mission import Mission

        return self.uploaded or MissionCheck(mission=Mission(home=(math.nan, math.nan, math.nan)),
                                             scenario=None)

    async def start_verdict(self) -> Verdict:
        """What the gate says to starting the uploaded mission now (no arming)."""
        return await start_verdict(self._need(), self._to_start(), limits=self.limits)

    async def start(self, *, force: bool = False) -> Verdict:
        return await start(self._need(), self._to_start(), force=force, limits=self.limits)

    async def command(self, what: str, seq: int | None = None) -> str:
        return await command(self._need(), what, seq)
