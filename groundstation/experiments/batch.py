"""Batch engine: many independent seeded runs, serial, on a local Dask cluster, or on a remote one.

``run_tasks(tasks, fn, executor=...)`` calls ``fn(task)`` for every task and returns the
results in task order. Tasks are small picklable descriptions with a unique ``key``
(str) and their own seed (see :func:`spawn_seeds`), so the numbers never depend on the
executor, the number of workers or the order of completion: serial, local and cluster
runs give identical results.

Results stream back as they complete:

* a :class:`Progress` (the front-end's bar, for example) hears of every finished run;
* with ``results_path`` every finished run is appended to a JSON-lines file at once
  (``{"key", "ok", "value", "error", "runtime_s"}`` per line, first line ``{"_meta": ...}``),
  so an interrupted experiment loses at most the runs in flight; ``resume=True`` reads the
  file back and runs only the tasks without a successful result (a torn last line is
  ignored; a file written with different ``meta`` is refused).

Executors: ``"serial"`` (this process), ``"local"`` (a ``distributed.LocalCluster`` of
worker *processes*, one thread each, started and shut down here), ``"dask"`` (an existing
scheduler at ``scheduler="tcp://host:port"``; ``fn`` and the task types must be importable
on the workers).
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from missions.limits import check_scheduler, check_workers

Executor = Literal["serial", "local", "dask"]
EXECUTORS: tuple[str, ...] = ("serial", "local", "dask")


class Task(Protocol):
    key: str


@dataclass(frozen=True)
class Seed:
    """A spawned seed as plain data: ``SeedSequence(entropy, spawn_key=spawn_key)``."""

    entropy: int
    spawn_key: tuple[int, ...]

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence(self.entropy, spawn_key=self.spawn_key))


def spawn_seeds(seed: int, n: int) -> list[Seed]:
    """The seeds of ``np.random.default_rng(seed).spawn(n)``, as picklable plain data.

    ``spawn_seeds(s, n)[i].rng()`` is the same generator as ``default_rng(s).spawn(n)[i]``.
    """
    out = []
    for g in np.random.default_rng(seed).spawn(n):
        ss = g.bit_generator.seed_seq
        out.append(Seed(int(ss.entropy), tuple(int(k) for k in ss.spawn_key)))  # type: ignore[attr-defined]
    return out


@dataclass(frozen=True)
class TaskResult:
    """Outcome of one task: ``value`` (JSON-able) when ``ok``, else ``error`` (one line)."""

    key: str
    ok: bool
    value: Any = None
    error: str = ""
    runtime_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"key": self.key, "ok": self.ok, "value": self.value, "error": self.error,
                "runtime_s": self.runtime_s}


def default_executor() -> str:
    """``$UAVPLAN_EXECUTOR`` if set, else ``local`` when this machine has more than one
    core, else ``serial``."""
    env = os.environ.get("UAVPLAN_EXECUTOR")
    if env:
        return env
    return "local" if (os.cpu_count() or 1) > 1 else "serial"


def call_task(fn: Callable[[Any], Any], task: Any) -> TaskResult:
    """Run one task, turning an exception into a failed result (runs on the worker)."""
    t0 = time.perf_counter()
    try:
        value = fn(task)
    except Exception as e:  # a failed run is data, not a crash of the whole experiment
        return TaskResult(task.key, False, None, f"{type(e).__name__}: {e}", time.perf_counter() - t0)
    return TaskResult(task.key, True, value, "", time.perf_counter() - t0)


def _refuse_to_discard(path: Path, meta: Mapping[str, Any] | None, keys: Sequence[str]) -> None:
    """A fresh run would start ``path`` over: refuse when it holds an unfinished run of
    this very experiment (same settings), the one case where ``resume`` would save work.
    A finished one, or one with other settings, is replaced as before."""
    try:
        old_meta, old = read_results(path)
    except (OSError, ValueError):
        return
    if meta is None or old_meta != _jsonable(meta):
        return
    n = sum(1 for k in keys if k in old and old[k].ok)
    if 0 < n < len(keys):
        raise ValueError(f"{path} holds {n} of {len(keys)} runs of this experiment, unfinished: "
                         "resume it (--resume) or remove the file to start over")


def read_results(path: str | os.PathLike[str]) -> tuple[dict[str, Any] | None, dict[str, TaskResult]]:
    """``(meta, {key: result})`` from a JSON-lines results file (last good line per key wins)."""
    meta: dict[str, Any] | None = None
    out: dict[str, TaskResult] = {}
    p = Path(path)
    if not p.exists():
        return None, out
    for line in p.read_text().splitlines():
        try:
            d = json.loads(line)
        except json.JSONDecodeError:
            continue  # torn line of an interrupted write
        if "_meta" in d:
            meta = d["_meta"]
        elif isinstance(d, dict) and "key" in d:
            out[d["key"]] = TaskResult(d["key"], bool(d.get("ok")), d.get("value"), d.get("error", ""),
                                       float(d.get("runtime_s", 0.0)))
    return meta, out


class _Sink:
    """Appends results to the JSON-lines file, flushed and synced per line."""

    def __init__(self, path: Path | None, meta: dict[str, Any] | None, append: bool):
        self.f = None
        if path is None:
            return
        if not path.parent.is_dir():
            raise FileNotFoundError(f"{path}: directory {path.parent} does not exist")
        from groundstation.fileio import check_replaceable

        check_replaceable(path)  # a FIFO would block the open, a device swallow the journal
        fresh = not append or not path.exists() or path.stat().st_size == 0
        if append and not fresh:
            text = path.read_bytes()
            self.f = open(path, "ab")  # noqa: SIM115 (closed in close())
            if text and not text.endswith(b"\n"):
                self.f.write(b"\n")  # seal a torn last line so the next record starts clean
        else:
            self.f = open(path, "wb")  # noqa: SIM115
            self._write({"_meta": meta or {}})

    def _write(self, obj: dict[str, Any]) -> None:
        assert self.f is not None
        self.f.write((json.dumps(obj, allow_nan=True) + "\n").encode())
        self.f.flush()
        os.fsync(self.f.fileno())

    def add(self, r: TaskResult) -> None:
        if self.f is not None:
            self._write(r.to_json())

    def close(self) -> None:
        if self.f is not None:
            self.f.close()


class Progress(Protocol):
    """What a progress display is told: the start, each finished run, the end."""

    def start(self, label: str, total: int, done: int) -> None: ...

    def advance(self, result: TaskResult) -> None: ...

    def close(self) -> None: ...


def run_tasks(tasks: Sequence[Any], fn: Callable[[Any], Any], *, executor: str = "serial",
              workers: int | None = None, scheduler: str | None = None,
              results_path: str | os.PathLike[str] | None = None, resume: bool = False,
              meta: dict[str, Any] | None = None, progress: Progress | None = None, label: str = "runs",
              on_result: Callable[[TaskResult], None] | None = None) -> list[TaskResult]:
    """Run ``fn(task)`` for every task; results in task order (see the module docstring).

    Parameters
    ----------
    tasks
        Picklable objects with a unique ``key`` attribute and their own seed.
    fn
        Module-level function (picklable by reference for the Dask executors).
    executor, workers, scheduler
        ``"serial"``; ``"local"`` with ``workers`` processes (default: the core count, at
        most 4); ``"dask"`` with the scheduler address.
    results_path, resume, meta
        Incremental JSON-lines file; resume from it; settings that must match to resume.
    progress, label
        Told of the start (with ``label``), every finished run and the end.
    on_result
        Called in this process with each result as it arrives (TUI, logging).
    """
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, not {executor!r}")
    if executor == "dask" and not scheduler:
        raise ValueError("executor 'dask' needs a scheduler address (tcp://HOST:PORT)")
    if resume and results_path is None:
        raise ValueError("resume needs a results file")
    if workers is not None:
        _check_limit(check_workers, workers)
    if executor == "dask" and scheduler:
        _check_limit(check_scheduler, scheduler)
    path = Path(results_path) if results_path is not None else None
    done: dict[str, TaskResult] = {}
    if not resume and path is not None and path.exists():
        _refuse_to_discard(path, meta, keys)
    if resume and path is not None and path.exists():
        old_meta, old = read_results(path)
        if meta is not None and old_meta is not None and old_meta != _jsonable(meta):
            raise ValueError(f"{path} was written with different settings; "
                             "remove it or run without --resume")
        done = {k: r for k, r in old.items() if r.ok and k in set(keys)}
    todo = [t for t in tasks if t.key not in done]
    # connect before the results file is touched: an unreachable scheduler is its own error
    dask = _open_dask(executor, workers, scheduler) if todo and executor != "serial" else None
    try:
        sink = _Sink(path, _jsonable(meta) if meta is not None else None, append=resume)
    except BaseException:
        if dask is not None:
            _close_dask(*dask)
        raise
    if progress is not None:
        progress.start(label, len(tasks), len(done))
    results = dict(done)

    def collect(r: TaskResult) -> None:
        results[r.key] = r
        sink.add(r)
        if progress is not None:
            progress.advance(r)
        if on_result is not None:
            on_result(r)

    try:
        if not todo:
            pass
        elif executor == "serial":
            for t in todo:
                collect(call_task(fn, t))
        else:
            assert dask is not None
            _run_dask(todo, fn, collect, *dask)
    finally:
        if progress is not None:
            progress.close()
        sink.close()
        if dask is not None:
            _close_dask(*dask)
    return [results[k] for k in keys]


def _close_dask(client: Any, cluster: Any) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


def _check_limit(check: Callable[[Any], None], value: Any) -> None:
    from groundstation.experiments.errors import ExperimentInputError
    from missions.limits import LimitError

    try:
        check(value)
    except LimitError as e:
        raise ExperimentInputError(str(e)) from None


def _open_dask(executor: str, workers: int | None, scheduler: str | None) -> tuple[Any, Any]:
    """(client, cluster or None): a local cluster, or a client of the scheduler at
    ``scheduler``; one that cannot be reached within SCHEDULER_CONNECT_TIMEOUT_S is bad
    input naming ``--scheduler``."""
    from distributed import Client, LocalCluster

    from groundstation.experiments.errors import ExperimentInputError
    from missions.limits import SCHEDULER_CONNECT_TIMEOUT_S

    if executor == "local":
        n = workers or min(os.cpu_count() or 1, 4)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               silence_logs=logging.ERROR, dashboard_address=":0")  # random port: no clash
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=SCHEDULER_CONNECT_TIMEOUT_S), None
    except (OSError, TimeoutError, ValueError) as e:
        raise ExperimentInputError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                                   f"within {SCHEDULER_CONNECT_TIMEOUT_S:g} s ({type(e).__name__})") from None


def _run_dask(todo: Iterable[Any], fn: Callable[[Any], Any], collect: Callable[[TaskResult], None],
              client: Any, cluster: Any) -> None:
    from distributed import as_completed

    todo = list(todo)
    check_importable(fn, todo[0])
    futures = {client.submit(call_task, fn, t, key=f"task-{t.key}", pure=False): t.key for t in todo}
    for fut in as_completed(list(futures)):
        try:
            r = fut.result()
        except Exception as e:  # the worker died or the task could not run there
            r = TaskResult(futures[fut], False, None, f"{type(e).__name__}: {e}")
        collect(r)
        fut.release()


def check_importable(fn: Callable[[Any], Any], task: Any) -> None:
    """Fail fast if a fresh worker process cannot unpickle ``fn`` and ``task``.

    Dask workers import task functions and task types by module name; one defined in a
    module they cannot import (a test collected with ``--import-mode=importlib``, a file
    loaded by path) makes the worker's handler crash and the run hang, so check first.
    """
    import subprocess
    import sys

    import cloudpickle

    code = "import pickle, sys; pickle.loads(sys.stdin.buffer.read())"
    p = subprocess.run([sys.executable, "-c", code], input=cloudpickle.dumps((fn, task)),
                       capture_output=True, timeout=120)
    if p.returncode != 0:
        last = (p.stderr.decode(errors="replace").strip().splitlines() or ["?"])[-1]
        raise ValueError(f"a worker process cannot load the task function or task: {last} "
                         "(define them in an importable module)")


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=str))
