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


def _env4_errors(prediction: str, taus: np.ndarray, trials: int = 6, t_from: float = 20.0) -> np.ndarray:
    """Prediction errors (3, n, len(taus)) over Env 4's obstacles at random phases, from
    ``t_from`` seconds of reports on: the distance, its horizontal part, and the vertical
    distance outside the altitudes between the track's present and predicted one (both
    clipped to its envelope: the cylinder margin's vertical span)."""
    sc = load_scenario("env4")
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(trials):
        mo = tuple(dataclasses.replace(m, phase=float(rng.uniform(0, 2 * math.pi)),
                                       phase_z=float(rng.uniform(0, 2 * math.pi))) for m in sc.moving_obstacles)
        world = World(dataclasses.replace(sc, moving_obstacles=mo), sc.home)
        kn = Knowledge(home=sc.home, prediction=prediction)
        t = 0.0
        for t_stop in np.arange(t_from, 50.0, 3.1):
            while t <= t_stop + 1e-9:
                world.t = t
                kn.clock(int(round(t * 1000)), t)
                for msg in world.traffic(t):
                    kn.update(msg, t)
                t += REPORT_S
            truth = np.stack([world.moving_state(kn.sim_now(world.t) + tau)[0] for tau in taus], axis=1)
            for i, tr in enumerate(sorted(kn.tracks.values(), key=lambda x: x.icao)):
                pred = tr.predict(kn.sim_now(world.t) + taus)
                d = pred - truth[i]
                z0 = float(np.clip(tr.pos[2], *tr.z_bounds))
                lo, hi = np.minimum(z0, pred[:, 2]), np.maximum(z0, pred[:, 2])
                zt = truth[i][:, 2]
                errs.append([np.linalg.norm(d, axis=1), np.hypot(d[:, 0], d[:, 1]),
                             np.maximum(np.maximum(lo - zt, zt - hi), 0.0)])
    return np.moveaxis(np.asarray(errs), 1, 0)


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
    p = ReplanParams(traffic_margin="sphere")
    taus = np.array([2.0, 4.0, 6.0, 8.0, 10.0, 12.0])
    margin = p.margin_m + p.margin_growth_mps * taus
    ctrv = np.percentile(_env4_errors("ctrv", taus)[0], 95, axis=0)
    cv = np.percentile(_env4_errors("cv", taus)[0], 95, axis=0)
    assert (ctrv < margin).all(), (ctrv, margin)
    assert (cv[2:] > margin[2:]).all(), (cv, margin)  # from 6 s ahead on
    assert (ctrv[3:] < 0.7 * cv[3:]).all(), (ctrv, cv)


def test_on_env4_from_take_off_the_ctrv_error_stays_inside_the_cylinder_margin_apart_in_each_direction():
    """The cylinder's calibration (ReplanParams.traffic_margin): the horizontal error's
    95th percentile inside margin + a t^2 / 2, the vertical one (outside the altitudes
    between the present and the predicted one) inside margin + 1.5 m/s t, from the first
    seconds of reports on (the flights meet the first obstacle 5-10 s after take-off);
    the horizontal bound is 2.4-3.6 m narrower than the sphere's at 4-8 s ahead."""
    p = ReplanParams()
    assert p.traffic_margin == "cylinder"
    taus = np.array([2.0, 4.0, 6.0, 8.0, 10.0, 12.0])
    _, horiz, vert = np.percentile(_env4_errors("ctrv", taus, t_from=1.0), 95, axis=1)
    h_margin = p.margin_m + 0.5 * p.margin_accel_mps2 * taus ** 2
    v_margin = p.margin_m + p.margin_growth_mps * taus
    assert (horiz < h_margin).all(), (horiz, h_margin)
    assert (vert < v_margin).all(), (vert, v_margin)
    assert (h_margin[1:4] < p.margin_m + p.margin_growth_mps * taus[1:4] - 2.0).all()
    # the horizontal error grows with the square of the time ahead, not linearly
    assert 1.7 < math.log(horiz[-1] / horiz[2]) / math.log(taus[-1] / taus[2]) < 2.3, horiz
    # the clipped climb alone, before the envelope is seen, is far outside the vertical
    # margin: the span between the present and the predicted altitude is what holds
    total_early = np.percentile(_env4_errors("ctrv", taus, t_from=1.0)[0], 95, axis=0)
    assert total_early[3] > v_margin[3] + 5.0, total_early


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


# ----------------------------------------------------------------------------- acting on it
def _crossing(kn: Knowledge, y: float, speed: float = 3.0) -> None:
    """A target flying west at 20 m that crosses the route (x = 0, north at 5 m/s) at
    ``y`` when the vehicle gets there (y / 5 s)."""
    kn.tracks[1] = Track(icao=1, callsign="X", pos=np.array([speed * y / 5.0, y, 20.0]),
                         vel=np.array([-speed, 0.0, 0.0]), sim_s=0.0, wall_s=0.0)


def test_traffic_is_acted_on_within_act_s_and_zones_anywhere():
    from groundstation.replan.knowledge import KnownZone
    from groundstation.replan.predict import conflict_to_act_on, timed_samples
    from planners.scenario import TimedZone, VehicleLimits

    kn = Knowledge(home=load_scenario("env4").home)
    route = np.array([[0.0, 0.0, 20.0], [0.0, 300.0, 20.0]])
    pts, tau = timed_samples(route, VehicleLimits(), spacing_m=1.0, horizon_s=math.inf)
    _crossing(kn, 50.0)  # the vehicle passes y = 50 at 10 s, the target crosses it at 10 s
    assert ReplanParams().act_s == 8.0 and ReplanParams().horizon_s == 12.0
    p = ReplanParams(margin_m=0.0, margin_growth_mps=0.0, margin_accel_mps2=0.0, traffic_radius_m=5.0)
    c = conflict_to_act_on(pts, tau, 0.0, kn, p)
    assert c is None  # within the horizon, not yet within 8 s
    c = conflict_to_act_on(pts, tau, 0.0, kn, dataclasses.replace(p, act_s=None))
    assert c is not None and c.what == "traffic" and 3.0 < c.tau_s <= 12.0
    _crossing(kn, 30.0)  # met at 6 s: acted on
    c = conflict_to_act_on(pts, tau, 0.0, kn, p)
    assert c is not None and c.what == "traffic" and c.tau_s <= 8.0
    del kn.tracks[1]
    kn.zones[1] = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(0.0, 250.0, 0.0), radius=5.0,
                                                     height=40.0), sim_s=0.0, wall_s=0.0)
    c = conflict_to_act_on(pts, tau, 0.0, kn, p)
    assert c is not None and c.what == "zone" and c.tau_s > 40.0  # a zone: however far ahead
    with pytest.raises(ValueError, match="act_s"):
        ReplanParams(act_s=0.0)


def test_a_wait_is_taken_only_when_it_still_clears_with_the_slack():
    from groundstation.replan.predict import first_conflict, timed_samples
    from groundstation.replan.replanner import replan, static_part

    st = static_part(load_scenario("env4"))
    # the vehicle reaches y = 40 at 6 s plus its wait (lead point at 2 s, y = 20); two
    # targets cross there at 6 s and 10.5 s: a 2 s wait slips between them, with 2 s of
    # slack it is not enough (4 s meets the second one) and the wait is longer
    route = np.array([[20.0, 10.0, 20.0], [20.0, 190.0, 20.0]])
    kn = Knowledge(home=st.home)
    for i, t_cross in enumerate((6.0, 10.5)):
        kn.tracks[i] = Track(icao=i, callsign="X", pos=np.array([20.0 + 3.0 * t_cross, 40.0, 20.0]),
                             vel=np.array([-3.0, 0.0, 0.0]), sim_s=0.0, wall_s=0.0)
    lim = st.vehicle
    got = {}
    for slack in (0.0, 2.0):
        p = ReplanParams(wait_slack_s=slack, local_repair=False, plan_budget_s=0.01, margin_m=0.0,
                         margin_growth_mps=0.0, margin_accel_mps2=0.0, traffic_radius_m=5.0, horizon_s=30.0)
        pts, tau = timed_samples(route, lim, spacing_m=1.0, horizon_s=math.inf)
        c = first_conflict(pts, tau, 0.0, kn, p)
        assert c is not None and c.what == "traffic"
        out = replan(st, kn, now_sim=0.0, vehicle_pos=route[0], remaining=route, conflict=c, params=p,
                     lead_s=2.0, lands=True, rng=np.random.default_rng(0))
        assert out.ok and out.how.startswith("wait "), (out.how, out.reason)
        w = float(out.how.split()[1])
        got[slack] = w
        # the chosen wait, and with the slack that much longer, both clear the traffic
        for extra in (0.0, slack):
            pts, tau = timed_samples(out.path, lim, spacing_m=1.0, horizon_s=math.inf, holds={1: w + extra})
            assert first_conflict(pts, tau, 0.0, kn, p, escaping=True) is None, (slack, w, extra)
    assert got[0.0] == 2.0 and got[2.0] > 4.0, got


def test_a_vehicle_just_inside_a_zones_margin_replans_only_if_the_route_goes_deeper():
    from groundstation.replan.knowledge import KnownZone
    from groundstation.replan.predict import conflict_to_act_on, timed_samples
    from planners.scenario import TimedZone, VehicleLimits

    kn = Knowledge(home=load_scenario("env3").home)
    kn.zones[1] = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(0.0, 50.0, 0.0), radius=8.0,
                                                     height=40.0), sim_s=0.0, wall_s=0.0)
    p = ReplanParams()  # margin 3 m: the margin's edge 11 m from the axis
    lim = VehicleLimits()

    def act(route):
        pts, tau = timed_samples(np.asarray(route, dtype=float), lim, spacing_m=1.0, horizon_s=math.inf)
        return conflict_to_act_on(pts, tau, 0.0, kn, p)

    # 10.5 m from the axis, flying along the margin (tangent) and away: no conflict
    assert act([[10.5, 50.0, 20.0], [10.5, 60.0, 20.0], [30.0, 90.0, 20.0]]) is None
    # ... but a route that goes 2.4 m deeper in (to 0.1 m from the cylinder) is one, at once
    c = act([[10.5, 50.0, 20.0], [7.5, 53.0, 20.0], [30.0, 90.0, 20.0]])
    assert c is not None and c.what == "zone" and c.tau_s < 2.0
    # outside the margin, a route that enters it by half a metre is a conflict as before
    c = act([[12.0, 30.0, 20.0], [10.5, 50.0, 20.0], [12.0, 70.0, 20.0]])
    assert c is not None and c.what == "zone"


def test_the_cylinder_margin_keeps_horizontal_and_vertical_apart_and_spans_a_climb():
    from groundstation.replan.predict import Conflict, track_extent, track_separation
    from groundstation.replan.repair import _centre_and_reach

    cyl = ReplanParams(margin_m=0.0, traffic_radius_m=5.0)  # 0.3 m/s^2 across, 1.5 m/s up and down
    sph = dataclasses.replace(cyl, traffic_margin="sphere")
    level = Track(icao=1, callsign="X", pos=np.array([0.0, 0.0, 20.0]), vel=np.zeros(3), sim_s=0.0, wall_s=0.0)
    at = np.array([4.0])  # 4 s ahead: 2.4 m across, 6 m up and down; the sphere 6 m
    beside, above = np.array([[10.0, 0.0, 20.0]]), np.array([[0.0, 0.0, 30.0]])
    sep = lambda tr, pt, p: float(track_separation(tr, pt, at, p)[0][0])  # noqa: E731
    assert sep(level, beside, cyl) == pytest.approx(10.0 - 2.4 - 5.0)
    assert sep(level, beside, sph) == pytest.approx(10.0 - 6.0 - 5.0)
    assert sep(level, above, cyl) == pytest.approx(10.0 - 6.0 - 5.0) == sep(level, above, sph)
    # a climb at 2 m/s: the track may be anywhere between 20 m now and 28 m then
    climb = dataclasses.replace(level, vel=np.array([0.0, 0.0, 2.0]))
    assert sep(climb, np.array([[0.0, 0.0, 24.0]]), cyl) == pytest.approx(-5.0)
    assert sep(climb, np.array([[0.0, 0.0, 10.0]]), cyl) == pytest.approx(10.0 - 6.0 - 5.0)  # below now
    assert sep(climb, np.array([[0.0, 0.0, 10.0]]), sph) == pytest.approx(18.0 - 6.0 - 5.0)  # from 28 m
    # the escaping rule's measure: the distance from the prediction (the span), no growth
    assert float(track_separation(climb, np.array([[3.0, 4.0, 24.0]]), at, cyl)[1][0]) == pytest.approx(5.0)
    # the extent a repair goes round: horizontal reach, the span grown both ways
    pred, reach, lo, hi = track_extent(climb, at, cyl)
    assert reach[0] == pytest.approx(7.4) and (lo[0], hi[0]) == pytest.approx((20.0 - 11.0, 28.0 + 11.0))
    c = Conflict(what="traffic", ident=1, tau_s=4.0, point=(0.0, 0.0, 28.0), reveal_wall_s=0.0, reveal_sim_s=0.0)
    kn = Knowledge(home=load_scenario("env4").home)
    kn.tracks[1] = climb
    got = _centre_and_reach(c, kn, 0.0, cyl)
    assert got is not None
    centre, r, span, vel = got
    assert np.allclose(centre, pred[0]) and r == pytest.approx(7.4) and span == pytest.approx((9.0, 39.0))
    with pytest.raises(ValueError, match="traffic_margin"):
        ReplanParams(traffic_margin="cone")
