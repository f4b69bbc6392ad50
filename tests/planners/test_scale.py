"""Large obstacle fields (issue 22): the generator, the k-d tree index against brute force,
and FPAPF escaping local minima on a 1,000-cylinder field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from missions.random_field import ENV3_CYLINDERS, field_side_m, random_field
from missions.scenarios import dumps, loads
from planners import geometry, plan, spatial
from planners.obstacle_planners._field import ObstacleField, segments_hit_cylinders
from planners.obstacle_planners.fpapf import FPAPFParams


def _brute(sc):
    """The same scenario with the index switched off (brute force over every cylinder)."""
    twin = dataclasses.replace(sc)
    twin.__dict__["_cylinder_index"] = None
    return twin


@pytest.fixture(scope="module")
def field300():
    return random_field(300, rng=np.random.default_rng(7))


def _points(sc, rng, n):
    hi = sc.bounds.hi
    p = rng.uniform([0, 0, -5], [hi[0], hi[1], 110], (n, 3))
    c, r, h = sc.cylinder_arrays
    # plus points at and just around walls and tops, where nearest-centre and nearest-wall differ
    i = rng.integers(0, len(r), n // 2)
    ang = rng.uniform(0, 2 * np.pi, n // 2)
    rad = r[i] + rng.uniform(-1, 3, n // 2)
    near = np.column_stack([c[i, 0] + rad * np.cos(ang), c[i, 1] + rad * np.sin(ang),
                            h[i] + rng.uniform(-3, 3, n // 2)])
    return np.vstack([p, near])


# ------------------------------------------------------------------------ generator
def test_random_field_density_gaps_endpoints_and_seed():
    a = random_field(200, rng=np.random.default_rng(3))
    b = random_field(200, rng=np.random.default_rng(3))
    assert [o.center for o in a.obstacles] == [o.center for o in b.obstacles]
    assert random_field(200, rng=np.random.default_rng(4)).obstacles != a.obstacles
    side = field_side_m(200)
    assert a.bounds.x == (0.0, round(side, 2)) and len(a.obstacles) == 200
    assert abs(side * side / 200 - 200 * 200 / 12) < 1e-6  # Env 3's area per cylinder
    c, r, h = a.cylinder_arrays
    assert set(zip(r, h, strict=True)) <= {(float(x), float(y)) for x, y in ENV3_CYLINDERS}
    gap = np.hypot(*(c[:, None] - c[None]).transpose(2, 0, 1)) - r[:, None] - r[None]
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= 1.0 - 0.02  # centres rounded to 1 cm
    for end in (a.start_array, a.goal_array):
        assert (np.hypot(*(c - end[:2]).T) - r).min() >= 15.0 - 0.01
    assert a.start == (10.0, 10.0, 10.0) and a.goal[:2] == (round(side - 10, 2),) * 2


def test_random_field_round_trips_through_the_scenario_format():
    sc = random_field(100, rng=np.random.default_rng(0))
    back = loads(dumps(sc), source="field100.toml")
    assert back.obstacles == sc.obstacles and back.bounds == sc.bounds
    assert back.start == sc.start and back.goal == sc.goal


def test_random_field_rejects_bad_input():
    with pytest.raises(ValueError, match="n must be >= 1"):
        random_field(0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="could not place"):
        random_field(50, rng=np.random.default_rng(0), min_gap_m=500.0, max_tries=3)


# ------------------------------------------------------------------------ index vs brute force
def test_index_clearance_equals_brute_force(field300):
    sc = field300
    assert spatial.cylinder_index(sc) is not None
    p = _points(sc, np.random.default_rng(1), 4000)
    fast = geometry.cylinder_clearance(sc, p)
    slow = geometry.cylinder_clearance(_brute(sc), p)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12)
    assert (slow == 0).any() and (slow > 20).any()  # inside, at the walls and far above
    fld = ObstacleField.from_scenario(sc)
    np.testing.assert_allclose(fld.clearance(p), fld.cylinder_distance(p).min(axis=-1), atol=1e-12)


def test_index_segment_checks_equal_brute_force(field300):
    sc, rng = field300, np.random.default_rng(2)
    a = _points(sc, rng, 1500)
    # short legs, long diagonals across the field and zero-length legs
    b = np.vstack([a[:500] + rng.normal(0, 15, (500, 3)), a[500:1000][::-1], a[1000:1100],
                   a[1100:] + rng.normal(0, 3, (len(a) - 1100, 3))])
    hit, t_hit = geometry._cylinder_hits(a, b, sc)
    c, r, h = sc.cylinder_arrays
    hit0, t0 = geometry._cylinder_hit_params(a, b, c, r, h)
    np.testing.assert_array_equal(hit, hit0)
    np.testing.assert_allclose(t_hit, t0, atol=1e-12)
    assert 0.05 < hit.mean() < 0.95
    np.testing.assert_array_equal(geometry.segments_clear(sc, a, b), geometry.segments_clear(_brute(sc), a, b))
    fld = ObstacleField.from_scenario(sc)
    for floor in (0.0, 2.0):
        ref = ~segments_hit_cylinders(a, b, c, r + floor, h + floor)
        np.testing.assert_array_equal(fld.legs_clear(a, b, floor_m=floor), ref)


def test_index_near_equals_brute_force(field300):
    fld = ObstacleField.from_scenario(field300)
    for q in _points(field300, np.random.default_rng(3), 50):
        sub = fld.near(q, 10.0)
        d = np.hypot(*(q[:2] - fld.centers).T) - fld.radii
        np.testing.assert_array_equal(sub.centers, fld.centers[d <= 10.0])
        assert sub.index is None


def test_index_path_metrics_and_cost_equal_brute_force(field300):
    sc = field300
    path = np.array([sc.start, (120, 300, 30), (700, 600, 95), sc.goal], dtype=float)
    m_fast, m_slow = (geometry.first_collision(s, path) for s in (sc, _brute(sc)))
    assert (m_fast is None) == (m_slow is None)
    if m_fast is not None:
        assert m_fast[0] == m_slow[0]
        np.testing.assert_allclose(m_fast[1], m_slow[1], atol=1e-9)
    from planners.cost import cost_dict
    from planners.metrics import path_metrics

    for k, v in path_metrics(sc, path).items():
        assert v == pytest.approx(path_metrics(_brute(sc), path)[k], abs=1e-9) if isinstance(v, float) else True
    assert cost_dict(sc, path) == pytest.approx(cost_dict(_brute(sc), path), rel=1e-12)


# ------------------------------------------------------------------------ FPAPF at scale
def test_fpapf_plans_exact_on_a_1000_cylinder_field():
    """Seed 0's field traps the paper's FPAPF between two cylinders 6 m apart (it stopped
    as a local minimum after 365 m of 2,560); the escape swarm gets it out."""
    sc = random_field(1000, rng=np.random.default_rng(0))
    small = FPAPFParams(pop_size=20, pso_iter=4)
    r = plan(sc, "fpapf", params=small, rng=np.random.default_rng(100))
    assert r.status == "exact", r.reason
    assert geometry.path_collision_free(_brute(sc), r.path)
    straight = float(np.linalg.norm(sc.goal_array - sc.start_array))
    assert r.metrics["length"] < 1.05 * straight
    assert r.metrics["min_clearance"] >= 1.0


def test_fpapf_escape_and_free_steps_stay_off_in_the_papers_worlds():
    from missions.scenarios import load_scenario

    r = plan(load_scenario("env3"), "fpapf", rng=np.random.default_rng(0))
    assert r.status == "exact" and r.extra["escapes"] == 0
    assert spatial.cylinder_index(load_scenario("env3")) is None


def test_free_space_runs_are_repeated_free_steps(monkeypatch):
    """One long free leg lands where the free steps one by one would have: the same raw
    path length with fewer waypoints (the ray cast switched off gives single steps)."""
    from planners.obstacle_planners import fpapf

    sc = random_field(150, rng=np.random.default_rng(11))
    small = FPAPFParams(pop_size=12, pso_iter=3, compiled=False)  # the numpy ray cast (the compiled one: test_kernel)
    macro = plan(sc, "fpapf", params=small, rng=np.random.default_rng(5))
    monkeypatch.setattr(fpapf, "free_run_steps", lambda *a: 0)
    single = plan(sc, "fpapf", params=small, rng=np.random.default_rng(5))
    assert macro.status == single.status == "exact"
    assert macro.extra["free_steps"] == single.extra["free_steps"] > 0
    assert macro.extra["raw_waypoints"] < single.extra["raw_waypoints"]
    assert macro.extra["raw_length"] == pytest.approx(single.extra["raw_length"], abs=1e-6)
    assert macro.metrics["length"] == pytest.approx(single.metrics["length"], rel=0.02)


def test_step_budget_grows_with_the_route():
    from planners.obstacle_planners._rollout import (
        MAX_ROLLOUT_STEPS,
        Termination,
        default_termination,
    )

    t = default_termination()
    assert FPAPFParams().termination == t
    assert t.budget(np.zeros(3), np.array([180.0, 180.0, 5.0])) == 2000  # Env 3: unchanged
    assert t.budget(np.zeros(3), np.array([2000.0, 2000.0, 0.0])) == 5657
    assert t.budget(np.zeros(3), np.array([9.9e6, 9.9e6, 0.0])) == MAX_ROLLOUT_STEPS  # capped
    assert Termination(max_steps=5).budget(np.zeros(3), np.array([5000.0, 0, 0])) == 5  # as asked
    with pytest.raises(ValueError):
        Termination(max_steps_per_m=-1)


def test_fpapf_escapes_the_pocket_between_two_cylinders():
    """Two cylinders 3.2 m apart across the route (their 4 m margins overlap in the gap):
    the swarm is trapped in the pocket (escapes >= 1) and the tabu column sends it around
    the pair, exact, on every seed (with tabu spheres the swarm fell back in above or
    below the sphere on the bench's 10,000-cylinder fields)."""
    from missions.random_field import DEFAULT_HOME
    from planners.scenario import Bounds, Cylinder, Scenario

    obs = [Cylinder(center=(200.0, 200.0 + s * 7.6), radius=6.0, height=60.0) for s in (-1, 1)]
    obs += [Cylinder(center=(20.0 + 6 * i, 950.0), radius=2.0, height=10.0) for i in range(62)]  # the index
    sc = Scenario(name="pocket", kind="obstacles", bounds=Bounds(x=(0, 400), y=(0, 1000), z=(0, 100)),
                  start=(50.0, 200.0, 15.0), goal=(350.0, 200.0, 15.0), home=DEFAULT_HOME,
                  obstacles=tuple(obs))
    assert spatial.cylinder_index(sc) is not None
    escapes = 0
    for seed in range(3):
        r = plan(sc, "fpapf", rng=np.random.default_rng(seed))
        assert r.status == "exact", r.reason
        assert geometry.path_collision_free(sc, r.path) and r.metrics["min_clearance"] >= 1.0
        assert r.metrics["length"] < 1.02 * 300.0
        escapes += r.extra["escapes"]
    assert escapes >= 3
