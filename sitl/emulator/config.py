"""Settings of one emulated vehicle (a frozen dataclass with documented defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from planners.scenario import Home, VehicleLimits
from sitl.emulator.modes import check_autopilot

#: Zurich airfield, the home used when neither ``--home`` nor a scenario gives one.
DEFAULT_HOME = Home(lat=47.397742, lon=8.545594, alt=488.0)


@dataclass(frozen=True, kw_only=True)
class EmulatorConfig:
    """One vehicle on the loopback link.

    sysid, compid        MAVLink address of the autopilot: 1/1 (what MAVSDK and MAVProxy expect)
    autopilot            ``px4`` | ``ardupilot`` | ``generic``: HEARTBEAT autopilot field and the
                         ``custom_mode`` convention
    speedup              simulated seconds per wall-clock second (1 = real time)
    drop, duplicate, reorder
                         probabilities per datagram, applied to both directions (lossy-link shim)
    signing_key          32-byte MAVLink 2 signing key; None = no signing
    home                 geodetic origin and altitude datum of the local ENU frame
    launch_xy            launch point (MAVLink home) in the local frame, on the ground: (0, 0)
                         or a scenario's start
    gcs_timeout_s        no ground-station HEARTBEAT for this long while flying -> RTL
                         (PX4 COM_DL_LOSS_T = 10 s; we default to 5 s so tests see it quickly)
    takeoff_alt_m        implicit takeoff altitude above home (PX4 MIS_TAKEOFF_ALT is 2.5 m; 10 m
                         clears the paper's obstacles)
    rtl_alt_m            return altitude above home (PX4 RTL_RETURN_ALT = 60 m; 30 m here)
    disarm_preflight_s   armed on the ground without taking off this long -> disarm
                         (PX4 COM_DISARM_PRFLT = 10 s), simulated seconds
    crash_disarm_s       in contact with the terrain while flying (away from the launch point,
                         not landing) this long -> a crash: STATUSTEXT EMERGENCY
                         "Crash: Disarming" and disarm, as ArduCopter's crash check does after
                         its 2 s trigger (CRASH_CHECK_TRIGGER_SEC); simulated seconds
    item_timeout_s       re-request a missing mission item after this long (mission protocol: 250 ms)
    item_retries         re-requests of one item before the upload is cancelled (protocol: 5)
    max_items            capacity of each mission store; larger uploads get MAV_MISSION_NO_SPACE
    fence_action         on leaving the uploaded geofence: ``none``, ``warn`` (STATUSTEXT; PX4's
                         default GF_ACTION = 1) or ``rtl``
    reject_item          fault injection: ``(seq, MAV_MISSION_RESULT)`` answers that upload item
                         with that error code (tests of the ground station's error handling)
    battery              charge at power-on, a fraction of a full battery (1.0 = full)
    arm_min_battery      pre-arm check: arming is denied (COMMAND_ACK DENIED and a STATUSTEXT)
                         below this charge; PX4 refuses to arm below its low-battery threshold
                         BAT_LOW_THR = 15 %, ArduPilot with BATT_ARM_VOLT / BATT_ARM_MAH set;
                         0 disables the check
    max_peers            ground stations one ``udpin`` endpoint answers (first come; a peer
                         counts once it sent a valid, and with signing a signed, message)
    tick_hz              wall-clock rate of the simulation/telemetry loop
    vehicle              flight envelope (speeds, accelerations, acceptance radius)
    """

    sysid: int = 1
    compid: int = 1
    autopilot: str = "px4"
    speedup: float = 1.0
    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    signing_key: bytes | None = field(default=None, repr=False)  # a secret: never in a repr
    home: Home = DEFAULT_HOME
    launch_xy: tuple[float, float] = (0.0, 0.0)
    gcs_timeout_s: float = 5.0
    takeoff_alt_m: float = 10.0
    rtl_alt_m: float = 30.0
    disarm_preflight_s: float = 10.0
    crash_disarm_s: float = 2.0
    item_timeout_s: float = 0.25
    item_retries: int = 5
    max_items: int = 10000
    fence_action: str = "warn"
    reject_item: tuple[int, int] | None = None
    battery: float = 1.0
    arm_min_battery: float = 0.15
    max_peers: int = 4
    tick_hz: float = 50.0
    vehicle: VehicleLimits = field(default_factory=VehicleLimits)

    def __post_init__(self) -> None:
        if not (1 <= self.sysid <= 255 and 0 <= self.compid <= 255):
            raise ValueError("sysid must be 1..255 and compid 0..255")
        check_autopilot(self.autopilot)
        if self.fence_action not in ("none", "warn", "rtl"):
            raise ValueError("fence_action must be none, warn or rtl")
        for name in ("drop", "duplicate", "reorder"):
            p = getattr(self, name)
            if not 0.0 <= p < 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1)")
        for name in ("speedup", "gcs_timeout_s", "takeoff_alt_m", "rtl_alt_m",
                     "disarm_preflight_s", "crash_disarm_s", "item_timeout_s", "tick_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number")
        for name in ("battery", "arm_min_battery"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must be a fraction in [0, 1], got {v}")
        if not (isinstance(self.max_peers, int) and 1 <= self.max_peers <= 1024):
            raise ValueError(f"max_peers must be an integer in 1..1024, got {self.max_peers!r}")
        if self.item_retries < 0 or self.max_items < 1:
            raise ValueError("item_retries must be >= 0 and max_items >= 1")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError("signing_key must be 32 bytes (64 hex digits)")


def parse_signing_key(text: str) -> bytes:
    """A 64-hex-digit key as bytes (ValueError with a one-line reason otherwise)."""
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise ValueError("signing key must be hexadecimal") from None
    if len(key) != 32:
        raise ValueError(f"signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


def parse_home(text: str) -> Home:
    """``LAT,LON,ALT`` (degrees, degrees, metres AMSL) as a :class:`Home`."""
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError("home must be LAT,LON,ALT")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise ValueError("home must be three numbers LAT,LON,ALT") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise ValueError("home latitude must be in [-90, 90] and longitude in [-180, 180]")
    return Home(lat=lat, lon=lon, alt=alt)


def config_for_scenario(scenario, **overrides) -> EmulatorConfig:
    """Config whose home, launch point (its start) and vehicle limits are the scenario's
    (``overrides`` win)."""
    fields = {"home": scenario.home, "vehicle": scenario.vehicle,
              "launch_xy": (float(scenario.start[0]), float(scenario.start[1]))}
    fields.update(overrides)
    return EmulatorConfig(**fields)
