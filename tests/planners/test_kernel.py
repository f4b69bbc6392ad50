"""FPAPF's compiled large-field step (numba) against the numpy step and the field's queries."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from missions.random_field import random_field
from planners.obstacle_planners._field import ObstacleField, segments_hit_cylinders
from planners.obstacle_planners._near import cylinder_table, free_run_steps
from planners.obstacle_planners.fpapf import FPAPFParams, _Stepper

kernel = pytest.importorskip("planners.obstacle_planners._kernel")


@pytest.fixture(scope="module")
def field300() -> ObstacleField:
    fld = ObstacleField.from_scenario(random_field(300, rng=np.random.default_rng(3)))
    assert fld.index is not None
    return fld


@pytest.fixture(scope="module")
def grid300(field300):
    table = cylinder_table(field300.index)
    return table, kernel.cylinder_grid(table, 19.0)


def test_compiled_step_plans_the_numpy_steps_path():
    """The same random stream, so the same swarm: steps, evaluations, escapes, guarded
    steps and the path (to rounding) equal the numpy large-field step's."""
    from planners import plan

    sc = random_field(300, rng=np.random.default_rng(3))
    fast = plan(sc, "fpapf", params=FPAPFParams(compiled=True), rng=np.random.default_rng(5))
    ref = plan(sc, "fpapf", params=FPAPFParams(compiled=False), rng=np.random.default_rng(5))
    assert fast.status == ref.status == "exact"
    keys = ("steps", "escapes", "guarded_steps", "free_steps", "raw_waypoints")
    assert fast.nfev == ref.nfev and [fast.extra[k] for k in keys] == [ref.extra[k] for k in keys]
    assert fast.extra["raw_length"] == pytest.approx(ref.extra["raw_length"], abs=1e-6)
    np.testing.assert_allclose(fast.path, ref.path, atol=1e-6)


def test_grid_near_set_equals_the_index(field300, grid300):
    fld, (table, (start, items, grid)) = field300, grid300
    rng = np.random.default_rng(0)
    sizes = set()
    for xy in np.vstack([rng.uniform(-50, fld.hi[0] + 50, (200, 2)), fld.centers[:50] + 9.0]):
        got = kernel.near_set(start, items, grid, table, xy[0], xy[1], 10.0)
        np.testing.assert_array_equal(got, fld.index.within(xy, 10.0))
        sizes.add(min(got.size, 2))
    assert sizes == {0, 1, 2}


def test_grid_free_run_equals_the_ray_cast(field300, grid300):
    fld, (table, (start, items, grid)) = field300, grid300
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(120):
        q = np.array([*rng.uniform(0, fld.hi[0], 2), 12.0])
        ang = rng.uniform(0, 2 * np.pi)
        step = np.array([2.85 * np.cos(ang), 2.85 * np.sin(ang), rng.uniform(-0.1, 0.1)])
        n_max = int(rng.integers(0, 300))
        ref = free_run_steps(fld.index, q, step, 10.0, n_max)
        assert kernel.free_run(start, items, grid, table, q, step, 10.0, n_max) == ref
        seen.add("all" if ref == n_max else ("none" if ref == 0 else "some"))
    assert seen == {"all", "none", "some"}


def test_leg_test_equals_the_fields(field300):
    fld, rng = field300, np.random.default_rng(2)
    hits = []
    for _ in range(300):
        a = np.array([*rng.uniform(0, fld.hi[0], 2), rng.uniform(0, 60)])
        b = a + rng.uniform(-30, 30, 3) * ([1, 1, 0.3] if rng.random() < 0.8 else [1, 1, 0])
        cx, cy, r, h = (np.ascontiguousarray(v) for v in (fld.centers[:, 0], fld.centers[:, 1], fld.radii,
                                                             fld.heights))
        ref = bool(segments_hit_cylinders(a, b, fld.centers, fld.radii, fld.heights))
        assert kernel._leg_hits(a, b, cx, cy, r, h) == ref
        hits.append(ref)
    assert 0 < np.mean(hits) < 1


def test_compiled_is_the_default_in_large_static_fields_only(field300, monkeypatch):
    assert _Stepper(field300, FPAPFParams(), np.random.default_rng(0)).kernel is kernel
    assert _Stepper(field300, FPAPFParams(compiled=False), np.random.default_rng(0)).kernel is None
    small = ObstacleField.from_scenario(random_field(12, rng=np.random.default_rng(0)))
    assert _Stepper(small, FPAPFParams(compiled=True), np.random.default_rng(0)).kernel is None
    # without numba: the numpy step by default, a clear error when it is required
    import planners.obstacle_planners as pkg

    monkeypatch.setitem(sys.modules, "planners.obstacle_planners._kernel", None)
    monkeypatch.delattr(pkg, "_kernel")
    assert _Stepper(field300, FPAPFParams(), np.random.default_rng(0)).kernel is None
    with pytest.raises(ValueError, match="needs numba"):
        _Stepper(field300, FPAPFParams(compiled=True), np.random.default_rng(0))


def test_grid_legs_test_equals_the_fields(field300, grid300):
    """The shortcut's fan test on the grid: short and long legs (up to 800 m, across many
    cells), with and without the floor, against ``ObstacleField.legs_clear``."""
    fld, (table, (start, items, grid)) = field300, grid300
    rng = np.random.default_rng(4)
    for floor in (0.0, 2.0):
        for span in (20.0, 300.0):
            a = np.array([*rng.uniform(0, fld.hi[0], 2), rng.uniform(0, 60)])
            b = a + rng.uniform(-span, span, (60, 3)) * [1, 1, 0.1]
            ref = fld.legs_clear(a, b, floor_m=floor)
            out = np.empty(len(b), dtype=bool)
            kernel.legs_clear(start, items, grid, table, np.repeat(a[None], len(b), axis=0), b, floor, out)
            np.testing.assert_array_equal(out, ref)
    assert 0 < ref.mean() < 1


def test_compiled_escape_equals_the_numpy_escape():
    """A seeded 1,000-cylinder route with an escape swarm: the compiled escape (the same
    draws, fitness, swarm and guard) gives the numpy path's steps, evaluations and path."""
    from planners import plan

    sc = random_field(1000, rng=np.random.default_rng(0))
    fast = plan(sc, "fpapf", params=FPAPFParams(compiled=True), rng=np.random.default_rng(5))
    ref = plan(sc, "fpapf", params=FPAPFParams(compiled=False), rng=np.random.default_rng(5))
    assert fast.status == ref.status == "exact" and fast.extra["escapes"] == ref.extra["escapes"] >= 1
    assert fast.nfev == ref.nfev and fast.extra["steps"] == ref.extra["steps"]
    assert fast.extra["guarded_steps"] == ref.extra["guarded_steps"]
    np.testing.assert_allclose(fast.path, ref.path, atol=1e-6)


def test_one_compiled_signature_whatever_the_scenarios_number_types():
    """Integer bounds and parameters reach the kernels as float64: no second compile
    (seconds each) for a scenario written with whole numbers."""
    import dataclasses

    from planners import plan
    from planners.scenario import Bounds

    sc = random_field(300, rng=np.random.default_rng(3))
    hi = [int(v) + 1 for v in (sc.bounds.x[1], sc.bounds.y[1], sc.bounds.z[1])]
    whole = dataclasses.replace(sc, bounds=Bounds(x=(0, hi[0]), y=(0, hi[1]), z=(0, hi[2])))
    params = FPAPFParams(reach_m=6, safety_margin_m=4, shortcut_clearance_m=2, escape_reach_m=24, tabu_radius_m=6)
    for s in (sc, whole):
        assert plan(s, "fpapf", params=params, rng=np.random.default_rng(5)).status == "exact"
    for fn in (kernel.fast_step, kernel.legs_clear):
        assert len(fn.signatures) == 1, fn.signatures


def test_sparse_field_over_a_large_area_gets_larger_cells():
    """100 cylinders over 2,000 km: the grid stays small (its cells grow) and answers the
    index's near sets."""
    from planners.spatial import CylinderIndex

    rng = np.random.default_rng(6)
    c = rng.uniform(0, 2e6, (100, 2))
    r, h = rng.uniform(4, 9, 100), rng.uniform(10, 60, 100)
    index = CylinderIndex(c, r, h)
    table = cylinder_table(index)
    start, items, grid = kernel.cylinder_grid(table, 19.0)
    assert start.size <= kernel.GRID_MAX_CELLS + 1 and grid[2] > 19.0
    for xy in np.vstack([c[:20] + 12.0, rng.uniform(0, 2e6, (20, 2))]):
        for radius in (10.0, 5e4):
            np.testing.assert_array_equal(kernel.near_set(start, items, grid, table, xy[0], xy[1], radius),
                                          index.within(xy, radius))
