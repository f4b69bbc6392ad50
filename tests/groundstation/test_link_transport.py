"""Connection URLs, TCP/UDP transports, signing keys, telemetry folding (no emulator)."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.connection import Connection
from groundstation.link.errors import ConnectionUrlError, SigningError
from groundstation.link.flight import format_status
from groundstation.link.signing import ENV_VAR, SigningKey, resolve_key
from groundstation.link.telemetry import Telemetry
from groundstation.link.transport import Endpoint, open_transport, parse_url
from missions.mavlink import mode_name, set_mode_params


@pytest.mark.parametrize("url, expect", [
    ("udpin:0.0.0.0:14550", Endpoint(scheme="udpin", host="0.0.0.0", port=14550)),
    ("udp://:14540", Endpoint(scheme="udpin", host="0.0.0.0", port=14540)),
    ("udpout:127.0.0.1:14550", Endpoint(scheme="udpout", host="127.0.0.1", port=14550)),
    ("tcp:localhost:5760", Endpoint(scheme="tcp", host="localhost", port=5760)),
    ("tcpin:0.0.0.0:0", Endpoint(scheme="tcpin", host="0.0.0.0", port=0)),
    ("serial:/dev/ttyUSB0:921600", Endpoint(scheme="serial", device="/dev/ttyUSB0", baud=921600)),
    ("serial:/dev/ttyACM0", Endpoint(scheme="serial", device="/dev/ttyACM0", baud=57600)),
])
def test_parse_url(url, expect):
    assert parse_url(url) == expect


@pytest.mark.parametrize("url", ["14550", "http://x:1", "udpout:host", "udpout:h:0", "udpin:h:70000",
                                 "serial:"])
def test_parse_url_rejects_with_one_line(url):
    with pytest.raises(ConnectionUrlError) as e:
        parse_url(url)
    assert url in str(e.value) and "\n" not in str(e.value)


async def test_udp_port_in_use_is_a_clear_error():
    got = []
    a = await open_transport("udpin:127.0.0.1:0", got.append)
    try:
        with pytest.raises(ConnectionUrlError, match="cannot open"):
            await open_transport(f"udpin:127.0.0.1:{a.local_port}", got.append)
    finally:
        await a.close()


async def test_tcp_transport_both_ways_and_reconnect(monkeypatch):
    from groundstation.link import transport

    monkeypatch.setattr(transport.TcpTransport, "RECONNECT_S", 0.05)
    srv_rx: list[bytes] = []
    cli_rx: list[bytes] = []
    server = await open_transport("tcpin:127.0.0.1:0", srv_rx.append)
    port = server._server.sockets[0].getsockname()[1]
    client = await open_transport(f"tcp:127.0.0.1:{port}", cli_rx.append)
    try:
        await asyncio.sleep(0.05)
        client.send(b"hello")
        server.send(b"world")
        await asyncio.sleep(0.05)
        assert b"".join(srv_rx) == b"hello" and b"".join(cli_rx) == b"world"
        server._stream.close()  # the vehicle side drops the connection
        await asyncio.sleep(0.3)
        client.send(b"again")
        await asyncio.sleep(0.05)
        assert b"".join(srv_rx).endswith(b"again"), "client reconnected by itself"
    finally:
        await client.close()
        await server.close()


def test_signing_key_parsing_and_redaction():
    k = SigningKey.from_hex("ab" * 32)
    assert k.secret == bytes([0xAB]) * 32
    assert "ab" * 4 not in repr(k) and "redacted" in repr(k) and "ab" * 4 not in str(k)
    with pytest.raises(SigningError, match="64 hex digits"):
        SigningKey.from_hex("zz" * 32)
    with pytest.raises(SigningError) as e:
        SigningKey.from_hex("0123456789")
    assert "0123456789" not in str(e.value)
    assert resolve_key(None, {ENV_VAR: "cd" * 32}).secret == bytes([0xCD]) * 32
    assert resolve_key("ab" * 32, {ENV_VAR: "cd" * 32}).secret == k.secret  # CLI wins
    assert resolve_key(None, {}) is None


def test_signed_messages_between_two_codecs():
    """Our connection's codec signs; a vehicle with the same key accepts, another key refuses."""
    key = SigningKey(bytes(range(32)))
    conn = Connection("udpout:127.0.0.1:9", signing_key=key)
    sent: list[bytes] = []

    class Sink:
        def send(self, data: bytes) -> None:
            sent.append(bytes(data))

    conn.transport = Sink()  # type: ignore[assignment]
    conn.send_heartbeat()
    for secret, ok in ((key.secret, True), (bytes(32), False)):
        veh = mavlink.MAVLink(None, 1, 1)
        veh.signing.secret_key = secret
        veh.signing.allow_unsigned_callback = lambda *_: False
        veh.robust_parsing = True
        m = veh.parse_char(sent[0])
        assert (m.get_type() == "HEARTBEAT") is ok
    assert sent[0][2] & mavlink.MAVLINK_IFLAG_SIGNED


def test_mode_names_and_set_mode_params():
    px4_mission = (4 << 16) | (4 << 24)
    assert mode_name(mavlink.MAV_AUTOPILOT_PX4, px4_mission) == "MISSION"
    assert mode_name(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 6) == "RTL"
    assert set_mode_params(mavlink.MAV_AUTOPILOT_PX4, "hold") == (1.0, 4.0, 3.0)
    assert set_mode_params(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, "rtl") == (1.0, 6.0, 0.0)
    with pytest.raises(ValueError, match="unknown mode"):
        set_mode_params(mavlink.MAV_AUTOPILOT_PX4, "fly-to-the-moon")


def test_telemetry_folds_messages_into_status():
    conn = Connection("udpout:127.0.0.1:9")
    tel = Telemetry(conn)
    seen = []
    tel.add_listener(seen.append)
    enc = mavlink.MAVLink(None, 1, 1)
    tel.update(enc.heartbeat_encode(2, 12, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, (4 << 16) | (4 << 24), 4))
    tel.update(enc.global_position_int_encode(0, 473977420, 85455940, 500000, 12000, 300, 400, 0, 0))
    tel.update(enc.sys_status_encode(0, 0, 0, 0, 15800, 0, 87, 0, 0, 0, 0, 0, 0))
    tel.update(enc.mission_current_encode(3, 10))
    tel.update(enc.extended_sys_state_encode(0, 2))
    s = tel.status
    assert s.armed and s.mode == "MISSION" and s.landed == "in_air"
    assert s.position.rel_alt_m == pytest.approx(12.0) and s.position.ground_speed_mps == pytest.approx(5.0)
    assert s.battery.remaining_pct == 87 and s.mission.current == 3 and s.mission.total == 10
    assert len(seen) == 5
    line = format_status(s, 10)
    assert "item 4/10" in line and "12.0 m" in line and "5.0 m/s" in line and "87%" in line
    assert "MISSION armed in_air" in line


async def test_serial_transport_on_a_pty():
    import os

    pytest.importorskip("serial")
    master, slave = os.openpty()
    got: list[bytes] = []
    tr = await open_transport(f"serial:{os.ttyname(slave)}:115200", got.append)
    try:
        os.write(master, b"\xfd\x09ping")
        for _ in range(50):
            if got:
                break
            await asyncio.sleep(0.01)
        assert b"".join(got) == b"\xfd\x09ping"
        tr.send(b"pong")
        await asyncio.sleep(0.05)
        assert os.read(master, 16) == b"pong"
    finally:
        await tr.close()
        os.close(master)
        os.close(slave)
