"""UDP endpoints named by URL, each with its own codec and lossy-link shim.

``udpin:HOST:PORT`` binds and answers every peer heard from in the last ``peer_timeout_s``;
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
                 rng: np.random.Generator | None = None, peer_timeout_s: float = 10.0) -> None:
        self.url = url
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
        if self.url.mode == "in":
            self._peers[addr] = now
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
        for msg in msgs:
            if msg.get_type() in ("BAD_DATA", "UNKNOWN"):
                self.rejected += msg.get_type() == "BAD_DATA"
                continue
            self.received += 1
            self._on_message(self, msg)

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
        stale = [a for a, t in self._peers.items() if now - t > self._peer_timeout_s]
        for a in stale:
            del self._peers[a]
        for addr in self._peers:
            self.transport.sendto(datagram, addr)
