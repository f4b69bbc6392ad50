"""Vehicle side of the MAVLink mission protocol as a state machine without sockets.

``MissionServer.handle(msg, src=..., link=..., now=...)`` takes one received message and
returns the replies; ``poll(now)`` returns re-requests whose 250 ms timer ran out. Times are
``time.monotonic()`` seconds supplied by the caller, so tests drive every path directly.

Protocol (https://mavlink.io/en/services/mission.html), one store per mission type
(MISSION, FENCE, RALLY):

* upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) .. (n-1), each answered by MISSION_ITEM_INT
  (a MISSION_ITEM is taken too), then MISSION_ACK ACCEPTED. A duplicate or out-of-order item
  gets a re-request of the expected seq; a missing item is re-requested after
  ``item_timeout_s`` up to ``item_retries`` times, then the upload is cancelled. The stored
  mission is replaced only when the new one is complete.
* download: MISSION_REQUEST_LIST -> MISSION_COUNT; every MISSION_REQUEST_INT / MISSION_REQUEST
  is answered on its own (any order, several at once, repeats), past the end with
  MISSION_ACK INVALID_SEQUENCE.
* MISSION_CLEAR_ALL, MISSION_SET_CURRENT.

One upload at a time (as PX4 and ArduPilot serve it, see ``MissionServer._busy``): a
MISSION_COUNT from another sysid/compid during an upload, or from the same one after its
first item, is answered MISSION_ACK DENIED and the upload under way goes on. A repeated
item that differs from the one stored for its seq means two senders share one sysid/compid
(two ground stations with the same ids): the upload is cancelled, the old store kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mav

from missions.items import (
    FENCE_COMMANDS,
    GLOBAL_FRAMES,
    RALLY_COMMANDS,
    Cmd,
    Frame,
    MissionItem,
    MissionType,
)
from missions.mavlink import enum_name, item_to_float_message, item_to_message, message_to_item

_ENC = mav.MAVLink(None)  # encoder only: *_encode builds message objects, no I/O

MISSION_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)
_SUPPORTED_FRAMES = frozenset(GLOBAL_FRAMES | {Frame.MISSION})
_POLYGON_VERTICES = (Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_CIRCLES = (Cmd.NAV_FENCE_CIRCLE_INCLUSION, Cmd.NAV_FENCE_CIRCLE_EXCLUSION)


@dataclass(frozen=True)
class Outgoing:
    """A message to send: on ``link`` (where the request came from), or on all if None."""

    msg: mav.MAVLink_message
    link: Hashable | None = None


@dataclass
class _Upload:
    partner: tuple[int, int]
    link: Hashable | None
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0
    retries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


def validate_item(item: MissionItem, mission_type: int) -> int:
    """MAV_MISSION_RESULT for one uploaded item (ACCEPTED when it can be stored)."""
    if item.frame not in _SUPPORTED_FRAMES:
        return mav.MAV_MISSION_UNSUPPORTED_FRAME
    cmd = item.command
    if mission_type == MissionType.FENCE and cmd not in FENCE_COMMANDS:
        return mav.MAV_MISSION_UNSUPPORTED
    if mission_type == MissionType.RALLY and cmd not in RALLY_COMMANDS:
        return mav.MAV_MISSION_UNSUPPORTED
    if mission_type == MissionType.MISSION and (cmd in FENCE_COMMANDS or cmd in RALLY_COMMANDS):
        return mav.MAV_MISSION_UNSUPPORTED
    if cmd in _POLYGON_VERTICES and not item.param1 >= 3:
        return mav.MAV_MISSION_INVALID_PARAM1  # polygon vertex count
    if cmd in _CIRCLES and not item.param1 > 0:
        return mav.MAV_MISSION_INVALID_PARAM1  # circle radius
    if item.frame in GLOBAL_FRAMES:
        if not -90.0 <= item.x <= 90.0:
            return mav.MAV_MISSION_INVALID_PARAM5_X
        if not -180.0 <= item.y <= 180.0:
            return mav.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(item.z):
        return mav.MAV_MISSION_INVALID_PARAM7
    return mav.MAV_MISSION_ACCEPTED


class MissionServer:
    """Mission, fence and rally stores plus the vehicle side of the transfer protocol.

    Parameters
    ----------
    item_timeout_s, item_retries
        Re-request a missing upload item after ``item_timeout_s`` up to ``item_retries``
        times, then answer MISSION_ACK OPERATION_CANCELLED and keep the old store.
    max_items
        Capacity of each store (MISSION_COUNT above it: MISSION_ACK NO_SPACE).
    reject_item
        Fault injection ``(seq, MAV_MISSION_RESULT)``: that item is answered with that code.
    on_statustext
        Called with (severity, text) for events worth a STATUSTEXT.
    home_item
        ArduPilot's convention when given: MISSION item 0 is the home position. Whatever
        an upload puts at seq 0 is replaced by ``home_item()`` (a downloaded mission shows
        the vehicle's home there), and flying starts at seq 1. PX4 stores the list as sent.
    """

    def __init__(self, *, item_timeout_s: float = 0.25, item_retries: int = 5,
                 max_items: int = 10000, reject_item: tuple[int, int] | None = None,
                 on_statustext: Callable[[int, str], None] | None = None,
                 home_item: Callable[[], MissionItem] | None = None) -> None:
        self.home_item = home_item
        self.item_timeout_s = item_timeout_s
        self.item_retries = item_retries
        self.max_items = max_items
        self.reject_item = reject_item
        self._statustext = on_statustext or (lambda severity, text: None)
        self.stores: dict[int, tuple[MissionItem, ...]] = {int(t): () for t in MISSION_TYPES}
        #: index of the MISSION item being flown (MISSION_CURRENT.seq)
        self.current = 0
        #: bumped whenever the MISSION store is replaced or cleared (the executor restarts)
        self.generation = 0
        self._upload: _Upload | None = None
        self._completed: tuple[tuple[int, int], int, int] | None = None  # partner, type, count

    # -- queries ---------------------------------------------------------------------
    def items(self, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
        return self.stores[int(mission_type)]

    @property
    def first_item(self) -> int:
        """The first MISSION item to fly: 1 when seq 0 is home (ArduPilot), else 0."""
        return 1 if self.home_item is not None and len(self.stores[MissionType.MISSION]) > 1 else 0

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    @property
    def upload_progress(self) -> tuple[int, int] | None:
        """(items received, items announced) of the upload under way; None without one."""
        up = self._upload
        return None if up is None else (up.expected, up.count)

    # -- input -----------------------------------------------------------------------
    def handle(self, msg: mav.MAVLink_message, *, src: tuple[int, int],
               link: Hashable | None = None, now: float) -> list[Outgoing]:
        """Replies to one received message (empty for messages that are not ours)."""
        kind = msg.get_type()
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
        }.get(kind)
        if handler is None:
            return []
        return handler(msg, src, link, now)

    def poll(self, now: float) -> list[Outgoing]:
        """Re-request the expected item when its timer ran out; cancel after the last retry."""
        up = self._upload
        if up is None or now < up.deadline:
            return []
        if up.retries >= self.item_retries:
            self._upload = None
            self._statustext(mav.MAV_SEVERITY_WARNING,
                             f"mission upload cancelled: no item {up.expected} after "
                             f"{up.retries} re-requests")
            return [self._ack(up.partner, mav.MAV_MISSION_OPERATION_CANCELLED, up.mission_type,
                              up.link)]
        up.retries += 1
        return [self._request(up, now)]

    # -- upload ----------------------------------------------------------------------
    def _on_count(self, msg, src, link, now) -> list[Outgoing]:
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self.stores:
            return [self._ack(src, mav.MAV_MISSION_UNSUPPORTED, mtype, link)]
        up = self._upload
        if up is not None and (up.partner != src or up.expected > 0):
            return self._busy(up, src, mtype, link)
        if msg.count > self.max_items:
            self._upload = None
            # as PX4 says why: the ACK code alone does not tell the capacity (50 chars max)
            self._statustext(mav.MAV_SEVERITY_CRITICAL,
                             f"Mission rejected: {msg.count} items > capacity {self.max_items}")
            return [self._ack(src, mav.MAV_MISSION_NO_SPACE, mtype, link)]
        if msg.count == 0:
            self._upload = None
            self._replace(mtype, ())
            self._completed = (src, mtype, 0)
            return [self._ack(src, mav.MAV_MISSION_ACCEPTED, mtype, link)]
        self._upload = _Upload(partner=src, link=link, mission_type=mtype, count=msg.count)
        self._completed = None
        return [self._request(self._upload, now)]

    def _busy(self, up: _Upload, src: tuple[int, int], mtype: int, link: Hashable | None) -> list[Outgoing]:
        """Refuse a MISSION_COUNT during an upload; the upload under way goes on.

        One mission transaction at a time, as real autopilots serve it:

        * PX4 (``MavlinkMissionManager::handle_mission_count``, src/modules/mavlink/
          mavlink_mission.cpp): a MISSION_COUNT from another partner while receiving, or
          over another MAVLink instance, is answered MAV_MISSION_ERROR to its sender; one
          from the partner itself after items have arrived ("busy, already receiving seq
          N") gets MAV_MISSION_ERROR and the STATUSTEXT "WPM: REJ. CMD: Busy", and the
          transfer continues; before any item it is taken as a lost request (seq 0 again).
        * ArduPilot (``MissionItemProtocol::handle_mission_count``, libraries/GCS_MAVLink/
          MissionItemProtocol.cpp): another sysid/compid while receiving gets
          MAV_MISSION_DENIED; the same one may restart.

        Here: another partner, or the partner after its first item, gets
        MAV_MISSION_DENIED (ArduPilot's code, PX4's rule) and a STATUSTEXT. A MISSION_COUNT
        from the same sysid/compid mid-transfer is, more often than a confused sender, a
        second ground station configured with the same ids (two ``uavplan upload`` at
        once): restarting for it would mix its items into the transfer under way, as both
        answer the same item requests.
        """
        self._statustext(mav.MAV_SEVERITY_CRITICAL,
                         f"Mission upload busy: receiving item {up.expected}/{up.count}")
        return [self._ack(src, mav.MAV_MISSION_DENIED, mtype, link)]

    def _on_item(self, msg, src, link, now) -> list[Outgoing]:
        mtype = int(getattr(msg, "mission_type", 0))
        up = self._upload
        if up is None or up.partner != src:
            done = self._completed
            if done is not None and done[0] == src and done[1] == mtype and msg.seq < done[2]:
                # our final ACK was lost and the sender repeats an item: ACK again
                return [self._ack(src, mav.MAV_MISSION_ACCEPTED, mtype, link)]
            return []
        item = message_to_item(msg)
        if (mtype == up.mission_type and msg.seq < up.expected
                and not item.same_as(up.items[msg.seq])):
            # A repeat that differs from what arrived: two senders share the partner's
            # sysid/compid and both answer our requests. Take neither (a mix of two lists
            # is no one's mission); both see the cancel and the old store stays.
            self._upload = None
            self._statustext(mav.MAV_SEVERITY_CRITICAL,
                             f"Mission upload cancelled: two senders for item {msg.seq}")
            return [self._ack(src, mav.MAV_MISSION_OPERATION_CANCELLED, mtype, link)]
        if mtype != up.mission_type or msg.seq != up.expected:
            return [self._request(up, now)]  # duplicate / out of order: ask for what we need
        code = validate_item(item, mtype)
        if self.reject_item is not None and self.reject_item[0] == msg.seq:
            code = self.reject_item[1]
        if code != mav.MAV_MISSION_ACCEPTED:
            self._upload = None
            name = enum_name("MAV_MISSION_RESULT", code) or code
            self._statustext(mav.MAV_SEVERITY_WARNING, f"mission item {msg.seq} rejected ({name})")
            return [self._ack(src, code, mtype, link)]
        up.items.append(item)
        up.retries = 0
        if up.expected < up.count:
            return [self._request(up, now)]
        self._upload = None
        if mtype == MissionType.MISSION and self.home_item is not None:
            up.items[0] = self.home_item()  # ArduPilot: seq 0 is home, whatever was sent
        self._replace(mtype, tuple(up.items))
        self._completed = (src, mtype, up.count)
        self._statustext(mav.MAV_SEVERITY_INFO,
                         f"{MissionType(mtype).name.lower()} uploaded: {up.count} items")
        return [self._ack(src, mav.MAV_MISSION_ACCEPTED, mtype, link)]

    def _on_ack(self, msg, src, link, now) -> list[Outgoing]:
        up = self._upload
        if up is not None and up.partner == src and msg.type != mav.MAV_MISSION_ACCEPTED:
            self._upload = None  # the sender gave up: keep the old store
        return []

    # -- download --------------------------------------------------------------------
    def _on_request_list(self, msg, src, link, now) -> list[Outgoing]:
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self.stores:
            return [self._ack(src, mav.MAV_MISSION_UNSUPPORTED, mtype, link)]
        count = len(self.stores[mtype])
        return [Outgoing(_ENC.mission_count_encode(src[0], src[1], count, mtype), link)]

    def _on_request(self, msg, src, link, now) -> list[Outgoing]:
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in self.stores:
            return [self._ack(src, mav.MAV_MISSION_UNSUPPORTED, mtype, link)]
        store = self.stores[mtype]
        if not 0 <= msg.seq < len(store):
            return [self._ack(src, mav.MAV_MISSION_INVALID_SEQUENCE, mtype, link)]
        make = item_to_message if msg.get_type() == "MISSION_REQUEST_INT" else item_to_float_message
        return [Outgoing(make(store[msg.seq], target=src), link)]

    # -- other -----------------------------------------------------------------------
    def _on_clear_all(self, msg, src, link, now) -> list[Outgoing]:
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype == mav.MAV_MISSION_TYPE_ALL:
            for t in self.stores:
                self._replace(t, ())
        elif mtype in self.stores:
            self._replace(mtype, ())
        else:
            return [self._ack(src, mav.MAV_MISSION_UNSUPPORTED, mtype, link)]
        if self._upload is not None and self._upload.partner == src:
            self._upload = None
        return [self._ack(src, mav.MAV_MISSION_ACCEPTED, mtype, link)]

    def _on_set_current(self, msg, src, link, now) -> list[Outgoing]:
        if not self.set_current(msg.seq):
            self._statustext(mav.MAV_SEVERITY_WARNING,
                             f"set current: no mission item {msg.seq}")
        return [Outgoing(self.mission_current_msg())]

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current MISSION item (False if there is no such item)."""
        if 0 <= seq < len(self.stores[MissionType.MISSION]):
            self.current = max(seq, self.first_item)  # ArduPilot never flies home (seq 0)
            return True
        return False

    def mission_current_msg(self, *, state: int | None = None, in_mission_mode: bool = False
                            ) -> mav.MAVLink_message:
        total = len(self.stores[MissionType.MISSION])
        if state is None:
            state = mav.MISSION_STATE_NO_MISSION if total == 0 else mav.MISSION_STATE_NOT_STARTED
        return _ENC.mission_current_encode(self.current, total, state, int(in_mission_mode))

    # -- helpers ---------------------------------------------------------------------
    def _replace(self, mtype: int, items: tuple[MissionItem, ...]) -> None:
        self.stores[mtype] = items
        if mtype == MissionType.MISSION:
            self.current = self.first_item
            self.generation += 1

    def _request(self, up: _Upload, now: float) -> Outgoing:
        up.deadline = now + self.item_timeout_s
        return Outgoing(_ENC.mission_request_int_encode(up.partner[0], up.partner[1],
                                                        up.expected, up.mission_type), up.link)

    @staticmethod
    def _ack(target: tuple[int, int], code: int, mtype: int, link: Hashable | None) -> Outgoing:
        return Outgoing(_ENC.mission_ack_encode(target[0], target[1], code, mtype), link)
