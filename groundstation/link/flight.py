"""Fly a mission: upload, arm, start, follow progress until landed, or stop safely.

:func:`fly` is what ``uavplan fly`` runs. It reports every status change to
``on_status`` (the live line, and the hook loggers such as Rerun attach to). When
``stop`` is set (Ctrl-C) it commands RTL (or hold) and returns saying so; when the
link is lost mid-flight it raises :class:`LinkLostError` naming the vehicle's failsafe.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from groundstation.link.errors import CommandError, LinkError, LinkLostError, MissionError
from groundstation.link.mission import UploadReport
from groundstation.link.telemetry import VehicleStatus
from groundstation.link.vehicle import Vehicle
from missions.items import MissionItem

StatusCallback = Callable[[VehicleStatus], None]


@dataclass(frozen=True, kw_only=True)
class FlightReport:
    """How a flight ended."""

    outcome: str  # "landed" | "crashed" | "stopped" | "timeout"
    message: str
    upload: UploadReport | None  # None: the mission was aboard already (fly(upload=False))
    duration_s: float
    max_item: int
    safe_mode: str = ""


def _where(s: VehicleStatus) -> str:
    """`` at lat,lon, alt m`` of the latest position for a message, or nothing."""
    p = s.position
    return f" at {p.lat_deg:.6f},{p.lon_deg:.6f}, {p.rel_alt_m:.1f} m" if p is not None else ""


def format_status(s: VehicleStatus, total: int) -> str:
    """One line: mission item, position, altitude, speed, battery, mode (pure, for tests)."""
    parts = [f"item {s.mission.current + 1 if total else 0}/{total}"]
    if s.position is not None:
        p = s.position
        parts.append(f"{p.lat_deg:.6f},{p.lon_deg:.6f} alt {p.rel_alt_m:6.1f} m "
                     f"{p.ground_speed_mps:5.1f} m/s")
    else:
        parts.append("no position")
    if s.battery is not None and not math.isnan(s.battery.remaining_pct):
        parts.append(f"battery {s.battery.remaining_pct:3.0f}%")
    elif s.battery is not None and not math.isnan(s.battery.voltage_v):
        parts.append(f"battery {s.battery.voltage_v:.1f} V")
    parts.append(f"{s.mode or '?'} {'armed' if s.armed else 'disarmed'} {s.landed}")
    if not s.link_ok:
        parts.append("LINK LOST")
    return "  ".join(parts)


async def fly(vehicle: Vehicle, items: Sequence[MissionItem], *, verify: bool = True,
              on_status: StatusCallback | None = None, stop: asyncio.Event | None = None,
              safe_mode: str = "rtl", timeout_s: float | None = None,
              vehicle_timeout_s: float | None = None,
              upload_progress: Callable[[str, int, int], None] | None = None,
              upload: bool = True,
              before_arm: Callable[[], Awaitable[None]] | None = None,
              mission_total: Callable[[], int] | None = None) -> FlightReport:
    """Upload ``items``, arm, start the mission and wait until the vehicle has landed.

    A vehicle that reports a crash (:func:`missions.mavlink.is_crash_text`)
    and disarms ends the flight with outcome ``crashed``, never ``landed``.

    Parameters
    ----------
    safe_mode
        ``rtl`` or ``hold``: what ``stop`` leaves the vehicle doing.
    timeout_s
        Give up waiting after this many wall seconds (the vehicle keeps flying; outcome
        ``timeout``).
    vehicle_timeout_s
        Give up once the vehicle's own clock (``time_boot_ms``) has run this many seconds
        since arming (outcome ``timeout``). This judges a flight by the vehicle's progress,
        not ours: an emulator starved of CPU, or run at a speedup, keeps its simulated clock,
        so "the flight takes too long" means the same on a loaded machine as on an idle one.
    upload
        False: ``items`` are aboard already (uploaded by the caller); they are not sent.
    before_arm
        Awaited right before arming: the pipeline's gate runs here, and raises to stop
        the flight before the vehicle is armed.
    mission_total
        The number of items the vehicle should hold now, when it may change in flight
        (in-flight replanning, ``groundstation.replan``); default ``len(items)``.

    Raises
    ------
    LinkLostError
        The vehicle went silent mid-flight (detected within the link timeout).
    MissionError, CommandError
        Upload or a command failed.
    """
    upload_report = (await vehicle.mission.upload(items, verify=verify, progress=upload_progress)
                     if upload else None)
    total = len(items)
    t0 = time.monotonic()
    changed = asyncio.Event()
    max_item = -1
    airborne = seen_total = False
    t_armed = math.inf
    boot_armed = -1  # the vehicle's clock (ms) at the first reading after the arm ACK
    reboots = vehicle.telemetry.status.reboots

    def listen(s: VehicleStatus) -> None:
        # every update counts: a short flight at speedup can begin and end between two
        # passes of the loop below
        nonlocal max_item, airborne
        if s.t >= t_armed:
            max_item = max(max_item, s.mission.current)
            # Evidence of flight: seen in the air, or the mission moved on (at a high
            # speedup the whole flight can fall between two position reports).
            airborne = (airborne or s.landed in ("in_air", "taking_off") or max_item >= 1
                        or s.mission.reached >= 0
                        or (s.position is not None and s.position.rel_alt_m > 1.0))
        changed.set()
        if on_status is not None:
            on_status(s)

    vehicle.telemetry.add_listener(listen)
    lost = asyncio.ensure_future(vehicle.conn.wait_link_lost())
    stopper = asyncio.ensure_future(stop.wait()) if stop is not None else None
    try:
        if stop is not None and stop.is_set():  # Ctrl-C during the upload: do not take off
            return FlightReport(outcome="stopped", upload=upload_report, max_item=-1, duration_s=0.0,
                                safe_mode="not armed",
                                message="stopped by operator before arming: vehicle not armed")
        if before_arm is not None:
            await before_arm()
        vehicle.telemetry.reset_progress()
        await vehicle.action.arm()
        t_armed = time.monotonic()
        await vehicle.action.start_mission(0, max(total - 1, 0))
        while True:
            s = vehicle.telemetry.status
            if mission_total is not None:
                total = mission_total()
            # Heartbeats come at 1 Hz: "disarmed" only means landed when it comes from a
            # heartbeat newer than the arm ACK, after the vehicle was seen airborne (an old
            # heartbeat must not end the flight; a whole short flight may fit between two).
            fresh = s.heartbeat_t > t_armed
            # A vehicle that reboots mid-flight comes back on the ground with no mission
            # (and another ground station may replace it): never wait for a landing then.
            seen_total = seen_total or (s.mission.total == total and total > 0)
            if s.reboots > reboots:
                raise MissionError(
                    f"the vehicle restarted mid-flight (its boot clock went back) at mission "
                    f"item {max_item + 1}/{total}: it is not flying the mission any more; check "
                    "it before flying again")
            if seen_total and s.link_ok and s.mission.total != total:
                raise MissionError(
                    f"the vehicle's mission changed mid-flight: it now holds "
                    f"{s.mission.total} items, {total} were uploaded (it restarted, or another "
                    f"ground station replaced the mission); it is {'armed' if s.armed else 'disarmed'}, "
                    f"{s.landed.replace('_', ' ')}, mode {s.mode or '?'}")
            if fresh and not s.armed and s.crash_t > t_armed:
                return FlightReport(outcome="crashed", upload=upload_report, max_item=max_item,
                                    duration_s=time.monotonic() - t0,
                                    message=f"crashed and disarmed{_where(s)} after {time.monotonic() - t0:.1f} s, "
                                            f"mission item {max_item + 1}/{total} (vehicle: "
                                            f"{s.crash_text!r}); check the vehicle before flying again")
            if (fresh and airborne and not s.armed and s.landed in ("on_ground", "unknown")
                    and not await _restarted(vehicle, reboots)):
                return FlightReport(outcome="landed", upload=upload_report, max_item=max_item,
                                    duration_s=time.monotonic() - t0,
                                    message=f"landed and disarmed after {time.monotonic() - t0:.1f} s")
            if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                return FlightReport(outcome="timeout", upload=upload_report, max_item=max_item,
                                    duration_s=time.monotonic() - t0,
                                    message=f"still flying after {timeout_s:g} s")
            if vehicle_timeout_s is not None and s.boot_ms >= 0 and fresh:
                if boot_armed < 0:
                    boot_armed = s.boot_ms
                elif (s.boot_ms - boot_armed) / 1000.0 > vehicle_timeout_s:
                    return FlightReport(outcome="timeout", upload=upload_report, max_item=max_item,
                                        duration_s=time.monotonic() - t0,
                                        message=f"still flying after {vehicle_timeout_s:g} s "
                                                "of the vehicle's clock")
            changed.clear()
            waiters = [w for w in (lost, stopper) if w is not None]
            tick = asyncio.ensure_future(changed.wait())
            done, _ = await asyncio.wait([tick, *waiters], timeout=1.0,
                                         return_when=asyncio.FIRST_COMPLETED)
            tick.cancel()
            if lost in done:
                s = vehicle.telemetry.status
                raise LinkLostError(
                    f"link to vehicle {vehicle.system_id} lost mid-flight (no message for "
                    f"{vehicle.conn.config.link_timeout_s:g} s){_where(s)}, mission item "
                    f"{s.mission.current + 1}/{total}; the vehicle's own failsafe applies "
                    "(usually RTL)")
            if stopper is not None and stopper in done:
                mode = await _make_safe(vehicle, safe_mode)
                return FlightReport(outcome="stopped", upload=upload_report, max_item=max_item,
                                    duration_s=time.monotonic() - t0, safe_mode=mode,
                                    message=f"stopped by operator: vehicle left in {mode}")
    finally:
        for w in (lost, stopper):
            if w is not None:
                w.cancel()
        vehicle.telemetry.remove_listener(listen)


async def _restarted(vehicle: Vehicle, reboots: int, wait_s: float = 0.6) -> bool:
    """After a disarm on the ground: wait for the next boot-clock reading (positions come
    at several Hz) and say whether the clock went back (a restart, not a landing)."""
    t_end = time.monotonic() + wait_s
    boot0 = vehicle.telemetry.status.boot_ms
    while (vehicle.telemetry.status.boot_ms == boot0 and vehicle.telemetry.status.reboots == reboots
           and time.monotonic() < t_end):
        await asyncio.sleep(0.02)
    return vehicle.telemetry.status.reboots > reboots


async def _make_safe(vehicle: Vehicle, safe_mode: str) -> str:
    """Command RTL (or hold), falling back to the other; say what the vehicle does now."""
    order = ["rtl", "hold"] if safe_mode == "rtl" else ["hold", "rtl"]
    errors = []
    for mode in order:
        try:
            if mode == "rtl":
                await vehicle.action.return_to_launch()
                return "RTL (returning to launch)"
            await vehicle.action.hold()
            return "HOLD (loitering in place)"
        except (CommandError, LinkError) as e:
            errors.append(str(e))
    s = vehicle.telemetry.status
    if s.landed == "on_ground":  # refused because there is nothing to make safe
        return "its current state (on the ground)"
    raise LinkError("could not put the vehicle in a safe mode: " + "; ".join(errors))
