"""Telemetry amplification (issue 25): one HEARTBEAT from each of 1,000 spoofed loopback
source ports. Before: about 33 datagrams back per datagram sent in 3 s (263 ports
answered, ~26 telemetry datagrams per second each; a signing vehicle streamed to
unsigned peers alike, 32.6). After: at most ``max_peers`` (4) peers are answered, only
after a valid message (with signing, a signed one), so the factor is below 1; a signing
vehicle answers unsigned sources with at most HINTS_PER_S signed HEARTBEATs in all.

Loopback only, 1,000 datagrams out, a 3 s window (see ``_amplification``).
"""

from __future__ import annotations

import asyncio
import socket
import time

import numpy as np
import pytest

from sitl import emulator
from sitl.emulator.endpoint import HINTS_PER_S, MAX_PEERS
from tests.hardening._amplification import heartbeat, measure_async

KEY = bytes(range(32))
WINDOW_S = 3.0


async def test_a_thousand_spoofed_heartbeats_get_less_back_than_they_send():
    a = await measure_async(1000, WINDOW_S)
    print(a)
    assert a.ports_answered <= MAX_PEERS, a
    assert a.factor < 1.0, a


async def test_a_signing_vehicle_streams_nothing_to_unsigned_peers():
    a = await measure_async(1000, WINDOW_S, signing_key=KEY)
    print(a)
    # only the rate-limited signed HEARTBEAT hints (so a real GCS can say "wrong key")
    assert a.back <= HINTS_PER_S * (WINDOW_S + 1), a


async def test_a_replayed_signed_heartbeat_makes_one_peer_only():
    a = await measure_async(1000, WINDOW_S, signing_key=KEY, sender_key=KEY)
    print(a)
    assert a.ports_answered <= 1 + HINTS_PER_S * (WINDOW_S + 1), a
    assert a.factor < 1.0, a


async def _recv_count(sock: socket.socket, window_s: float) -> int:
    sock.setblocking(False)
    n = 0
    t_end = time.monotonic() + window_s
    loop = asyncio.get_running_loop()
    while time.monotonic() < t_end:
        try:
            await asyncio.wait_for(loop.sock_recv(sock, 4096), timeout=max(0.01, t_end - time.monotonic()))
            n += 1
        except TimeoutError:
            break
    return n


async def test_garbage_makes_no_peer_and_a_first_ground_station_keeps_its_stream():
    emu = emulator.Emulator(emulator.EmulatorConfig(), ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    junk = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(50)]
    try:
        port = emu.addresses[0][1]
        ep = emu.endpoints[0]
        for s in junk[:25]:
            s.sendto(b"\xfd\x09garbage that is not MAVLink", ("127.0.0.1", port))
        gcs.sendto(heartbeat(), ("127.0.0.1", port))
        t_end = time.monotonic() + 5.0
        while len(ep.peers) < 1:
            assert time.monotonic() < t_end, "the ground station never became a peer"
            await asyncio.sleep(0.02)
        assert len(ep.peers) == 1, ep.peers  # garbage made none
        for s in junk[25:]:  # a flood of valid heartbeats fills the other slots, no more
            s.sendto(heartbeat(), ("127.0.0.1", port))
        t_end = time.monotonic() + 5.0
        while ep.refused_peers < 50 - 25 - (MAX_PEERS - 1):
            assert time.monotonic() < t_end, f"refused {ep.refused_peers}, peers {len(ep.peers)}"
            await asyncio.sleep(0.02)
        assert len(ep.peers) == MAX_PEERS
        assert gcs.getsockname() in ep.peers
        assert await _recv_count(gcs, 1.0) > 5, "the first ground station lost its telemetry"
    finally:
        gcs.close()
        for s in junk:
            s.close()
        await emu.stop()


@pytest.mark.parametrize("bad", [0, -1, 5000])
def test_max_peers_is_checked(bad):
    with pytest.raises(ValueError, match="max_peers"):
        emulator.EmulatorConfig(max_peers=bad)
