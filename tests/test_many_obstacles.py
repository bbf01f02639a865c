"""Lesson 7 against closed forms: the collinear stop point, the notch, the empty input-space
intersection of a hand-computed case, the second-order barrier's row, the map of starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lessons.core.diagnosis import CONFLICT, infeasible_reason
from lessons.core.inset import feasible_polygon, polygon_area
from lessons.core.safety_filter import SafetyFilter
from lessons.core.verdict import against
from lessons.many_obstacles import ManyObstacles, first_disk_hit, rows_beyond_box
from lessons.stuck_map import REACH, STUCK, StuckMap, stuck_map


@pytest.mark.parametrize(("x0", "c", "R", "gamma"), [
    ((0.0, 0.0), (2.0, 0.0), 0.5, 1.0),
    ((1.0, -1.5), (1.0, 0.5), 0.8, 3.0),
])
def test_the_collinear_start_stops_where_the_closed_form_says(x0, c, R, gamma):
    """x* = c + R (x₀ − c)/‖x₀ − c‖, whatever γ and K: there u_des is opposite the row's
    normal and the row's right side −γh vanishes. (Lines along an axis: their symmetry is
    exact in floating point, and off the line the equilibrium does not hold, see below.)"""
    x0, c = np.array(x0), np.array(c)
    e = (c - x0) / np.linalg.norm(c - x0)
    target = c + (R + 1.5) * e  # beyond the disk, on the same line
    L = ManyObstacles(count=1, obstacle_1=tuple(c), radii=(R, 0.5, 0.5, 0.4, 0.4),
                      x0=tuple(x0), target=tuple(target), gamma=gamma, k=2.0)
    L.run()
    m = L.metrics()
    predicted = c - R * e
    off = float(np.linalg.norm(L.position - predicted))
    assert against(off, 1e-3, "from x* [m]").clear and off < 1e-3
    assert m["equilibrium_offset_mm"] == pytest.approx(1e3 * off)
    assert m["stuck"] == 1.0 and against(m["final_error"], REACH, "short of target").clear
    assert m["final_error"] == pytest.approx(R + 1.5 + R, abs=1e-3)


def test_off_the_line_the_single_disk_equilibrium_lets_go_later_the_closer_it_starts():
    """The text's "unstable along the boundary, more slowly the closer to the line"."""
    arrival = []
    for dy in (1e-2, 1e-5):
        L = ManyObstacles(count=1, obstacle_1=(2.0, 0.0), x0=(0.0, dy), duration=30.0)
        L.run()
        assert L.metrics()["reached"] == 1.0
        arrival.append(float(L.history["t"][np.argmax(L.history["error"] < REACH)]))
    assert against(arrival[1], arrival[0], "arrival, 1e-5 vs 1e-2 off").ratio > 1.2


def test_the_notch_holds_the_robot_at_its_bottom_with_both_rows_active():
    """Disks of radius R at (2, ±a) overlap; the notch's bottom is (2 − √(R² − a²), 0) and its
    normals lie φ = arcsin(a/R) either side of the axis (30° for the defaults)."""
    L = ManyObstacles(duration=12.0)
    L.run()
    m = L.metrics()
    a, R = 0.25, 0.5
    bottom = np.array([2.0 - math.sqrt(R * R - a * a), 0.0])
    assert np.linalg.norm(L.position - bottom) < 1e-3
    assert m["active_final"] == 2 and m["stuck"] == 1.0
    n1 = (L.position - L.centers[0]) / R
    phi = math.degrees(math.atan2(abs(n1[1]), abs(n1[0])))
    assert phi == pytest.approx(math.degrees(math.asin(a / R)), abs=0.1)
    assert phi == pytest.approx(30.0, abs=0.1)


def test_a_hand_computed_empty_intersection():
    """u_x + u_y >= 1.5 and u_x − u_y >= 1.5 each hold somewhere in |u_i| <= 1 (at (1, 1)
    and (1, −1), where each gives 2), but together they ask for u_x >= 1.5: empty. With
    |u_i| <= 2 they meet, and u* = (1.5, 0) is the nearest point to u_des = 0."""
    A, b = np.array([[1.0, 1.0], [1.0, -1.0]]), np.array([1.5, 1.5])
    assert len(feasible_polygon(A, b, 1.0)) == 0
    assert rows_beyond_box(A, b, 1.0) == 0  # each alone could hold: a conflict of rows
    f = SafetyFilter(2, 2, -1.0, 1.0)
    res = f.solve(np.zeros(2), A, b)
    assert res.status == "infeasible" and infeasible_reason(A, res) == CONFLICT
    wide = SafetyFilter(2, 2, -2.0, 2.0).solve(np.zeros(2), A, b)
    assert wide.ok and np.allclose(wide.u, [1.5, 0.0], atol=1e-9)
    poly = feasible_polygon(A, b, 2.0)  # the triangle (1.5, 0), (2, 0.5), (2, −0.5)
    assert polygon_area(poly) == pytest.approx(0.25)
    assert rows_beyond_box(np.array([[1.0, 1.0]]), np.array([2.5]), 1.0) == 1


def test_one_half_plane_cuts_the_box_where_it_should():
    poly = feasible_polygon(np.array([[1.0, 0.0]]), np.array([0.5]), 1.0)  # u_x >= 0.5
    assert polygon_area(poly) == pytest.approx(1.0) and poly[:, 0].min() == pytest.approx(0.5)


def test_the_second_order_row_is_the_derivative_of_psi():
    """Along a double-integrator run, (ψ_{k+1} − ψ_k)/dt matches L_f ψ + L_g ψ·u at the
    midpoint to O(dt²) (finite differences of the row the filter was given)."""
    L = ManyObstacles(system="double", x0=(0.0, 0.9), dt=0.001, duration=1.0)
    for _ in range(300):
        L.step()
    b = L.barriers[0]
    x0 = L.x.copy()
    u = L.nominal()
    dt = 1e-4
    x1 = L.system.step(x0, u, dt)
    row0, row1 = (b.row(L.system, x, L.condition) for x in (x0, x1))
    fd = (b.value(x1) - b.value(x0)) / dt
    mid = 0.5 * (row0.hdot(u) + row1.hdot(u))
    assert fd == pytest.approx(mid, rel=1e-6, abs=1e-9)


def test_the_single_integrator_is_never_infeasible_and_keeps_every_disk_clear():
    tol = ManyObstacles.tolerance
    for count, x0 in ((5, (0.0, 0.9)), (4, (-0.5, -1.0)), (3, (1.0, 1.0))):
        L = ManyObstacles(count=count, x0=x0, gamma=20.0, duration=6.0)
        L.run()
        m = L.metrics()
        assert m["infeasible_steps"] == 0 and tol.margin(m["gap_min_mm"], "gap").clear


def test_conflicting_rows_are_counted_drawn_and_named():
    L = ManyObstacles(system="double", gamma=4.0, duration=6.0)
    while L.step() and L.history.status[-1] != "infeasible":
        pass
    assert L.history.status[-1] == "infeasible"
    scene = L.scene().by_name()
    assert scene["inset_title"].text.startswith("no input meets every row")
    assert len(scene["infeasible"].points) >= 1
    L.run()
    m = L.metrics()
    assert m["infeasible_steps"] == m["infeasible_conflict_steps"] + m["infeasible_box_steps"]
    assert m["infeasible_conflict_steps"] > 0 and m["within_tolerance"] == 0.0


def test_count_is_live_and_every_obstacle_drags_its_own_parameter():
    L = ManyObstacles(duration=1.0)
    L.set(count=5)
    assert L.filter.k == 5 and len(L.rows()) == 5
    drags = {e.drag for e in L.scene().elements if e.drag}
    assert {f"obstacle_{i}" for i in range(1, 6)} | {"target", "x0"} <= drags


def test_first_disk_hit_is_the_nearest_along_the_segment():
    centers, radii = np.array([[3.0, 0.0], [1.0, 0.0]]), np.array([0.5, 0.5])
    assert first_disk_hit(np.zeros(2), np.array([4.0, 0.0]), centers, radii) == 1
    assert first_disk_hit(np.zeros(2), np.array([0.0, 4.0]), centers, radii) is None


def test_the_map_is_a_grid_of_runs_cached_by_settings_and_drawn():
    values = dict(ManyObstacles(map_grid=3).p)
    first = stuck_map(ManyObstacles, values)
    assert stuck_map(ManyObstacles, values) is first  # cached
    assert first.key == StuckMap.key_of({**values, "x0": (1.0, 1.0)})  # the start is not a key
    assert len(first.starts) == len(first.outcome) <= 9 and (first.outcome == STUCK).any()
    L = ManyObstacles(map_grid=3)
    assert L.stuck_map() is first
    pts = L.scene().by_name()["stuck_map"]
    assert len(pts.points) == len(first.starts) and pts.colors.shape == (len(first.starts), 3)


@pytest.mark.parametrize(("exercise", "truth"), [
    ("collinear", "on the disk's boundary, short of the target"),
    ("rotation", "yes, some starts stay stuck"),
    ("double", "it enters a disk"),
])
def test_the_study_answers_are_what_the_text_says(exercise, truth):
    from lessons.study import GUIDES, check

    other = next(c for c in GUIDES["many-obstacles"].exercise(exercise).choices if c != truth)
    wrong = check("many-obstacles", exercise, other)  # one run: the answer comes with it
    assert not wrong.correct and wrong.answer == truth and wrong.clear and wrong.detail


def test_the_legend_names_the_purple_infeasible_marks_only_when_there_are_some():
    """The text points at the purple marks of the double integrator's infeasible steps."""
    from app.ui.scene.elements import legend_entries

    def names(**kw):
        lesson = ManyObstacles(**kw)
        lesson.run()
        return [name for name, _ in legend_entries(lesson.scene())]
    assert "infeasible step" not in names()
    assert "infeasible step" in names(system="double", gamma=4.0)
