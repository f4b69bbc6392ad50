"""Telemetry service: vehicle state as async iterators and as one live snapshot.

``Telemetry.position()``, ``battery()``, ``mission_progress()``, ``flight_mode()``,
``armed()``, ``landed_state()``, ``status_text()`` each yield small frozen dataclasses
(as MAVSDK's telemetry plugin does). ``Telemetry.track()`` keeps a
:class:`VehicleStatus` up to date and calls listeners on every change (the ``fly``
line and loggers hang off it).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.connection import Connection
from missions.mavlink import LANDED_STATES, e7_to_deg, is_crash_text, mode_name


@dataclass(frozen=True, kw_only=True)
class Position:
    """GLOBAL_POSITION_INT in SI units."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    rel_alt_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vn_mps, self.ve_mps)


@dataclass(frozen=True, kw_only=True)
class Battery:
    voltage_v: float
    remaining_pct: float  # NaN when the vehicle does not know


@dataclass(frozen=True, kw_only=True)
class MissionProgress:
    current: int
    total: int
    reached: int = -1  # last MISSION_ITEM_REACHED seq


@dataclass(frozen=True, kw_only=True)
class VehicleStatus:
    """Latest of everything, as one immutable snapshot (``t`` = monotonic time)."""

    t: float = 0.0
    armed: bool = False
    mode: str = ""
    landed: str = "unknown"
    position: Position | None = None
    battery: Battery | None = None
    mission: MissionProgress = MissionProgress(current=0, total=0)
    last_text: str = ""
    link_ok: bool = True
    #: monotonic time of the latest HEARTBEAT (armed and mode are as fresh as this)
    heartbeat_t: float = -1.0
    #: latest ``time_boot_ms`` (GLOBAL_POSITION_INT / SYSTEM_TIME), -1 before the first
    boot_ms: int = -1
    #: times the vehicle's boot clock jumped back (it restarted) since tracking began
    reboots: int = 0
    #: monotonic time of the latest crash report (:func:`is_crash_text`), -1 before any
    crash_t: float = -1.0
    crash_text: str = ""


def to_position(m: Any) -> Position:
    return Position(lat_deg=e7_to_deg(m.lat), lon_deg=e7_to_deg(m.lon), alt_amsl_m=m.alt / 1000.0,
                    rel_alt_m=m.relative_alt / 1000.0, vn_mps=m.vx / 100.0, ve_mps=m.vy / 100.0,
                    vd_mps=m.vz / 100.0)


def to_battery(m: Any) -> Battery | None:
    if m.get_type() == "SYS_STATUS":
        v = m.voltage_battery / 1000.0 if m.voltage_battery != 65535 else math.nan
        pct = float(m.battery_remaining) if m.battery_remaining >= 0 else math.nan
        return Battery(voltage_v=v, remaining_pct=pct)
    if m.get_type() == "BATTERY_STATUS":
        cells = [c for c in m.voltages if c != 65535]
        v = sum(cells) / 1000.0 if cells else math.nan
        pct = float(m.battery_remaining) if m.battery_remaining >= 0 else math.nan
        return Battery(voltage_v=v, remaining_pct=pct)
    return None


class Telemetry:
    """Telemetry microservice of one vehicle."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self.status = VehicleStatus()
        self._listeners: list[Callable[[VehicleStatus], None]] = []
        self._task: asyncio.Task[None] | None = None

    # -- iterators --------------------------------------------------------------------
    async def position(self) -> AsyncIterator[Position]:
        async for m in self.conn.messages(("GLOBAL_POSITION_INT",)):
            yield to_position(m)

    async def battery(self) -> AsyncIterator[Battery]:
        async for m in self.conn.messages(("BATTERY_STATUS", "SYS_STATUS")):
            b = to_battery(m)
            if b is not None:
                yield b

    async def mission_progress(self) -> AsyncIterator[MissionProgress]:
        async for m in self.conn.messages(("MISSION_CURRENT",)):
            yield self._progress(MissionProgress(current=0, total=0), m)

    async def flight_mode(self) -> AsyncIterator[str]:
        async for m in self.conn.messages(("HEARTBEAT",)):
            yield mode_name(m.autopilot, m.custom_mode)

    async def armed(self) -> AsyncIterator[bool]:
        async for m in self.conn.messages(("HEARTBEAT",)):
            yield bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    async def landed_state(self) -> AsyncIterator[str]:
        async for m in self.conn.messages(("EXTENDED_SYS_STATE",)):
            yield LANDED_STATES.get(m.landed_state, "unknown")

    async def status_text(self) -> AsyncIterator[str]:
        async for m in self.conn.messages(("STATUSTEXT",)):
            yield _text(m)

    # -- snapshot ---------------------------------------------------------------------
    def add_listener(self, fn: Callable[[VehicleStatus], None]) -> None:
        """Call ``fn(status)`` on every status update (telemetry hook for loggers, Rerun)."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[VehicleStatus], None]) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    def start(self) -> None:
        """Start keeping :attr:`status` current (idempotent)."""
        if self._task is None:
            v = self.conn.vehicle  # the discovery heartbeat came before we listened
            if v is not None:
                self.status = replace(self.status, armed=v.armed,
                                      mode=mode_name(v.autopilot, v.custom_mode))
            self._task = asyncio.get_running_loop().create_task(self._track())
            self.conn.on_link_change.append(self._on_link)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
            with contextlib.suppress(ValueError):
                self.conn.on_link_change.remove(self._on_link)

    def reset_progress(self) -> None:
        """Forget the last MISSION_ITEM_REACHED (a new flight starts)."""
        self.status = replace(self.status, mission=replace(self.status.mission, reached=-1))

    def _on_link(self, ok: bool) -> None:
        self._publish(replace(self.status, link_ok=ok, t=time.monotonic()))

    def _publish(self, status: VehicleStatus) -> None:
        self.status = status
        for fn in list(self._listeners):
            fn(status)

    def _progress(self, mission: MissionProgress, m: Any) -> MissionProgress:
        """MISSION_CURRENT in the operator's item indices (ArduPilot's home slot removed)."""
        off = self.conn.mission_seq_offset
        total = int(getattr(m, "total", 0))
        return replace(mission, current=max(int(m.seq) - off, 0), total=max(total - off, 0))

    def update(self, m: Any) -> None:
        """Fold one message into :attr:`status` (pure apart from the listeners)."""
        s = self.status
        t = m.get_type()
        if t == "HEARTBEAT":
            s = replace(s, armed=bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                        mode=mode_name(m.autopilot, m.custom_mode), heartbeat_t=time.monotonic())
        elif t == "GLOBAL_POSITION_INT":
            s = replace(_boot_clock(s, m.time_boot_ms), position=to_position(m))
        elif t == "SYSTEM_TIME":
            s = _boot_clock(s, m.time_boot_ms)
        elif t in ("BATTERY_STATUS", "SYS_STATUS"):
            b = to_battery(m)
            if b is None or (t == "SYS_STATUS" and s.battery is not None and math.isnan(b.remaining_pct)):
                return
            s = replace(s, battery=b)
        elif t == "MISSION_CURRENT":
            s = replace(s, mission=self._progress(s.mission, m))
        elif t == "MISSION_ITEM_REACHED":
            s = replace(s, mission=replace(s.mission, reached=m.seq - self.conn.mission_seq_offset))
        elif t == "EXTENDED_SYS_STATE":
            s = replace(s, landed=LANDED_STATES.get(m.landed_state, "unknown"))
        elif t == "STATUSTEXT":
            text = _text(m)
            s = replace(s, last_text=text)
            if is_crash_text(int(m.severity), text):
                s = replace(s, crash_t=time.monotonic(), crash_text=text)
        else:
            return
        self._publish(replace(s, t=time.monotonic(), link_ok=self.conn.link_ok))

    async def _track(self) -> None:
        types = ("HEARTBEAT", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS",
                 "MISSION_CURRENT", "MISSION_ITEM_REACHED", "EXTENDED_SYS_STATE", "STATUSTEXT",
                 "SYSTEM_TIME")
        async for m in self.conn.messages(types):
            self.update(m)


def _boot_clock(s: VehicleStatus, boot_ms: int) -> VehicleStatus:
    """Fold a ``time_boot_ms``: a jump back by more than a second is a restart (the
    32-bit counter wraps only after 49 days)."""
    rebooted = s.boot_ms >= 0 and boot_ms + 1000 < s.boot_ms
    return replace(s, boot_ms=int(boot_ms), reboots=s.reboots + int(rebooted))


def _text(m: Any) -> str:
    text = m.text
    return text.decode("utf-8", "replace") if isinstance(text, bytes) else str(text)
