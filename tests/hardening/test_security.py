"""MAVLink 2 signing under attack, and the key kept out of every output.

With signing on, the emulator and our link must refuse unsigned messages, messages
signed with another key, and signed messages captured and sent again (replay); a forged
message must not lock the real peer out. The key (hex or raw) never shows in CLI
output, error messages, status JSON, logs or reprs.
"""

from __future__ import annotations

import asyncio
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.experiments.reliability import random_mission
from groundstation.link import LinkConfig, MissionTimeouts, SigningKey, Vehicle
from groundstation.link.errors import SigningError
from groundstation.link.mission import compare_missions
from missions import wpl
from missions.mission import Mission

emulator = pytest.importorskip("sitl.emulator")

KEY = SigningKey(bytes(range(1, 33)))
OTHER = SigningKey(bytes(range(101, 133)))
FAST = MissionTimeouts().scaled(0.2)


def leaks(text: str, key: SigningKey = KEY) -> bool:
    """Whether ``text`` shows the key in any usual spelling."""
    forms = {key.secret.hex(), key.secret.hex().upper(), repr(key.secret)[2:-1],
             key.secret.decode("latin-1")}
    return any(f in text for f in forms)


async def until(predicate, timeout_s: float = 10.0) -> bool:
    """Let the loop run until ``predicate`` holds (True) or ``timeout_s`` passes (False)."""
    t_end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > t_end:
            return False
        await asyncio.sleep(0.01)
    return True


async def signed_pair(vehicle_key: SigningKey | None = KEY, our_key: SigningKey | None = KEY):
    emu = emulator.Emulator(emulator.EmulatorConfig(
        signing_key=vehicle_key.secret if vehicle_key else None, item_timeout_s=FAST.item_s),
        ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0))
    await emu.start()
    port = emu.addresses[0][1]
    try:
        v = await Vehicle.connect(f"udpout:127.0.0.1:{port}", signing_key=our_key, timeout_s=3.0,
                                  mission_timeouts=FAST, config=LinkConfig(link_timeout_s=2.0))
    except BaseException:
        await emu.stop()
        raise
    return emu, v, port


def packed(msg, *, key: SigningKey | None, sysid: int = 255, compid: int = 190,
           timestamp: int | None = None) -> bytes:
    mav = mavlink.MAVLink(None, sysid, compid)
    if key is not None:
        mav.signing.secret_key = key.secret
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 0
        from groundstation.link.signing import signing_timestamp

        mav.signing.timestamp = signing_timestamp() if timestamp is None else timestamp
    return bytes(msg.pack(mav))


def send_raw(port: int, *datagrams: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in datagrams:
            s.sendto(d, ("127.0.0.1", port))


def clear_all() -> mavlink.MAVLink_message:
    return mavlink.MAVLink_mission_clear_all_message(1, 1, 0)


# ----------------------------------------------------------------------------- the vehicle
async def test_emulator_refuses_unsigned_wrong_key_and_replayed_messages(caplog):
    import logging

    caplog.set_level(logging.DEBUG)  # pymavlink and ours log signature trouble at debug/info
    emu, v, port = await signed_pair()
    try:
        items = random_mission(np.random.default_rng(0), 5, (emu.config.home.lat, emu.config.home.lon))
        # capture what our link sends: a genuine, signed MISSION_CLEAR_ALL
        sent: list[bytes] = []
        real_send = v.conn.transport.send

        def tap(data: bytes) -> None:
            sent.append(bytes(data))
            real_send(data)

        v.conn.transport.send = tap
        await v.mission.clear()
        captured = [d for d in sent if d[0] == mavlink.PROTOCOL_MARKER_V2
                    and int.from_bytes(d[7:10], "little") == mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL]
        assert captured and all(d[2] & mavlink.MAVLINK_IFLAG_SIGNED for d in captured)
        v.conn.transport.send = real_send
        await v.mission.upload(items)
        before = emu.status().rejected
        # 1. unsigned, 2. wrong key, 3. the captured genuine message replayed
        send_raw(port, packed(clear_all(), key=None), packed(clear_all(), key=OTHER), *captured)
        assert await until(lambda: emu.status().rejected >= before + 2 + len(captured)), (
            f"{emu.status().rejected - before} of {2 + len(captured)} refused")
        assert compare_missions(items, list(emu.missions.items())) is None, "a refused message acted"
        # the genuine ground station is not locked out by the forgeries
        await v.mission.clear()
        assert emu.missions.items() == ()
        assert not leaks(caplog.text) and not leaks(caplog.text, OTHER)
    finally:
        await v.close()
        await emu.stop()


async def test_forged_future_timestamp_does_not_lock_out_the_ground_station():
    emu, v, port = await signed_pair()
    try:
        from groundstation.link.signing import signing_timestamp

        far = signing_timestamp() + 10**12  # ~4 months ahead, wrong key
        before = emu.status().rejected
        send_raw(port, packed(clear_all(), key=OTHER, timestamp=far))
        assert await until(lambda: emu.status().rejected > before), "the forgery never arrived"
        items = random_mission(np.random.default_rng(1), 4, (emu.config.home.lat, emu.config.home.lon))
        await v.mission.upload(items)
        assert compare_missions(items, list(emu.missions.items())) is None
    finally:
        await v.close()
        await emu.stop()


# ----------------------------------------------------------------------------- our link
def vehicle_datagram(msg, *, key: SigningKey | None, timestamp: int | None = None) -> bytes:
    return packed(msg, key=key, sysid=1, compid=1, timestamp=timestamp)


def statustext(text: str) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text.encode())


async def test_our_link_refuses_unsigned_wrong_key_and_replayed_messages():
    emu, v, port = await signed_pair()
    try:
        seen: list[str] = []

        def on(msg) -> None:
            if msg.get_type() == "STATUSTEXT":
                seen.append(msg.text)

        with v.conn.handler(on):
            good = vehicle_datagram(statustext("genuine"), key=KEY)
            v.conn._on_data(good)
            assert seen == ["genuine"]
            v.conn._on_data(vehicle_datagram(statustext("unsigned"), key=None))
            v.conn._on_data(vehicle_datagram(statustext("wrong key"), key=OTHER))
            v.conn._on_data(good)  # replay of the genuine datagram
            assert seen == ["genuine"], seen
            assert v.conn.stats.bad_signature >= 1 and v.conn.stats.unsigned_rejected >= 1
    finally:
        await v.close()
        await emu.stop()


async def test_forged_future_timestamp_does_not_lock_out_the_vehicle():
    emu, v, port = await signed_pair()
    try:
        from groundstation.link.signing import signing_timestamp

        far = signing_timestamp() + 10**12
        v.conn._on_data(vehicle_datagram(statustext("forged"), key=OTHER, timestamp=far))
        items = random_mission(np.random.default_rng(2), 4, (emu.config.home.lat, emu.config.home.lon))
        await v.mission.upload(items)  # needs the vehicle's (genuine, older-stamped) answers
        assert compare_missions(items, list(emu.missions.items())) is None
    finally:
        await v.close()
        await emu.stop()


async def test_wrong_key_error_does_not_quote_the_key():
    emu = emulator.Emulator(emulator.EmulatorConfig(signing_key=KEY.secret), ["udpin:127.0.0.1:0"],
                            rng=np.random.default_rng(0))
    await emu.start()
    try:
        with pytest.raises(SigningError) as ei:
            await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", signing_key=OTHER,
                                  timeout_s=1.5)
        assert not leaks(str(ei.value)) and not leaks(str(ei.value), OTHER)
    finally:
        await emu.stop()


def test_key_types_never_print_the_secret():
    assert not leaks(repr(KEY)) and not leaks(str(KEY)) and not leaks(f"{KEY!r} {KEY}")
    cfg = emulator.EmulatorConfig(signing_key=KEY.secret)
    assert not leaks(repr(cfg)), "EmulatorConfig repr shows the signing key"
    with pytest.raises(SigningError) as ei:
        SigningKey.from_hex(KEY.secret.hex()[:-1] + "z")
    assert not leaks(str(ei.value))


# ----------------------------------------------------------------------------- CLI outputs
def uavplan(*args: str, env: dict[str, str] | None = None, timeout: float = 60,
            **kw) -> subprocess.CompletedProcess[str]:
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                           *args], capture_output=True, text=True, timeout=timeout, env=e, **kw)


@pytest.fixture(scope="module")
def short_mission(tmp_path_factory):
    d = tmp_path_factory.mktemp("sec")
    home = emulator.DEFAULT_HOME
    items = random_mission(np.random.default_rng(4), 4, (home.lat, home.lon))
    f = d / "m.waypoints"
    f.write_text(wpl.dumps(Mission(home=(home.lat, home.lon, home.alt), items=tuple(items))))
    return f


def test_cli_upload_with_a_wrong_key_fails_without_quoting_either_key(short_mission):
    emu = emulator.EmulatorThread(emulator.EmulatorConfig(signing_key=KEY.secret),
                                  ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0)).start()
    try:
        port = emu.addresses[0][1]
        r = uavplan("upload", str(short_mission), "--connect", f"udpout:127.0.0.1:{port}",
                    "--signing-key", OTHER.secret.hex(), "--timeout", "1.5")
        assert r.returncode in (1, 2) and r.stderr.startswith("error: "), r.stderr
        assert "sign" in r.stderr
        assert not leaks(r.stdout + r.stderr) and not leaks(r.stdout + r.stderr, OTHER)
        # the right key works and still prints nothing of it
        r = uavplan("upload", str(short_mission), "--connect", f"udpout:127.0.0.1:{port}",
                    "--signing-key", KEY.secret.hex(), "--json")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["uploads"][0]["verified"]
        assert not leaks(r.stdout + r.stderr)
    finally:
        emu.stop()


@pytest.mark.slow
def test_cli_upload_key_from_the_environment_is_not_printed_either(short_mission):
    emu = emulator.EmulatorThread(emulator.EmulatorConfig(signing_key=KEY.secret),
                                  ["udpin:127.0.0.1:0"], rng=np.random.default_rng(0)).start()
    try:
        port = emu.addresses[0][1]
        r = uavplan("upload", str(short_mission), "--connect", f"udpout:127.0.0.1:{port}",
                    "--timeout", "1.5", env={"UAVPLAN_SIGNING_KEY": OTHER.secret.hex()})
        assert r.returncode in (1, 2) and r.stderr.startswith("error: ")
        assert not leaks(r.stdout + r.stderr, OTHER) and not leaks(r.stdout + r.stderr)
    finally:
        emu.stop()


def test_cli_fly_with_signing_keeps_the_key_out_of_output_and_recording(short_mission, tmp_path):
    rrd = tmp_path / "fly.rrd"
    r = uavplan("fly", str(short_mission), "--signing-key", KEY.secret.hex(), "--speedup", "20",
                "--json", "--rerun", str(rrd), "--max-flight", "4", timeout=60)
    assert r.returncode in (0, 1), r.stderr
    assert not leaks(r.stdout + r.stderr)
    assert rrd.exists() and rrd.stat().st_size > 0, r.stderr
    assert not leaks(rrd.read_bytes().decode("latin-1"))


def test_cli_sitl_with_signing_keeps_the_key_out_of_its_status(tmp_path):
    p = subprocess.Popen([sys.executable, "-c", "from groundstation.cli.app import main; main()",
                          "sitl", "--listen", "udpin:127.0.0.1:0", "--signing-key", KEY.secret.hex(),
                          "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in p.stdout], daemon=True)
    reader.start()
    try:
        # the first status line comes once the vehicle is serving (the import alone may take
        # seconds on a loaded machine); a second one shows it kept running with the key
        first = lines.get(timeout=60)
        second = lines.get(timeout=30)
    except queue.Empty:
        p.kill()
        p.wait()
        raise AssertionError(f"sitl printed no status; stderr: {p.stderr.read()[-2000:]}") from None
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)  # Ctrl-C
    try:
        rc = p.wait(20)
    finally:
        if p.poll() is None:
            p.kill()
    reader.join(10)
    err = p.stderr.read()
    out = first + second + "".join(lines.get() for _ in range(lines.qsize()))
    assert rc in (0, 130), err
    assert json.loads(first)["addresses"] and json.loads(second)["addresses"]
    assert not leaks(out + err)


def test_kml_entity_expansion_and_external_entities_are_refused_quickly():
    from missions import kml
    from missions.mission import MissionFileError

    ents = "".join(f'<!ENTITY lol{i + 1} "' + ("&lol%s;" % ("" if i == 0 else i)) * 10 + '">'
                   for i in range(9))
    body = ('<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><LineString>'
            "<coordinates>{}</coordinates></LineString></Placemark></Document></kml>")
    bomb = f'<?xml version="1.0"?><!DOCTYPE l [<!ENTITY lol "lol">{ents}]>' + body.format("&lol9;")
    external = ('<?xml version="1.0"?><!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
                + body.format("&e;"))
    for text in (bomb, external):
        t0 = time.monotonic()
        with pytest.raises(MissionFileError):
            kml.loads(text)
        assert time.monotonic() - t0 < 5.0
