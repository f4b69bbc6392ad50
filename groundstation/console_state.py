"""The operator's console state: one model folded from the link's MAVLink messages.

Everything the console shows during a flight (the telemetry panel, the alarms, the
mission table's current and reached items, the vehicle on the map and the side view)
comes from :class:`ConsoleState`. It is fed pymavlink messages one at a time
(:meth:`ConsoleState.feed`) and asked for a :class:`ConsoleTelemetry` snapshot at a given
monotonic time (:meth:`ConsoleState.snapshot`); it opens no socket and draws nothing, so
tests feed it messages directly. :class:`groundstation.pipeline.vehicle.VehicleSession`
feeds it from the live link.

Messages folded: HEARTBEAT (mode, armed, system status), GLOBAL_POSITION_INT (position,
AMSL, velocity, vehicle clock), VFR_HUD (ground speed, climb, heading), SYS_STATUS and
BATTERY_STATUS (voltage, remaining), GPS_RAW_INT (fix, satellites, HDOP), MISSION_CURRENT,
MISSION_ITEM_REACHED, STATUSTEXT, EXTENDED_SYS_STATE (landed state), HOME_POSITION.

Derived: height above ground (AGL) from the scenario's terrain or DEM under the vehicle,
distance to the next waypoint and to home, time in air and the flight time (on the
vehicle's clock, ``time_boot_ms``, so an emulator's speed-up is honoured), battery time
left (from the rate the remaining charge falls), the age of the data.

Alarms (:class:`Alarm`, keyed ``link``, ``failsafe``, ``battery``, ``terrain``,
``obstacle``, ``fence``) are raised while their condition holds; :meth:`ConsoleState.dismiss`
silences one until its condition clears and comes back. Thresholds are
:class:`AlarmLimits` (sources in its docstring).

Hand-written rather than taken from a library: pymavlink's ``mavutil`` keeps a similar
"latest of each message" table but polls sockets and knows nothing of a scenario's
terrain or obstacles; MAVSDK's telemetry plugin needs its server.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from missions.mavlink import LANDED_STATES, e7_to_deg, is_crash_text, mode_name
from planners.scenario import Scenario

#: GPS_FIX_TYPE as an operator reads it.
GPS_FIX = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK fixed",
           7: "static", 8: "PPP"}
#: Alarm keys, most urgent first (the order the console lists them in).
ALARM_KEYS = ("link", "failsafe", "fence", "obstacle", "terrain", "battery")


@dataclass(frozen=True, kw_only=True)
class AlarmLimits:
    """Alarm thresholds.

    link_timeout_s
        2 s without any message from the vehicle: the link is lost. Telemetry streams
        at >= 1 Hz (the heartbeat), so two missed heartbeats; with the console's 5 Hz
        refresh the alarm shows within 3 s of the last message (the issue's bound).
    low_battery_pct
        20 %: the gate's landing reserve (``GateLimits.battery_reserve_pct``), above
        PX4's BAT_LOW_THR (15 %) so the operator hears it before the autopilot acts.
    terrain_clearance_m
        5 m above ground in flight, away from launch and landing: a consumer GNSS
        receiver's vertical error (~5 m), so below it the vehicle may be on the ground.
    obstacle_clearance_m
        2.5 m to a cylinder or moving obstacle: a consumer GNSS receiver's horizontal
        accuracy (CEP, the gate's launch tolerance is twice it). Planned paths may pass
        closer than any bigger margin (verification asks only for no contact, 0 m), so
        a larger one would sound on every dense field.
    ends_radius_m
        20 m around home and the landing point, where being near the ground is the plan
        (no terrain alarm there).
    """

    link_timeout_s: float = 2.0
    low_battery_pct: float = 20.0
    terrain_clearance_m: float = 5.0
    obstacle_clearance_m: float = 2.5
    ends_radius_m: float = 20.0

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a positive finite number")


@dataclass(frozen=True, kw_only=True)
class Alarm:
    key: str  # one of ALARM_KEYS
    text: str
    critical: bool = True


@dataclass(frozen=True, kw_only=True)
class ConsoleTelemetry:
    """What the console shows, at one moment (NaN / None where unknown)."""

    connected: bool = False
    link_ok: bool = False
    data_age_s: float = math.inf
    mode: str = ""
    armed: bool = False
    landed: str = "unknown"
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    amsl_m: float = math.nan
    rel_alt_m: float = math.nan
    agl_m: float = math.nan  # above the scenario's ground under the vehicle
    local: tuple[float, float, float] | None = None  # scenario ENU (m)
    ground_speed_mps: float = math.nan
    climb_mps: float = math.nan
    heading_deg: float = math.nan
    battery_v: float = math.nan
    battery_pct: float = math.nan
    battery_left_s: float = math.nan
    gps_fix: str = ""
    satellites: int = -1
    hdop: float = math.nan
    time_in_air_s: float = 0.0
    flight_time_s: float = 0.0  # vehicle clock since arming: the time moving obstacles are drawn at
    current: int = -1  # MISSION_CURRENT in the operator's indices
    total: int = 0
    reached: frozenset[int] = frozenset()
    dist_next_m: float = math.nan
    dist_home_m: float = math.nan
    last_text: str = ""
    energy_used_wh: float = math.nan  # since arming (this flight, or the last one when disarmed)
    battery_used_pct: float = math.nan
    last_flight: FlightRecord | None = None  # the flight that ended last (None while armed)
    tracking_error_m: float = math.nan  # distance to the mission's polyline
    alarms: tuple[Alarm, ...] = ()  # active and not dismissed, most urgent first


@dataclass(frozen=True, kw_only=True)
class FlightRecord:
    """What one flight (arming to disarming) took, from the vehicle's own reports.

    ``energy_wh`` from BATTERY_STATUS ``energy_consumed``; without it from
    ``current_consumed`` at the mean pack voltage; NaN when the vehicle reports neither.
    ``used_pct`` is the fall of the remaining charge (whole percent on MAVLink).
    """

    armed_s: float  # vehicle clock, arming to disarming (each half way between two heartbeats)
    in_air_s: float
    energy_wh: float
    used_pct: float
    crash: str = ""  # the vehicle's crash report of this flight (missions.mavlink.is_crash_text), if any


@dataclass
class _Raw:
    """Latest of everything (mutable: only ConsoleState touches it)."""

    last_msg_t: float = -math.inf
    mode: str = ""
    armed: bool = False
    system_status: int = 0
    landed: str = "unknown"
    lat: float = math.nan
    lon: float = math.nan
    amsl: float = math.nan
    rel_alt: float = math.nan
    vel_ned: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    hud_speed: float = math.nan
    hud_climb: float = math.nan
    heading: float = math.nan
    battery_v: float = math.nan
    battery_pct: float = math.nan
    gps_fix: int = -1
    satellites: int = -1
    hdop: float = math.nan
    boot_s: float = math.nan
    armed_boot_s: float = math.nan
    air_boot_s: float = math.nan
    air_total_s: float = 0.0
    current: int = -1
    total: int = 0
    reached: set[int] = field(default_factory=set)
    last_text: str = ""
    texts: deque[tuple[int, str]] = field(default_factory=lambda: deque(maxlen=50))
    failsafe_text: str = ""
    fence_text: str = ""
    crash_text: str = ""  # a crash reported since the last arming
    home_geo: tuple[float, float, float] | None = None
    energy_hj: float = math.nan  # BATTERY_STATUS energy_consumed (hJ) since the vehicle's power-on
    consumed_mah: float = math.nan  # BATTERY_STATUS current_consumed (mAh)
    at_arm: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # pct, hJ, mAh when it armed
    at_arm_air: float = 0.0  # time in air before this flight
    pre_arm: tuple[float, float, float] = (math.nan, math.nan, math.nan)  # at_arm's, at the last disarmed heartbeat
    hb_boot_s: float = math.nan  # vehicle clock at the last heartbeat
    post_flight: bool = False  # disarmed, the flight's final battery report not in yet
    last_flight: FlightRecord | None = None
    battery_samples: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=600))


class ConsoleState:
    """Fold MAVLink messages into the console's telemetry and alarms.

    Parameters
    ----------
    scenario
        The world the vehicle flies in (terrain for AGL, obstacles for proximity);
        None: no AGL or proximity.
    limits
        Alarm thresholds.
    seq_offset
        Mission items before the operator's first (ArduPilot's home slot: 1).
    clock
        Monotonic clock for message arrival (``time.monotonic``; tests pass their own).
    """

    def __init__(self, scenario: Scenario | None = None, *, limits: AlarmLimits | None = None,
                 seq_offset: int = 0, clock: Callable[[], float] = time.monotonic) -> None:
        self.scenario = scenario
        self.limits = limits or AlarmLimits()
        self.seq_offset = seq_offset
        self.clock = clock
        self.connected = True
        self.raw = _Raw()
        self.items_local: np.ndarray = np.zeros((0, 3))  # (n, 3) scenario ENU of each item, NaN if none
        #: (m, 3) what the vehicle is to fly: the launch point, then every positioned item
        self.track_reference: np.ndarray = np.zeros((0, 3))
        self.fence: list[Any] = []  # sitl.emulator.geofence.FenceShape of the uploaded fence
        self._fence_home: Any = None
        self._dismissed: set[str] = set()
        self._active: dict[str, Alarm] = {}

    # -- the mission aboard --------------------------------------------------------------
    def set_mission(self, mission: Any) -> None:
        """The mission uploaded from here: item positions (for the distance to the next
        waypoint) and its fence (for the fence alarm); home from the mission until the
        vehicle reports its own."""
        from missions.convert import geodetic_to_enu, items_to_amsl
        from missions.items import GLOBAL_FRAMES

        out = np.full((len(mission.items), 3), np.nan)
        self.raw.reached.clear()
        if self.raw.home_geo is None:
            self.raw.home_geo = tuple(float(v) for v in mission.home)  # type: ignore[assignment]
        sc = self.scenario
        if sc is not None:
            for i, it in enumerate(mission.items):
                if it.frame not in GLOBAL_FRAMES or it.command not in (16, 21, 22):
                    continue
                if it.x == 0 and it.y == 0:
                    it = replace(it, x=mission.home[0], y=mission.home[1])
                try:
                    g = items_to_amsl(sc, mission, (it,))
                except ValueError:
                    continue
                out[i] = geodetic_to_enu(sc.home, g[:, 0], g[:, 1], g[:, 2]).reshape(3)
        self.items_local = out
        fin = out[np.all(np.isfinite(out), axis=1)]
        if sc is not None and len(fin):
            launch = geodetic_to_enu(sc.home, *mission.home).reshape(1, 3)
            self.track_reference = np.concatenate([launch, fin]) if np.all(np.isfinite(launch)) else fin
        else:
            self.track_reference = fin
        from planners.scenario import Home
        from sitl.emulator.geofence import fence_shapes

        lat, lon, alt = mission.home
        self.fence = fence_shapes(list(mission.fence), Home(lat=lat, lon=lon, alt=alt)) if mission.fence else []
        self._fence_home = Home(lat=lat, lon=lon, alt=alt)

    # -- folding ---------------------------------------------------------------------------
    def feed(self, m: Any, now: float | None = None) -> None:
        """Fold one pymavlink message (any type; unknown ones only refresh the data age)."""
        r = self.raw
        r.last_msg_t = self.clock() if now is None else now
        t = m.get_type()
        handler = _HANDLERS.get(t)
        if handler is not None:
            handler(self, m)

    def _heartbeat(self, m: Any) -> None:
        r = self.raw
        if m.type == mavlink.MAV_TYPE_GCS:
            return
        armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        # the vehicle armed (disarmed) between the last heartbeat and this one: half way on its
        # clock, so the flight's length is not off by a heartbeat period (an emulator's
        # speed-up stretches the period: 20 s of vehicle time at 20x)
        prev, r.hb_boot_s = r.hb_boot_s, r.boot_s
        between = (prev + r.boot_s) / 2 if math.isfinite(prev) and prev <= r.boot_s else r.boot_s
        now_batt = (r.battery_pct, r.energy_hj, r.consumed_mah)
        if armed and not r.armed:
            r.armed_boot_s = between
            r.battery_samples.clear()
            self._dismissed.clear()
            # the battery as of the last heartbeat that said disarmed: a report since may count
            # the first seconds of the flight already
            r.at_arm = r.pre_arm if any(math.isfinite(v) for v in r.pre_arm) else now_batt
            r.at_arm_air = self._in_air_s()
            r.post_flight = False
            r.crash_text = ""
        elif r.armed and not armed:
            r.post_flight = True
            armed_s = between - r.armed_boot_s if math.isfinite(r.armed_boot_s) else self.flight_time_s()
            r.last_flight = self._flight_record(armed_s=max(armed_s, 0.0))
        if not armed:
            r.pre_arm = now_batt
        r.armed = armed
        r.mode = mode_name(m.autopilot, m.custom_mode)
        r.system_status = int(m.system_status)

    def _clock(self, boot_ms: int) -> None:
        r = self.raw
        s = boot_ms / 1000.0
        if math.isfinite(r.boot_s) and s + 1.0 < r.boot_s:  # the vehicle restarted
            r.armed_boot_s = r.air_boot_s = math.nan
        r.boot_s = s
        if r.armed and not math.isfinite(r.armed_boot_s):
            r.armed_boot_s = s

    def _global_position(self, m: Any) -> None:
        r = self.raw
        self._clock(m.time_boot_ms)
        r.lat, r.lon = e7_to_deg(m.lat), e7_to_deg(m.lon)
        r.amsl, r.rel_alt = m.alt / 1000.0, m.relative_alt / 1000.0
        r.vel_ned = (m.vx / 100.0, m.vy / 100.0, m.vz / 100.0)
        if m.hdg != 65535:
            r.heading = m.hdg / 100.0

    def _vfr_hud(self, m: Any) -> None:
        r = self.raw
        r.hud_speed, r.hud_climb = float(m.groundspeed), float(m.climb)
        r.heading = float(m.heading)

    def _battery(self, m: Any) -> None:
        from groundstation.link.telemetry import to_battery

        b = to_battery(m)
        if b is None:
            return
        r = self.raw
        if m.get_type() == "BATTERY_STATUS":
            if m.energy_consumed >= 0:
                r.energy_hj = float(m.energy_consumed)
            if m.current_consumed >= 0:
                r.consumed_mah = float(m.current_consumed)
        if m.get_type() == "SYS_STATUS" and math.isnan(b.remaining_pct) and math.isfinite(r.battery_pct):
            return
        r.battery_v, r.battery_pct = b.voltage_v, b.remaining_pct
        if math.isfinite(b.remaining_pct) and math.isfinite(r.boot_s) and r.armed:
            r.battery_samples.append((r.boot_s, b.remaining_pct))
        if m.get_type() == "BATTERY_STATUS" and not r.armed and r.last_flight is not None and r.post_flight:
            # the first report after disarming counts the flight's last moments (the one
            # before it is up to a stream period old)
            r.post_flight = False
            r.last_flight = self._flight_record(armed_s=r.last_flight.armed_s)

    def energy_used(self) -> tuple[float, float]:
        """(Wh, %) used since arming: the flight so far, or the last one when disarmed
        (NaN before any report)."""
        r = self.raw
        pct0, hj0, mah0 = r.at_arm
        used_pct = pct0 - r.battery_pct
        if math.isfinite(hj0) and math.isfinite(r.energy_hj):
            wh = (r.energy_hj - hj0) * 100.0 / 3600.0
        elif math.isfinite(mah0) and math.isfinite(r.consumed_mah) and math.isfinite(r.battery_v):
            wh = (r.consumed_mah - mah0) / 1000.0 * r.battery_v
        else:
            wh = math.nan
        return wh, used_pct

    def _flight_record(self, *, armed_s: float) -> FlightRecord:
        wh, pct = self.energy_used()
        return FlightRecord(armed_s=armed_s, in_air_s=self._in_air_s() - self.raw.at_arm_air,
                            energy_wh=wh, used_pct=pct, crash=self.raw.crash_text)

    def _in_air_s(self) -> float:
        r = self.raw
        return r.air_total_s + (max(r.boot_s - r.air_boot_s, 0.0) if math.isfinite(r.air_boot_s) else 0.0)

    def _gps(self, m: Any) -> None:
        r = self.raw
        r.gps_fix = int(m.fix_type)
        r.satellites = int(m.satellites_visible) if m.satellites_visible != 255 else -1
        r.hdop = m.eph / 100.0 if m.eph != 65535 else math.nan

    def _mission_current(self, m: Any) -> None:
        r = self.raw
        r.current = max(int(m.seq) - self.seq_offset, 0)
        total = int(getattr(m, "total", 0))
        if total:
            r.total = max(total - self.seq_offset, 0)

    def _reached(self, m: Any) -> None:
        self.raw.reached.add(int(m.seq) - self.seq_offset)

    def _statustext(self, m: Any) -> None:
        from groundstation.textsafe import printable

        text = m.text.decode("utf-8", "replace") if isinstance(m.text, bytes) else str(m.text)
        text = printable(text.rstrip("\x00"))
        r = self.raw
        r.last_text = text
        r.texts.append((int(m.severity), text))
        low = text.lower()
        if is_crash_text(int(m.severity), text):
            r.crash_text = text
        if m.severity <= mavlink.MAV_SEVERITY_CRITICAL:
            if "fence" in low:
                r.fence_text = text
            else:
                r.failsafe_text = text
        elif "failsafe" in low:
            r.failsafe_text = text

    def _extended(self, m: Any) -> None:
        r = self.raw
        landed = LANDED_STATES.get(m.landed_state, "unknown")
        flying = landed in ("in_air", "landing", "taking_off")
        if flying and not math.isfinite(r.air_boot_s):
            r.air_boot_s = r.boot_s
        elif not flying and math.isfinite(r.air_boot_s):
            r.air_total_s += max(r.boot_s - r.air_boot_s, 0.0)
            r.air_boot_s = math.nan
        if landed == "on_ground" and not r.armed:
            r.failsafe_text = r.fence_text = ""  # on the ground and safe: the episode is over
        r.landed = landed

    def _home(self, m: Any) -> None:
        self.raw.home_geo = (e7_to_deg(m.latitude), e7_to_deg(m.longitude), m.altitude / 1000.0)

    # -- the snapshot ----------------------------------------------------------------------
    def local(self) -> np.ndarray | None:
        """The vehicle in the scenario's local ENU frame (m), if known."""
        from missions.convert import geodetic_to_enu

        r, sc = self.raw, self.scenario
        if sc is None or not math.isfinite(r.lat):
            return None
        return np.asarray(geodetic_to_enu(sc.home, r.lat, r.lon, r.amsl), dtype=float).reshape(3)

    def tracking_error(self, local: Any) -> float:
        """Distance (m) of a local point from :attr:`track_reference` (NaN without a mission)."""
        if local is None or len(self.track_reference) == 0:
            return math.nan
        return float(polyline_distance(np.asarray(local, dtype=float)[None], self.track_reference)[0])

    def flight_time_s(self) -> float:
        """Vehicle-clock seconds since arming (0 when disarmed or unknown)."""
        r = self.raw
        if not (r.armed and math.isfinite(r.armed_boot_s) and math.isfinite(r.boot_s)):
            return 0.0
        return max(r.boot_s - r.armed_boot_s, 0.0)

    def _battery_left_s(self) -> float:
        """Seconds to empty at the rate the remaining charge fell over the last minute
        of vehicle time (NaN before it fell by 1 %)."""
        r = self.raw
        s = r.battery_samples
        if len(s) < 2 or not math.isfinite(r.battery_pct):
            return math.nan
        t1, p1 = s[-1]
        older = [(t, p) for t, p in s if t1 - t <= 60.0]
        t0, p0 = older[0]
        if p0 - p1 < 1.0 or t1 <= t0:
            t0, p0 = s[0]
        if p0 - p1 < 1.0 or t1 <= t0:
            return math.nan
        return p1 / ((p0 - p1) / (t1 - t0))

    def snapshot(self, now: float | None = None) -> ConsoleTelemetry:
        """Everything the console shows at monotonic time ``now`` (alarms updated)."""
        from missions.convert import geodetic_to_enu

        now = self.clock() if now is None else now
        r, sc, lim = self.raw, self.scenario, self.limits
        age = now - r.last_msg_t
        link_ok = self.connected and age <= lim.link_timeout_s
        local = self.local()
        agl = math.nan
        if local is not None and sc is not None:
            agl = float(local[2] - float(np.asarray(sc.terrain_height(local[0], local[1]))))
        vn, ve, vd = r.vel_ned
        speed = r.hud_speed if math.isfinite(r.hud_speed) else math.hypot(vn, ve)
        climb = r.hud_climb if math.isfinite(r.hud_climb) else -vd
        dist_next = dist_home = math.nan
        home_local = None
        if local is not None and sc is not None and r.home_geo is not None:
            home_local = geodetic_to_enu(sc.home, *r.home_geo).reshape(3)
            dist_home = float(np.hypot(*(local[:2] - home_local[:2])))
        if local is not None and 0 <= r.current < len(self.items_local):
            tgt = self.items_local[r.current]
            if np.all(np.isfinite(tgt)):
                dist_next = float(np.linalg.norm(tgt - local))
        in_air = self._in_air_s()
        used_wh, used_pct = self.energy_used() if r.armed or r.last_flight is not None else (math.nan, math.nan)
        snap = ConsoleTelemetry(
            connected=self.connected, link_ok=link_ok, data_age_s=age, mode=r.mode, armed=r.armed,
            landed=r.landed, lat_deg=r.lat, lon_deg=r.lon, amsl_m=r.amsl, rel_alt_m=r.rel_alt, agl_m=agl,
            local=None if local is None else (float(local[0]), float(local[1]), float(local[2])),
            ground_speed_mps=speed, climb_mps=climb, heading_deg=r.heading, battery_v=r.battery_v,
            battery_pct=r.battery_pct, battery_left_s=self._battery_left_s(),
            gps_fix=GPS_FIX.get(r.gps_fix, "") if r.gps_fix >= 0 else "", satellites=r.satellites, hdop=r.hdop,
            time_in_air_s=in_air, flight_time_s=self.flight_time_s(), current=r.current, total=r.total,
            reached=frozenset(r.reached), dist_next_m=dist_next, dist_home_m=dist_home, last_text=r.last_text,
            energy_used_wh=used_wh, battery_used_pct=used_pct, last_flight=None if r.armed else r.last_flight,
            tracking_error_m=self.tracking_error(local))
        return replace(snap, alarms=self._alarms(snap, local, home_local))

    # -- alarms ----------------------------------------------------------------------------
    def _conditions(self, s: ConsoleTelemetry, local: np.ndarray | None,
                    home_local: np.ndarray | None) -> dict[str, Alarm]:
        r, sc, lim = self.raw, self.scenario, self.limits
        out: dict[str, Alarm] = {}
        if self.connected and not s.link_ok and math.isfinite(s.data_age_s):
            out["link"] = Alarm(key="link", text=f"LINK LOST: no message for {s.data_age_s:.1f} s "
                                "(the vehicle's failsafe applies, usually RTL)")
        if r.failsafe_text or r.system_status in (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY):
            out["failsafe"] = Alarm(key="failsafe", text=f"FAILSAFE: {r.failsafe_text or 'vehicle state critical'}")
        flying = s.armed and s.landed in ("in_air", "landing", "taking_off")
        if r.fence_text:
            out["fence"] = Alarm(key="fence", text=f"FENCE: {r.fence_text}")
        elif flying and local is not None and self.fence:
            from sitl.emulator.geofence import breach

            hit = breach(self.fence, self._fence_xy(local))
            if hit is not None:
                out["fence"] = Alarm(key="fence", text=f"FENCE: outside the geofence ({hit.describe()})")
        if flying and math.isfinite(s.battery_pct) and s.battery_pct < lim.low_battery_pct:
            out["battery"] = Alarm(key="battery", text=f"LOW BATTERY: {s.battery_pct:.0f}% "
                                   f"(< {lim.low_battery_pct:g}%)", critical=s.battery_pct < lim.low_battery_pct / 2)
        if flying and local is not None and sc is not None:
            ends = [] if home_local is None else [home_local[:2]]
            fin = self.items_local[np.all(np.isfinite(self.items_local), axis=1)]
            if len(fin):
                ends.append(fin[-1, :2])
            near_end = any(float(np.hypot(*(local[:2] - e))) < lim.ends_radius_m for e in ends)
            if (sc.terrain is not None and not near_end and s.landed == "in_air"
                    and math.isfinite(s.agl_m) and s.agl_m < lim.terrain_clearance_m):
                out["terrain"] = Alarm(key="terrain", text=f"TERRAIN: {s.agl_m:.1f} m above ground "
                                       f"(< {lim.terrain_clearance_m:g} m)")
            clear = self._obstacle_clearance(local, s.flight_time_s)
            if clear < lim.obstacle_clearance_m:
                out["obstacle"] = Alarm(key="obstacle", text=f"OBSTACLE: {max(clear, 0.0):.1f} m from an obstacle "
                                        f"(< {lim.obstacle_clearance_m:g} m)")
        return out

    def _fence_xy(self, local: np.ndarray) -> np.ndarray:
        """The vehicle in the fence's frame (ENU around the mission's home)."""
        from missions.convert import geodetic_to_enu

        r = self.raw
        return np.asarray(geodetic_to_enu(self._fence_home, r.lat, r.lon, r.amsl), dtype=float).reshape(3)[:2]

    def _obstacle_clearance(self, local: np.ndarray, t_s: float) -> float:
        from planners.geometry import cylinder_clearance, moving_clearance

        sc = self.scenario
        if sc is None:
            return math.inf
        c = float(np.asarray(cylinder_clearance(sc, local[None])).min()) if sc.obstacles else math.inf
        if sc.moving_obstacles:
            c = min(c, float(np.asarray(moving_clearance(sc, local[None], np.array([t_s]))).min()))
        return c

    def _alarms(self, s: ConsoleTelemetry, local: np.ndarray | None,
                home_local: np.ndarray | None) -> tuple[Alarm, ...]:
        now = self._conditions(s, local, home_local)
        self._dismissed &= set(now)  # a cleared condition may sound again
        self._active = now
        return tuple(now[k] for k in ALARM_KEYS if k in now and k not in self._dismissed)

    def dismiss(self, key: str | None = None) -> list[str]:
        """Silence alarm ``key`` (None: every active one) until it clears; the keys silenced."""
        keys = [k for k in self._active if k not in self._dismissed and (key is None or k == key)]
        self._dismissed.update(keys)
        return keys

    def texts(self) -> list[tuple[int, str]]:
        """The last STATUSTEXTs (severity, text), oldest first."""
        return list(self.raw.texts)


_HANDLERS: dict[str, Callable[[ConsoleState, Any], None]] = {
    "HEARTBEAT": ConsoleState._heartbeat,
    "GLOBAL_POSITION_INT": ConsoleState._global_position,
    "VFR_HUD": ConsoleState._vfr_hud,
    "SYS_STATUS": ConsoleState._battery,
    "BATTERY_STATUS": ConsoleState._battery,
    "GPS_RAW_INT": ConsoleState._gps,
    "MISSION_CURRENT": ConsoleState._mission_current,
    "MISSION_ITEM_REACHED": ConsoleState._reached,
    "STATUSTEXT": ConsoleState._statustext,
    "EXTENDED_SYS_STATE": ConsoleState._extended,
    "HOME_POSITION": ConsoleState._home,
}
#: The message types the console folds (what a link subscription asks for).
MESSAGE_TYPES: tuple[str, ...] = tuple(_HANDLERS)


def polyline_distance(points: Any, polyline: Any) -> np.ndarray:
    """Distance (m) of each point (k, 3) from a polyline (m, 3): the tracking error of a
    flown track against the mission it flies. Shape (k,); NaN for an empty polyline."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    q = np.asarray(polyline, dtype=float).reshape(-1, 3)
    if len(q) == 0:
        return np.full(len(p), math.nan)
    if len(q) == 1:
        return np.asarray(np.linalg.norm(p - q[0], axis=1))
    a, ab = q[:-1], np.diff(q, axis=0)  # (s, 3)
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    t = np.clip(np.einsum("ksj,sj->ks", p[:, None, :] - a[None], ab) / L2, 0.0, 1.0)  # (k, s)
    d = np.linalg.norm(a[None] + t[..., None] * ab[None] - p[:, None, :], axis=2)
    return np.asarray(d.min(axis=1))


def fmt_duration(s: float) -> str:
    """``m:ss`` (``h:mm:ss`` past an hour); ``-`` when unknown."""
    if not math.isfinite(s) or s < 0:
        return "-"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    return f"{h}:{rem // 60:02d}:{rem % 60:02d}" if h else f"{rem // 60}:{rem % 60:02d}"


__all__ = ["ALARM_KEYS", "GPS_FIX", "MESSAGE_TYPES", "Alarm", "AlarmLimits", "ConsoleState",
           "ConsoleTelemetry", "FlightRecord", "fmt_duration", "polyline_distance"]
