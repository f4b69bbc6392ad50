"""A MAVLink 2 connection on asyncio over pymavlink's codec (no ``mavutil`` polling).

Bytes from a :mod:`~groundstation.link.transport` go through ``MAVLink.parse_char``;
each decoded message updates the vehicle table and is handed to subscribers (one
bounded queue each). Our heartbeat goes out at 1 Hz as a GCS (sysid 255, compid 190
by default); the vehicle is discovered from its heartbeat; a vehicle silent for
``link_timeout_s`` is reported lost, and found again when it speaks. All times are
``time.monotonic()``.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, TypeAlias

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.errors import LinkLostError, NoVehicleError, SigningError
from groundstation.link.signing import CheckedMAVLink, SigningKey, apply_signing, signing_timestamp
from groundstation.link.transport import Endpoint, Transport, open_transport, parse_url

#: A pymavlink message object; its fields depend on its type, so it is typed loosely.
Message: TypeAlias = Any


@dataclass(frozen=True, kw_only=True)
class LinkConfig:
    """How our end of the link behaves.

    Parameters
    ----------
    system_id, component_id
        Our identity: 255 / 190 (MAV_COMP_ID_MISSIONPLANNER), the usual GCS ids.
    heartbeat_period_s
        Our heartbeat period; the MAVLink heartbeat microservice asks for 1 Hz.
    link_timeout_s
        Silence from the vehicle after which the link is reported lost. 2 s, so loss is
        detected within 3 s even when the last heartbeat came just before a 1 s gap.
    target_system
        Talk to this sysid only; None takes the first vehicle heard.
    """

    system_id: int = 255
    component_id: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
    heartbeat_period_s: float = 1.0
    link_timeout_s: float = 2.0
    target_system: int | None = None

    def __post_init__(self) -> None:
        if not (1 <= self.system_id <= 255 and 0 <= self.component_id <= 255):
            raise ValueError("system_id must be 1..255 and component_id 0..255")
        if self.heartbeat_period_s <= 0 or self.link_timeout_s <= 0:
            raise ValueError("heartbeat_period_s and link_timeout_s must be positive")


@dataclass(kw_only=True)
class VehicleInfo:
    """What the latest heartbeat of a vehicle said."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    last_heartbeat: float

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


@dataclass(kw_only=True)
class LinkStats:
    received: int = 0
    sent: int = 0
    bad_data: int = 0
    bad_signature: int = 0
    unsigned_rejected: int = 0
    signed_seen: int = 0
    link_lost: int = 0
    link_restored: int = 0


class Subscription:
    """A bounded queue of messages of some types from the target vehicle."""

    def __init__(self, types: frozenset[str] | None, maxsize: int) -> None:
        self.types = types
        self.queue: asyncio.Queue[Message] = asyncio.Queue(maxsize)

    def offer(self, msg: Message) -> None:
        if self.types is not None and msg.get_type() not in self.types:
            return
        if self.queue.full():  # a slow reader loses the oldest, never blocks the link
            self.queue.get_nowait()
        self.queue.put_nowait(msg)

    async def get(self, timeout_s: float | None = None) -> Message | None:
        """Next message, or None after ``timeout_s``."""
        if timeout_s is None:
            return await self.queue.get()
        if not self.queue.empty():
            return self.queue.get_nowait()
        if timeout_s <= 0:
            return None
        try:
            return await asyncio.wait_for(self.queue.get(), timeout_s)
        except TimeoutError:
            return None


class _Writer:
    """The ``file`` pymavlink's ``MAVLink.send`` writes packed bytes to."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn

    def write(self, data: bytes) -> None:
        if self.conn.transport is not None:
            self.conn.transport.send(data)


class Connection:
    """One MAVLink link to one vehicle, opened from a URL.

    Use as ``async with Connection(url) as conn: await conn.wait_vehicle()``.
    """

    def __init__(self, url: str | Endpoint, *, config: LinkConfig | None = None,
                 signing_key: SigningKey | None = None) -> None:
        self.endpoint = parse_url(url) if isinstance(url, str) else url
        self.config = config or LinkConfig()
        self.mav = CheckedMAVLink(_Writer(self), self.config.system_id, self.config.component_id)
        self.mav.robust_parsing = True  # bad bytes become BAD_DATA, never an exception
        self.signing_key = signing_key
        if signing_key is not None:
            apply_signing(self.mav, signing_key)
        self.transport: Transport | None = None
        self.vehicles: dict[int, VehicleInfo] = {}
        self.target_system: int | None = self.config.target_system
        self.target_component: int = mavlink.MAV_COMP_ID_AUTOPILOT1
        self.stats = LinkStats()
        self.link_ok = False
        self.last_rx: float = -1.0
        self._subs: list[Subscription] = []
        self._handlers: list[Callable[[Message], None]] = []
        self._tasks: list[asyncio.Task[None]] = []
        self._vehicle_seen = asyncio.Event()
        self._lost = asyncio.Event()
        self.on_link_change: list[Callable[[bool], None]] = []

    # -- lifecycle --------------------------------------------------------------------
    async def open(self) -> Connection:
        self.transport = await open_transport(self.endpoint, self._on_data)
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._heartbeat_loop()), loop.create_task(self._watch_loop())]
        return self

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await t
        self._tasks = []
        if self.transport is not None:
            await self.transport.close()
            self.transport = None

    async def __aenter__(self) -> Connection:
        return await self.open()

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # -- sending ----------------------------------------------------------------------
    def send(self, msg: Message) -> None:
        """Pack (and sign, if a key is set) one message and send it."""
        if self.signing_key is not None:
            # pymavlink only counts up per message; follow the clock so a vehicle that
            # (re)joins later does not see our stream as more than a minute old
            self.mav.signing.timestamp = max(self.mav.signing.timestamp, signing_timestamp())
        self.mav.send(msg)
        self.stats.sent += 1

    def send_all(self, msgs: Iterable[Message]) -> None:
        for m in msgs:
            self.send(m)

    def send_heartbeat(self) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3))

    async def _heartbeat_loop(self) -> None:
        while True:
            self.send_heartbeat()
            await asyncio.sleep(self.config.heartbeat_period_s)

    # -- receiving --------------------------------------------------------------------
    def _on_data(self, data: bytes) -> None:
        try:
            msg = self.mav.parse_char(data)
            while msg is not None:
                self._handle(msg)
                msg = self.mav.parse_char(b"")
        except mavlink.MAVError:
            self.stats.bad_data += 1

    def _handle(self, msg: Message) -> None:
        if msg.get_type() == "BAD_DATA":
            self._bad_data(msg)
            return
        self.stats.received += 1
        hdr = msg.get_header()
        if hdr.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED:
            self.stats.signed_seen += 1
        src = msg.get_srcSystem()
        if msg.get_type() == "HEARTBEAT":
            self._heartbeat(msg, src, msg.get_srcComponent())
        if src != self.target_system:
            return
        tgt = getattr(msg, "target_system", 0)
        if tgt not in (0, self.config.system_id):
            return  # addressed to another ground station
        tcomp = getattr(msg, "target_component", 0)
        if tcomp not in (0, self.config.component_id):
            return
        self.last_rx = time.monotonic()
        if not self.link_ok:
            self._set_link(True)
        for sub in self._subs:
            sub.offer(msg)
        for fn in self._handlers:
            fn(msg)

    def _bad_data(self, msg: Any) -> None:
        self.stats.bad_data += 1
        if "signature" not in str(getattr(msg, "reason", "")):
            return
        raw = bytes(getattr(msg, "data", b""))
        signed = len(raw) > 2 and raw[0] == mavlink.PROTOCOL_MARKER_V2 and raw[2] & mavlink.MAVLINK_IFLAG_SIGNED
        if signed:
            self.stats.bad_signature += 1
        else:
            self.stats.unsigned_rejected += 1

    def _heartbeat(self, msg: Any, src: int, comp: int) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            return  # another ground station, a camera, a gimbal...
        if self.target_system is None:
            self.target_system = src
        if src != self.target_system:
            return
        self.target_component = comp
        self.vehicles[src] = VehicleInfo(
            system_id=src, component_id=comp, mav_type=msg.type, autopilot=msg.autopilot,
            base_mode=msg.base_mode, custom_mode=msg.custom_mode,
            system_status=msg.system_status, last_heartbeat=time.monotonic())
        self._vehicle_seen.set()

    # -- subscriptions ----------------------------------------------------------------
    @contextlib.contextmanager
    def subscribe(self, types: Iterable[str] | None = None, *,
                  maxsize: int = 2000) -> Iterator[Subscription]:
        """Messages of ``types`` (all if None) from the target vehicle, while open."""
        sub = Subscription(frozenset(types) if types is not None else None, maxsize)
        self._subs.append(sub)
        try:
            yield sub
        finally:
            self._subs.remove(sub)

    @contextlib.contextmanager
    def handler(self, fn: Callable[[Message], None]) -> Iterator[None]:
        """Call ``fn(msg)`` synchronously for every message from the target, while open.

        For protocol state machines: they answer from inside the datagram callback, with
        no task switch per message.
        """
        self._handlers.append(fn)
        try:
            yield
        finally:
            self._handlers.remove(fn)

    async def messages(self, types: Iterable[str] | None = None) -> AsyncIterator[Message]:
        """Async iterator over messages of ``types`` from the vehicle (runs until cancelled)."""
        with self.subscribe(types, maxsize=100) as sub:
            while True:
                m = await sub.get()
                if m is not None:
                    yield m

    # -- vehicle and link state -------------------------------------------------------
    @property
    def vehicle(self) -> VehicleInfo | None:
        return self.vehicles.get(self.target_system) if self.target_system is not None else None

    @property
    def mission_seq_offset(self) -> int:
        """1 when the vehicle keeps its home at MISSION seq 0 (ArduPilot), else 0.

        Mission item indices on this side of the link (uploads, downloads, MISSION_START,
        progress) are the operator's: item 0 is the first real item. For ArduPilot the
        link adds the home slot on upload, drops it on download and shifts sequence
        numbers by one, as QGroundControl and MAVProxy do.
        """
        v = self.vehicle
        return 1 if v is not None and v.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else 0

    async def wait_vehicle(self, timeout_s: float = 5.0) -> VehicleInfo:
        """Wait for the first heartbeat of a vehicle.

        Raises
        ------
        SigningError
            Messages arrived but failed the signature check (wrong or missing key).
        NoVehicleError
            Nothing that looks like a vehicle was heard.
        """
        try:
            await asyncio.wait_for(self._vehicle_seen.wait(), timeout_s)
        except TimeoutError:
            problem = self.signing_problem()
            if problem:
                raise SigningError(problem) from None
            raise NoVehicleError(f"no vehicle heartbeat on {self.endpoint} within {timeout_s:g} s") from None
        v = self.vehicle
        assert v is not None
        return v

    def signing_problem(self) -> str | None:
        """A one-line diagnosis when signing explains the silence, else None."""
        s = self.stats
        good = self.mav.signing.goodsig_count
        if self.signing_key is not None and good == 0:
            if s.bad_signature:
                return ("messages from the vehicle fail the signature check: "
                        "the signing key does not match the vehicle's")
            if s.unsigned_rejected:
                return "the vehicle sends unsigned messages but a signing key was given"
        if self.signing_key is None and s.signed_seen:
            return ("the vehicle signs its messages and may refuse ours: "
                    "give its key with --signing-key or UAVPLAN_SIGNING_KEY")
        return None

    def timeout_hint(self) -> str:
        p = self.signing_problem()
        return f" ({p})" if p else ""

    def _set_link(self, ok: bool) -> None:
        if ok == self.link_ok:
            return
        self.link_ok = ok
        if ok:
            self._lost.clear()
            if self.stats.link_lost:
                self.stats.link_restored += 1
        else:
            self.stats.link_lost += 1
            self._lost.set()
        for cb in list(self.on_link_change):
            cb(ok)

    async def _watch_loop(self) -> None:
        period = min(0.1, self.config.link_timeout_s / 10)
        while True:
            await asyncio.sleep(period)
            if self.link_ok and time.monotonic() - self.last_rx > self.config.link_timeout_s:
                self._set_link(False)

    async def wait_link_lost(self) -> None:
        """Return when the vehicle has gone silent for ``link_timeout_s``."""
        await self._lost.wait()

    def check_link(self) -> None:
        """Raise :class:`LinkLostError` if the vehicle is currently silent."""
        if self._lost.is_set():
            silent = time.monotonic() - self.last_rx
            raise LinkLostError(f"link to vehicle {self.target_system} lost: silent for {silent:.1f} s")


async def connect(url: str, *, config: LinkConfig | None = None, signing_key: SigningKey | None = None,
                  timeout_s: float = 5.0) -> Connection:
    """Open ``url`` and wait for a vehicle heartbeat; closes the link again on failure."""
    conn = Connection(url, config=config, signing_key=signing_key)
    await conn.open()
    try:
        await conn.wait_vehicle(timeout_s)
    except BaseException:
        await conn.close()
        raise
    return conn


__all__ = ["Connection", "LinkConfig", "LinkStats", "Subscription", "VehicleInfo", "connect"]
