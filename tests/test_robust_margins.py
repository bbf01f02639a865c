"""Lesson 8: robust margins against closed forms. With the worst-case margin h >= 0 for every
disturbance within the bound; without it the nominal filter leaks by more than three
tolerances; on the disk robot the resting distance is (d_max - d)/γ exactly; the ISSf form
stays above -ε d²/(4γ)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lessons.core.barriers import Row
from lessons.core.params import ParamError
from lessons.core.robust import Disturbance, RobustMargin, issf_floor
from lessons.robust_margins import RobustMargins

TOL = RobustMargins.tolerance


@functools.cache
def _metrics(**kw) -> dict[str, float]:
    L = RobustMargins(**kw)
    L.run()
    return L.metrics()


def test_margins_shift_the_row_by_their_closed_forms():
    row = Row("h", 0.5, -1.0, np.array([3.0, 4.0]), 2.0)
    assert RobustMargin("none").apply(row) is row
    wc = RobustMargin("worst-case", d_max=2.0).apply(row)
    assert wc.alpha_h == pytest.approx(2.0 - 5.0 * 2.0) and wc.b == pytest.approx(row.b + 10.0)
    issf = RobustMargin("issf", epsilon=0.5).apply(row)
    assert issf.b == pytest.approx(row.b + 25.0 / 0.5)
    assert issf_floor(0.002, 1.0, 10.0) == pytest.approx(-5e-5)


@pytest.mark.parametrize("kind", ["constant", "sinusoid", "random"])
def test_disturbances_stay_within_their_amplitude_and_repeat(kind):
    t = 0.001 * np.arange(3000)
    for e in ((1.0,), (1.0, 0.0)):
        d = Disturbance(kind, 0.7, e, 3.0, seed=4).samples(t)
        assert d.shape == (len(t), len(e))
        assert np.linalg.norm(d, axis=1).max() <= 0.7 + 1e-12
        np.testing.assert_array_equal(d, Disturbance(kind, 0.7, e, 3.0, seed=4).samples(t))
    if kind == "random":  # another seed, another draw
        assert not np.array_equal(d, Disturbance(kind, 0.7, e, 3.0, seed=5).samples(t))


WITHIN = [dict(disturbance=1.0), dict(disturbance=-1.0), dict(disturbance=0.0),
          dict(disturbance_kind="sinusoid", frequency=0.5),
          dict(disturbance_kind="sinusoid", frequency=5.0),
          *(dict(disturbance_kind="random", seed=s) for s in (0, 1, 2))]


def test_worst_case_margin_holds_for_every_disturbance_within_the_bound_cart():
    for kw in WITHIN:
        m = _metrics(duration=2.5, **kw)
        assert m["h_min"] >= 0.0 and m["infeasible_steps"] == 0, kw
        assert m["within_tolerance"] == 1.0


def test_worst_case_margin_holds_for_every_disturbance_within_the_bound_disk():
    for kw in WITHIN[:1] + WITHIN[3:4] + WITHIN[5:6]:
        assert _metrics(robot="disk", duration=2.0, **kw)["h_min"] >= -1e-12, kw


def test_the_nominal_filter_leaks_by_more_than_three_tolerances():
    for robot in ("cart", "disk"):
        m = _metrics(robot=robot, margin="none", duration=2.5)
        assert TOL.violated(m["h_min"]) and TOL.margin(m["h_min"], robot).ratio > 3.0, robot
        assert m["within_tolerance"] == 0.0 and m["overshoot_mm"] > 0.3


@pytest.mark.parametrize(("margin", "d_max", "push", "eps"),
                         [("worst-case", 1.0, 0.0, 1.0), ("worst-case", 2.0, 0.5, 1.0),
                          ("none", 1.0, 1.0, 1.0), ("issf", 1.0, 0.5, 0.5)])
def test_disk_rests_at_its_closed_form(margin, d_max, push, eps):
    """Head on, pushed into the disk by d = push·d_max: at rest u* = -d, and the row
    n·u >= -γh + m gives γh = m - d, with m = d_max, 1/ε (‖L_g h‖ = 1) or 0."""
    gamma = 10.0
    m = _metrics(robot="disk", margin=margin, d_max=d_max, disturbance=push, epsilon=eps,
                 gamma=gamma, duration=3.0)
    kept = {"worst-case": d_max, "issf": 1.0 / eps, "none": 0.0}[margin]
    assert m["gap_end_mm"] == pytest.approx(1e3 * (kept - push * d_max) / gamma, abs=1e-6)


def test_issf_stays_above_its_floor():
    for d_max in (0.5, 1.0):
        m = _metrics(margin="issf", d_max=d_max, duration=2.5)
        assert m["h_min"] >= issf_floor(0.002, d_max, 10.0)


def test_beyond_the_bound_the_margin_leaks():
    assert TOL.violated(_metrics(disturbance=1.5, duration=2.5)["h_min"])


def test_refused_settings():
    with pytest.raises(ParamError, match="d_max"):
        RobustMargins(d_max=4.5)
    with pytest.raises(ParamError, match="delay"):
        RobustMargins(delay=0.0015)
    L = RobustMargins(delay=0.02, delay_assumed=0.02, duration=0.3)
    L.run()  # a delay the predictor knows runs; its predicted state is where it lands
    assert len(L.history) == 300


def test_a_known_delay_needs_the_push_in_its_prediction():
    """The disk, pushed head on at the bound, commands landing 20 ms late: predicted with the
    nominal model it rests d·τ inside the disk (the prediction misses the push over
    the delay); with the worst push in the prediction it rests on the edge, h = 0."""
    late = dict(robot="disk", delay=0.02, delay_assumed=0.02, duration=2.0)
    assert _metrics(**late)["gap_end_mm"] == pytest.approx(-1e3 * 1.0 * 0.02, abs=1e-3)
    assert _metrics(predict_push=True, **late)["gap_end_mm"] == pytest.approx(0.0, abs=1e-3)
    assert _metrics(predict_push=True, delay=0.02, delay_assumed=0.02, duration=2.5)[
        "h_min"] >= 0.0


def test_the_discrete_row_with_the_margin_holds_to_round_off_where_the_sampled_one_slips():
    """At d_max = 3 (60 % of the braking) the held step at the wall defeats the sampled
    continuous row; the discrete row's interval u <= U shifted by d_max is the exact worst case
    of a disturbance held over the step."""
    assert TOL.violated(_metrics(d_max=3.0, duration=2.5)["h_min"])
    for kw in (dict(d_max=3.0), dict(d_max=1.0, disturbance_kind="random", seed=2),
               dict(d_max=2.0, disturbance=-1.0)):
        m = _metrics(condition="discrete", duration=2.5, **kw)
        assert m["h_min"] >= -1e-12 and m["infeasible_steps"] == 0, kw


def test_scenes_of_both_robots_mark_the_leak():
    cart = RobustMargins(margin="none", duration=2.0)
    cart.run()
    els = cart.scene().by_name()
    assert "wall" in els and len(els["violations"].points) > 0
    disk = RobustMargins(robot="disk", duration=1.0)
    disk.run()
    els = disk.scene(comparison=disk.comparison(values=(0.5,))).by_name()
    assert els["obstacle"].radius == pytest.approx(0.3) and not els["obstacle"].alarm
    assert len(els["violations"].points) == 0 and "compare_0" in els


def test_the_discrete_braking_row_keeps_its_direction_once_the_cart_cannot_stop():
    """Past the point of no return (no braking stops it by the floor) the discrete row still
    asks for braking, with a slope the infeasible fallback keeps (it used to underflow to 0,
    the fallback dropped the row and applied u_des: the nominal run then leaked 271 mm)."""
    from lessons.core.barriers import braking_bound

    u, slope = braking_bound(room=-0.01, v=0.03, brake=5.0, T=0.001, floor=-0.0099)
    assert u < -1e6 and slope < -1e-9 and np.isfinite(u)
    m = _metrics(condition="discrete", margin="none", duration=2.5)
    assert TOL.violated(m["h_min"]) and m["overshoot_mm"] < 30.0
    assert m["gap_end_mm"] > -TOL.gap_mm  # and the discrete row brings it back


@pytest.mark.parametrize(("exercise", "answer"), [
    ("which-leaks", "the nominal row (margin none)"),
    ("beyond", "it goes through the wall"), ("weak-drive", "it goes through the wall")])
def test_study_answers_are_what_the_text_claims(exercise, answer):
    from lessons.study import check

    outcome = check("robust-margins", exercise, answer)
    assert outcome.correct and outcome.answer == answer and outcome.clear


@pytest.mark.parametrize("margin", ["none", "worst-case"])
def test_the_cart_view_holds_the_whole_arc_and_the_wall_label(margin):
    """The 2-D view shows center ± MARGIN_2D·extent/2 each way; the default push peaks above
    1.6 m/s, which a 2.5 m view cut off together with the wall's label."""
    from app.ui.scene.camera import MARGIN_2D

    lesson = RobustMargins(margin=margin)
    lesson.run()
    scene = lesson.scene()
    half = 0.5 * MARGIN_2D * scene.extent
    top = max(float(np.abs(lesson.history["y"]).max()),
              float(scene.by_name()["wall_label"].position[1]))
    assert top > 1.6 and top + 0.1 < scene.center[1] + half
