"""Track prediction (issue 21): constant turn rate and velocity (CTRV) from ADS-B reports.

The reports are the emulator's own (``sitl.emulator.world.World.traffic``: the encoder and
its quantisation of heading and speed), folded by :class:`Knowledge` as in flight; no
sockets, a few hundred reports per test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from groundstation.replan.knowledge import Knowledge, Track
from groundstation.replan.predict import ReplanParams
from groundstation.replan.replanner import track_as_moving
from missions.scenarios import load_scenario
from planners.scenario import MovingObstacle
from sitl.emulator.world import World

REPORT_S = 0.2  # the emulator's 5 Hz


def _fly(world: World, kn: Knowledge, t_end: float) -> None:
    """Reports of every obstacle from t = 0 to ``t_end`` (vehicle clock = world clock)."""
    for t in np.arange(0.0, t_end + 1e-9, REPORT_S):
        world.t = float(t)
        kn.clock(int(round(t * 1000)), float(t))
        for msg in world.traffic(float(t)):
            kn.update(msg, float(t))


def _env4_errors(prediction: str, taus: np.ndarray, trials: int = 6) -> np.ndarray:
    """Prediction errors (n, len(taus)) over Env 4's obstacles at random phases."""
    sc = load_scenario("env4")
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(trials):
        mo = tuple(dataclasses.replace(m, phase=float(rng.uniform(0, 2 * math.pi)),
                                       phase_z=float(rng.uniform(0, 2 * math.pi))) for m in sc.moving_obstacles)
        world = World(dataclasses.replace(sc, moving_obstacles=mo), sc.home)
        kn = Knowledge(home=sc.home, prediction=prediction)
        t = 0.0
        for t_stop in np.arange(20.0, 50.0, 3.1):
            while t <= t_stop + 1e-9:
                world.t = t
                kn.clock(int(round(t * 1000)), t)
                for msg in world.traffic(t):
                    kn.update(msg, t)
                t += REPORT_S
            truth = np.stack([world.moving_state(kn.sim_now(world.t) + tau)[0] for tau in taus], axis=1)
            for i, tr in enumerate(sorted(kn.tracks.values(), key=lambda x: x.icao)):
                pred = tr.predict(kn.sim_now(world.t) + taus)
                errs.append(np.linalg.norm(pred - truth[i], axis=1))
    return np.asarray(errs)


def test_ctrv_predicts_a_circling_target_where_a_straight_line_does_not():
    sc = load_scenario("env4")
    circle = MovingObstacle(center=(100.0, 100.0, 30.0), semi_axes=(15.0, 15.0), period_s=30.0, radius=6.0)
    world = World(dataclasses.replace(sc, moving_obstacles=(circle,)), sc.home)
    for model, worst in (("ctrv", 0.5), ("cv", None)):
        kn = Knowledge(home=sc.home, prediction=model)
        _fly(world, kn, 5.0)
        (tr,) = kn.tracks.values()
        truth = world.moving_state(world.t + 6.0)[0][0]
        err = float(np.linalg.norm(tr.predict(world.t + 6.0) - truth))
        if worst is not None:
            assert abs(tr.turn_rate_rps - 2 * math.pi / 30.0) < 0.01, tr.turn_rate_rps
            assert err < worst, err
        else:
            assert err > 8.0, err  # the tangent: 6 s at 3.1 m/s on a 15 m circle


def test_on_env4_the_ctrv_error_stays_inside_the_grown_margin_and_the_straight_lines_leaves_it():
    p = ReplanParams()
    taus = np.array([2.0, 4.0, 6.0, 8.0, 10.0, 12.0])
    margin = p.margin_m + p.margin_growth_mps * taus
    ctrv = np.percentile(_env4_errors("ctrv", taus), 95, axis=0)
    cv = np.percentile(_env4_errors("cv", taus), 95, axis=0)
    assert (ctrv < margin).all(), (ctrv, margin)
    assert (cv[2:] > margin[2:]).all(), (cv, margin)  # from 6 s ahead on
    assert (ctrv[3:] < 0.7 * cv[3:]).all(), (ctrv, cv)


def test_the_climb_is_clipped_to_the_envelope_only_once_the_target_turned_back_both_ways():
    sc = load_scenario("env4")
    bob = MovingObstacle(center=(100.0, 100.0, 30.0), semi_axes=(15.0, 15.0), period_s=30.0, radius=6.0,
                         vertical_amplitude=5.0, vertical_period_s=12.0)
    world = World(dataclasses.replace(sc, moving_obstacles=(bob,)), sc.home)
    kn = Knowledge(home=sc.home)
    _fly(world, kn, 2.0)  # climbing from 30 m: not turned back yet
    (tr,) = kn.tracks.values()
    assert tr.z_bounds == (-math.inf, math.inf)
    assert tr.predict(world.t + 10.0)[2] > 40.0
    _fly(world, kn, 20.0)  # over a top (t = 3 s) and a bottom (t = 9 s)
    (tr,) = kn.tracks.values()
    lo, hi = tr.z_bounds
    assert 24.9 < lo < 25.2 and 34.8 < hi < 35.1, tr.z_bounds
    z = tr.predict(world.t + np.arange(0.0, 12.0, 0.5))[:, 2]
    assert z.min() >= lo and z.max() <= hi
    # a steady climber is never clipped
    climber = Track(icao=2, callsign="C", pos=np.array([0.0, 0.0, 10.0]), vel=np.array([3.0, 0.0, 2.0]),
                    sim_s=0.0, wall_s=0.0)
    assert climber.predict(10.0)[2] == pytest.approx(30.0)


def test_a_turning_track_is_the_planners_moving_sphere_on_its_predicted_circle():
    for turn in (0.25, -0.25, 0.0):
        tr = Track(icao=1, callsign="X", pos=np.array([10.0, 20.0, 30.0]), vel=np.array([2.0, 1.0, 0.0]),
                   sim_s=5.0, wall_s=0.0, turn_rate_rps=turn)
        m = track_as_moving(tr, 7.0, 5.0)
        w = 2 * math.pi / m.period_s
        for t in (0.0, 3.0, 8.0):
            th = w * t + m.phase
            p = (m.center[0] + m.semi_axes[0] * math.cos(th), m.center[1] + m.semi_axes[1] * math.sin(th))
            assert np.allclose(p, tr.predict(7.0 + t)[:2], atol=0.02), (turn, t)


def test_the_prediction_model_is_a_checked_parameter():
    assert ReplanParams().prediction == "ctrv"
    with pytest.raises(ValueError, match="prediction"):
        ReplanParams(prediction="kalman")
    with pytest.raises(ValueError, match="prediction"):
        Knowledge(home=load_scenario("env4").home, prediction="straight")
