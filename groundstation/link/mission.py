"""Mission service: upload, download and clear missions, fences and rally points.

Drives the socket-free state machines of :mod:`~groundstation.link.mission_protocol`
over a :class:`~groundstation.link.connection.Connection`. An upload is verified by
downloading it back and comparing item by item (on by default), which also settles an
upload whose final MISSION_ACK was lost.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.connection import Connection
from groundstation.link.errors import (
    LinkLostError,
    MissionCancelledError,
    MissionDeniedError,
    MissionError,
    MissionTakenOverError,
    MissionTimeoutError,
    MissionVerifyError,
)
from groundstation.link.mission_protocol import (
    MISSION_MESSAGES,
    Clear,
    Download,
    MissionTimeouts,
    Transfer,
    Upload,
    type_name,
)
from missions.items import GLOBAL_FRAMES, MissionItem, MissionType

Progress = Callable[[str, int, int], None]  # (phase, done, total)


@dataclass(frozen=True, kw_only=True)
class UploadReport:
    """What an upload did: items, whether it was read back, how many resends it took."""

    mission_type: int
    count: int
    verified: bool
    acked: bool
    retries: int
    upload_s: float
    verify_s: float


def compare_missions(sent: Sequence[MissionItem], got: Sequence[MissionItem], *,
                     mission_type: int = MissionType.MISSION) -> str | None:
    """None when ``got`` equals ``sent`` (renumbered, as ``mission_type``) up to
    MISSION_ITEM_INT precision, else a description of the first difference."""
    if len(sent) != len(got):
        return f"vehicle holds {len(got)} items, {len(sent)} were uploaded"
    for i, (a, b) in enumerate(zip(sent, got, strict=True)):
        a = replace(a, seq=i, mission_type=int(mission_type))
        if not a.same_as(b):
            return (f"item {i} differs: uploaded cmd {int(a.command)} at ({a.x:.7f}, {a.y:.7f}, "
                    f"{a.z:.2f}), vehicle has cmd {int(b.command)} at ({b.x:.7f}, {b.y:.7f}, {b.z:.2f})")
    return None


class MissionClient:
    """Mission microservice of one vehicle (like MAVSDK's ``mission_raw``).

    Parameters
    ----------
    conn
        An open connection with a discovered vehicle.
    timeouts
        Mission protocol timing (defaults: 1.5 s, 0.25 s per item, 5 retries).
    restarts
        Times a stalled transfer that had made progress is started over (upload from
        MISSION_COUNT, download from MISSION_REQUEST_LIST): 1. In simulation at 20 % loss
        with duplicates and reordering, 1 in 60 200-item uploads and 1 in 60 downloads
        stall once (the vehicle's own 5 re-requests, or our 5 for the last item, run
        out); none did twice. At 50 % loss the restart fails too.
    """

    def __init__(self, conn: Connection, *, timeouts: MissionTimeouts | None = None,
                 restarts: int = 1) -> None:
        self.conn = conn
        #: ArduPilot's MISSION seq 0 (its home) from the last download, if any
        self.home_item: MissionItem | None = None
        self.timeouts = timeouts or MissionTimeouts()
        self.restarts = restarts
        self._lock = asyncio.Lock()  # one transfer at a time on this link

    def _target(self) -> tuple[int, int]:
        if self.conn.target_system is None:
            raise MissionError("no vehicle: wait for its heartbeat before a mission transfer")
        return (self.conn.target_system, self.conn.target_component)

    async def _run(self, fsm: Transfer, progress: Progress | None = None) -> None:
        """Drive the state machine until it is done; raise its error.

        Messages are fed from the connection's datagram callback and timeouts from a
        loop timer (``loop.time()`` is ``time.monotonic()``), so an answer goes out
        without waiting for a task switch.
        """
        conn = self.conn
        loop = asyncio.get_running_loop()
        finished: asyncio.Future[None] = loop.create_future()
        timer: list[asyncio.TimerHandle | None] = [None]

        def settle() -> None:
            if fsm.done:
                if timer[0] is not None:
                    timer[0].cancel()
                if not finished.done():
                    finished.set_result(None)
                return
            if timer[0] is None or timer[0].when() != fsm.deadline:
                if timer[0] is not None:
                    timer[0].cancel()
                timer[0] = loop.call_at(fsm.deadline, on_timer) if fsm.deadline != math.inf else None

        def step(out: list[Any]) -> None:
            try:
                conn.send_all(out)
                conn.send_all(fsm.on_tick(time.monotonic()))
                settle()
            except Exception as e:  # never lose an error inside a callback
                if not finished.done():
                    finished.set_exception(e)

        def on_message(msg: Any) -> None:
            if msg.get_type() in MISSION_MESSAGES and not fsm.done:
                step(fsm.on_message(msg, time.monotonic()))
                if progress is not None:
                    _report(fsm, progress)

        def on_timer() -> None:
            timer[0] = None
            step([])

        async with self._lock:
            with conn.handler(on_message):
                step(fsm.start(time.monotonic()))
                try:
                    await finished
                finally:
                    if timer[0] is not None:
                        timer[0].cancel()
        if fsm.error is not None:
            if isinstance(fsm.error, MissionTimeoutError):
                hint = conn.timeout_hint()
                if not conn.link_ok:
                    raise LinkLostError(f"{fsm.error} (link to the vehicle lost)") from None
                if hint:
                    raise MissionTimeoutError(f"{fsm.error}{hint}") from None
            raise fsm.error

    async def upload(self, items: Sequence[MissionItem], *,
                     mission_type: int = MissionType.MISSION, verify: bool = True,
                     progress: Progress | None = None) -> UploadReport:
        """Upload ``items`` (renumbered 0..n-1) as the vehicle's ``mission_type`` list.

        Raises
        ------
        MissionAckError
            The vehicle answered with an error code (typed by code; the message names it
            and the item).
        MissionTimeoutError
            The vehicle stopped answering after all retries; it keeps its previous list.
        MissionVerifyError
            The list read back differs from the one sent.
        """
        t0 = time.monotonic()
        acked = True
        retries = 0
        sent = list(items)
        if mission_type == MissionType.MISSION and self.conn.mission_seq_offset:
            sent = [_home_slot(items), *sent]  # ArduPilot overwrites seq 0 with its home
        foreign = 0
        name = type_name(mission_type)
        for attempt in range(self.restarts + 1):
            fsm = Upload(sent, mission_type=mission_type, target=self._target(),
                         timeouts=self.timeouts)
            try:
                try:
                    await self._run(fsm, progress)
                finally:
                    foreign += fsm.foreign
            except MissionDeniedError as e:
                if fsm.last_sent >= 0:
                    raise
                # Refused on MISSION_COUNT: the vehicle serves one transfer at a time and
                # one is under way (see sitl.emulator.mission.MissionServer._busy).
                if attempt == 0:
                    raise MissionDeniedError(
                        f"{name} upload refused: the vehicle is receiving another ground "
                        f"station's {name} upload and did not take this one; its answer to "
                        f"MISSION_COUNT {fsm.count}", e.code) from None
                # our restart after a stall: the vehicle still serves the stalled transfer
                # (our cancel was lost) or another station's; a list changes only when a
                # transfer completes, and ours never will
                raise MissionDeniedError(
                    f"{name} upload failed: our first attempt stalled on the link and the "
                    f"vehicle refused the restart (it is still serving the stalled transfer, "
                    f"or another ground station's); the vehicle keeps its previous {name} "
                    f"unless that other upload completes; its answer to MISSION_COUNT "
                    f"{fsm.count}", e.code) from None
            except (MissionTimeoutError, MissionCancelledError) as e:
                retries += fsm.retries_used
                if fsm.unconfirmed and verify:
                    acked = False  # every item went out; the read-back decides
                    break
                # A transfer that was progressing and then stalled on a lossy link is
                # started over (the vehicle keeps its old list until one completes).
                if attempt < self.restarts and fsm.highest >= 0:
                    self._abandon(fsm)
                    continue
                keep = (f"{'; gave up after 2 tries' if attempt else ''}; the vehicle keeps "
                        f"its previous {type_name(mission_type)}")
                if isinstance(e, MissionCancelledError):
                    raise MissionCancelledError(e.context + keep, e.code) from None
                raise MissionTimeoutError(f"{e}{keep}") from None
            retries += fsm.retries_used
            break
        t1 = time.monotonic()
        if verify:
            try:
                got = await self.download(mission_type=mission_type, progress=progress)
            except MissionTimeoutError as e:
                # the items went out: say so, or the operator believes nothing changed
                state = "acknowledged" if acked else "sent (final ACK lost)"
                raise MissionTimeoutError(
                    f"{type_name(mission_type)} upload {state} but the read-back failed: {e}; "
                    f"the vehicle probably holds the new {type_name(mission_type)}: "
                    "download it to check") from None
            diff = compare_missions(items, got, mission_type=mission_type)
            if diff is not None:
                # Once more: a second station's upload may have completed during ours.
                again = await self.download(mission_type=mission_type)
                if compare_missions(again, got, mission_type=mission_type) is not None:
                    foreign += 1  # the vehicle's list changed while we read it
                got = again
                diff = compare_missions(items, got, mission_type=mission_type)
            if diff is not None:
                if foreign or not _shares_an_item(items, got, mission_type):
                    raise MissionTakenOverError(
                        f"another ground station's upload took over: the vehicle holds a "
                        f"different {name} ({len(got)} items), not this one ({diff}); "
                        "download it to see what it would fly")
                what = "upload not acknowledged and read-back" if not acked else "read-back"
                # the transfer completed: the vehicle dropped its previous list for this one
                raise MissionVerifyError(f"{name} {what} failed: {diff}; the vehicle now holds "
                                         f"that differing {name}, not its previous one: upload "
                                         "again before starting")
        t2 = time.monotonic()
        return UploadReport(mission_type=int(mission_type), count=len(items), verified=verify,
                            acked=acked, retries=retries, upload_s=t1 - t0,
                            verify_s=t2 - t1)

    def _abandon(self, fsm: Upload) -> None:
        """Tell the vehicle we gave up on ``fsm`` (MISSION_ACK OPERATION_CANCELLED, the
        protocol's cancel), so the restart's MISSION_COUNT finds it idle, not busy."""
        with contextlib.suppress(OSError):
            self.conn.send_all([mavlink.MAVLink_mission_ack_message(
                fsm.target[0], fsm.target[1], mavlink.MAV_MISSION_OPERATION_CANCELLED, fsm.mission_type)])

    async def download(self, *, mission_type: int = MissionType.MISSION,
                       progress: Progress | None = None) -> list[MissionItem]:
        """The vehicle's ``mission_type`` list, in order.

        A download that stalls after receiving items is started over ``restarts`` times
        (at 20 % loss about one 200-item download in sixty loses one item six times).
        From an ArduPilot vehicle the MISSION list comes without its seq 0 (home; kept
        in :attr:`home_item`), renumbered from 0.
        """
        for attempt in range(self.restarts + 1):
            fsm = Download(mission_type=mission_type, target=self._target(),
                           timeouts=self.timeouts)
            try:
                await self._run(fsm, progress)
            except MissionTimeoutError:
                if attempt < self.restarts and fsm.received > 0:
                    continue
                raise
            break
        got = list(fsm.result)
        if mission_type == MissionType.MISSION and self.conn.mission_seq_offset and got:
            self.home_item = got[0]
            got = [it.with_seq(it.seq - 1) for it in got[1:]]
        return got

    async def clear(self, *, mission_type: int = MissionType.MISSION) -> None:
        """Remove the vehicle's ``mission_type`` list."""
        await self._run(Clear(mission_type=mission_type, target=self._target(),
                              timeouts=self.timeouts))

    async def upload_all(self, *, mission: Sequence[MissionItem] | None = None,
                         fence: Sequence[MissionItem] | None = None,
                         rally: Sequence[MissionItem] | None = None,
                         verify: bool = True) -> list[UploadReport]:
        """Upload whichever of mission, fence and rally are given (fence first, as QGC does)."""
        reports = []
        for mtype, items in ((MissionType.FENCE, fence), (MissionType.RALLY, rally),
                             (MissionType.MISSION, mission)):
            if items is not None:
                reports.append(await self.upload(items, mission_type=mtype, verify=verify))
        return reports


def _shares_an_item(sent: Sequence[MissionItem], got: Sequence[MissionItem], mission_type: int) -> bool:
    """Whether any item of ``got`` equals ours at its seq (a list altered on board keeps
    most of ours; another station's mission shares none, or only a takeoff at home)."""
    same = [i for i, (a, b) in enumerate(zip(sent, got, strict=False))
            if replace(a, seq=i, mission_type=int(mission_type)).same_as(b)]
    return any(i > 0 for i in same) or (len(sent) == 1 and bool(same))


def _home_slot(items: Sequence[MissionItem]) -> MissionItem:
    """The placeholder sent as ArduPilot's seq 0 (it stores its own home there): a
    NAV_WAYPOINT at the first global item's position, AMSL frame, as Mission Planner's
    home row."""
    first = next((it for it in items if it.frame in GLOBAL_FRAMES and (it.x or it.y)), None)
    x, y = (first.x, first.y) if first is not None else (0.0, 0.0)
    return MissionItem(seq=0, command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_GLOBAL,
                       x=x, y=y, z=0.0)


def _report(fsm: Transfer, progress: Progress) -> None:
    if isinstance(fsm, Upload):
        progress("upload", fsm.highest + 1, fsm.count)
    elif isinstance(fsm, Download) and fsm.count >= 0:
        progress("download", fsm.received, fsm.count)
