"""Telemetry amplification of the emulator, measured (issue 25).

``measure(n_ports, window_s)`` starts an emulator on ``udpin:127.0.0.1:0``, sends one
HEARTBEAT from each of ``n_ports`` UDP sockets (distinct source ports, as a spoofing
attacker would), then counts every datagram that comes back to those sockets during
``window_s`` seconds. The factor is datagrams back per datagram sent. Traffic is
loopback only and bounded in count (``n_ports`` datagrams out) and time (``window_s``).

``python -m groundstation.experiments.hostile.amplification [N] [WINDOW_S]`` (or
``python -m tests.hardening._amplification``) prints the figures.
"""

from __future__ import annotations

import asyncio
import selectors
import socket
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav


@dataclass(frozen=True)
class Amplification:
    sent: int
    back: int
    ports_answered: int
    window_s: float

    @property
    def factor(self) -> float:
        return self.back / self.sent if self.sent else 0.0

    def __str__(self) -> str:
        return (f"{self.sent} datagrams sent from {self.sent} source ports -> {self.back} back to "
                f"{self.ports_answered} of them in {self.window_s:g} s: factor {self.factor:.2f}")


def heartbeat(signing_key: bytes | None = None) -> bytes:
    enc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    if signing_key is not None:
        enc.signing.secret_key = signing_key
        enc.signing.link_id = 0
        enc.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        enc.signing.sign_outgoing = True
    return enc.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(enc)


def _blast_and_count(port: int, n_ports: int, window_s: float, payload: bytes) -> tuple[int, int]:
    socks = []
    sel = selectors.DefaultSelector()
    try:
        for _ in range(n_ports):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            socks.append(s)
            sel.register(s, selectors.EVENT_READ)
        for s in socks:
            s.sendto(payload, ("127.0.0.1", port))
        back = 0
        answered: set[int] = set()
        t_end = time.monotonic() + window_s
        while (left := t_end - time.monotonic()) > 0:
            for key, _ in sel.select(timeout=min(left, 0.1)):
                rs = key.fileobj
                assert isinstance(rs, socket.socket)
                while True:
                    try:
                        rs.recv(4096)
                    except BlockingIOError:
                        break
                    back += 1
                    answered.add(id(rs))
        return back, len(answered)
    finally:
        for s in socks:
            sel.unregister(s)
            s.close()


async def measure_async(n_ports: int = 1000, window_s: float = 3.0, *, signing_key: bytes | None = None,
                        sender_key: bytes | None = None, **config: Any) -> Amplification:
    from sitl import emulator

    cfg = emulator.EmulatorConfig(signing_key=signing_key, **config)
    emu = emulator.Emulator(cfg, ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    try:
        port = emu.addresses[0][1]
        back, answered = await asyncio.to_thread(_blast_and_count, port, n_ports, window_s, heartbeat(sender_key))
    finally:
        await emu.stop()
    return Amplification(n_ports, back, answered, window_s)


def measure(n_ports: int = 1000, window_s: float = 3.0, **kw: Any) -> Amplification:
    return asyncio.run(measure_async(n_ports, window_s, **kw))


def main(argv: list[str]) -> None:
    n = int(argv[0]) if argv else 1000
    w = float(argv[1]) if len(argv) > 1 else 3.0
    key = bytes(range(32))
    for label, kw in (("unsigned vehicle, unsigned heartbeats:", {}),
                      ("signing vehicle, unsigned heartbeats: ", {"signing_key": key}),
                      ("signing vehicle, signed heartbeats:   ", {"signing_key": key, "sender_key": key})):
        sys.stdout.write(f"{label} {measure(n, w, **kw)}\n")


if __name__ == "__main__":
    main(sys.argv[1:])
