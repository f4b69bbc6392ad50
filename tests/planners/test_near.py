"""The nearby-cylinder kernels of FPAPF's large-field step against the field's brute force."""

from __future__ import annotations

import numpy as np
import pytest

from missions.random_field import random_field
from planners.obstacle_planners._field import ObstacleField
from planners.obstacle_planners._near import cylinder_table, free_run_steps, near_cylinders
from planners.obstacle_planners.fpapf import FPAPFParams, _Stepper, gaussian_repulsion


@pytest.fixture(scope="module")
def field300() -> ObstacleField:
    fld = ObstacleField.from_scenario(random_field(300, rng=np.random.default_rng(3)))
    assert fld.index is not None
    return fld


def _points_near_walls(fld: ObstacleField, rng: np.random.Generator, n: int) -> np.ndarray:
    """Points 0-12 m outside (and some inside) random walls, at 0-100 m (some above tops)."""
    i = rng.integers(0, fld.radii.size, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    rad = fld.radii[i] + rng.uniform(-2.0, 12.0, n)
    return np.column_stack([fld.centers[i, 0] + rad * np.cos(ang), fld.centers[i, 1] + rad * np.sin(ang),
                            rng.uniform(0, 100, n)])


def test_near_set_penalty_and_repulsion_equal_the_fields(field300):
    fld, rng = field300, np.random.default_rng(0)
    assert fld.index is not None
    table = cylinder_table(fld.index)
    st = _Stepper(fld, FPAPFParams(), np.random.default_rng(0))
    assert st.fast
    st.tabu.append(np.array([1.0, 2.0, 3.0]))
    st.tabu_r.append(6.0)
    kinds = set()
    for q in _points_near_walls(fld, rng, 60):
        near = near_cylinders(fld.index, table, table[:, 0] + 1j * table[:, 1], q, st.near_radius)
        sub = fld.near(q, st.near_radius)
        np.testing.assert_array_equal(near.r, sub.radii)
        x = q + rng.uniform(-6, 6, (40, 3))
        st.tabu[0] = q + rng.uniform(-5, 5, 3)
        st.near = sub
        ref = st.penalty(x, q, 0.0)
        np.testing.assert_allclose(st.fast_penalty(x, q, near), ref, rtol=1e-12, atol=1e-9)
        rel = near.relative_penalty(q, len(x), margin_m=4.0, per_m=10.0, collision=1e6,
                                    tabu=np.asarray(st.tabu), tabu_m=np.asarray(st.tabu_r), z_lo=-1.0)
        np.testing.assert_allclose(rel(x - q), ref, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(rel(x[::-1] - q), ref[::-1], rtol=1e-9, atol=1e-6)  # buffer reused
        kinds |= {bool((ref == 0).any()), bool((ref > 1e5).any())}
        if near.size:
            rho, away, below = sub.cylinder_horizontal(q)
            f_ref = gaussian_repulsion(rho, away, below, k_rep=0.1, zeta=10.0, sigma=5.0)
            np.testing.assert_allclose(near.repulsion(q, k_rep=0.1, zeta=10.0, sigma=5.0), f_ref,
                                       rtol=1e-12, atol=1e-15)
            legs = q + rng.uniform(-8, 8, (4, 3))
            clear = sub.legs_clear(q, legs)
            i = near.first_clear(q, legs)
            assert i == (int(np.argmax(clear)) if clear.any() else -1)
    assert kinds == {True, False}  # zero penalties and collisions both occurred


def test_free_run_steps_equals_stepping_point_by_point(field300):
    fld, rng = field300, np.random.default_rng(1)
    assert fld.index is not None
    radius = 10.0
    seen = set()
    for _ in range(80):
        q = np.array([*rng.uniform(0, fld.hi[0], 2), 12.0])
        if fld.index.within(q[:2], radius).size:
            continue
        ang = rng.uniform(0, 2 * np.pi)
        step = np.array([2.85 * np.cos(ang), 2.85 * np.sin(ang), rng.uniform(-0.1, 0.1)])
        n = free_run_steps(fld.index, q, step, radius, 60)
        ref = 0
        while ref < 60 and not fld.index.within((q + (ref + 1) * step)[:2], radius).size:
            ref += 1
        assert n == ref
        seen.add(n == 60)
    assert seen == {True, False}


def test_flat_array_step_plans_the_reference_steps_path(monkeypatch):
    """The large-field step (flat arrays, certificates, one draw per swarm) against the
    reference step on field subsets (``_Stepper.fast = False``, the code the paper's
    worlds run): the same evaluations, steps and raw path (to rounding), exact."""
    from planners import plan
    from planners.obstacle_planners import fpapf

    sc = random_field(300, rng=np.random.default_rng(3))
    fast = plan(sc, "fpapf", rng=np.random.default_rng(5))
    init = fpapf._Stepper.__init__

    def reference(self, *a, **k):
        init(self, *a, **k)
        self.fast = False

    monkeypatch.setattr(fpapf._Stepper, "__init__", reference)
    ref = plan(sc, "fpapf", rng=np.random.default_rng(5))
    assert fast.status == ref.status == "exact"
    assert (fast.nfev, fast.extra["steps"], fast.extra["escapes"]) == (ref.nfev, ref.extra["steps"], ref.extra["escapes"])
    assert fast.extra["raw_length"] == pytest.approx(ref.extra["raw_length"], abs=1e-6)
    np.testing.assert_allclose(fast.path, ref.path, atol=1e-6)


def test_shortcut_fan_test_equals_the_fields_leg_test(field300):
    from planners.obstacle_planners._shortcut import _fan_clear

    fld, rng = field300, np.random.default_rng(2)
    for floor in (0.0, 2.0):
        for _ in range(20):
            a = np.array([*rng.uniform(0, fld.hi[0], 2), rng.uniform(0, 60)])
            b = a + rng.uniform(-300, 300, (50, 3)) * [1, 1, 0.1]
            ref = fld.legs_clear(a, b, floor_m=floor)
            np.testing.assert_array_equal(_fan_clear(fld, a, b, floor), ref)
    assert 0 < ref.mean() < 1
