"""Lesson 5: second-order CBF on replayed motion capture with delay (eqs. 16-18, Figs. 12-14)."""

from __future__ import annotations

import numpy as np
import pytest

from lessons import recordings
from lessons.core.params import ParamError
from lessons.human_replay import HumanReplay


@pytest.fixture(scope="module")
def runs():
    out = {}
    for g in (1.0, 3.0, 10.0):
        L = HumanReplay(gamma=g)
        L.run()
        out[g] = L
    return out


def test_predictor_keeps_true_clearance_for_several_gamma(runs):
    for g, L in runs.items():
        m = L.metrics()
        assert m["d_min"] > 0, g  # the actual robot never touches the real box corner
        assert m["h_min"] > 0, g
        assert np.all(np.isfinite(L.history.matrix()))


def test_lower_gamma_keeps_larger_distance(runs):
    kept = [runs[g].metrics()["clearance_mean"] for g in (1.0, 3.0, 10.0)]
    assert kept[0] > kept[1] > kept[2]


def test_predictor_matters_at_large_delay():
    """Same recording, 150 ms delay: with the predictor the arm stays clear; without it, the
    filter reasons about where the arm was, and the arm runs into the box (by ~16 cm)."""
    on = HumanReplay(delay=0.15, predictor=True, duration=22.0)
    off = HumanReplay(delay=0.15, predictor=False, duration=22.0)
    on.run()
    off.run()
    assert on.metrics()["d_min"] > 0
    assert off.metrics()["d_min"] < -0.05


def test_delay_shifts_actual_behind_commanded():
    L = HumanReplay(delay=0.2, duration=3.0)
    L.run()
    h = L.history
    n = round(0.2 / L.p["dt"])
    np.testing.assert_allclose(h["ee_y"][n + 10:], h["ee_cmd_y"][10:-n], atol=1e-9)


def test_joint_limits_hold(runs):
    L = runs[3.0]
    q = np.column_stack([L.history[f"q{i}"] for i in range(1, 7)])
    qdot = np.diff(q, axis=0) / L.p["dt"]
    assert np.abs(qdot).max() <= L.p["qdot_max"] + 1e-6


def test_finite_difference_differentiator_runs():
    L = HumanReplay(differentiator="finite-difference", duration=8.0)
    L.run()
    assert np.all(np.isfinite(L.history.matrix()))


def test_a_recording_is_named_by_reference_never_by_path(tmp_path):
    csv = tmp_path / "mine.csv"
    csv.write_text("t,x,y,z\n" + "\n".join(f"{i / 100:.2f},2,0,0.4" for i in range(300)))
    for ref in (str(csv), "mine.csv", "upload-" + "f" * 32):
        with pytest.raises(ParamError, match="recording") as err:
            HumanReplay(recording=ref)
        assert str(tmp_path) not in str(err.value)


def test_user_recording_plays_to_its_end_and_duration_is_checked():
    t = np.arange(0, 5, 0.01)
    rows = "\n".join(f"{x:.2f},{2.0:.3f},{0.5 * np.sin(x):.4f},0.4" for x in t)
    ref = recordings.register("t,x,y,z\n" + rows + "\n", source="mine.csv")
    L = HumanReplay(recording=ref)
    assert L.duration == pytest.approx(4.99, abs=0.005)  # default: the whole recording
    L.run()
    assert L.metrics()["d_min"] > 1.0  # the box stayed 2 m away
    assert HumanReplay(recording=ref, duration=4.0).n_steps == 1000
    with pytest.raises(ParamError, match="^duration: 10 s is longer than the recording"):
        HumanReplay(recording=ref, duration=10.0)
    lesson = HumanReplay(duration=1.0)
    with pytest.raises(ParamError, match="duration"):
        lesson.set(recording=ref, duration=10.0)
    assert lesson.p["recording"] == "box_carry.csv" and lesson.duration == pytest.approx(1.0)


def test_even_window_rejected():
    with pytest.raises(ParamError, match="savgol_window"):
        HumanReplay(savgol_window=10, duration=1.0)


def test_safe_set_boundary_figure_12():
    L = HumanReplay(duration=0.1, a_max=2.0)
    ddot, d = L.safe_set_boundary()
    assert np.all(d[ddot > 0] == 0)
    i = np.argmin(np.abs(ddot + 1.0))
    assert d[i] == pytest.approx(ddot[i] ** 2 / 4.0)
