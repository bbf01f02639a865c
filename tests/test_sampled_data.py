"""Lesson 6: a sampled, delayed filter on lesson 1's cart. The continuous condition goes through
the wall from 50 ms periods on; the discrete condition holds at every period, between samples
too; and the text's other claims, from the lesson's own numbers."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lessons.core.params import ParamError
from lessons.sampled_data import SampledData

TOL = SampledData.tolerance


@functools.cache
def _metrics(**kw) -> dict[str, float]:
    L = SampledData(**kw)
    L.run()
    return L.metrics()


def test_defaults_continuous_goes_through_the_wall_discrete_holds():
    cont, disc = _metrics(condition="continuous"), _metrics(condition="discrete")
    assert TOL.violated(cont["h_min"]) and cont["gap_min_mm"] < -0.5  # past the wall
    assert not TOL.violated(disc["h_min"]) and disc["infeasible_steps"] == 0
    assert disc["within_tolerance"] == 1.0 and cont["within_tolerance"] == 0.0


def test_the_sweep_continuous_breaks_from_50_ms_discrete_never():
    """What the lesson's sweep plots: h_min per period and condition, at the defaults."""
    for T in SampledData.sweep_values:
        cont = _metrics(condition="continuous", control_period=T)["h_min"]
        assert TOL.violated(cont) == (T >= 0.05), T
        assert not TOL.violated(_metrics(condition="discrete", control_period=T)["h_min"]), T


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1])
def test_discrete_holds_for_any_delay_and_period(delay):
    for T in (0.001, 0.01, 0.05, 0.2):
        m = _metrics(condition="discrete", control_period=T, delay=delay)
        assert m["h_min"] >= -TOL.value and m["infeasible_steps"] == 0, (T, delay)


def test_discrete_guarantee_holds_between_samples():
    """h is recorded every simulation step, between the samples: the discrete condition keeps
    all of them, including the instants where the cart stops inside a period."""
    L = SampledData(condition="discrete", control_period=0.2, delay=0.05, gamma=50.0)
    L.run()
    h = L.history
    between = h["sample"] == 0
    assert between.sum() > 0.9 * len(h)
    assert h["h"][between].min() >= -TOL.value
    assert (np.diff(h["v"]) < 0).any() and (h["v"] < 0).any()  # it does brake and stop


def test_zero_order_hold_and_delay():
    """The applied input is the command of the sample τ earlier, held until the next lands."""
    L = SampledData(control_period=0.02, delay=0.03, duration=1.0)
    L.run()
    h = L.history
    n_T, n_tau = 20, 30
    cmd = h["u_cmd"][::n_T]  # the command computed at each sample
    for j in range(2, len(cmd)):
        k = j * n_T + n_tau
        if k + n_T <= len(h):
            np.testing.assert_array_equal(h["u"][k:k + n_T], cmd[j])
    assert np.all(h["u"][:n_tau] == 0.0)  # nothing has landed yet


def test_the_predictor_is_exact():
    """The state the discrete condition predicts for a command's landing is the state the
    plant is in when it lands."""
    L = SampledData(condition="discrete", control_period=0.02, delay=0.03, duration=1.0)
    predictions = {}
    predict = L.predicted

    def recorded():  # called by the filter at each sample
        x = predict()
        predictions[L.k + 30] = x
        return x

    L.predicted = recorded
    L.run()
    h = L.history
    assert len(predictions) > 40
    for k, x in predictions.items():
        if k < len(h):
            np.testing.assert_allclose(x, [h["p"][k], h["v"][k]], atol=1e-12)


def test_what_each_costs():
    """The text: at short periods the two conditions behave alike; at long ones the discrete
    condition brakes for a period not yet lived and reaches the wall later."""
    short = [_metrics(condition=c, control_period=0.005)["time_to_10mm"]
             for c in ("continuous", "discrete")]
    assert abs(short[0] - short[1]) < 0.03
    long = [_metrics(condition=c, control_period=0.1)["time_to_10mm"]
            for c in ("continuous", "discrete")]
    assert long[1] > long[0] + 0.02


def test_rate_is_capped_at_one():
    """γT > 1: the discrete condition asks h(x(t)) >= 0, never a negative h."""
    L = SampledData(condition="discrete", control_period=0.2, gamma=100.0)
    assert L.condition.floor(0.5) == 0.0
    L.run()
    assert L.metrics()["h_min"] >= -TOL.value


def test_periods_must_be_whole_steps_and_bad_values_lose_nothing():
    with pytest.raises(ParamError, match="control_period"):
        SampledData(control_period=0.0015)
    L = SampledData()
    for _ in range(100):
        L.step()
    with pytest.raises(ParamError, match="delay"):
        L.set(delay=0.0105)
    assert L.k == 100 and L.p["delay"] == 0.02
    L.set(control_period=0.01)  # live: the next samples come every 10 ms
    L.run()
    assert L.history["sample"][100:].sum() == pytest.approx((len(L.history) - 100) / 10, abs=1)


@pytest.mark.parametrize("values", [{}, {"control_period": 0.2}, {"delay": 0.1},
                                    {"condition": "discrete"}, {"target": 5.0}])
def test_the_view_framed_at_the_start_holds_the_whole_run(values):
    """A camera framed before the run (as a tab frames it) must show the wall label and the
    trail at the end: the scene's extent is known at t = 0 and does not grow."""
    lesson = SampledData(**values)
    start = lesson.scene()
    lesson.run()
    end = lesson.scene()
    assert end.extent == pytest.approx(start.extent)
    label = next(e for e in end.elements if e.name == "wall_label")
    half = 0.5 * start.extent
    assert abs(label.position[1] - start.center[1]) < half
    assert np.abs(lesson.history["v"]).max() < half


def test_the_legend_names_the_samples_and_only_drawn_violations_in_their_own_colours():
    """The text points at the dots (samples) and the red (violated steps): the legend names
    both, lists the red only when a step is violated, and no comparison trail wears the
    samples' orange."""
    from app.ui.scene.elements import legend_entries
    from lessons.core.lesson import Comparison
    from lessons.core.scene import ORANGE, RED

    def legend(**kw):
        lesson = SampledData(duration=1.5, **kw)
        lesson.run()
        runs = [Comparison(T, np.zeros((2, 3)), np.zeros(2), np.zeros(2))
                for T in (0.005, 0.05, 0.1)]
        return dict(legend_entries(lesson.scene(runs)))

    broken, held = legend(), legend(condition="discrete")
    assert broken["filter samples"] == ORANGE and held["filter samples"] == ORANGE
    assert broken["violated (below tolerance)"] == RED
    assert "violated (below tolerance)" not in held
    assert all(color != ORANGE for name, color in broken.items() if name.startswith("T = "))
