"""``uavplan upload / download / fly`` end to end against the emulator (in a thread)."""

from __future__ import annotations

import json
import re
import socket
import sys

import numpy as np
import pytest

from groundstation.cli.app import main

emulator = pytest.importorskip("sitl.emulator")
from missions import formats  # noqa: E402
from missions.items import Cmd, MissionItem  # noqa: E402
from missions.mission import Mission  # noqa: E402

KEY = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"


def cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """Run the console entry point in-process: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["uavplan", *args])
    with pytest.raises(SystemExit) as e:
        main()
    out = capsys.readouterr()
    return int(e.value.code or 0), out.out, out.err


def mission_file(tmp_path, n: int = 6):
    h = emulator.DEFAULT_HOME
    items = [MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=h.lat, y=h.lon, z=12.0)]
    items += [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, x=h.lat + 1e-4 * i, y=h.lon, z=12.0)
              for i in range(1, n - 1)]
    items.append(MissionItem(seq=n - 1, command=Cmd.NAV_LAND, x=h.lat + 1e-4 * (n - 2), y=h.lon))
    f = tmp_path / "m.waypoints"
    f.write_text(formats.dumps(Mission(home=(h.lat, h.lon, h.alt), items=tuple(items)), "wpl"))
    return f, items


@pytest.fixture
def vehicle():
    with emulator.EmulatorThread(emulator.EmulatorConfig(speedup=10.0), ["udpin:127.0.0.1:0"],
                                 rng=np.random.default_rng(0)) as emu:
        yield emu, f"udpout:127.0.0.1:{emu.addresses[0][1]}"


def test_upload_then_download_roundtrip(vehicle, tmp_path, monkeypatch, capsys):
    emu, url = vehicle
    f, items = mission_file(tmp_path)
    code, out, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["kind"] == "mission" and d["uploads"][0]["verified"] and d["uploads"][0]["count"] == 6
    assert len(emu.emulator.missions.items()) == 6
    back = tmp_path / "back.plan"
    code, out, err = cli(monkeypatch, capsys, "download", "--connect", url, "--out", str(back))
    assert code == 0, err
    m = formats.loads(back.read_text(), "plan")
    assert len(m.items) == 6 and all(a.same_as(b) for a, b in zip(items, m.items, strict=True))
    assert m.home[0] == pytest.approx(emulator.DEFAULT_HOME.lat)


def test_bad_input_is_one_line_exit_2(vehicle, tmp_path, monkeypatch, capsys):
    _, url = vehicle
    f, _ = mission_file(tmp_path)
    for args, needle in ((["--connect", "bogus:1"], "scheme must be one of"),
                         (["--connect", url, "--signing-key", "abc"], "64 hex digits")):
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), *args)
        assert code == 2 and err.strip().startswith("error: ") and needle in err
        assert len(err.strip().splitlines()) == 1
    code, _, err = cli(monkeypatch, capsys, "upload", str(tmp_path / "none.waypoints"), "--connect", url)
    assert code == 2 and "cannot read" in err


def test_no_vehicle_and_wrong_key_fail_with_exit_1(tmp_path, monkeypatch, capsys):
    f, _ = mission_file(tmp_path)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        silent = s.getsockname()[1]
    code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect",
                       f"udpout:127.0.0.1:{silent}", "--timeout", "0.5")
    assert code == 1 and "no vehicle heartbeat" in err
    cfg = emulator.EmulatorConfig(signing_key=bytes.fromhex(KEY))
    with emulator.EmulatorThread(cfg, ["udpin:127.0.0.1:0"]) as emu:
        url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"
        wrong = KEY[::-1]
        code, _, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url,
                           "--signing-key", wrong, "--timeout", "1.5")
        assert code == 1 and "signing key does not match" in err and wrong not in err
        monkeypatch.setenv("UAVPLAN_SIGNING_KEY", KEY)  # the right key, from the environment
        code, out, err = cli(monkeypatch, capsys, "upload", str(f), "--connect", url)
        assert code == 0, err
        assert "verified by read-back" in out and KEY not in out + err


def _path_file(tmp_path, waypoints, name="p.json"):
    f = tmp_path / name
    f.write_text(json.dumps({"scenario": "env1", "waypoints": waypoints}))
    return f


def test_path_file_is_checked_before_upload(vehicle, tmp_path, monkeypatch, capsys):
    emu, url = vehicle
    bad = _path_file(tmp_path, [[8, 12, 10], [50, 50, 5], [92, 88, 10]], "bad.json")
    code, _, err = cli(monkeypatch, capsys, "upload", str(bad), "--connect", url)
    assert code == 1 and "refused to upload: leg 0 hits an obstacle" in err and "--force" in err
    assert len(emu.emulator.missions.items()) == 0, "nothing was uploaded"
    code, out, err = cli(monkeypatch, capsys, "upload", str(bad), "--connect", url, "--force", "--json")
    assert code == 0 and "warning" in err and json.loads(out)["forced"]
    assert json.loads(out)["estimate"]["energy_wh"] > 0
    code, _, err = cli(monkeypatch, capsys, "upload", str(bad), "--connect", url, "--force")
    assert code == 0 and re.search(r"upload: estimate [\d.]+ min, [\d.]+ Wh \([\d.]+% of a full battery\): "
                                   r"takeoff \d+ s", err), err
    assert len(emu.emulator.missions.items()) > 0


def test_fly_with_builtin_emulator_lands(tmp_path, monkeypatch, capsys):
    good = _path_file(tmp_path, [[8, 12, 10], [8, 30, 12], [20, 40, 12]])
    code, out, err = cli(monkeypatch, capsys, "fly", str(good), "--speedup", "20", "--json",
                         "--max-flight", "60")
    assert code == 0, err
    d = json.loads(out)
    assert d["outcome"] == "landed" and d["kind"] == "path" and d["upload"]["verified"]
    assert d["max_item"] == d["upload"]["count"] - 1
    est = d["estimate"]  # the app's flight time and energy estimate, in the CLI too
    assert 0 < est["time_s"] < 600 and est["energy_wh"] > 0 and 0 < est["battery_pct"] < 100
    assert est["time_s"] == pytest.approx(sum(p["time_s"] for p in est["phases"].values()))


def test_fly_replan_refuses_an_unknown_traffic_margin_in_one_line_before_connecting(tmp_path, monkeypatch, capsys):
    good = _path_file(tmp_path, [[8, 12, 10], [8, 30, 12], [20, 40, 12]])
    code, _, err = cli(monkeypatch, capsys, "fly", str(good), "--replan", "--traffic-margin", "cone",
                       "--connect", "udpout:127.0.0.1:9")
    assert code == 2 and "traffic_margin must be one of cylinder, sphere, got 'cone'" in err, err
    assert len(err.strip().splitlines()) == 1
