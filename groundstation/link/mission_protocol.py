"""Ground-station side of the MAVLink mission protocol, as socket-free state machines.

Each transfer (upload, download, clear) is an object fed with incoming messages and the
current ``time.monotonic()``; it answers with the messages to send. ``deadline`` says
when to call :meth:`on_tick` if nothing arrives. Tests drive them message by message.

Timeouts and retries are the protocol's (https://mavlink.io/en/services/mission.html):
1500 ms for a protocol step (COUNT, REQUEST_LIST, CLEAR_ALL, final ACK), 250 ms per
item, 5 retries. An upload answers every request, including a repeated one; a download
keeps up to ``window`` item requests in flight (MAVProxy asks for up to 5 at once) and
re-requests each missing item on its own timer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.errors import MissionError, MissionTimeoutError, mission_ack_error
from missions.items import MissionItem, MissionType
from missions.mavlink import item_to_message, message_to_item

#: A pymavlink message object; its fields depend on its type, so it is typed loosely.
Message: TypeAlias = Any
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
REQUEST_TYPES = ("MISSION_REQUEST_INT", "MISSION_REQUEST")
MISSION_MESSAGES = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK",
                              "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM"})


@dataclass(frozen=True, kw_only=True)
class MissionTimeouts:
    """Mission protocol timing.

    Parameters
    ----------
    protocol_s
        Wait for the answer to MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL and
        for the final MISSION_ACK: 1.5 s (MAVLink mission protocol default).
    item_s
        Wait for the next item request (upload) or a requested item (download): 0.25 s
        (MAVLink mission protocol, per item).
    retries
        Resends of one step before giving up: 5 (MAVLink mission protocol).
    window
        Download item requests in flight at once: 5 (as MAVProxy does).
    """

    protocol_s: float = 1.5
    item_s: float = 0.25
    retries: int = 5
    window: int = 5

    def __post_init__(self) -> None:
        if self.protocol_s <= 0 or self.item_s <= 0:
            raise ValueError("mission timeouts must be positive")
        if self.retries < 0 or self.window < 1:
            raise ValueError("retries must be >= 0 and window >= 1")

    def scaled(self, factor: float) -> MissionTimeouts:
        """The same protocol with every timeout multiplied by ``factor`` (tests, speedup)."""
        return MissionTimeouts(protocol_s=self.protocol_s * factor, item_s=self.item_s * factor,
                               retries=self.retries, window=self.window)


def type_name(mission_type: int) -> str:
    try:
        return MissionType(mission_type).name.lower()
    except ValueError:
        return f"mission type {mission_type}"


class Transfer:
    """Common state: target, timing, outcome."""

    kind = "transfer"

    def __init__(self, *, mission_type: int, target: tuple[int, int],
                 timeouts: MissionTimeouts) -> None:
        self.mission_type = int(mission_type)
        self.target = target
        self.timeouts = timeouts
        self.deadline = math.inf
        self.done = False
        self.error: MissionError | None = None
        self.retries_used = 0  # total resends, for reports and benchmarks

    def _fail(self, error: MissionError) -> list[Message]:
        self.done, self.error, self.deadline = True, error, math.inf
        return []

    def _finish(self) -> None:
        self.done, self.deadline = True, math.inf

    def _mine(self, msg: Any) -> bool:
        return getattr(msg, "mission_type", 0) == self.mission_type

    def start(self, now: float) -> list[Message]:  # pragma: no cover - interface
        raise NotImplementedError

    def on_message(self, msg: Any, now: float) -> list[Message]:  # pragma: no cover - interface
        raise NotImplementedError

    def on_tick(self, now: float) -> list[Message]:  # pragma: no cover - interface
        raise NotImplementedError


class Upload(Transfer):
    """MISSION_COUNT, then answer each MISSION_REQUEST_INT(seq), until MISSION_ACK.

    ``unconfirmed`` is True when every item was sent but the final ACK never came
    (the vehicle may have it all): the caller settles this by downloading to compare.
    """

    kind = "upload"

    def __init__(self, items: Sequence[MissionItem], *, mission_type: int = MissionType.MISSION,
                 target: tuple[int, int] = (1, 1), timeouts: MissionTimeouts = MissionTimeouts()) -> None:
        super().__init__(mission_type=mission_type, target=target, timeouts=timeouts)
        self.messages = [item_to_message(it, target=target, seq=i, mission_type=self.mission_type)
                         for i, it in enumerate(items)]
        self.count = len(self.messages)
        self.state = "idle"
        self.attempts = 0
        self.highest = -1  # highest seq requested so far
        self.last_sent = -1
        self.unconfirmed = False
        #: messages that answer another transfer with our ids (a second ground station with
        #: the same sysid/compid hears the vehicle's requests and ACKs to it as ours)
        self.foreign = 0

    def _count_msg(self) -> Message:
        return mavlink.MAVLink_mission_count_message(self.target[0], self.target[1], self.count,
                                                     self.mission_type)

    def start(self, now: float) -> list[Message]:
        self.state = "count"
        self.attempts = 0
        self.deadline = now + self.timeouts.protocol_s
        return [self._count_msg()]

    def on_message(self, msg: Any, now: float) -> list[Message]:
        if self.done or not self._mine(msg):
            return []
        t = msg.get_type()
        if t in REQUEST_TYPES and self.state in ("count", "items"):
            seq = int(msg.seq)
            if not 0 <= seq < self.count:
                return []  # a request from a stale transfer; the vehicle will re-ask
            if seq > self.highest + 1:
                # The vehicle asks for seq 0 first and then for one past what it holds:
                # nothing we sent leads to this request. Answering it would put our item
                # into someone else's transfer (a mix of two missions).
                self.foreign += 1
                return []
            if seq > self.highest:
                self.highest, self.attempts = seq, 0  # progress resets the retry budget
            self.state = "items"
            self.last_sent = seq
            self.deadline = now + self.timeouts.item_s
            return [self.messages[seq]]
        if t == "MISSION_ACK":
            if msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED and self.state == "count":
                # Before its first request the vehicle has nothing of ours to cancel: this is
                # the end of an earlier transfer we abandoned (Ctrl-C), crossing our COUNT.
                return []
            if msg.type == ACCEPTED:
                # Only an ACK after the last item (or for an empty list) ends the upload;
                # an earlier one is a duplicate or a left-over of a previous transfer.
                if self.highest == self.count - 1:
                    self._finish()
                return []
            if msg.type == mavlink.MAV_MISSION_DENIED and self.state == "items":
                # DENIED answers a MISSION_COUNT (PX4, ArduPilot: "busy"); once the vehicle
                # requests our items it is another station's COUNT being refused.
                self.foreign += 1
                return []
            where = (f"at item {self.last_sent} of {self.count}" if self.last_sent >= 0
                     else f"on MISSION_COUNT {self.count}")
            if msg.type == mavlink.MAV_MISSION_NO_SPACE:
                where += f" (the vehicle has room for fewer than {self.count} items)"
            return self._fail(mission_ack_error(
                msg.type, f"vehicle rejected the {type_name(self.mission_type)} upload {where}"))
        return []

    def on_tick(self, now: float) -> list[Message]:
        if self.done or now < self.deadline:
            return []
        self.attempts += 1
        self.retries_used += 1
        if self.attempts > self.timeouts.retries:
            return self._give_up()
        if self.state == "count":
            self.deadline = now + self.timeouts.protocol_s
            return [self._count_msg()]
        # Resend the item last asked for: if it was lost the vehicle takes it now, and if
        # its next request was lost a duplicate makes the vehicle ask again.
        self.deadline = now + self.timeouts.item_s
        return [self.messages[self.last_sent]]

    def _give_up(self) -> list[Message]:
        n = self.timeouts.retries + 1
        kind = type_name(self.mission_type)
        if self.state == "count":
            return self._fail(MissionTimeoutError(
                f"{kind} upload: no item request after MISSION_COUNT ({self.count} items), "
                f"{n} attempts of {self.timeouts.protocol_s:g} s"))
        if self.last_sent == self.count - 1:
            self.unconfirmed = True
            return self._fail(MissionTimeoutError(
                f"{kind} upload: all {self.count} items sent but no MISSION_ACK after {n} attempts"))
        return self._fail(MissionTimeoutError(
            f"{kind} upload stalled: vehicle stopped requesting after item {self.last_sent} "
            f"of {self.count} ({n} attempts)"))


class Download(Transfer):
    """MISSION_REQUEST_LIST, MISSION_COUNT, windowed MISSION_REQUEST_INT, final ACK."""

    kind = "download"

    def __init__(self, *, mission_type: int = MissionType.MISSION, target: tuple[int, int] = (1, 1),
                 timeouts: MissionTimeouts = MissionTimeouts()) -> None:
        super().__init__(mission_type=mission_type, target=target, timeouts=timeouts)
        self.state = "idle"
        self.attempts = 0
        self.count = -1
        self.items: list[MissionItem | None] = []
        self.received = 0
        self.in_flight: dict[int, tuple[float, int]] = {}  # seq -> (deadline, attempts)
        self.next_seq = 0

    @property
    def result(self) -> list[MissionItem]:
        assert self.done and self.error is None
        return [it for it in self.items if it is not None]

    def _list_msg(self) -> Message:
        return mavlink.MAVLink_mission_request_list_message(self.target[0], self.target[1],
                                                            self.mission_type)

    def _request(self, seq: int) -> Message:
        return mavlink.MAVLink_mission_request_int_message(self.target[0], self.target[1], seq,
                                                           self.mission_type)

    def _ack(self) -> Message:
        return mavlink.MAVLink_mission_ack_message(self.target[0], self.target[1], ACCEPTED,
                                                   self.mission_type)

    def start(self, now: float) -> list[Message]:
        self.state = "list"
        self.deadline = now + self.timeouts.protocol_s
        return [self._list_msg()]

    def _fill(self, now: float) -> list[Message]:
        out = []
        while len(self.in_flight) < self.timeouts.window and self.next_seq < self.count:
            seq = self.next_seq
            self.next_seq += 1
            if self.items[seq] is not None:
                continue
            self.in_flight[seq] = (now + self.timeouts.item_s, 0)
            out.append(self._request(seq))
        self._update_deadline()
        return out

    def _update_deadline(self) -> None:
        self.deadline = min((d for d, _ in self.in_flight.values()), default=math.inf)

    def on_message(self, msg: Any, now: float) -> list[Message]:
        if self.done or not self._mine(msg):
            return []
        t = msg.get_type()
        if t == "MISSION_COUNT" and self.state == "list":
            self.count = int(msg.count)
            self.items = [None] * self.count
            if self.count == 0:
                self._finish()
                return [self._ack()]
            self.state = "items"
            return self._fill(now)
        if t in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.state == "items":
            seq = int(msg.seq)
            if not 0 <= seq < self.count or self.items[seq] is not None:
                return []  # duplicate or stray
            self.items[seq] = message_to_item(msg)
            self.received += 1
            self.in_flight.pop(seq, None)
            # Progress shows the vehicle is answering: the retry budget of the items still
            # in flight counts from here (retries are for a silent vehicle, not a lossy one).
            self.in_flight = {s: (dl, 0) for s, (dl, _) in self.in_flight.items()}
            if self.received == self.count:
                self._finish()
                return [self._ack()]
            return self._fill(now)
        if t == "MISSION_ACK" and msg.type != ACCEPTED and self.state in ("list", "items"):
            return self._fail(mission_ack_error(
                msg.type, f"vehicle refused the {type_name(self.mission_type)} download"))
        return []

    def on_tick(self, now: float) -> list[Message]:
        if self.done or now < self.deadline:
            return []
        n = self.timeouts.retries + 1
        kind = type_name(self.mission_type)
        if self.state == "list":
            self.attempts += 1
            self.retries_used += 1
            if self.attempts > self.timeouts.retries:
                return self._fail(MissionTimeoutError(
                    f"{kind} download: no MISSION_COUNT after {n} MISSION_REQUEST_LIST "
                    f"of {self.timeouts.protocol_s:g} s"))
            self.deadline = now + self.timeouts.protocol_s
            return [self._list_msg()]
        out = []
        for seq, (dl, attempts) in sorted(self.in_flight.items()):
            if dl > now:
                continue
            if attempts + 1 > self.timeouts.retries:
                return self._fail(MissionTimeoutError(
                    f"{kind} download stalled: no answer for item {seq} after {n} requests "
                    f"({self.received} of {self.count} items received)"))
            self.in_flight[seq] = (now + self.timeouts.item_s, attempts + 1)
            self.retries_used += 1
            out.append(self._request(seq))
        self._update_deadline()
        return out


class Clear(Transfer):
    """MISSION_CLEAR_ALL until MISSION_ACK."""

    kind = "clear"

    def __init__(self, *, mission_type: int = MissionType.MISSION, target: tuple[int, int] = (1, 1),
                 timeouts: MissionTimeouts = MissionTimeouts()) -> None:
        super().__init__(mission_type=mission_type, target=target, timeouts=timeouts)
        self.attempts = 0

    def _clear_msg(self) -> Message:
        return mavlink.MAVLink_mission_clear_all_message(self.target[0], self.target[1],
                                                         self.mission_type)

    def start(self, now: float) -> list[Message]:
        self.deadline = now + self.timeouts.protocol_s
        return [self._clear_msg()]

    def on_message(self, msg: Any, now: float) -> list[Message]:
        if self.done or not self._mine(msg) or msg.get_type() != "MISSION_ACK":
            return []
        if msg.type == ACCEPTED:
            self._finish()
            return []
        return self._fail(mission_ack_error(
            msg.type, f"vehicle refused to clear its {type_name(self.mission_type)}"))

    def on_tick(self, now: float) -> list[Message]:
        if self.done or now < self.deadline:
            return []
        self.attempts += 1
        self.retries_used += 1
        if self.attempts > self.timeouts.retries:
            return self._fail(MissionTimeoutError(
                f"{type_name(self.mission_type)} clear: no MISSION_ACK after "
                f"{self.timeouts.retries + 1} MISSION_CLEAR_ALL"))
        self.deadline = now + self.timeouts.protocol_s
        return [self._clear_msg()]
