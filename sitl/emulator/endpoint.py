"""UDP endpoints named by URL, each with its own codec and lossy-link shim.

``udpin:HOST:PORT`` binds and answers the peers heard from in the last ``peer_timeout_s``:
at most ``max_peers`` of them (first come), and only peers that sent a valid MAVLink
message (good CRC; with signing, a good signature). A datagram of garbage, or an unsigned
HEARTBEAT to a signing vehicle, gets nothing back: without this, one spoofed HEARTBEAT
per source port bought about 30 telemetry datagrams back in 3 s (issue 25);
``udpout:HOST:PORT`` sends to a fixed address (and hears whatever comes back). MAVSDK-style
``udpin://`` / ``udpout://`` and mavutil's ``udp:`` (= udpin) are accepted too.
"""

from __future__ import annotations

import asyncio
import errno
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.emulator.codec import make_codec
from sitl.emulator.lossy import LossyLink

#: Peers one ``udpin`` endpoint streams telemetry to: a ground station, a companion
#: computer, a second GCS and a logger. PX4 streams each MAVLink instance to one remote.
MAX_PEERS = 4
#: A peer silent this long (three missed 1 Hz HEARTBEATs) gives its slot to a new one.
IDLE_PEER_S = 3.0
#: Signed HEARTBEATs per second sent, in all, to sources whose messages failed the
#: signature check (see ``UdpEndpoint._send_hint``).
HINTS_PER_S = 2


class EndpointError(OSError):
    """An endpoint could not be opened (bad URL, port in use); the message says which."""


@dataclass(frozen=True)
class EndpointUrl:
    mode: str  # "in" | "out"
    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> EndpointUrl:
        scheme, sep, rest = text.partition(":")
        if not sep:
            raise EndpointError(f"{text}: endpoint must look like udpin:HOST:PORT or udpout:HOST:PORT")
        rest = rest.removeprefix("//")
        modes = {"udpin": "in", "udp": "in", "udpout": "out"}
        if scheme not in modes:
            raise EndpointError(f"{text}: unsupported scheme {scheme!r} (use udpin: or udpout:)")
        host, sep, port_text = rest.rpartition(":")
        if not sep or not host:
            raise EndpointError(f"{text}: endpoint needs HOST:PORT")
        try:
            port = int(port_text)
        except ValueError:
            raise EndpointError(f"{text}: port {port_text!r} is not a number") from None
        if not 0 <= port <= 65535 or (modes[scheme] == "out" and port == 0):
            raise EndpointError(f"{text}: port {port} out of range")
        return cls(modes[scheme], host, port)

    def __str__(self) -> str:
        return f"udp{self.mode}:{self.host}:{self.port}"


class _Writer:
    """The codec's ``file``: packed bytes go through the outgoing shim to the peers."""

    def __init__(self, endpoint: UdpEndpoint) -> None:
        self._endpoint = endpoint

    def write(self, data: bytes) -> None:
        self._endpoint._send_datagram(bytes(data))


class UdpEndpoint(asyncio.DatagramProtocol):
    """One UDP endpoint of the vehicle (also the ``link`` key of replies)."""

    def __init__(self, url: EndpointUrl, *, sysid: int, compid: int,
                 on_message: Callable[[UdpEndpoint, mav.MAVLink_message], None],
                 signing_key: bytes | None = None, link_id: int = 0,
                 drop: float = 0.0, duplicate: float = 0.0, reorder: float = 0.0,
                 rng: np.random.Generator | None = None, peer_timeout_s: float = 10.0,
                 max_peers: int = MAX_PEERS,
                 hint: Callable[[], mav.MAVLink_message] | None = None) -> None:
        self.url = url
        self._hint = hint
        self._hints_sent: dict[tuple, float] = {}
        self._signing = signing_key is not None
        self.max_peers = max_peers
        self._from: tuple | None = None  # source of the datagram being parsed
        self.refused_peers = 0  # sources that sent valid messages while max_peers were live
        self.codec = make_codec(_Writer(self), sysid=sysid, compid=compid,
                                signing_key=signing_key, link_id=link_id)
        rng_in, rng_out = (rng or np.random.default_rng(0)).spawn(2)  # seeded: reproducible
        self.incoming = LossyLink(drop=drop, duplicate=duplicate, reorder=reorder, rng=rng_in)
        self.outgoing = LossyLink(drop=drop, duplicate=duplicate, reorder=reorder, rng=rng_out)
        self._on_message = on_message
        self._peer_timeout_s = peer_timeout_s
        self._peers: dict[tuple, float] = {}
        self.transport: asyncio.DatagramTransport | None = None
        self.rejected = 0  # messages refused (bad signature, unsigned, CRC)
        self.received = 0

    # -- lifecycle -------------------------------------------------------------------
    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            if self.url.mode == "in":
                await loop.create_datagram_endpoint(lambda: self,
                                                    local_addr=(self.url.host, self.url.port))
            else:
                await loop.create_datagram_endpoint(lambda: self,
                                                    remote_addr=(self.url.host, self.url.port))
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                raise EndpointError(f"{self.url}: port {self.url.port} is already in use") from None
            raise EndpointError(f"{self.url}: {e.strerror or e}") from None

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None

    @property
    def local_address(self) -> tuple[str, int]:
        assert self.transport is not None
        return self.transport.get_extra_info("sockname")[:2]

    # -- asyncio callbacks -----------------------------------------------------------
    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[override]
        now = time.monotonic()
        self._from = addr if self.url.mode == "in" else None
        for datagram in self.incoming.push(data, now):
            self._parse(datagram)

    def error_received(self, exc: Exception) -> None:  # e.g. ICMP port unreachable on udpout
        pass

    # -- traffic ---------------------------------------------------------------------
    def send(self, msg: mav.MAVLink_message) -> None:
        if self.transport is not None:
            self.codec.send(msg)

    def poll(self, now: float) -> None:
        """Release held (reordered) datagrams in both directions."""
        for datagram in self.incoming.flush(now):
            self._parse(datagram)
        for datagram in self.outgoing.flush(now):
            self._sendto(datagram, now)

    def _parse(self, datagram: bytes) -> None:
        msgs = self.codec.parse_buffer(datagram) or []
        if self.url.mode == "in":
            # a datagram is whole: a torn frame from one source must not swallow the next
            # source's datagram (the codec is shared by every peer of the endpoint)
            self.codec.buf = bytearray()
            self.codec.buf_index = 0
            self.codec.expected_length = mav.HEADER_LEN_V1 + 2
        for msg in msgs:
            if msg.get_type() in ("BAD_DATA", "UNKNOWN"):
                self.rejected += msg.get_type() == "BAD_DATA"
                if getattr(msg, "reason", "") == "Invalid signature":
                    self._send_hint(time.monotonic())
                continue
            if self._signing and not msg.get_signed():
                continue  # e.g. RADIO_STATUS, accepted unsigned: it does not make a peer
            self.received += 1
            self._admit(time.monotonic())
            self._on_message(self, msg)

    def _admit(self, now: float) -> None:
        """The source of a valid message becomes (or stays) a peer, up to ``max_peers``."""
        addr = self._from
        if addr is None:
            return
        if addr not in self._peers:
            self._expire(now)
            if len(self._peers) >= self.max_peers:
                # A ground station that reconnects (every `uavplan upload` opens a new
                # port) must not wait for peer_timeout_s: the quietest peer gives its slot
                # up once it has missed three 1 Hz heartbeats. A live peer never does, so a
                # flood cannot push out the ground station that is flying.
                quiet, t = min(self._peers.items(), key=lambda kv: kv[1])
                if now - t <= IDLE_PEER_S:
                    self.refused_peers += 1
                    return
                del self._peers[quiet]
        self._peers[addr] = now

    def _send_hint(self, now: float) -> None:
        """One signed HEARTBEAT to a source whose message failed the signature check, so
        that its ground station can say "wrong key" or "the vehicle signs" rather than "no
        vehicle": at most one per source per ``peer_timeout_s`` and HINTS_PER_S in all, so
        a flood gets back less than it sends."""
        addr = self._from
        if addr is None or self._hint is None or self.transport is None or addr in self._peers:
            return
        for a in [a for a, t in self._hints_sent.items() if now - t > self._peer_timeout_s]:
            del self._hints_sent[a]
        recent = sum(1 for t in self._hints_sent.values() if now - t < 1.0)
        if addr in self._hints_sent or recent >= HINTS_PER_S or len(self._hints_sent) >= 4 * HINTS_PER_S * 60:
            return
        self._hints_sent[addr] = now
        self.transport.sendto(self._hint().pack(self.codec), addr)

    def _expire(self, now: float) -> None:
        stale = [a for a, t in self._peers.items() if now - t > self._peer_timeout_s]
        for a in stale:
            del self._peers[a]

    @property
    def peers(self) -> tuple[tuple, ...]:
        return tuple(self._peers)

    def _send_datagram(self, data: bytes) -> None:
        now = time.monotonic()
        for datagram in self.outgoing.push(data, now):
            self._sendto(datagram, now)

    def _sendto(self, datagram: bytes, now: float) -> None:
        if self.transport is None:
            return
        if self.url.mode == "out":
            self.transport.sendto(datagram)
            return
        self._expire(now)
        for addr in self._peers:
            self.transport.sendto(datagram, addr)
