"""Escape from traffic (groundstation.replan.escape): the move that keeps the most separation."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.replan.escape import escape_candidates, separation_score
from groundstation.replan.knowledge import Knowledge, KnownZone, Track
from groundstation.replan.predict import ReplanParams
from groundstation.replan.replanner import replan, static_part
from missions.scenarios import load_scenario
from planners.scenario import TimedZone


def _env4_static():
    return static_part(load_scenario("env4"))


def _head_on(kn: Knowledge, pos: np.ndarray) -> None:
    # a target 20 m north of the vehicle flying south at 3 m/s, straight at it
    kn.tracks[1] = Track(icao=1, callsign="X", pos=pos + np.array([0.0, 20.0, 0.0]), vel=np.array([0.0, -3.0, 0.0]),
                         sim_s=0.0, wall_s=0.0)


def test_the_best_escape_from_a_head_on_target_moves_away_from_its_line_and_beats_holding():
    st = _env4_static()
    kn = Knowledge(home=st.home)
    pos = np.array([60.0, 60.0, 30.0])
    _head_on(kn, pos)
    goal = np.array([100.0, 150.0, 50.0])
    esc = escape_candidates(st, kn, now_sim=0.0, vehicle_pos=pos, goal=goal, params=ReplanParams())
    assert esc and esc[0].path is not None
    hold = next(e for e in esc if e.path is None)
    assert esc[0].score_m > hold.score_m + 5.0  # holding is worse: the target comes to it
    move = esc[0].path[1] - pos
    # away from the target's line (sideways or vertically), not towards the target
    assert np.hypot(move[0], move[2]) > 0.5 * np.linalg.norm(move) and move[1] < 0.5 * np.linalg.norm(move)
    # the score is the worst separation beyond the grown margin over 6 s: recomputed on
    # the predictor's own timing of the chosen route (1 m samples, so within half a metre)
    from groundstation.replan.predict import timed_samples

    pts, tau = timed_samples(esc[0].path, st.vehicle, spacing_m=0.25, horizon_s=6.0)
    tr, p = kn.tracks[1], ReplanParams()
    # the level target's cylinder: radius a t^2 / 2 about the prediction, its own
    # altitude grown by 1.5 m/s t up and down
    pred = tr.predict(tau)
    eh = np.maximum(np.hypot(*(pts - pred)[:, :2].T) - 0.5 * p.margin_accel_mps2 * tau ** 2, 0.0)
    ev = np.maximum(np.abs(pts[:, 2] - pred[:, 2]) - p.margin_growth_mps * tau, 0.0)
    worst = float(np.min(np.hypot(eh, ev) - (p.traffic_radius_m + p.margin_m)))
    assert abs(worst - esc[0].score_m) < 0.5
    assert abs(separation_score(pts[None], tau, 0.0, kn, p)[0] - worst) < 1e-9


def test_holding_is_chosen_when_the_target_is_moving_away():
    st = _env4_static()
    kn = Knowledge(home=st.home)
    pos = np.array([60.0, 60.0, 30.0])
    kn.tracks[1] = Track(icao=1, callsign="X", pos=pos + np.array([0.0, 12.0, 0.0]), vel=np.array([0.0, 3.0, 0.0]),
                         sim_s=0.0, wall_s=0.0)
    esc = escape_candidates(st, kn, now_sim=0.0, vehicle_pos=pos, goal=pos + np.array([0.0, 100.0, 0.0]),
                            params=ReplanParams(margin_growth_mps=0.0, margin_accel_mps2=0.0))
    # every move but those towards the target keeps as much separation as holding (its
    # worst is now); holding, first or tied within rounding, is among the best
    hold = next(e for e in esc if e.path is None)
    assert hold.score_m >= esc[0].score_m - 0.5


def test_an_escape_never_goes_deeper_into_a_known_zone():
    st = _env4_static()
    kn = Knowledge(home=st.home)
    pos = np.array([60.0, 60.0, 30.0])
    _head_on(kn, pos)
    # a zone just east of the vehicle: the moves east are refused
    kn.zones[5] = KnownZone(ident=5, zone=TimedZone(kind="cylinder", center=(75.0, 60.0, 0.0), radius=5.0,
                                                     height=80.0), sim_s=0.0, wall_s=0.0)
    esc = escape_candidates(st, kn, now_sim=0.0, vehicle_pos=pos, goal=np.array([100.0, 150.0, 50.0]),
                            params=ReplanParams())
    for e in esc:
        if e.path is not None:
            end = e.path[1]
            assert np.hypot(end[0] - 75.0, end[1] - 60.0) > 5.0 + 3.0


def test_a_cornered_replan_escapes_instead_of_holding():
    st = _env4_static()
    kn = Knowledge(home=st.home)
    pos = np.array([60.0, 60.0, 30.0])
    _head_on(kn, pos)
    remaining = np.array([pos, [60.0, 140.0, 30.0]])  # the route runs straight at the target
    from groundstation.replan.predict import first_conflict, timed_samples

    pts, tau = timed_samples(remaining, st.vehicle, spacing_m=1.0, horizon_s=12.0)
    c = first_conflict(pts, tau, 0.0, kn, ReplanParams())
    assert c is not None and c.tau_s < 4.0
    common = dict(now_sim=0.0, vehicle_pos=pos, remaining=remaining, conflict=c, lead_s=2.0, lands=True,
                  rng=np.random.default_rng(0))
    # no repair, no planner: what is left is the escape, or (off) a hold
    out = replan(st, kn, params=ReplanParams(local_repair=False), **common)
    assert out.ok and out.escape and out.how.startswith("escape") and out.check is not None
    assert out.path is not None and np.allclose(out.path[0], pos)
    off = replan(st, kn, params=ReplanParams(local_repair=False, escape_window_s=0.0, plan_budget_s=0.01), **common)
    assert not off.escape


def test_the_planners_budget_is_what_is_left_on_the_vehicles_clock_before_the_escape_is_due():
    from groundstation.replan.predict import Conflict
    from groundstation.replan.replanner import planner_budget_s

    p = ReplanParams()  # 1.5 s budget, escape at once within 4 s
    def conflict(what: str, tau: float) -> Conflict:
        return Conflict(what=what, ident=1, tau_s=tau, point=(0.0, 0.0, 0.0), reveal_wall_s=0.0, reveal_sim_s=0.0)
    assert planner_budget_s(conflict("traffic", 8.0), p, 1.0) == 1.5  # speed-up 1, 8 s ahead: unchanged
    assert planner_budget_s(conflict("traffic", 5.0), p, 1.0) == pytest.approx(1.0)
    assert planner_budget_s(conflict("traffic", 8.0), p, 4.0) == pytest.approx(1.0)  # 4 s of flight at 4x
    assert planner_budget_s(conflict("traffic", 6.0), p, 8.0) == pytest.approx(0.25)
    assert planner_budget_s(conflict("traffic", 3.0), p, 1.0) == pytest.approx(0.05)  # one try at most
    assert planner_budget_s(conflict("zone", 5.0), p, 8.0) == 1.5  # the monitor brakes before a zone
    assert planner_budget_s(None, p, 4.0) == 1.5  # holding: replanning from where it holds
