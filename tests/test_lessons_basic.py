"""Lessons 1 and 2 reproduce the article's claims (Figures 2-5), and their texts' claims about
the continuous and the discrete condition hold on their own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lessons import REGISTRY
from lessons.core.diagnosis import NO_AUTHORITY
from lessons.core.safety_filter import INFEASIBLE
from lessons.disk_2d import Disk2D, clip_half_plane
from lessons.phase_plane import PhasePlane

# The lesson's own verdict: with exact zero-order-hold integration only round-off is forgiven.
PHASE_TOL = PhasePlane.tolerance.value


@pytest.fixture(scope="module")
def phase_runs():
    return {g: PhasePlane(gamma=g).run() for g in (1.0, 5.0, 25.0)}


def test_phase_plane_stays_in_safe_set(phase_runs):
    """The article's scene (u_des = -1, Figure 3) never leaves the safe set, not even by
    round-off, under the continuous condition."""
    for g, h in phase_runs.items():
        p, v = h["p"], h["v"]
        assert p.min() >= -1 - PHASE_TOL and p.max() <= 1 + PHASE_TOL, g
        assert v.min() >= -1 - PHASE_TOL and v.max() <= 1 + PHASE_TOL, g
        hs = np.column_stack([h[c] for c in ("h1", "h2", "h3", "h4")])
        assert hs.min() >= -PHASE_TOL, g
        assert h.status.count(INFEASIBLE) == 0


def test_phase_plane_input_box_holds(phase_runs):
    for h in phase_runs.values():
        assert h["u"].min() >= -5 - 1e-12 and h["u"].max() <= 5 + 1e-12
        assert np.all(np.isfinite(h.matrix()))


def test_phase_plane_smaller_gamma_keeps_more_margin(phase_runs):
    """Figure 3: the larger γ, the closer the state gets to p_m."""
    margins = [h["p"].min() + 1.0 for _, h in sorted(phase_runs.items())]
    assert margins[0] > margins[1] > margins[2]
    assert margins[0] > 0.005  # γ = 1 stops visibly short of the wall


def test_phase_plane_filter_changes_input_only_when_needed(phase_runs):
    h = phase_runs[5.0]
    free = h["t"] < 0.2  # far from every boundary at the start
    assert np.allclose(h["u"][free], -1.0)
    assert np.any(np.abs(h["u"] + 1.0) > 1.0)  # later it brakes hard


def test_phase_plane_braking_points_and_safe_set():
    L = PhasePlane()
    p_D, p_d = L.braking_points()
    assert p_D == pytest.approx(1 + 1 / (2 * -5)) and p_d == pytest.approx(-1 + 1 / 10)
    poly = L.safe_set_polygon()
    top = poly[np.isclose(poly[:, 1], 1.0)]
    assert top[:, 0].max() == pytest.approx(p_D)  # the top edge ends where the parabola starts
    assert top[:, 0].min() == pytest.approx(-1.0)
    L.set(u_min=-2.0)  # weaker brakes: p_D moves left, the set shrinks
    assert L.braking_points()[0] == pytest.approx(0.75)


def test_continuous_condition_leaks_at_the_wall_and_says_why():
    """The text: pushing into the wall at the input limit, most steps are infeasible (the
    braking row loses its input at rest on the wall) and the cart creeps through p_M by
    millimetres; the leak is reported, marked and explained, never hidden."""
    L = PhasePlane(gamma=5.0, u_des=5.0, duration=8.0)
    L.run()
    m = L.metrics()
    n = L.infeasible_count()
    assert n > 0.5 * L.n_steps
    assert -m["h_min"] > 1e-3 and m["margin_to_p_max"] < -1e-3 and m["within_tolerance"] == 0
    assert len(L.bad_states) == n == L.history.status.count(INFEASIBLE)
    assert L.scene().by_name()["infeasible"].points.shape == (n, 3)
    reasons = L.history["reason"][np.array(L.history.status) == INFEASIBLE]
    assert (reasons == NO_AUTHORITY).mean() > 0.4  # at rest on the wall: no authority
    assert np.all(np.isfinite(L.history.matrix()))


def test_discrete_condition_holds_the_wall_where_the_continuous_one_leaks():
    for u_des in (5.0, -5.0, 50.0):
        L = PhasePlane(gamma=5.0, u_des=u_des, duration=8.0, condition="discrete")
        L.run()
        m = L.metrics()
        assert m["h_min"] >= -1e-9 and m["infeasible_steps"] == 0, u_des
        assert m["within_tolerance"] == 1.0
        assert min(m["margin_to_p_max"], m["margin_to_p_min"]) < 1e-6  # it does reach the wall


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p_min=st.floats(-3.0, -0.05), p_max=st.floats(0.05, 3.0), v_min=st.floats(-3.0, -0.05),
       v_max=st.floats(0.05, 3.0), u_min=st.floats(-20.0, -0.1), u_max=st.floats(0.1, 20.0),
       push=st.floats(0.1, 2.0), toward_max=st.booleans(), gamma=st.floats(1.0, 25.0),
       start=st.floats(-0.5, 0.5))
def test_discrete_condition_on_random_bounds(p_min, p_max, v_min, v_max, u_min, u_max, push,
                                             toward_max, gamma, start):
    """Issue 10's target: min h >= -1e-9 and no infeasible step on random bounds, u_des
    constant and pushing into a wall, γ from 1 to 25, wherever the rows can be met together
    (the text's proviso γ|v_m| >= |u_m|, γ v_M >= u_M)."""
    gamma = max(gamma, -u_min / -v_min, u_max / v_max)
    if gamma > 25.0:
        return
    u_des = push * (u_max if toward_max else u_min)
    p0 = start * (p_max if start > 0 else -p_min)
    L = PhasePlane(gamma=gamma, condition="discrete", p_min=p_min, p_max=p_max, v_min=v_min,
                   v_max=v_max, u_min=u_min, u_max=u_max, u_des=u_des, p0=p0, v0=0.0,
                   duration=3.0)
    L.run()
    m = L.metrics()
    assert m["h_min"] >= -1e-9 and m["infeasible_steps"] == 0


def test_several_barriers_can_conflict_under_either_condition():
    """The text's proviso, shown: with γ|v_m| < |u_m|, braking for h1 near v = 0 needs a
    deceleration that h4 forbids, and the steps say "conflict"."""
    L = PhasePlane(gamma=16.0, condition="discrete", p_min=-1.86, p_max=2.76, v_min=-0.167,
                   v_max=1.61, u_min=-9.24, u_max=1.34, u_des=1.64, duration=4.0)
    assert 16.0 * 0.167 < 9.24
    L.run()
    assert L.infeasible_count() > 0
    assert set(L.history["reason"][np.array(L.history.status) == INFEASIBLE]) == {2.0}


def test_phase_plane_incompatible_bounds_still_run():
    L = PhasePlane(p_min=-0.2, p_max=0.2, v_max=5.0, v_min=-5.0, u_min=-0.5, u_max=0.5,
                   p0=0.0, v0=0.0, duration=1.0)
    assert len(L.safe_set_polygon()) > 0
    L.run()
    assert np.all(np.isfinite(L.history.matrix()))


def test_phase_plane_alpha_choices_run_safe():
    for alpha in ("cubic", "atan"):
        for condition in ("continuous", "discrete"):
            L = PhasePlane(alpha=alpha, gamma=5.0, condition=condition)
            L.run()
            assert L.metrics()["h_min"] >= -PHASE_TOL


# -- disk-2d -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def disk_runs():
    out = {}
    for g in (0.5, 1.0, 5.0, 20.0):
        L = Disk2D(gamma=g)
        L.run()
        out[g] = L
    return out


def test_unfiltered_path_would_collide():
    """The straight line start -> target crosses the disk, so the filter has work to do."""
    start, target, c, R = np.zeros(2), np.array([2.0, 2.5]), np.array([1.0, 1.0]), 0.3
    s = np.linspace(0, 1, 1001)[:, None]
    line = start + s * (target - start)
    assert np.linalg.norm(line - c, axis=1).min() < R


def test_disk_h_positive_and_target_reached(disk_runs):
    for g, L in disk_runs.items():
        m = L.metrics()
        assert m["h_min"] > 0, g  # Figure 5: h stays strictly positive
        assert m["final_error"] < 0.02, g
        assert np.abs(L.history["u_x"]).max() <= 1 + 1e-12


def test_disk_smaller_gamma_keeps_more_distance(disk_runs):
    """Figure 4: smaller γ keeps a larger distance; the largest nearly touches the disk."""
    d = [disk_runs[g].metrics()["dist_min"] for g in sorted(disk_runs)]
    assert all(a > b for a, b in zip(d, d[1:], strict=False))
    assert d[-1] < 0.01


def test_squared_form_is_the_more_conservative_one():
    """Lesson 2's text: at equal γ the squared form allows the slower approach,
    ṙ >= -γ(r - R)(r + R)/(2r) against the distance form's -γ(r - R), so it keeps the point
    farther from the disk; read off the lesson's own rows and runs."""
    for g in (0.5, 1.0, 5.0):
        sq, di = Disk2D(gamma=g), Disk2D(gamma=g, barrier="distance")
        for L in (sq, di):
            L.run()
        assert sq.metrics()["dist_min"] > di.metrics()["dist_min"], g
    L = Disk2D(gamma=2.0)
    R = L.p["radius"]
    for r in (0.31, 0.5, 1.0, 3.0):
        x = L.barrier.center + r * np.array([0.6, 0.8])
        n = (x - L.barrier.center) / r
        rates = []
        for form in ("squared", "distance"):
            L.set(barrier=form)
            L.x = x
            row = L.row()
            rates.append(row.b / float(row.lg_h @ n))  # slowest radial speed the row allows
        assert rates[0] == pytest.approx(-2.0 * (r - R) * (r + R) / (2 * r))
        assert rates[1] == pytest.approx(-2.0 * (r - R))
        assert rates[0] > rates[1]  # a slower approach


@pytest.mark.parametrize("form", ["squared", "distance"])
def test_disk_sampling_costs_nothing_even_between_samples(form):
    """Lesson 2's text: with γ·dt <= 1 the held step keeps h > 0 at every instant. Coarse
    steps and large γ, checked along every segment, not only at the samples."""
    for dt, g in ((0.05, 20.0), (0.02, 50.0), (0.001, 200.0)):
        L = Disk2D(gamma=g, dt=dt, barrier=form, obstacle=(1.0, 1.1), duration=4.0)
        L.run()
        xy = np.column_stack([L.history["x"], L.history["y"]])
        a, b = xy[:-1], xy[1:]
        c = np.array(L.p["obstacle"])
        s = np.clip(np.einsum("ij,ij->i", c - a, b - a)
                    / np.maximum(np.einsum("ij,ij->i", b - a, b - a), 1e-300), 0.0, 1.0)
        closest = np.linalg.norm(a + s[:, None] * (b - a) - c, axis=1)
        assert closest.min() > L.p["radius"], (dt, g)
        assert L.metrics()["within_tolerance"] == 1.0


def test_disk_filter_equals_closed_form_projection(disk_runs):
    """With the box slack, u* is the KKT projection of u_des onto the CBF half-plane."""
    L = Disk2D(gamma=5.0, u_max=20.0, k=1.0)
    for _ in range(1500):
        L.step()
        row, u_des, u = L.live.rows[0], L.u_des, L.live.result.u
        a, b = row.lg_h, row.b
        expected = u_des + max(0.0, b - a @ u_des) * a / (a @ a)
        np.testing.assert_allclose(u, expected, atol=1e-8)


def test_disk_distance_barrier_and_live_obstacle_move():
    L = Disk2D(barrier="distance", gamma=2.0)
    for _ in range(500):
        L.step()
    L.set(obstacle=(1.5, 1.8))  # live: the run continues, the barrier follows
    assert L.k == 500
    L.run()
    assert L.metrics()["dist_min"] > 0
    assert math.isclose(L.barrier.center[0], 1.5)


def test_disk_half_plane_clip():
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    half = clip_half_plane(sq, np.array([1.0, 0.0]), 0.0)  # u_x >= 0
    assert half[:, 0].min() == pytest.approx(0.0) and len(half) == 4


def test_every_lesson_has_text_plots_and_valid_scene():
    for cls in REGISTRY.values():
        L = cls(duration=0.1)
        L.run()
        assert "$$" in L.text and len(L.text) > 400
        scene = L.scene(comparison=L.comparison(values=cls.compare_values[:1]))
        assert len(scene.by_name()) == len(scene.elements)  # names are unique
        for plot in L.plots:
            for col in plot.series:
                assert col in L.history.columns


def test_seek_is_deterministic_both_ways():
    """The replay timeline: seeking back restarts and replays to exactly the same state."""
    L = Disk2D(duration=2.0)
    L.seek(1.5)
    x_at = L.x.copy()
    L.seek(0.5)
    assert L.k == 500
    L.seek(1.5)
    np.testing.assert_array_equal(L.x, x_at)


def test_comparison_carries_trail_and_signal():
    L = Disk2D(duration=2.0)
    runs = L.comparison(values=(0.5, 20.0))
    assert [r.value for r in runs] == [0.5, 20.0]
    for r in runs:
        assert r.trail.shape[1] == 3 and len(r.t) == len(r.signal) == len(r.trail)
    assert runs[0].signal.min() > runs[1].signal.min()  # Figure 5 for two γ: smaller keeps more


@pytest.mark.parametrize("lesson_id", list(REGISTRY))
def test_every_lesson_states_its_tolerance_and_judges_with_it(lesson_id):
    """The verdict a sweep, a summary, a guide and a test use is the lesson's own: its metric
    is what the sweep plots, it is the smallest value of the columns a face marks, and every
    run reports whether it held."""
    cls = REGISTRY[lesson_id]
    tol = cls.tolerance
    assert tol is not None and tol.value >= 0 and tol.why and tol.columns
    assert cls.sweep_metric == tol.metric
    L = cls(duration=0.3)
    L.run()
    assert set(tol.columns) <= set(L.columns())
    m = L.metrics()
    lowest = min(float(L.history[c].min()) for c in tol.columns)
    assert m[tol.metric] == pytest.approx(lowest)
    assert m["within_tolerance"] == float(not tol.violated(m[tol.metric]))
    assert tol.below(L.history).shape == (len(L.history),)
    assert tol.describe().startswith(tol.metric)


def test_texts_typeset_what_issue_11_asked():
    """Piecewise barriers show both branches (cases), arg min is an operator (upright, limits
    under it), and every lesson says what its continuous guarantee promises and what sampling
    does to it."""
    texts = {lid: cls.text for lid, cls in REGISTRY.items()}
    assert texts["phase-plane"].count(r"\begin{cases}") == 2
    assert r"\begin{cases}" in texts["human-replay"]
    for lid in ("phase-plane", "disk-2d", "puma-wrist", "human-replay"):
        assert r"\underset" in texts[lid] and r"\mathrm{arg\,min}" in texts[lid], lid
    for lid, text in texts.items():
        assert r"\operatorname{arg" not in text, lid
        low = text.lower()
        assert "continuous" in low and ("sampl" in low or "period" in low), lid
        assert "promise" in low or lid == "human-replay" and "sampling" in low, lid


def test_history_points_grow_by_copying_only_new_rows_and_match_the_columns():
    from lessons.core.records import History

    h = History(("t", "x", "y"), capacity=4)
    for k in range(3000):  # the columns and the path buffer both grow past their capacity
        h.append((0.001 * k, np.sin(k), np.cos(k)), "ok")
        if k % 700 == 0:
            early = h.points("x", "y")
    path = h.points("x", "y")
    assert path.shape == (3000, 3) and not path[:, 2].any()
    assert np.array_equal(path[:, :2], np.column_stack([h["x"], h["y"]]))
    assert np.array_equal(early, path[: len(early)])  # rows handed out never change
    assert np.array_equal(h.points("t", "x", "y"), h.matrix())
    assert np.all(h.points("x", "y", z=0.5)[:, 2] == 0.5)
