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


# -- the text's claims about sampling, infeasible steps and the data -------------------------------
@pytest.fixture(scope="module")
def conditions():
    """The default replay under both conditions, with the predictor's error recorded."""
    out = {}
    for condition in ("discrete", "continuous"):
        L = HumanReplay(condition=condition)
        errors = []
        while L.step():
            if L.estimator.ready and L.k % 5 == 0:
                p_o = L.estimator.predict(L.t + L.p["delay"])[0]
                errors.append(float(np.linalg.norm(p_o - L._truth(L.t + L.p["delay"])[0])))
        out[condition] = (L, np.array(errors))
    return out


def test_infeasible_steps_are_few_by_default_and_explained(conditions):
    """Issue 10's target: at most 0.5 % of the default run infeasible, each with its reason."""
    L, _ = conditions["discrete"]
    assert L.p["condition"] == "discrete"  # the default
    m = L.metrics()
    assert m["infeasible_steps"] <= 0.005 * m["steps"]
    assert m["infeasible_steps"] == m["infeasible_no_authority"] + m["infeasible_conflict"]
    assert m["uncontrolled_steps"] == 0  # the discrete rows keep their input


def test_continuous_rows_lose_their_input_near_zero_closing_speed(conditions):
    """The text: written as ḣ >= -γh, about 0.5 % of the replay has no admissible input, on
    rows whose input coefficient -ḋ/a_max nᵀJ has all but vanished; some opening-branch rows
    with no input at all are only asked not to get worse."""
    L, _ = conditions["continuous"]
    m = L.metrics()
    assert 0.002 * m["steps"] < m["infeasible_steps"] < 0.01 * m["steps"]
    assert m["infeasible_steps"] > 3 * conditions["discrete"][0].metrics()["infeasible_steps"]
    assert m["uncontrolled_steps"] > 0
    bad = np.array(L.history.status) == "infeasible"
    assert np.all(L.history["h_filter"][bad] < 0)  # inside the filter's margin
    assert np.all(np.abs(L.history["ddot"][bad]) < 0.5)


def test_the_margin_covers_the_estimators_error(conditions):
    """The text: the true clearance stays positive under both conditions; the predictor is
    off by about 1.4 cm typically and a few cm at worst, the size of the 5 cm margin."""
    for L, errors in conditions.values():
        assert L.metrics()["d_min"] > 0 and L.metrics()["within_tolerance"] == 1.0
        assert 0.005 < np.median(errors) < 0.025
        assert np.percentile(errors, 99) < L.p["margin"] < 1.5 * errors.max()


def test_the_recording_is_synthetic_and_says_how_it_is_made():
    """The text says what the data are, as the recording's README and the generator do."""
    text = HumanReplay.text
    assert "**synthetic**" in text and "make_box_carry.py" in text and "CR-15iA" in text
    folder = recordings.shipped_path(recordings.DEFAULT).parent
    assert "**Synthetic.**" in (folder / "README.md").read_text()
    assert (folder / "make_box_carry.py").is_file()
    assert recordings.SHIPPED[recordings.DEFAULT].startswith("Synthetic")


def test_qp_18_objective_is_what_the_text_defines():
    """ε = 0.01 and q̈_post = k_p (q_home - q) - k_d q̇ with k_p = 10, k_d = 2√10: the QP's H and
    u_ref minimise ‖u_des - Jq̈ - J̇q̇‖² + ε‖q̈ - q̈_post‖² exactly."""
    from lessons import human_replay as hr
    assert hr.POSTURE_WEIGHT == 0.01 and HumanReplay.KP_POST == 10.0
    assert pytest.approx(2 * np.sqrt(10.0)) == HumanReplay.KD_POST
    assert "\\epsilon = 0.01" in HumanReplay.text and "k_p = 10" in HumanReplay.text
    L = HumanReplay(duration=0.1)
    rng = np.random.default_rng(0)
    q, v = L.robot.q_home + 0.1 * rng.normal(size=6), rng.normal(size=6)
    H, u_ref = L._objective(q, v, 0.3)
    p_ee, J, drift = L.robot.ee(q, v)
    p_ref, v_ref, a_ref = L.reference(0.3)
    u_des = a_ref + L.KP * (p_ref - p_ee) + L.KD * (v_ref - J @ v)
    post = L.KP_POST * (L.robot.q_home - q) - L.KD_POST * v

    def cost(a):
        return np.sum((u_des - J @ a - drift) ** 2) + 0.01 * np.sum((a - post) ** 2)

    for _ in range(5):
        a = u_ref + rng.normal(size=6)
        assert cost(a) - cost(u_ref) == pytest.approx(0.5 * (a - u_ref) @ H @ (a - u_ref))


def test_gap_column_is_the_true_distance_in_mm(conditions):
    L, _ = conditions["discrete"]
    np.testing.assert_allclose(L.history["gap_mm"], 1e3 * L.history["d_min"])
    assert L.metrics()["gap_min_mm"] == pytest.approx(1e3 * L.metrics()["d_min"])
