"""Pure rendering of the terminal app (no Textual): maps, profiles, tables."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from groundstation.tui import formatting as fm
from missions.scenarios import load_scenario
from planners.scenario import Bounds, Cylinder, Home, Radar, Scenario


def small_scenario(**kw) -> Scenario:
    base = dict(name="t", kind="obstacles", bounds=Bounds(x=(0.0, 100.0), y=(0.0, 100.0), z=(0.0, 50.0)),
                start=(5.0, 5.0, 10.0), goal=(95.0, 95.0, 10.0), home=Home(lat=47.0, lon=8.0, alt=400.0),
                obstacles=(Cylinder(center=(50.0, 50.0), radius=10.0, height=30.0),))
    base.update(kw)
    return Scenario(**base)


def cell_of(view, w, h, p):
    c, r, ok = fm.world_to_cell(view, w, h, np.asarray(p, dtype=float))
    assert ok
    return int(r), int(c)


def test_fit_view_shows_whole_bounds_with_square_ground_cells():
    sc = small_scenario()
    for w, h in ((80, 24), (40, 40), (120, 20)):
        v = fm.fit_view(sc, w, h)
        xs, ys = fm.cell_centres(v, w, h)
        dx, dy = xs[1] - xs[0], ys[0] - ys[1]
        assert dy == pytest.approx(fm.CELL_ASPECT * dx)
        assert xs[0] - dx / 2 <= 0 and xs[-1] + dx / 2 >= 100
        assert ys[-1] - dy / 2 <= 0 and ys[0] + dy / 2 >= 100
        # tight in at least one direction
        assert min(v.span_x / 100, (h * dy) / 100) < 1.05


def test_map_places_start_goal_cylinder_and_path_where_they_are():
    sc = small_scenario()
    w, h = 60, 30
    v = fm.fit_view(sc, w, h)
    path = np.array([[5.0, 5.0, 10.0], [5.0, 95.0, 10.0], [95.0, 95.0, 10.0]])
    text = fm.render_map(sc, [path], w, h)
    rows = text.plain.split("\n")
    assert len(rows) == h and all(len(r) == w for r in rows)
    r, c = cell_of(v, w, h, sc.start)
    assert rows[r][c] == "S"
    r, c = cell_of(v, w, h, sc.goal)
    assert rows[r][c] == "G"
    r, c = cell_of(v, w, h, (50.0, 50.0))
    assert rows[r][c] == "█"
    r, c = cell_of(v, w, h, (5.0, 50.0))  # on the first leg
    assert rows[r][c] in "·•"
    r, c = cell_of(v, w, h, (75.0, 25.0))  # open ground, far from everything
    assert rows[r][c] == " "
    r, c = cell_of(v, w, h, (5.0, 95.0))  # the middle waypoint
    assert rows[r][c] == "•"


def test_map_marks_vehicle_violation_target_and_radar_ring():
    sc = small_scenario(obstacles=(), radars=(Radar(center=(50.0, 50.0, 0.0), radius=30.0),))
    w, h = 80, 40
    v = fm.fit_view(sc, w, h)
    rows = fm.render_map(sc, [], w, h, vehicle=(20.0, 80.0, 5.0), violation=(80.0, 20.0, 3.0),
                         target=(20.0, 20.0, 3.0)).plain.split("\n")
    assert rows[cell_of(v, w, h, (20, 80))[0]][cell_of(v, w, h, (20, 80))[1]] == "@"
    assert rows[cell_of(v, w, h, (80, 20))[0]][cell_of(v, w, h, (80, 20))[1]] == "X"
    assert rows[cell_of(v, w, h, (20, 20))[0]][cell_of(v, w, h, (20, 20))[1]] == "+"
    assert rows[cell_of(v, w, h, (50, 50))[0]][cell_of(v, w, h, (50, 50))[1]] == "R"
    assert rows[cell_of(v, w, h, (80, 50))[0]][cell_of(v, w, h, (80, 50))[1]] == "○"  # on the ring
    assert rows[cell_of(v, w, h, (65, 50))[0]][cell_of(v, w, h, (65, 50))[1]] != "○"  # inside it


def test_terrain_shading_follows_height_and_contours_appear():
    sc = load_scenario("map1")
    w, h = 60, 30
    text = fm.render_map(sc, [], w, h)
    v = fm.fit_view(sc, w, h)
    xs, ys = fm.cell_centres(v, w, h)
    X, Y = np.meshgrid(xs, ys)
    hgt = np.asarray(sc.terrain_height(X, Y))
    lev = fm.terrain_levels(hgt)
    hi = np.unravel_index(np.argmax(hgt), hgt.shape)
    lo = np.unravel_index(np.argmin(hgt), hgt.shape)
    assert lev[hi] == len(fm.TERRAIN_COLOURS) - 1 and lev[lo] == 0
    # the background of the highest cell is the top shade
    spans = _styles_by_cell(text, w)
    assert fm.TERRAIN_COLOURS[-1] in spans[hi[0]][hi[1]]
    assert "·" in text.plain  # contour lines


def _styles_by_cell(text, w):
    rows = [[""] * w for _ in text.plain.split("\n")]
    pos = 0
    starts = []
    for line in text.plain.split("\n"):
        starts.append(pos)
        pos += len(line) + 1
    for span in text.spans:
        for k in range(span.start, span.end):
            r = max(i for i, s in enumerate(starts) if s <= k)
            c = k - starts[r]
            if c < w:
                rows[r][c] = str(span.style)
    return rows


def test_dem_terrain_renders_with_no_data_cells():
    sc = load_scenario("spso")
    text = fm.render_map(sc, [], 50, 20)
    assert len(text.plain.split("\n")) == 20
    assert any(fm.TERRAIN_COLOURS[0] in str(s.style) for s in text.spans)


def test_zoom_and_pan_move_the_window():
    v = fm.MapView(cx=0.0, cy=0.0, span_x=100.0)
    assert fm.zoom(v, 2).span_x == 50
    p = fm.pan(v, 0.1, -0.2)
    assert (p.cx, p.cy) == (10.0, -20.0)
    with pytest.raises(ValueError):
        fm.MapView(cx=0, cy=0, span_x=0)


def test_profile_puts_ground_below_path_and_obstacle_under_it():
    sc = small_scenario()
    path = np.array([[5.0, 50.0, 40.0], [95.0, 50.0, 40.0]])  # over the cylinder (top 30 m)
    w, h = 40, 12
    rows = fm.render_profile(sc, path, w, h).plain.split("\n")
    assert len(rows) == h
    mid = w // 2
    col = [r[mid] for r in rows]
    k_path = col.index("•")
    assert "▒" in col[k_path + 1:], "the cylinder is drawn under the path"
    assert "▒" not in col[:k_path]
    edge = [r[5] for r in rows]  # before the cylinder: no obstacle
    assert "▒" not in edge
    top, bottom = float(rows[0].split()[0]), float(rows[-1].split()[0])
    assert top >= 40 and bottom <= 0  # the labels span the path and the ground


def test_profile_terrain_under_path():
    sc = load_scenario("map1")
    path = np.array([sc.start, sc.goal], dtype=float)
    rows = fm.render_profile(sc, path, 60, 15).plain.split("\n")
    assert any("█" in r for r in rows)
    assert any("•" in r for r in rows)


def test_arc_samples_even_in_horizontal_distance():
    pts, s = fm.arc_samples(np.array([[0.0, 0, 0], [10, 0, 0], [10, 10, 5]]), 5)
    assert s[-1] == pytest.approx(20) and np.allclose(np.diff(s), 5)
    assert np.allclose(pts[2], [10, 0, 0])


def test_fmt_num():
    assert fm.fmt_num(None) == "-" and fm.fmt_num(float("nan")) == "-"
    assert fm.fmt_num(float("inf")) == "inf"
    assert fm.fmt_num(True) == "yes"
    assert fm.fmt_num(1234.5678) == "1235"
    assert fm.fmt_num(0.012345) == "0.01235"
    assert "e" in fm.fmt_num(1.5e9)


def test_cost_rows_have_every_term():
    r = SimpleNamespace(planner="ahapso", status="failed", reason="collision on leg 2",
                        cost={"f1": 1.0, "f2": 2.0, "f3": 3.0, "f4": 4.0, "f5": 5.0, "total": float("inf")},
                        metrics={"length": 123.4, "min_clearance": -1.5}, runtime_s=0.5, nit=7, nfev=70)
    head, rows = fm.cost_rows([r])
    row = dict(zip(head, rows[0], strict=True))
    assert row["Status"] == "failed (collision on leg 2)" and row["Total"] == "inf"
    assert row["f3 alt"] == "3" and row["Length m"] == "123.4" and row["Min clear m"] == "-1.5"
    assert row["Evals"] == "70"


def fake_report(executable: bool):
    viol = None if executable else SimpleNamespace(limit="clearance", time_s=3.0, position=(1.0, 2.0, 3.0),
                                                   message="clearance 0.1 m <= 0.5 m at t=3.00 s")
    r1 = SimpleNamespace(controller="lqr", executable=True, violation=None, metrics={"rmse_m": 0.12})
    r2 = SimpleNamespace(controller="pid", executable=executable, violation=viol, metrics={"rmse_m": 0.5})
    return SimpleNamespace(results=(r1, r2), executable=True, best="lqr",
                           reference=SimpleNamespace(flight_time_s=10.0))


def test_verify_rows_and_first_violation():
    rep = fake_report(False)
    head, rows = fm.verify_rows(rep)
    assert head[:2] == ["Controller", "Verdict"]
    assert rows[0][:3] == ["LQR", "executable", "0.12"]
    assert rows[1][1] == "NO: clearance"
    c, v = fm.first_violation(rep)
    assert c == "pid" and v.position == (1.0, 2.0, 3.0)
    assert fm.first_violation(fake_report(True)) is None
    assert "LQR" in fm.verify_verdict(rep)


def test_vehicle_lines_disconnected_and_connected():
    lines = dict(fm.vehicle_lines(None, url="udpin:x", connected=False))
    assert lines["Link"].startswith("not connected")
    st = SimpleNamespace(link_ok=False, mode="MISSION", armed=True, landed="in_air",
                         battery=SimpleNamespace(remaining_pct=87.0, voltage_v=16.1),
                         position=SimpleNamespace(lat_deg=47.1, lon_deg=8.2, rel_alt_m=12.0, ground_speed_mps=5.0),
                         mission=SimpleNamespace(current=3, total=10, reached=2), last_text="hi")
    d = dict(fm.vehicle_lines(st, url="u", connected=True, local=(1, 2, 3)))
    assert d["Link"].startswith("LOST") and d["Armed"] == "ARMED" and d["Battery"].startswith("87%")
    assert "item 4/10" in d["Mission"] and "seq 3" in d["Mission"] and "reached 2" in d["Mission"] and "E 1" in d["Position"]


def test_help_rows_readable_and_unique():
    rows = fm.help_rows([("question_mark", "Help"), ("p", "Plan"), ("p", "Plan again"), ("plus,equals_sign", "Zoom")])
    assert rows == [("?", "Help"), ("p", "Plan"), ("+,=", "Zoom")]


def test_scenario_summary_names_features():
    s = fm.scenario_summary(load_scenario("map1"))
    assert "map1" in s and "radars" in s and "terrain" in s


def test_distance_along_and_vehicle_mark_on_profile():
    path = np.array([[0.0, 0, 10], [100, 0, 10], [100, 50, 10]])
    assert fm.distance_along(path, (30.0, 5.0, 0.0)) == pytest.approx(30.0)
    assert fm.distance_along(path, (104.0, 20.0)) == pytest.approx(120.0)
    assert fm.distance_along(path, (-50.0, 0.0)) == 0.0
    sc = small_scenario(obstacles=())
    rows = fm.render_profile(sc, path, 31, 8, vehicle_s=75.0).plain.split("\n")
    cols = [r.index("@") for r in rows if "@" in r]
    assert cols == [15]  # 75 of 150 m: the middle column


# ----------------------------------------------------------------------------- the console
def test_side_view_draws_the_vehicle_at_its_real_altitude():
    sc = load_scenario("env3")
    path = np.array([[10.0, 10.0, 50.0], [190.0, 190.0, 50.0]])

    def at_row(text, ch="@"):
        rows = [i for i, line in enumerate(text.plain.split("\n")) if ch in line]
        return rows[0]

    planned = fm.render_profile(sc, path, 60, 12, vehicle_s=100.0)
    real = fm.render_profile(sc, path, 60, 12, vehicle_s=100.0, vehicle_z=5.0,
                             flown=np.array([[0.0, 0.0], [50.0, 3.0], [100.0, 5.0]]))
    assert at_row(real) > at_row(planned) + 3  # below the 50 m line, where it really is
    assert "∘" in real.plain


def test_env4_moving_obstacles_are_drawn_where_they_are_at_the_time():
    sc = load_scenario("env4")
    a = fm.render_map(sc, [], 60, 30, t_s=0.0).plain
    b = fm.render_map(sc, [], 60, 30, t_s=10.0).plain
    assert "◍" in a and "◍" in b and a != b


def test_scale_bar_north_arrow_and_cursor():
    sc = load_scenario("env3")
    v = fm.fit_view(sc, 60, 20)
    cols, label = fm.scale_bar_cells(v, 60)
    assert label in ("50 m", "20 m", "100 m") and 2 <= cols <= 18
    assert abs(cols * v.span_x / 60 - float(label.split()[0])) <= v.span_x / 60  # the bar is that long
    text = fm.render_map(sc, [], 60, 20, cursor=(100.0, 100.0)).plain.split("\n")
    assert text[0].endswith("N↑") and text[-1].startswith("├") and label in text[-1]
    assert any("✛" in line for line in text)


def test_telemetry_lines_and_mission_marks():
    from dataclasses import replace

    from groundstation.console_state import Alarm, ConsoleTelemetry

    t = ConsoleTelemetry(connected=True, link_ok=True, data_age_s=0.2, mode="MISSION", armed=True, landed="in_air",
                         agl_m=42.04, amsl_m=530.0, rel_alt_m=40.0, ground_speed_mps=5.0, climb_mps=-0.5,
                         heading_deg=7.0, battery_pct=80.0, battery_v=16.0, battery_left_s=600.0, gps_fix="3D",
                         satellites=12, hdop=0.9, current=2, total=6, reached=frozenset({0, 1}),
                         dist_next_m=120.0, dist_home_m=1500.0, time_in_air_s=65.0, flight_time_s=70.0)
    d = dict(fm.telemetry_lines(t, url="udp", connected=True))
    assert d["Altitude"].startswith("AGL 42.0 m") and "AMSL 530.0 m" in d["Altitude"]
    assert d["Speed"] == "5.0 m/s  climb -0.5 m/s  hdg 007°"
    assert d["Battery"] == "80%  16.00 V  10:00 left" and d["GPS"] == "3D  12 sats  HDOP 0.9"
    assert d["Mission"] == "item 3/6 (seq 2)  reached 1" and d["Distance"] == "next wp 120 m  home 1,500 m"
    assert d["Time"] == "in air 1:05  since arming 1:10" and d["Link"].startswith("OK")
    lost = dict(fm.telemetry_lines(replace(t, link_ok=False, data_age_s=2.6), url="udp", connected=True))
    assert lost["Link"].startswith("LOST  no data for 3 s")
    assert str(fm.mission_mark(2, 2, {0, 1})) == "▶" and str(fm.mission_mark(1, 2, {0, 1})) == "✓"
    assert str(fm.mission_mark(4, 2, {0, 1})) == ""
    bar = fm.alarm_text([Alarm(key="link", text="LINK LOST: no message for 2.1 s")]).plain
    assert "LINK LOST" in bar and "a: acknowledge" in bar
    assert fm.alarm_text([]).plain == ""


def test_trail_bins_colours_and_legend():
    # AGL: five round steps covering what was flown, never narrower than the terrain alarm (5 m)
    assert fm.trail_bins([3.0, 12.0, 16.0], "agl")[0] == (0.0, 5.0, 10.0, 15.0, 20.0)
    assert fm.trail_bins([0.0, 480.0], "agl")[0] == (0.0, 100.0, 200.0, 300.0, 400.0)
    assert fm.trail_bins([], "agl")[0] == (0.0, 5.0, 10.0, 15.0, 20.0)
    agl = fm.trail_colours([0.5, 7.0, 19.0, np.nan], "agl")
    assert agl[:3] == [fm.AGL_COLOURS[0], fm.AGL_COLOURS[1], fm.AGL_COLOURS[3]] and agl[3] == "grey50"
    err = fm.trail_colours([0.2, 1.5, 3.0, 30.0], "error")  # fixed bins around the 2 m acceptance radius
    assert err == [fm.ERROR_COLOURS[0], fm.ERROR_COLOURS[1], fm.ERROR_COLOURS[2], fm.ERROR_COLOURS[4]]
    leg = fm.trail_legend("error", [0.2])
    assert leg.plain == "∘ track err m ■<1 ■1 ■2 ■4 ■8+ (b)"
    assert any(str(s.style) == fm.ERROR_COLOURS[4] for s in leg.spans)
    with pytest.raises(ValueError, match="trail mode"):
        fm.trail_values(small_scenario(), [[0.0, 0.0, 0.0]], "speed")


def test_trail_values_are_agl_and_distance_from_the_mission():
    sc = load_scenario("map1")
    trail = np.array([[400.0, 300.0, 350.0], [420.0, 310.0, 360.0]])
    ground = np.asarray(sc.terrain_height(trail[:, 0], trail[:, 1]))
    assert fm.trail_values(sc, trail, "agl") == pytest.approx(trail[:, 2] - ground)
    ref = np.array([[400.0, 290.0, 350.0], [500.0, 290.0, 350.0]])
    assert fm.trail_values(sc, trail, "error", ref) == pytest.approx([10.0, np.hypot(20.0, 10.0)])
    assert np.isnan(fm.trail_values(sc, trail, "error")).all()  # no mission: unknown


def test_map_draws_the_trail_in_its_colours_and_the_picked_waypoint():
    sc = small_scenario(obstacles=())
    trail = np.array([[10.0, 10.0, 10.0], [30.0, 10.0, 10.0], [60.0, 10.0, 10.0]])
    text = fm.render_map(sc, [], 40, 20, trail=trail, trail_colours=["red1", "red1", "green3"],
                         picked=(80.0, 80.0, 10.0))
    v = fm.fit_view(sc, 40, 20)
    lines = text.plain.split("\n")

    def style_at(p) -> str:
        r, c = cell_of(v, 40, 20, p)
        off = sum(len(line) + 1 for line in lines[:r]) + c
        assert lines[r][c] == "∘"
        return next(str(s.style) for s in text.spans if s.start <= off < s.end)

    # each leg in the colour of the point it starts at
    assert style_at((20.0, 10.0)).startswith("red1") and style_at((45.0, 10.0)).startswith("red1")
    assert style_at((60.0, 10.0)).startswith("green3") and "◆" in text.plain
    plain = fm.render_map(sc, [], 40, 20, trail=trail)  # no colours: white as before
    assert any(str(s.style).startswith("white") for s in plain.spans)


def test_cursor_readout_energy_and_flown_texts():
    from groundstation.console_state import FlightRecord
    from groundstation.pipeline.energy import EnergyEstimate
    from missions.convert import enu_to_geodetic

    sc = load_scenario("map1")
    text = fm.cursor_text(sc, (400.0, 300.0), near="waypoint 2")
    g = float(sc.terrain_height(400.0, 300.0))
    lat, lon, _ = enu_to_geodetic(sc.home, np.array([400.0, 300.0, g]))
    assert text == f"cursor {float(lat):.6f}, {float(lon):.6f}  E 400 N 300 m  ground {g:,.0f} m  waypoint 2"
    est = EnergyEstimate(time_s=64.7, energy_wh=3.99, battery_pct=5.39,
                         phases={"takeoff": (3.3, 0.2), "climb": (0.0, 0.0), "cruise": (51.4, 3.2),
                                 "landing": (10.0, 0.6)})
    # the app's words are the CLI's (EnergyEstimate.line): one formatter
    assert fm.energy_text(est) == "1.1 min, 4.0 Wh (5.4% of a full battery)"
    assert fm.energy_phases(est) == "takeoff 3 s, cruise 51 s, landing 10 s"
    assert est.line() == f"{fm.energy_text(est)}: {fm.energy_phases(est)}"
    flown = FlightRecord(armed_s=67.8, in_air_s=66.0, energy_wh=4.18, used_pct=6.0)
    assert fm.flown_text(flown, est) == ("flown 1:08 armed, 4.18 Wh (6% battery); estimated 1:05, 3.99 Wh: "
                                         "estimate/flown time 0.95, energy 0.95")
    no_energy = FlightRecord(armed_s=67.8, in_air_s=66.0, energy_wh=float("nan"), used_pct=6.0)
    assert fm.flown_text(no_energy, est).endswith("energy 0.90")  # from the battery's percent instead
    assert fm.energy_text(None) == "no estimate" and fm.energy_phases(None) == ""
