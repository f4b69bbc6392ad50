"""Hostile cases no single command shows: the ones that need a vehicle (issue 25).

Each probe starts the emulator on loopback (in process, or in a thread for a ``uavplan``
subprocess to talk to), does what the hostile user or a second ground station would, and
returns what went wrong (empty: handled as documented). Themes: *battery* (the pre-arm
check and the gate's energy check), *amplification* (spoofed heartbeats), *misleading
outcomes* (two ground stations uploading at once, a read-back that differs).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.experiments.hostile.runner import Case, run_uavplan
from groundstation.fileio import atomic_write_text
from missions.items import Cmd, Frame, MissionItem, MissionType

HOME = (47.397742, 8.545594, 488.0)


def _mission(n: int, dz: float) -> list[MissionItem]:
    return [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT,
                        x=HOME[0] + 1e-5 * i, y=HOME[1] + 1e-5 * dz, z=20.0 + dz) for i in range(n)]


async def _until(cond: Callable[[], bool], deadline_s: float) -> bool:
    t_end = time.monotonic() + deadline_s
    while not cond():
        if time.monotonic() > t_end:
            return False
        await asyncio.sleep(0.001)
    return True


async def _with_stations(n: int, same_ids: bool, body: Callable[[Any, list[Any]], Awaitable[list[str]]],
                         **config: Any) -> list[str]:
    """An emulator and ``n`` link sessions to it (sysid 255 each, or 255, 254, ...)."""
    from groundstation.link import LinkConfig, MissionTimeouts, Vehicle
    from sitl import emulator

    t = MissionTimeouts().scaled(0.2)
    emu = emulator.Emulator(emulator.EmulatorConfig(item_timeout_s=t.item_s, **config), ["udpin:127.0.0.1:0"],
                            rng=np.random.default_rng(0))
    await emu.start()
    vs: list[Any] = []
    try:
        url = f"udpout:127.0.0.1:{emu.addresses[0][1]}"
        for k in range(n):
            vs.append(await Vehicle.connect(url, timeout_s=20.0, mission_timeouts=t, config=LinkConfig(
                system_id=255 if same_ids else 255 - k, link_timeout_s=5.0)))
        return await body(emu, vs)
    finally:
        for v in vs:
            await v.close()
        await emu.stop()


# ----------------------------------------------------------------------------- misleading outcomes
def _second_station_mid_upload(same_ids: bool) -> Callable[[Path], list[str]]:
    """A second station uploads while the first one's items flow: the first reads back its
    own mission (success), the second is refused in one line naming the other upload."""
    async def body(emu: Any, vs: list[Any]) -> list[str]:
        from groundstation.experiments.reliability import classify
        from groundstation.link.errors import LinkError

        ours, theirs = _mission(200, 0.0), _mission(150, 5.0)
        first = asyncio.ensure_future(vs[0].mission.upload(ours))
        if not await _until(lambda: (emu.missions.upload_progress or (0, 0))[0] >= 2, 20.0):
            first.cancel()
            return ["the first upload never got under way"]
        bad = []
        try:
            await vs[1].mission.upload(theirs)
            bad.append("the second upload reported success during the first")
        except LinkError as e:
            if "another ground station's" not in str(e) or "\n" in str(e):
                bad.append(f"the refusal does not say what happened: {e}")
        try:
            await first
        except LinkError as e:
            bad.append(f"the first upload failed: {e}")
        held = classify(emu.missions.items(), {"first": ours, "second": theirs})
        if held != "first":
            bad.append(f"the vehicle holds {held}, not the first station's mission")
        return bad
    return lambda tmp: asyncio.run(_with_stations(2, same_ids, body))


def _same_instant(delay_s: float) -> Callable[[Path], list[str]]:
    """Two stations with the same ids, the second ``delay_s`` later: never a mix aboard;
    success only with one's own mission aboard (or a later one's that succeeded too)."""
    async def body(emu: Any, vs: list[Any]) -> list[str]:
        from groundstation.experiments.reliability import classify
        from groundstation.link.errors import LinkError

        old, a, b = _mission(5, 9.0), _mission(60, 0.0), _mission(61, 5.0)
        emu.missions._replace(int(MissionType.MISSION), tuple(old))

        async def later() -> Any:
            await asyncio.sleep(delay_s)
            return await vs[1].mission.upload(b)

        res = await asyncio.gather(vs[0].mission.upload(a), later(), return_exceptions=True)
        held = classify(emu.missions.items(), {"a": a, "b": b, "old": old})
        bad = [] if held != "corrupt" else ["a mix of the two missions aboard"]
        for k, (who, r) in enumerate(zip("ab", res, strict=True)):
            if isinstance(r, BaseException):
                if not isinstance(r, LinkError):
                    bad.append(f"{who}: {type(r).__name__}: {r}")
                elif held == who:
                    bad.append(f"{who} reported failure with its mission aboard: {r}")
            elif held != who and isinstance(res[1 - k], BaseException):
                bad.append(f"{who} reported success, the vehicle holds {held}")
        return bad
    return lambda tmp: asyncio.run(_with_stations(2, True, body))


def _taken_over(tmp: Path) -> list[str]:
    """Another station's mission lands between our upload and our read-back."""
    async def body(emu: Any, vs: list[Any]) -> list[str]:
        from groundstation.link.errors import MissionTakenOverError

        srv, other = emu.missions, _mission(7, 5.0)
        answer = srv._on_request_list

        def theirs_landed(msg: Any, src: Any, link: Any, now: float) -> Any:
            srv._replace(int(MissionType.MISSION), tuple(it.with_seq(i) for i, it in enumerate(other)))
            return answer(msg, src, link, now)

        srv._on_request_list = theirs_landed
        try:
            await vs[0].mission.upload(_mission(4, 0.0))
        except MissionTakenOverError as e:
            ok = str(e).startswith("another ground station's upload took over: the vehicle holds a different "
                                   "mission (7 items)")
            return [] if ok else [f"message: {e}"]
        except Exception as e:
            return [f"{type(e).__name__}: {e}"]
        return ["the upload reported success with another station's mission aboard"]
    return asyncio.run(_with_stations(1, True, body))


def _differing_read_back(tmp: Path) -> list[str]:
    """The vehicle stores item 2 altered: the error says it now holds that differing list."""
    async def body(emu: Any, vs: list[Any]) -> list[str]:
        from dataclasses import replace

        from groundstation.link.errors import MissionVerifyError

        srv, done = emu.missions, [False]
        answer = srv._on_request_list

        def altered(msg: Any, src: Any, link: Any, now: float) -> Any:
            store = list(srv.stores[int(MissionType.MISSION)])
            if store and not done[0]:
                done[0] = True
                store[2] = replace(store[2], z=store[2].z + 7.0)
                srv.stores[int(MissionType.MISSION)] = tuple(store)
            return answer(msg, src, link, now)

        srv._on_request_list = altered
        try:
            await vs[0].mission.upload(_mission(4, 0.0))
        except MissionVerifyError as e:
            ok = "item 2 differs" in str(e) and "now holds that differing mission" in str(e)
            return [] if ok else [f"message: {e}"]
        return ["the upload reported success with an altered item aboard"]
    return asyncio.run(_with_stations(1, True, body))


# ----------------------------------------------------------------------------- battery
def _arming(charge: float, denied: bool) -> Callable[[Path], list[str]]:
    """Arming at ``charge`` (fraction): denied below 15 % (PX4's BAT_LOW_THR) with a
    STATUSTEXT, accepted at or above it."""
    async def body(emu: Any, vs: list[Any]) -> list[str]:
        from groundstation.link.errors import CommandDeniedError

        try:
            await vs[0].action.arm()
        except CommandDeniedError as e:
            if not denied:
                return [f"arming denied at {100 * charge:g}%: {e}"]
            return [] if not emu.vehicle.armed else ["denied, yet armed"]
        if denied:
            return [f"armed at {100 * charge:g}% battery"]
        return []
    return lambda tmp: asyncio.run(_with_stations(1, True, body, battery=charge))


def _fly_at_low_battery(force: bool) -> Callable[[Path], list[str]]:
    """``uavplan fly`` against a vehicle at 5 %: the gate refuses (exit 1, names the
    battery); with --force the vehicle's pre-arm check denies arming (exit 1)."""
    def probe(tmp: Path) -> list[str]:
        from missions import wpl
        from missions.mission import Mission
        from sitl.emulator import EmulatorConfig, EmulatorThread

        f = tmp / "m.waypoints"
        atomic_write_text(f, wpl.dumps(Mission(home=HOME, items=tuple(_mission(3, 0.0)))))
        with EmulatorThread(EmulatorConfig(battery=0.05), ["udpin:127.0.0.1:0"],
                            rng=np.random.default_rng(0)) as emu:
            port = emu.emulator.addresses[0][1]
            o = run_uavplan(["fly", str(f), "--connect", f"udpout:127.0.0.1:{port}", "--timeout", "30",
                             *(["--force"] if force else [])], cwd=tmp)
        want = "ARM_DISARM refused" if force else "battery 5% is not enough"
        bad = [] if o.code == 1 else [f"exit {o.code}, expected 1"]
        if want not in o.stderr or "Traceback" in o.stderr:
            bad.append(f"stderr lacks {want!r}: {o.stderr.strip().splitlines()[-1:]}")
        if "landed" in o.stdout:
            bad.append("it flew")
        return bad
    return probe


# ----------------------------------------------------------------------------- amplification
def _amplification(signing: bool, bound: float) -> Callable[[Path], list[str]]:
    """1,000 spoofed heartbeats (one per source port) get fewer than ``bound`` datagrams
    back each in 2 s, and at most MAX_PEERS ports hear anything (before: about 26
    datagrams per second to every one of them); a signing vehicle answers unsigned ones
    with next to nothing."""
    def probe(tmp: Path) -> list[str]:
        from groundstation.experiments.hostile.amplification import measure
        from sitl.emulator.endpoint import HINTS_PER_S, MAX_PEERS

        a = measure(1000, 2.0, signing_key=bytes(range(32)) if signing else None)
        bad = [] if a.factor < bound else [f"factor {a.factor:.2f} >= {bound:g}: {a}"]
        # a signing vehicle's only answer: HINTS_PER_S signed HEARTBEATs ("wrong key") in all
        if a.ports_answered > (HINTS_PER_S * 3 if signing else MAX_PEERS):
            bad.append(f"{a.ports_answered} spoofed ports got telemetry: {a}")
        return bad
    return probe


def probe_cases() -> list[Case]:
    """The probes as cases of the catalogue (``make`` unused)."""
    def case(cid: str, theme: str, probe: Callable[[Path], list[str]], fast: bool = False) -> Case:
        return Case(cid, lambda t: [], 0, theme=theme, probe=probe, fast=fast)

    out = [
        case("second station mid-upload, same sysid/compid", "misleading outcomes", _second_station_mid_upload(True)),
        case("second station mid-upload, other sysid", "misleading outcomes", _second_station_mid_upload(False)),
        *(case(f"two stations, same ids, {1000 * d:g} ms apart", "misleading outcomes", _same_instant(d))
          for d in (0.0, 0.0005, 0.002, 0.01)),
        case("another station's mission lands before our read-back", "misleading outcomes", _taken_over),
        case("read-back differs in one item", "misleading outcomes", _differing_read_back),
        *(case(f"arm at {100 * c:g}% battery is denied", "battery", _arming(c, True)) for c in (0.0, 0.05, 0.149)),
        *(case(f"arm at {100 * c:g}% battery is accepted", "battery", _arming(c, False)) for c in (0.15, 0.9)),
        case("fly at 5% battery: the gate refuses", "battery", _fly_at_low_battery(False)),
        case("fly --force at 5% battery: the vehicle denies arming", "battery", _fly_at_low_battery(True)),
        case("1,000 spoofed heartbeats, unsigned vehicle", "amplification", _amplification(False, 1.0)),
        case("1,000 unsigned heartbeats to a signing vehicle", "amplification", _amplification(True, 0.05)),
    ]
    return out


__all__ = ["probe_cases"]
