"""Fault trials of mission upload against the emulator: the ``bench reliability`` table.

Each *setting* is one kind of hostile link or vehicle; each *trial* uploads a fresh
random mission over a vehicle that already holds another one, then reads the
vehicle's store directly (not over the link) and classifies it:

* ``new``: the complete new mission (item by item, MISSION_ITEM_INT precision);
* ``old``: the previous mission, untouched;
* ``empty``: nothing (only legitimate after a reboot: a fresh vehicle has no mission);
* ``other``: the complete mission of the second ground station;
* ``corrupt``: anything else (a partial, mixed or reordered list). Must never happen.

A trial is *completed* when our upload returned (verified by read-back) and the vehicle
holds the new mission at that moment. Settings where the upload cannot succeed (the
vehicle stops answering) count *clean* failures instead: a typed link error and the
old mission still on board.

Settings
--------
``loss-0/5/10/20/30``   datagram loss each way (the emulator's lossy shim)
``dup-20``, ``reorder-20``  duplicates / reordering of 20 % of datagrams each way
``stall``               the vehicle stops answering after a random number of items
``restart``             the vehicle, flying the old mission, reboots (new boot, empty
                        mission, on the ground); then we upload the new one
``second-gcs``          a second ground station uploads its own mission at the same time
``second-gcs-same-ids`` the same with both stations on sysid/compid 255/190 (two ``uavplan
                        upload`` at once): each hears the vehicle's requests to the other

Protocol timeouts on both sides are scaled by ``scale`` (default 0.2: 50 ms per item,
300 ms per step), the emulator runs ``speedup`` times faster than real time, so 100
trials of a setting take seconds to a few minutes. Randomness (missions, the fault point,
the shim's losses) comes from one seed through ``Generator.spawn``; the wall-clock
timing of the loopback sockets still varies between runs.
"""

from __future__ import annotations

import asyncio
import math
import statistics
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.experiments.batch import Progress
from groundstation.experiments.errors import ExperimentFailed, ExperimentInputError
from missions.items import Cmd, MissionItem, MissionType

#: Trial outcomes (what the vehicle holds afterwards).
OUTCOMES = ("new", "old", "empty", "other", "corrupt")


@dataclass(frozen=True, kw_only=True)
class FaultSetting:
    """One row of the fault table.

    name        row label
    drop, duplicate, reorder
                per-datagram probabilities of the emulator's lossy shim, both directions
    fault       ``none`` | ``stall`` | ``restart`` | ``second-gcs``
    expect_ok   whether a successful upload is the expected outcome (False for ``stall``)
    same_ids    ``second-gcs``: both stations use one sysid/compid
    """

    name: str
    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    fault: str = "none"
    expect_ok: bool = True
    same_ids: bool = False

    def __post_init__(self) -> None:
        if self.fault not in ("none", "stall", "restart", "second-gcs"):
            raise ValueError(f"unknown fault {self.fault!r}")
        for p in (self.drop, self.duplicate, self.reorder):
            if not 0.0 <= p < 1.0:
                raise ValueError("probabilities must be in [0, 1)")


SETTINGS: tuple[FaultSetting, ...] = (
    *(FaultSetting(name=f"loss-{p}", drop=p / 100) for p in (0, 5, 10, 20, 30)),
    FaultSetting(name="dup-20", duplicate=0.2),
    FaultSetting(name="reorder-20", reorder=0.2),
    FaultSetting(name="stall", fault="stall", expect_ok=False),
    FaultSetting(name="restart", fault="restart"),
    FaultSetting(name="second-gcs", fault="second-gcs"),
    FaultSetting(name="second-gcs-same-ids", fault="second-gcs", same_ids=True),
)
SETTING_NAMES = tuple(s.name for s in SETTINGS)


def setting(name: str) -> FaultSetting:
    for s in SETTINGS:
        if s.name == name:
            return s
    raise ValueError(f"unknown setting {name!r} (choose from {', '.join(SETTING_NAMES)})")


@dataclass(frozen=True, kw_only=True)
class TrialConfig:
    """How trials run.

    items       mission items per upload (16: a short survey; the old mission has as many)
    scale       protocol timeouts x ``scale`` on both sides (0.2: as the link tests use)
    speedup     emulator simulated seconds per wall second (20: a restart trial's takeoff
                takes ~0.5 s of wall time)
    link_timeout_s  our link-loss detector (1 s: a stalled vehicle is noticed quickly)
    """

    items: int = 16
    scale: float = 0.2
    speedup: float = 20.0
    link_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        if self.items < 2:
            raise ValueError("items must be >= 2")
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError("scale must be a positive number")


@dataclass(frozen=True)
class ReliabilityTask:
    """A chunk of trials of one setting (picklable, for ``groundstation.experiments.batch.run_tasks``)."""

    key: str
    setting: str
    first_trial: int
    trials: int
    seed: Any  # groundstation.experiments.batch.Seed
    config: TrialConfig = field(default_factory=TrialConfig)


# ----------------------------------------------------------------------------- missions
def random_mission(rng: np.random.Generator, n: int, home: tuple[float, float]) -> list[MissionItem]:
    """Takeoff then ``n - 1`` waypoints within ~200 m of ``home``, 20-60 m up."""
    lat = home[0] + rng.uniform(-0.002, 0.002, n)
    lon = home[1] + rng.uniform(-0.002, 0.002, n)
    alt = rng.uniform(20.0, 60.0, n)
    items = [MissionItem(seq=i, command=Cmd.NAV_WAYPOINT, x=float(lat[i]), y=float(lon[i]),
                         z=float(alt[i])) for i in range(n)]
    items[0] = MissionItem(seq=0, command=Cmd.NAV_TAKEOFF, x=home[0], y=home[1], z=20.0)
    return items


def classify(store: tuple[MissionItem, ...] | list[MissionItem], candidates: dict[str, list[MissionItem]]) -> str:
    """Which of ``candidates`` (name -> items) the vehicle's store equals, else ``corrupt``."""
    from groundstation.link.mission import compare_missions

    for name, items in candidates.items():
        if compare_missions(items, list(store)) is None:
            return name
    return "corrupt"


# ----------------------------------------------------------------------------- one setting
class _Bench:
    """An emulator on a fixed loopback port and our vehicle connection(s) to it."""

    def __init__(self, s: FaultSetting, cfg: TrialConfig, rng: np.random.Generator) -> None:
        self.s, self.cfg, self.rng = s, cfg, rng
        self.emu: Any = None
        self.port = 0
        self.vehicles: list[Any] = []

    def _emu_config(self) -> Any:
        from groundstation.link import MissionTimeouts
        from sitl.emulator import EmulatorConfig

        t = MissionTimeouts().scaled(self.cfg.scale)
        return EmulatorConfig(speedup=self.cfg.speedup, item_timeout_s=t.item_s,
                              drop=self.s.drop, duplicate=self.s.duplicate, reorder=self.s.reorder)

    async def _start_emulator(self) -> None:
        from sitl.emulator import Emulator, EndpointError

        for attempt in range(50):  # a closed socket frees its port on the next loop turn
            self.emu = Emulator(self._emu_config(), [f"udpin:127.0.0.1:{self.port}"],
                                rng=self.rng.spawn(1)[0])
            try:
                await self.emu.start()
                break
            except EndpointError:
                if attempt == 49:
                    raise
                await asyncio.sleep(0.02)
        self.port = self.emu.addresses[0][1]

    async def __aenter__(self) -> _Bench:
        from groundstation.link import LinkConfig, MissionTimeouts, Vehicle

        await self._start_emulator()
        timeouts = MissionTimeouts().scaled(self.cfg.scale)
        n = 2 if self.s.fault == "second-gcs" else 1
        for k in range(n):
            self.vehicles.append(await Vehicle.connect(
                f"udpout:127.0.0.1:{self.port}", timeout_s=5.0, mission_timeouts=timeouts,
                config=LinkConfig(system_id=255 if self.s.same_ids else 255 - k,
                                  link_timeout_s=self.cfg.link_timeout_s)))
        return self

    async def __aexit__(self, *exc: object) -> None:
        for v in self.vehicles:
            await v.close()
        if self.emu is not None:
            await self.emu.stop()

    def reset_shims(self, rng: np.random.Generator) -> None:
        """The setting's loss on every endpoint, with this trial's generators."""
        for ep in self.emu.endpoints:
            for shim, g in zip((ep.incoming, ep.outgoing), rng.spawn(2), strict=True):
                shim.drop, shim.duplicate, shim.reorder = self.s.drop, self.s.duplicate, self.s.reorder
                shim.rng = g
                shim._held = []

    def seed_store(self, items: list[MissionItem]) -> None:
        """Put the old mission on the vehicle directly (not a trial of the link)."""
        from missions.mission import renumber

        self.emu.missions._upload = None
        self.emu.missions._completed = None
        self.emu.missions._replace(int(MissionType.MISSION), renumber(items))

    async def restart_vehicle(self) -> None:
        """Reboot: the vehicle is gone and a new one (empty, on the ground) comes up."""
        await self.emu.stop()
        await self._start_emulator()

    def stall_after(self, k: int) -> None:
        """Stop answering (both directions) once ``k`` upload items have arrived."""
        server = self.emu.missions
        seen = [0]
        endpoints = list(self.emu.endpoints)

        def handle(msg: Any, **kw: Any) -> Any:
            if msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                seen[0] += 1
                if seen[0] >= k:
                    for ep in endpoints:
                        ep.incoming.drop = ep.outgoing.drop = 1.0  # u < 1 always: all lost
            return type(server).handle(server, msg, **kw)

        server.handle = handle  # instance attribute shadows the method for this trial

    def unstall(self) -> None:
        self.emu.missions.__dict__.pop("handle", None)


async def _trial(b: _Bench, trial: int, rng: np.random.Generator) -> dict[str, Any]:
    from groundstation.link.errors import LinkError, MissionError

    s, cfg = b.s, b.cfg
    home = (b.emu.config.home.lat, b.emu.config.home.lon)
    r_old, r_new, r_other, r_shim, r_fault = rng.spawn(5)
    old = random_mission(r_old, cfg.items, home)
    new = random_mission(r_new, cfg.items, home)
    other = random_mission(r_other, cfg.items, home)
    b.seed_store(old)
    b.reset_shims(r_shim)
    ours = b.vehicles[0]
    notes = ""
    if s.fault == "restart":
        # fly the old mission, then reboot mid-flight
        await ours.action.arm()
        await ours.action.start_mission(0, cfg.items - 1)
        t_end = time.monotonic() + 10.0
        while b.emu.vehicle.pos[2] < 3.0 and time.monotonic() < t_end:
            await asyncio.sleep(0.02)
        if b.emu.vehicle.pos[2] < 3.0:
            notes = "did not take off"
        await asyncio.sleep(float(r_fault.uniform(0.0, 0.3)))
        await b.restart_vehicle()
        b.reset_shims(r_shim)
    elif s.fault == "stall":
        b.stall_after(int(r_fault.integers(1, cfg.items)))
    t0 = time.monotonic()
    error = message = ""
    ok = False
    at_return = ""
    try:
        if s.fault == "second-gcs":
            delay = float(r_fault.uniform(0.0, 0.01))

            async def theirs() -> Any:
                await asyncio.sleep(delay)
                return await b.vehicles[1].mission.upload(other)

            res = await asyncio.gather(ours.mission.upload(new), theirs(), return_exceptions=True)
            for r in res:
                if isinstance(r, BaseException) and not isinstance(r, (MissionError, LinkError)):
                    raise r
            ok = not isinstance(res[0], BaseException)
            if not ok:
                error, message = type(res[0]).__name__, str(res[0])
            elif isinstance(res[1], BaseException):
                notes = f"theirs: {type(res[1]).__name__}"
            else:
                notes = "both uploaded"
        else:
            await ours.mission.upload(new)
            ok = True
            at_return = classify(b.emu.missions.items(), {"new": new})
    except (MissionError, LinkError) as e:
        error, message = type(e).__name__, str(e)
    elapsed = time.monotonic() - t0
    if s.fault == "stall":
        b.unstall()
    cands = {"new": new, "old": old}
    if s.fault == "restart":
        cands = {"new": new, "empty": []}
    if s.fault == "second-gcs":
        cands["other"] = other
    outcome = classify(b.emu.missions.items(), cands)
    completed = ok and (at_return == "new" if s.fault != "second-gcs" else outcome in ("new", "other"))
    if s.fault == "second-gcs" and ok and outcome == "other" and notes != "both uploaded":
        completed = False  # we said "done" but the vehicle holds theirs and they failed
    return {"setting": s.name, "trial": trial, "ok": ok, "completed": bool(completed),
            "outcome": outcome, "corrupted": outcome == "corrupt", "error": error, "message": message,
            "time_s": elapsed, "note": notes}


async def run_setting(s: FaultSetting, trials: int, rng: np.random.Generator, *,
                      config: TrialConfig | None = None, first_trial: int = 0) -> list[dict[str, Any]]:
    """``trials`` trials of one setting on one emulator (restarted when the setting says)."""
    cfg = config or TrialConfig()
    out = []
    async with _Bench(s, cfg, rng.spawn(1)[0]) as b:
        for i, r in enumerate(rng.spawn(trials)):
            out.append(await _trial(b, first_trial + i, r))
            if s.fault == "stall":
                # let the vehicle's own upload timer run out and the link come back
                await asyncio.sleep(cfg.scale * 1.5)
            b.emu.check()
    return out


def run_task(task: ReliabilityTask) -> list[dict[str, Any]]:
    """Worker entry point: one chunk of trials on its own event loop."""
    return asyncio.run(run_setting(setting(task.setting), task.trials, task.seed.rng(),
                                   config=task.config, first_trial=task.first_trial))


def make_tasks(settings: list[str], trials: int, seed: int, *, chunk: int = 50,
               config: TrialConfig | None = None) -> list[ReliabilityTask]:
    """Chunks of at most ``chunk`` trials per setting, each with its own spawned seed."""
    from groundstation.experiments.batch import spawn_seeds

    cfg = config or TrialConfig()
    plan = [(name, first, min(chunk, trials - first)) for name in settings
            for first in range(0, trials, chunk)]
    seeds = spawn_seeds(seed, len(plan))
    return [ReliabilityTask(key=f"{name}/{first}", setting=name, first_trial=first, trials=n,
                            seed=sd, config=cfg) for (name, first, n), sd in zip(plan, seeds, strict=True)]


# ----------------------------------------------------------------------------- the table
def summarize(trials: list[dict[str, Any]], settings: list[str] | None = None) -> list[dict[str, Any]]:
    """One row per setting: completion rate, clean failures, outcomes, time, corrupted."""
    names = settings or list(dict.fromkeys(t["setting"] for t in trials))
    rows = []
    for name in names:
        ts = [t for t in trials if t["setting"] == name]
        if not ts:
            continue
        s = setting(name)
        times = sorted(t["time_s"] for t in ts)
        done = [t["time_s"] for t in ts if t["completed"]]
        clean = sum(1 for t in ts if not t["ok"] and t["error"] and t["outcome"] != "corrupt"
                    and (t["outcome"] == "old" or s.fault != "stall"))
        counts = {o: sum(1 for t in ts if t["outcome"] == o) for o in OUTCOMES}
        errors: dict[str, int] = {}
        for t in ts:
            if t["error"]:
                errors[t["error"]] = errors.get(t["error"], 0) + 1
        rows.append({
            "setting": name, "trials": len(ts),
            "completed": sum(1 for t in ts if t["completed"]),
            "completion_rate": sum(1 for t in ts if t["completed"]) / len(ts),
            "clean_failures": clean, "corrupted": counts["corrupt"], "outcomes": counts,
            "errors": errors, "expect_ok": s.expect_ok,
            "median_s": statistics.median(times),
            "p95_s": times[min(len(times) - 1, math.ceil(0.95 * len(times)) - 1)],
            "median_completed_s": statistics.median(done) if done else None,
        })
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """Plain-text fault table (fixed-width, for the terminal and the report)."""
    head = (f"{'setting':<19} {'trials':>6} {'completed':>9} {'rate':>6} {'clean fail':>10} "
            f"{'median s':>8} {'p95 s':>6} {'corrupted':>9}  outcomes / errors")
    lines = [head, "-" * len(head)]
    for r in rows:
        oc = " ".join(f"{k}={v}" for k, v in r["outcomes"].items() if v)
        er = " ".join(f"{k}={v}" for k, v in sorted(r["errors"].items()))
        lines.append(f"{r['setting']:<19} {r['trials']:>6} {r['completed']:>9} "
                     f"{100 * r['completion_rate']:>5.1f}% {r['clean_failures']:>10} "
                     f"{r['median_s']:>8.3f} {r['p95_s']:>6.3f} {r['corrupted']:>9}  "
                     f"{oc}{'; ' + er if er else ''}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the experiment
def check_settings(names: tuple[str, ...] | None) -> tuple[str, ...]:
    """The settings to run (None: all of them), each a known one."""
    if names is None:
        return SETTING_NAMES
    if not names:
        raise ExperimentInputError("--settings: give at least one setting")
    for n in names:
        if n not in SETTING_NAMES:
            raise ExperimentInputError(f"--settings: unknown setting {n!r}; choose from {', '.join(SETTING_NAMES)}")
    return names


def run_reliability(names: tuple[str, ...] | None, trials: int, seed: int, *, config: TrialConfig,
                    executor: str = "serial", workers: int | None = None, scheduler: str | None = None,
                    progress: Progress | None = None) -> dict[str, Any]:
    """The fault table and every trial, as the JSON document ``bench reliability`` writes.

    A crashed chunk of trials is :class:`ExperimentFailed` (the table would be incomplete);
    corrupted missions are counted in the rows (``corrupted``), not raised.
    """
    from groundstation.experiments.batch import run_tasks

    names = check_settings(names)
    if executor not in ("serial", "local", "dask"):
        raise ExperimentInputError(f"--executor: expected serial, local or dask, got {executor!r}")
    tasks = make_tasks(list(names), trials, seed, config=config)
    try:
        results = run_tasks(tasks, run_task, executor=executor, workers=workers,
                            scheduler=scheduler, progress=progress, label="trial chunks")
    except ValueError as e:
        raise ExperimentInputError(str(e)) from None
    failed = [r for r in results if not r.ok]
    if failed:
        raise ExperimentFailed(f"{len(failed)} of {len(results)} trial chunks crashed; first: "
                               f"{failed[0].key}: {failed[0].error}")
    trials_out = [t for r in results for t in r.value]
    rows = summarize(trials_out, list(names))
    return {"settings": list(names), "trials_per_setting": trials, "items": config.items,
            "scale": config.scale, "seed": seed, "table": rows, "trials": trials_out}


__all__ = ["OUTCOMES", "SETTINGS", "SETTING_NAMES", "FaultSetting", "ReliabilityTask",
           "TrialConfig", "check_settings", "classify", "format_table", "make_tasks", "random_mission",
           "run_reliability", "run_setting", "run_task", "setting", "summarize"]
