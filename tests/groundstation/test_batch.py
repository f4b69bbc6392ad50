"""Batch engine: executors agree bit for bit, results stream to disk, runs resume."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from groundstation.experiments.batch import Seed, read_results, run_tasks, spawn_seeds
from planners.benchmarks.experiment import CecTask, run_cec


def _cec_tasks(runs=3, iters=15):
    seeds = spawn_seeds(7, runs)
    return [CecTask(m, k, 10, r, 12, iters, None, seeds[r].entropy, seeds[r].spawn_key)
            for m in ("ahapso", "gwo") for k in (1, 22) for r in range(runs)]


@dataclass(frozen=True)
class Job:
    key: str
    seed: Seed
    fail: bool = False


def draw(job: Job) -> float:
    if job.fail:
        raise RuntimeError("boom")
    return float(job.seed.rng().random())


def test_spawned_seeds_equal_generator_spawn():
    gens = np.random.default_rng(11).spawn(4)
    for s, g in zip(spawn_seeds(11, 4), gens, strict=True):
        assert s.rng().random(3).tolist() == g.random(3).tolist()


def test_serial_and_local_cluster_identical():
    tasks = _cec_tasks()
    a = run_tasks(tasks, run_cec, executor="serial")
    b = run_tasks(tasks, run_cec, executor="local", workers=2)
    assert [r.key for r in a] == [t.key for t in tasks] == [r.key for r in b]
    assert all(r.ok for r in a + b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.value["error"] == rb.value["error"]
        assert ra.value["x"] == rb.value["x"]
        assert ra.value["curve_error"] == rb.value["curve_error"]
    # runs differ from each other (seeds really are spawned per run)
    assert len({r.value["error"] for r in a}) > len(a) // 2


def test_failures_are_results_not_crashes(tmp_path):
    seeds = spawn_seeds(0, 3)
    jobs = [Job("a", seeds[0]), Job("b", seeds[1], fail=True), Job("c", seeds[2])]
    res = run_tasks(jobs, draw, results_path=tmp_path / "r.jsonl")
    assert [r.ok for r in res] == [True, False, True]
    assert "RuntimeError: boom" in res[1].error
    meta, stored = read_results(tmp_path / "r.jsonl")
    assert meta == {} and set(stored) == {"a", "b", "c"}


def interrupted_after(n: int, calls: list[str]):
    """A job function that runs ``n`` jobs (their keys into ``calls``), then is interrupted."""
    def fn(job):
        if len(calls) == n:
            raise KeyboardInterrupt
        calls.append(job.key)
        return draw(job)
    return fn


def test_interrupted_run_resumes_without_redoing_finished_runs(tmp_path):
    seeds = spawn_seeds(5, 6)
    jobs = [Job(f"j{i}", s) for i, s in enumerate(seeds)]
    path = tmp_path / "runs.jsonl"
    meta = {"experiment": "draws", "seed": 5}
    full = run_tasks(jobs, draw)

    calls: list[str] = []
    with pytest.raises(KeyboardInterrupt):
        run_tasks(jobs, interrupted_after(3, calls), results_path=path, meta=meta)
    assert calls == ["j0", "j1", "j2"]
    with open(path, "a") as f:  # a write torn by the interruption
        f.write('{"key": "j3", "ok": tr')

    rerun: list[str] = []

    def counting(job):
        rerun.append(job.key)
        return draw(job)

    res = run_tasks(jobs, counting, results_path=path, resume=True, meta=meta)
    assert rerun == ["j3", "j4", "j5"]
    assert [r.value for r in res] == [r.value for r in full]
    _, stored = read_results(path)
    assert set(stored) == {f"j{i}" for i in range(6)}

    with pytest.raises(ValueError, match="different settings"):
        run_tasks(jobs, draw, results_path=path, resume=True, meta={"seed": 6})


def test_a_fresh_run_does_not_discard_an_unfinished_journal(tmp_path):
    """Forgetting --resume after an interruption must not throw the finished runs away."""
    jobs = [Job(f"j{i}", s) for i, s in enumerate(spawn_seeds(2, 4))]
    path = tmp_path / "runs.jsonl"
    meta = {"experiment": "draws"}

    with pytest.raises(KeyboardInterrupt):
        run_tasks(jobs, interrupted_after(2, []), results_path=path, meta=meta)
    before = path.read_text()
    with pytest.raises(ValueError, match="holds 2 of 4 runs.*--resume"):
        run_tasks(jobs, draw, results_path=path, meta=meta)
    assert path.read_text() == before  # untouched
    # other settings, or a finished journal: a fresh run replaces it as before
    run_tasks(jobs, draw, results_path=path, meta={"experiment": "other"})
    run_tasks(jobs, draw, results_path=path, meta={"experiment": "other"})
    assert len(read_results(path)[1]) == 4


def test_bad_arguments():
    jobs = [Job("a", spawn_seeds(0, 1)[0])] * 2
    with pytest.raises(ValueError, match="unique"):
        run_tasks(jobs, draw)
    with pytest.raises(ValueError, match="scheduler"):
        run_tasks(jobs[:1], draw, executor="dask")
    with pytest.raises(ValueError, match="executor"):
        run_tasks(jobs[:1], draw, executor="threads")



def test_existing_scheduler_gives_the_same_numbers():
    """``executor="dask"`` submits to a running scheduler (here one we start ourselves).
    Task functions must be importable on the workers: a planners function, not a test's."""
    import logging

    from distributed import LocalCluster

    tasks = _cec_tasks(runs=2, iters=5)[:4]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                      dashboard_address=":0") as cluster:
        remote = run_tasks(tasks, run_cec, executor="dask", scheduler=cluster.scheduler_address)
    local = run_tasks(tasks, run_cec)
    assert [r.value["error"] for r in remote] == [r.value["error"] for r in local]


def test_unimportable_task_function_fails_fast(tmp_path):
    import importlib.util
    import sys

    from groundstation.experiments.batch import check_importable

    src = tmp_path / "hidden_tasks.py"
    src.write_text("def fn(task):\n    return 1\n")
    spec = importlib.util.spec_from_file_location("uavplan_hidden_tasks", src)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["uavplan_hidden_tasks"] = mod
    try:
        spec.loader.exec_module(mod)
        with pytest.raises(ValueError, match="cannot load"):
            check_importable(mod.fn, _cec_tasks(runs=1)[0])
        check_importable(run_cec, _cec_tasks(runs=1)[0])  # an importable one passes
    finally:
        del sys.modules["uavplan_hidden_tasks"]
