"""In-flight replanning (issue 21): prediction without sockets, and flights on the emulator.

The flights run the emulator in a process of its own (``EmulatorProcess``: the ground
station's planning must not stall the vehicle, as it did when both shared one event loop)
at a speed-up (4: what the two busy CI cores keep up with) and are ``slow``; they wait for
the flight's end with generous deadlines.
"""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np
import pytest

from groundstation.replan.knowledge import Knowledge, KnownZone, Track
from groundstation.replan.predict import ReplanParams, first_conflict, timed_samples
from missions.scenarios import load_scenario
from planners.scenario import MovingObstacle, TimedZone, VehicleLimits

LIM = VehicleLimits()


# ----------------------------------------------------------------------------- pure logic
def _straight(n: float = 100.0) -> np.ndarray:
    return np.array([[0.0, 0.0, 20.0], [0.0, n, 20.0]])


def test_traffic_crossing_the_route_is_a_conflict_at_the_meeting_time_and_one_moving_away_is_not():
    kn = Knowledge(home=load_scenario("env4").home)
    pts, tau = timed_samples(_straight(), LIM, spacing_m=1.0, horizon_s=30.0)
    # the vehicle passes y = 50 at t = 10 s; a target 30 m east of there flies west at 3 m/s
    kn.tracks[1] = Track(icao=1, callsign="X", pos=np.array([30.0, 50.0, 20.0]), vel=np.array([-3.0, 0.0, 0.0]),
                         sim_s=0.0, wall_s=0.0)
    p = ReplanParams(margin_growth_mps=0.0, margin_accel_mps2=0.0, margin_m=0.0, traffic_radius_m=5.0)
    c = first_conflict(pts, tau, 0.0, kn, p)
    assert c is not None and c.what == "traffic" and 5.0 < c.tau_s < 10.5
    kn.tracks[1] = dataclasses.replace(kn.tracks[1], vel=np.array([3.0, 0.0, 0.0]))
    assert first_conflict(pts, tau, 0.0, kn, p) is None
    # a target standing 30 m off the route: clear, unless the margin grows with the
    # extrapolation (5 m + 3 m/s x 10 s reaches it when the vehicle passes)
    kn.tracks[1] = dataclasses.replace(kn.tracks[1], vel=np.zeros(3))
    assert first_conflict(pts, tau, 0.0, kn, p) is None
    # the sphere grown at 3 m/s, or the cylinder's horizontal reach at 0.6 m/s^2 (5 m +
    # 0.3 x 10^2 m)
    for grown in (ReplanParams(traffic_margin="sphere", margin_growth_mps=3.0, margin_m=0.0, traffic_radius_m=5.0),
                  ReplanParams(margin_accel_mps2=0.6, margin_m=0.0, traffic_radius_m=5.0)):
        c = first_conflict(pts, tau, 0.0, kn, grown)
        assert c is not None and c.tau_s > 7.0, grown


def test_a_zone_conflicts_anywhere_on_the_route_traffic_only_within_the_horizon_and_a_wait_shifts_the_times():
    kn = Knowledge(home=load_scenario("env3").home)
    kn.zones[1] = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(0.0, 80.0, 0.0), radius=5.0,
                                                     height=40.0), sim_s=0.0, wall_s=0.0)
    route = timed_samples(_straight(), LIM, spacing_m=1.0, horizon_s=np.inf)
    c = first_conflict(*route, 0.0, kn, ReplanParams(margin_m=0.0, horizon_s=10.0))
    assert c is not None and c.what == "zone" and abs(c.tau_s - 15.0) < 0.3  # 75 m at 5 m/s, beyond 10 s
    # a target standing on the route at y = 80: met at 15 s, beyond a 10 s horizon, within 30 s
    del kn.zones[1]
    kn.tracks[1] = Track(icao=1, callsign="X", pos=np.array([0.0, 80.0, 20.0]), vel=np.zeros(3), sim_s=0.0,
                         wall_s=0.0)
    p = dict(margin_m=0.0, margin_growth_mps=0.0, margin_accel_mps2=0.0, traffic_radius_m=4.0)
    assert first_conflict(*route, 0.0, kn, ReplanParams(horizon_s=10.0, **p)) is None
    c = first_conflict(*route, 0.0, kn, ReplanParams(horizon_s=30.0, **p))
    assert c is not None and c.what == "traffic" and abs(c.tau_s - 15.2) < 0.3
    _, tau = timed_samples(_straight(), LIM, spacing_m=1.0, horizon_s=100.0, holds={1: 7.0})
    assert abs(tau.max() - (20.0 + 7.0)) < 1e-9
    # a wait's samples are in time order with the route's: the conflict reported is the
    # earliest, here at the waiting point (4-10 s), not the later one on the way on
    route = np.array([[0.0, 0.0, 20.0], [0.0, 20.0, 20.0], [0.0, 100.0, 20.0]])
    pts, tau = timed_samples(route, LIM, spacing_m=1.0, horizon_s=100.0, holds={1: 6.0})
    assert np.all(np.diff(tau) >= 0)
    # (a target standing 6 m beside the waiting point, its reach 5 m + 0.2 m/s t: the
    # waiting vehicle meets it from 5 s on, and again on the way on at 10 s)
    kn.tracks[1] = dataclasses.replace(kn.tracks[1], pos=np.array([6.0, 20.0, 20.0]))
    slow = ReplanParams(horizon_s=30.0, traffic_margin="sphere", margin_m=0.0, margin_growth_mps=0.2,
                        traffic_radius_m=5.0)
    c = first_conflict(pts, tau, 0.0, kn, slow)
    assert c is not None and 5.0 <= c.tau_s <= 5.5, c


def test_an_escaping_candidate_is_refused_only_where_it_comes_closer_than_it_starts():
    kn = Knowledge(home=load_scenario("env3").home)
    # a target 6 m east of the route's start, standing: the start is inside its 11 m reach
    kn.tracks[1] = Track(icao=1, callsign="X", pos=np.array([6.0, 0.0, 20.0]), vel=np.zeros(3), sim_s=0.0,
                         wall_s=0.0)
    p = ReplanParams(margin_growth_mps=0.0, margin_accel_mps2=0.0)
    away = timed_samples(np.array([[0.0, 0.0, 20.0], [-40.0, 0.0, 20.0]]), LIM, spacing_m=1.0, horizon_s=np.inf)
    past = timed_samples(np.array([[0.0, 0.0, 20.0], [12.0, 10.0, 20.0]]), LIM, spacing_m=1.0, horizon_s=np.inf)
    assert first_conflict(*away, 0.0, kn, p) is not None  # the flown route: a conflict now
    assert first_conflict(*away, 0.0, kn, p, escaping=True) is None  # leaving it
    c = first_conflict(*past, 0.0, kn, p, escaping=True)  # going closer on the way
    assert c is not None and c.tau_s > 0.0


def test_knowledge_knows_nothing_before_the_message_and_keeps_the_first_reception():
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from sitl.emulator.world import zone_text

    sc = load_scenario("env3-popup")
    kn = Knowledge(home=sc.home)
    assert not kn.zones and not kn.learned
    text = zone_text(1, sc.timed_zones[0], sc.home)
    msg = mav.MAVLink_statustext_message(mav.MAV_SEVERITY_NOTICE, text.encode())
    assert kn.update(msg, 5.0) == "zone on"
    assert kn.update(msg, 6.0) is None  # a repetition is no news
    assert [(x.what, x.ident, x.wall_s) for x in kn.learned] == [("zone on", 1, 5.0)]
    got = kn.zones[1].zone
    assert np.allclose(got.center[:2], sc.timed_zones[0].center[:2], atol=0.2)


# ----------------------------------------------------------------------------- flights
SPEEDUP = 4.0


def _crossing() -> object:
    """Open field; one sphere crossing the straight route start -> goal, timed to meet the
    vehicle (an ellipse so wide its arc near the route is a straight line)."""
    sc = load_scenario("env4")
    # x = -390 + 500 cos(w t + 0.550): at x = 10 (the route) 15.6 s after arming, when the
    # vehicle, climbing along the line from the start on the ground to the goal at 20 m
    # (the emulator follows the leg, sitl/emulator/flight.py at 8aeab22), crosses y = 90
    # at 11 m; 3 m/s westwards
    mo = MovingObstacle(center=(-390.0, 90.0, 11.0), semi_axes=(500.0, 1.0), period_s=1047.0, radius=6.0,
                        phase=0.550)
    return dataclasses.replace(sc, name="crossing", start=(10.0, 10.0, 0.0), goal=(10.0, 170.0, 20.0),
                               moving_obstacles=(mo,))


async def _fly(scenario, *, replanning: bool = True, timeout_s: float = 240.0):
    """Plan on the static part, fly ``scenario`` on its own emulator process; the flight
    report, the monitor (None without replanning) and the emulator's (status, world)."""
    from groundstation.link import Vehicle
    from groundstation.pipeline import vehicle as ops
    from groundstation.pipeline.build import build_mission
    from groundstation.pipeline.checks import check_mission
    from groundstation.replan.monitor import fly_replanning
    from groundstation.replan.replanner import static_part
    from planners.plan import plan
    from sitl.emulator.process import EmulatorProcess

    st = static_part(scenario)
    r = plan(st, "fpapf" if st.kind == "obstacles" else "ahapso", rng=np.random.default_rng(0))
    built = build_mission(st, r.path)
    # checked on what is known before take-off (the moving obstacles are news in flight)
    chk = check_mission(built.mission, scenario=st, path=built.path, rng=np.random.default_rng(0))
    emu = EmulatorProcess(ops.emulator_config(scenario, built.mission, speedup=SPEEDUP), ["udpin:127.0.0.1:0"],
                          scenario=scenario)
    await asyncio.to_thread(emu.start)
    try:
        v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=30)
        try:
            if replanning:
                rep, mon = await asyncio.wait_for(fly_replanning(v, chk, rng=np.random.default_rng(1)), timeout_s)
            else:
                rep, mon = await asyncio.wait_for(ops.fly(v, chk), timeout_s), None
        finally:
            await v.close()
    finally:
        final = await asyncio.to_thread(emu.stop)
    assert final is not None, "the emulator process died"
    return rep, mon, final


def _never_early(mon, world) -> None:
    """Every first reception by the ground station comes after the emulator's first
    publication of the same thing (one monotonic clock for both processes)."""
    published = {(p.what, p.ident): p.wall_s for p in reversed(world.log)}
    assert mon.knowledge.learned, "the ground station learned nothing"
    for got in mon.knowledge.learned:
        assert (got.what, got.ident) in published, f"{got} was never published"
        assert got.wall_s >= published[(got.what, got.ident)], (got, published[(got.what, got.ident)])


@pytest.mark.slow
def test_a_popup_cylinder_on_the_route_is_flown_around_without_collision():
    rep, mon, (st, world) = asyncio.run(_fly(load_scenario("env3-popup")))
    assert rep.outcome == "landed", rep.message
    assert st.collisions == 0 and st.violations == 0, world.incidents
    assert any(r.outcome == "replanned" and r.cause.startswith("zone 1") for r in mon.records)
    _never_early(mon, world)
    assert world.log[0].what == "zone on" and world.log[0].world_s >= 15.0


@pytest.mark.slow
def test_crossing_traffic_is_avoided_and_the_emulator_sees_no_collision():
    sc = _crossing()
    rep, mon, (st, world) = asyncio.run(_fly(sc))
    assert rep.outcome == "landed", rep.message
    assert st.collisions == 0 and st.violations == 0, world.incidents
    assert any(r.cause.startswith("traffic") and r.outcome == "replanned" for r in mon.records)
    _never_early(mon, world)


@pytest.mark.slow
def test_env4_moving_obstacles_are_flown_through_without_collision():
    rep, mon, (st, world) = asyncio.run(_fly(load_scenario("env4")))
    assert rep.outcome == "landed", rep.message
    assert st.collisions == 0 and st.violations == 0, world.incidents
    assert any(r.outcome in ("replanned", "resumed") for r in mon.records)
    e, n, _ = st.position_enu
    assert np.hypot(e - 100.0, n - 150.0) < 5.0
    _never_early(mon, world)


@pytest.mark.slow
def test_crossing_traffic_without_replanning_collides():
    """The baseline the test above beats: the same flight, nobody replans."""
    rep, _, (st, _world) = asyncio.run(_fly(_crossing(), replanning=False))
    assert st.collisions >= 1


@pytest.mark.slow
def test_no_safe_route_ends_in_a_hold_not_a_collision():
    from groundstation.link import Vehicle
    from groundstation.pipeline import vehicle as ops
    from groundstation.pipeline.build import build_mission
    from groundstation.pipeline.checks import check_mission
    from groundstation.replan.monitor import ReplanMonitor, warm_up
    from planners.plan import plan
    from sitl.emulator.process import EmulatorProcess

    base = load_scenario("env3")
    # a pop-up cylinder over the goal: no route reaches it
    wall = TimedZone(kind="cylinder", center=(190.0, 190.0, 0.0), radius=30.0, height=90.0, appear_s=8.0)
    sc = dataclasses.replace(base, timed_zones=(wall,))

    async def go():
        r = plan(base, "fpapf", rng=np.random.default_rng(0))
        built = build_mission(base, r.path)
        chk = check_mission(built.mission, scenario=base, path=built.path, rng=np.random.default_rng(0))
        await asyncio.to_thread(warm_up, sc)
        emu = EmulatorProcess(ops.emulator_config(sc, built.mission, speedup=SPEEDUP), ["udpin:127.0.0.1:0"],
                              scenario=sc)
        await asyncio.to_thread(emu.start)
        try:
            v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=30)
            try:
                return await hold(v, built.mission, chk, emu)
            finally:
                await v.close()
        finally:
            await asyncio.to_thread(emu.stop)

    async def hold(v, mission, chk, emu):
        mon = ReplanMonitor(v, sc, mission, rng=np.random.default_rng(1))
        task = asyncio.ensure_future(mon.run())
        flight = asyncio.ensure_future(ops.fly(v, chk, mission_total=lambda: mon.total))
        try:
            loop = asyncio.get_running_loop()
            t_end = loop.time() + 180.0
            while not (mon.holding and v.telemetry.status.mode == "HOLD"):
                assert loop.time() < t_end, f"no hold; records {[r.line() for r in mon.records]}"
                assert not flight.done(), flight.result().message
                await asyncio.sleep(0.1)
            # holding: it stays there, clear of the zone, for 10 s of vehicle time
            t0 = (await asyncio.to_thread(emu.status)).sim_time_s
            while (await asyncio.to_thread(emu.status)).sim_time_s < t0 + 10.0:
                assert loop.time() < t_end
                await asyncio.sleep(0.1)
            return mon, await asyncio.to_thread(emu.status), await asyncio.to_thread(emu.world)
        finally:
            for t in (task, flight):
                t.cancel()
            await asyncio.gather(task, flight, return_exceptions=True)

    mon, st, world = asyncio.run(go())
    assert st.collisions == 0 and st.violations == 0, world.incidents
    assert st.mode.lower() == "hold" and st.armed
    assert mon.records[0].outcome == "hold" and mon.records[0].cause.startswith("zone 1")
    e, n, _ = st.position_enu
    assert np.hypot(e - 190.0, n - 190.0) > 30.0 + 1.0


@pytest.mark.slow
def test_replan_goes_around_a_known_zone_and_refuses_when_the_goal_is_walled_in():
    from groundstation.pipeline.build import build_mission
    from groundstation.replan.replanner import gate_scenario, replan, route_of, static_part
    from planners.geometry import first_collision
    from planners.plan import plan

    st = static_part(load_scenario("env3-popup"))
    path = plan(st, "fpapf", rng=np.random.default_rng(0)).path
    route = route_of(st, build_mission(st, path).mission)
    pos = path[0] + 0.3 * (path[1] - path[0])
    remaining = route.remaining(2, pos)
    kn = Knowledge(home=st.home)
    zone = load_scenario("env3-popup").timed_zones[0]
    kn.zones[1] = KnownZone(ident=1, zone=zone, sim_s=0.0, wall_s=0.0)
    p = ReplanParams()
    pts, tau = timed_samples(remaining, st.vehicle, spacing_m=1.0, horizon_s=1e9)
    c = first_conflict(pts, tau, 0.0, kn, p)
    assert c is not None  # the old route runs through the zone
    out = replan(st, kn, now_sim=0.0, vehicle_pos=pos, remaining=remaining, conflict=c, params=p, lead_s=3.0,
                 lands=True, rng=np.random.default_rng(1))
    assert out.ok, out.reason
    assert first_collision(gate_scenario(st, kn), out.path) is None
    assert np.allclose(out.path[0], pos) and np.allclose(out.path[-1], remaining[-1], atol=1e-6)
    # a zone over the goal: nothing to fly to, the answer is no route (the monitor holds)
    kn.zones[2] = KnownZone(ident=2, zone=TimedZone(kind="cylinder", center=(190.0, 190.0, 0.0), radius=30.0,
                                                     height=90.0), sim_s=0.0, wall_s=0.0)
    c = first_conflict(pts, tau, 0.0, kn, p)
    out = replan(st, kn, now_sim=0.0, vehicle_pos=pos, remaining=remaining, conflict=c, params=p, lead_s=3.0,
                 lands=True, rng=np.random.default_rng(1))
    assert not out.ok and out.path is None and out.reason


def test_a_replan_is_recorded_in_rerun_with_its_routes_conflict_and_what_was_known(tmp_path):
    import uuid

    import rerun as rr
    from rerun.chunk import RrdReader

    from groundstation.replan.monitor import ReplanRecord
    from groundstation.rerun_log.replan import ReplanLogger

    zone = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(50.0, 50.0, 0.0), radius=8.0, height=40.0),
                     sim_s=3.0, wall_s=1.0)
    track = Track(icao=0xA00001, callsign="OBST1", pos=np.array([10.0, 60.0, 20.0]), vel=np.array([1.0, 0.0, 0.0]),
                  sim_s=3.0, wall_s=1.0)
    common = dict(cause="zone 1 in 5.0 s near (50, 42, 20)", reveal_wall_s=1.0, reveal_sim_s=3.0, detect_wall_s=1.1,
                  plan_s=0.2, gate_s=0.05, old_route=_straight(), known_zones=(zone,), known_tracks=(track,),
                  conflict_point=(0.0, 42.0, 20.0))
    ok = ReplanRecord(outcome="replanned", reason="", how="detour", accepted_wall_s=1.4, accepted_sim_s=3.4,
                      upload_s=0.05, new_route=np.array([[0.0, 0.0, 20.0], [-20.0, 50.0, 20.0], [0.0, 100.0, 20.0]]),
                      **common)
    held = ReplanRecord(outcome="hold", reason="goal: no path", how="", accepted_wall_s=float("nan"),
                        accepted_sim_s=float("nan"), upload_s=0.0, new_route=None, **common)
    path = tmp_path / "replan.rrd"
    stream = rr.RecordingStream("uavplan-test", recording_id=uuid.uuid4())
    stream.save(path)
    log = ReplanLogger(stream, root="env3-popup")
    short = ReplanRecord(outcome="shortened", reason="", how="shorter by 9 m", accepted_wall_s=2.4,
                         accepted_sim_s=4.4, upload_s=0.05, new_route=np.array([[0.0, 0.0, 20.0], [0.0, 100.0, 20.0]]),
                         **{**common, "cause": "shorter route", "conflict_point": None})
    assert short.route_accepted and "shorter by 9 m, 2 waypoints, accepted in 1.30 s" in short.line()
    log(ok)
    log(held)
    log(short)
    stream.flush()
    stream.disconnect()
    rows: dict[str, int] = {}
    for ch in RrdReader(path).stream().to_chunks():
        rows[ch.entity_path.lstrip("/")] = rows.get(ch.entity_path.lstrip("/"), 0) + ch.num_rows
    base = "env3-popup/link/replan/"
    for child in ("old_route", "new_route", "conflict", "known/zones", "known/traffic", "latency_wall_s", "events"):
        assert rows.get(base + child, 0) >= 1, (child, sorted(rows))
    # a hold and a shortening have no latency (nothing was reported to answer)
    assert rows[base + "events"] == 3 and rows[base + "latency_wall_s"] == 1


def test_local_repair_goes_beside_a_zone_and_a_crossing_track():
    from groundstation.replan.repair import repair_candidates
    from groundstation.replan.replanner import gate_scenario, static_part
    from planners.geometry import first_collision

    st = static_part(load_scenario("env4"))  # an open field: only what is known is in the way
    route = np.array([[10.0, 10.0, 20.0], [10.0, 60.0, 20.0], [10.0, 120.0, 20.0], [10.0, 170.0, 20.0]])
    kn = Knowledge(home=st.home)
    kn.zones[1] = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(12.0, 90.0, 0.0), radius=8.0,
                                                     height=40.0), sim_s=0.0, wall_s=0.0)
    p = ReplanParams()
    pts, tau = timed_samples(route, LIM, spacing_m=1.0, horizon_s=np.inf)
    c = first_conflict(pts, tau, 0.0, kn, p)
    assert c is not None and c.what == "zone"
    lead = np.array([10.0, 20.0, 20.0])
    got = repair_candidates(st, kn, now_sim=0.0, vehicle_pos=route[0], lead=lead,
                            remaining=np.vstack([route[0], route[1:]]), nxt=1, rejoin=2, conflict=c, params=p,
                            max_candidates=50)
    assert got, "no repair"
    best = got[0]
    assert np.allclose(best[:2], [route[0], lead]) and np.allclose(best[-1], route[-1])
    # candidates rejoining the route keep the rest of it; the vertex before the conflict stays
    assert any(np.allclose(g[-2:], route[2:]) for g in got)
    assert any(np.allclose(g[2], route[1]) for g in got)
    via = best[2]
    assert np.hypot(via[0] - 12.0, via[1] - 90.0) > 8.0 + p.margin_m
    assert first_collision(gate_scenario(st, kn), best) is None
    samples = timed_samples(best, LIM, spacing_m=1.0, horizon_s=np.inf)
    assert first_conflict(*samples, 0.0, kn, p) is None
    # a target crossing the route westwards, meeting the vehicle near y = 90
    del kn.zones[1]
    kn.tracks[7] = Track(icao=7, callsign="T", pos=np.array([40.0, 90.0, 20.0]), vel=np.array([-3.0, 0.0, 0.0]),
                         sim_s=0.0, wall_s=0.0)
    c = first_conflict(pts, tau, 0.0, kn, p)
    assert c is not None and c.what == "traffic"
    got = repair_candidates(st, kn, now_sim=0.0, vehicle_pos=route[0], lead=lead,
                            remaining=np.vstack([route[0], route[1:]]), nxt=1, rejoin=None, conflict=c, params=p)
    assert got, "no repair around the traffic"
    for cand in got:
        samples = timed_samples(cand, LIM, spacing_m=1.0, horizon_s=np.inf)
        assert first_conflict(*samples, 0.0, kn, p) is None


def test_the_ground_station_learns_a_popup_zone_only_after_the_emulator_publishes_it():
    """Over the link (fast): a zone 1 s after arming; what the monitor's knowledge folds
    from the datagrams is first received after the world's first publication, and
    nothing is known before it."""
    from groundstation.link import Vehicle
    from groundstation.pipeline import vehicle as ops
    from sitl.emulator import Emulator

    base = load_scenario("env3")
    zone = TimedZone(kind="cylinder", center=(100.0, 40.0, 0.0), radius=5.0, height=30.0, appear_s=1.0)
    sc = dataclasses.replace(base, timed_zones=(zone,))

    async def go():
        emu = Emulator(ops.emulator_config(sc, None, speedup=10.0), ["udpin:127.0.0.1:0"], scenario=sc)
        await emu.start()
        try:
            v = await Vehicle.connect(f"udpout:127.0.0.1:{emu.addresses[0][1]}", timeout_s=30)
            try:
                kn = Knowledge(home=sc.home)
                seen_before_arming = []
                with v.conn.handler(lambda m: kn.update(m, time.monotonic())):
                    t_end = time.monotonic() + 30.0
                    while v.telemetry.status.position is None:  # the link is up and reporting
                        assert time.monotonic() < t_end, "no position from the emulator"
                        await asyncio.sleep(0.02)
                    seen_before_arming = list(kn.learned) + list(emu.world.log)
                    await v.action.arm()
                    t_end = time.monotonic() + 30.0
                    while not kn.zones:
                        assert time.monotonic() < t_end, f"no zone learned; published {emu.world.log}"
                        await asyncio.sleep(0.02)
                return seen_before_arming, kn, list(emu.world.log)
            finally:
                await v.close()
        finally:
            await emu.stop()

    import time

    before, kn, log = asyncio.run(go())
    assert before == []  # the world's clock starts at arming: nothing appeared, nothing was learned
    pub = next(p for p in log if p.what == "zone on")
    got = next(x for x in kn.learned if x.what == "zone on")
    assert got.ident == pub.ident == 1 and got.wall_s >= pub.wall_s and pub.world_s >= 1.0
    assert np.hypot(kn.zones[1].zone.center[0] - 100.0, kn.zones[1].zone.center[1] - 40.0) < 0.5


@pytest.mark.slow  # a fresh interpreter imports the planners and the gate: 5-15 s on busy cores
def test_the_replanning_process_answers_as_the_replanner_in_this_process():
    from groundstation.replan.replanner import replan, static_part
    from groundstation.replan.worker import ReplanWorker

    st = static_part(load_scenario("env4"))
    route = np.array([[10.0, 10.0, 20.0], [10.0, 60.0, 20.0], [10.0, 120.0, 20.0], [10.0, 170.0, 20.0]])
    kn = Knowledge(home=st.home)
    kn.zones[1] = KnownZone(ident=1, zone=TimedZone(kind="cylinder", center=(12.0, 90.0, 0.0), radius=8.0,
                                                     height=40.0), sim_s=0.0, wall_s=0.0)
    p = ReplanParams()
    pts, tau = timed_samples(route, LIM, spacing_m=1.0, horizon_s=np.inf)
    kw = dict(static=st, knowledge=kn, now_sim=0.0, vehicle_pos=route[0], remaining=route,
              conflict=first_conflict(pts, tau, 0.0, kn, p), params=p, lead_s=2.0, lands=True)
    here = replan(**kw, rng=np.random.default_rng(3))
    with ReplanWorker().start() as w:
        there = w.replan(**kw, rng=np.random.default_rng(3))
    assert here.ok and there.ok and there.how == here.how
    assert np.allclose(there.path, here.path)
    assert [it.command for it in there.check.mission.items] == [it.command for it in here.check.mission.items]
    # the flyability series stay in the child (2.7 MB of pickle on map1): the verdict comes back
    assert there.check.report is None and here.check.report is not None and not there.check.reasons


def test_a_repair_round_traffic_is_never_longer_than_with_the_zones_few_directions_and_often_shorter(monkeypatch):
    """The traffic via points (all round the target and on a lattice in the route's frame)
    hold the zones' sideways, across, away, over and under ones: the shortest clear
    repair is no longer, and in these crossings shorter; every candidate clears the exact
    check."""
    import groundstation.replan.repair as rep
    from groundstation.replan.replanner import static_part

    st = static_part(load_scenario("env4"))
    route = np.array([[10.0, 10.0, 20.0], [10.0, 170.0, 20.0]])
    lead = np.array([10.0, 20.0, 20.0])
    p = ReplanParams()
    pts, tau = timed_samples(route, LIM, spacing_m=1.0, horizon_s=np.inf)

    def shortest(kn: Knowledge) -> tuple[float, list[np.ndarray]]:
        c = first_conflict(pts, tau, 0.0, kn, p)
        assert c is not None and c.what == "traffic"
        got = rep.repair_candidates(st, kn, now_sim=0.0, vehicle_pos=route[0], lead=lead, remaining=route, nxt=1,
                                    rejoin=None, conflict=c, params=p)
        return (float(np.linalg.norm(np.diff(got[0], axis=0), axis=1).sum()) if got else np.inf), got

    shorter = 0
    for x0, vx, vy, w in ((40.0, -3.0, 0.0, 0.0), (-20.0, 3.0, 0.5, 0.0), (35.0, -2.0, 1.5, 0.2), (30.0, -2.5, -1.0, -0.15)):
        kn = Knowledge(home=st.home)
        kn.tracks[7] = Track(icao=7, callsign="T", pos=np.array([x0, 55.0, 20.0]), vel=np.array([vx, vy, 0.0]),
                             sim_s=0.0, wall_s=0.0, turn_rate_rps=w)
        new, got = shortest(kn)
        for cand in got:
            assert first_conflict(*timed_samples(cand, LIM, spacing_m=1.0, horizon_s=np.inf), 0.0, kn, p,
                                  escaping=True) is None
        with monkeypatch.context() as m:
            m.setattr(rep, "_traffic_vias", rep._vias)
            old, _ = shortest(kn)
        assert new <= old + 0.5, (x0, new, old)
        shorter += new < old - 1.0
    assert shorter >= 2, shorter


def test_shortening_takes_the_shortest_clear_route_from_the_lead_point_and_nothing_when_none_is_shorter():
    from groundstation.replan.replanner import shorten, static_part

    st = static_part(load_scenario("env4"))
    # a detour 40 m to the east round where a target was; the goal straight north
    route = np.array([[10.0, 10.0, 20.0], [10.0, 20.0, 20.0], [50.0, 60.0, 20.0], [10.0, 150.0, 20.0]])
    p = ReplanParams()
    common = dict(now_sim=0.0, vehicle_pos=route[0], remaining=route, params=p, lead_s=2.0, lands=True,
                  rng=np.random.default_rng(0))
    kn = Knowledge(home=st.home)
    out = shorten(st, kn, **common)  # nothing known in the way: straight from the lead point to the goal
    assert out.ok and out.check is not None and out.how.startswith("shorter by")
    assert np.allclose(out.path[0], route[0]) and np.allclose(out.path[-1], route[-1]) and len(out.path) == 3
    # a target standing on the straight line: the shortest clear route goes round it, and
    # is still shorter than the detour flown; every one is clear of it
    kn.tracks[1] = Track(icao=1, callsign="X", pos=np.array([10.0, 70.0, 20.0]), vel=np.zeros(3), sim_s=0.0,
                         wall_s=0.0)
    out = shorten(st, kn, **common)
    length = lambda q: float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())  # noqa: E731
    assert out.ok and out.path is not None and length(out.path) <= length(route) - p.shorten_min_m
    assert first_conflict(*timed_samples(out.path, LIM, spacing_m=1.0, horizon_s=np.inf), 0.0, kn, p,
                          escaping=True) is None
    assert len(out.path) == 4  # lead, one via point, goal (from the vehicle)
    # already straight: nothing shorter
    straight = np.array([[10.0, 10.0, 20.0], [10.0, 150.0, 20.0]])
    del kn.tracks[1]
    out = shorten(st, kn, **{**common, "remaining": straight, "vehicle_pos": straight[0]})
    assert not out.ok and out.reason == "no shorter route"
