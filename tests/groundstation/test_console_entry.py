"""The ``uavplan`` entry point: one BLAS thread by default, the user's setting kept."""

from __future__ import annotations

import os

from groundstation import console


def test_one_blas_thread_unless_the_user_sets_it(monkeypatch):
    for var in console.BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    console.one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "4"
    assert os.environ["OMP_NUM_THREADS"] == os.environ["MKL_NUM_THREADS"] == "1"
