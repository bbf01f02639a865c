"""Lesson 4: the kinematic CBF fails for large γ on the real dynamics; the energy CBF holds,
under the continuous condition while γ·dt is small and under the discrete (cone) condition for
every γ up to 2000 (eqs. 13-14, Figures 8-9), judged with the lesson's stated tolerance."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from lessons.energy_cbf import EnergyCBF
from lessons.robots.puma560 import Puma560
from lessons.robots.puma_team import PumaTeam

TOL = EnergyCBF.tolerance  # the gap in mm below which the wrist sphere counts as colliding
SAG_OBSTACLE = (0.55, 0.33, 0.05)  # on the path of the arm sagging without gravity compensation
# Obstacles in the way of the unfiltered arm: with gravity compensation, and without it.
IN_THE_WAY = [(True, o) for o in ((0.0, 0.55, 0.55), (0.1, 0.5, 0.45), (-0.2, 0.45, 0.4),
                                  (0.3, 0.4, 0.5), (0.45, 0.3, 0.3))]
IN_THE_WAY += [(False, SAG_OBSTACLE), (False, (0.45, 0.3, 0.3))]


@functools.cache
def _run(mode: str, **kw) -> dict[str, float]:
    L = EnergyCBF(mode=mode, ghosts=False, **kw)
    L.run()
    return L.metrics()


def _gap(mode: str, **kw) -> float:
    return _run(mode, **kw)["gap_min_mm"]


def test_kinematic_cbf_safe_for_small_gamma_fails_for_large():
    """Figure 8: γ = 1 and 2 keep clear, from γ = 5 on the wrist sphere enters by millimetres."""
    assert _gap("kinematic", gamma=1.0) > 50.0 and _gap("kinematic", gamma=2.0) > 10.0
    for g in (5.0, 20.0, 200.0):
        assert _gap("kinematic", gamma=g) < -1.0, g


def test_unfiltered_arm_collides():
    assert _gap("none") < -10.0
    assert _gap("none", gravity_compensation=False, obstacle=SAG_OBSTACLE) < -10.0


@pytest.mark.parametrize("gravity_compensation, obstacle", IN_THE_WAY)
def test_discrete_energy_cbf_holds_for_every_gamma_up_to_2000(gravity_compensation, obstacle):
    """Issue 10's target: h >= -5e-6 m² (a gap of -0.0125 mm) for γ up to 2000 at 1 kHz, with
    and without gravity compensation, every obstacle in the arm's way."""
    assert _gap("none", gravity_compensation=gravity_compensation, obstacle=obstacle) < 0
    for g in (1.0, 100.0, 1000.0, 2000.0):
        m = _run("energy", gamma=g, condition="discrete",
                 gravity_compensation=gravity_compensation, obstacle=obstacle)
        assert m["h_min"] >= -5e-6 and m["infeasible_steps"] == 0, g
        assert not TOL.violated(m["gap_min_mm"]), g


@functools.cache
def _free_path(gravity_compensation: bool) -> np.ndarray:
    free = EnergyCBF(mode="none", ghosts=False, gravity_compensation=gravity_compensation,
                     duration=2.6)
    free.run()
    return free.trail()


@pytest.mark.parametrize("seed", range(6))
def test_discrete_energy_cbf_holds_wherever_the_obstacle_is(seed):
    """Any placement within reach: an obstacle centred near where the unfiltered wrist passes
    at a random instant (so the arm would hit it), clear of the start (the guarantee needs
    h_D >= 0 there), for both controllers and γ of 200 and 2000."""
    rng = np.random.default_rng(seed)
    gc, gamma = bool(seed % 2), (200.0, 2000.0)[seed // 2 % 2]
    path = _free_path(gc)
    while True:
        centre = path[int(rng.uniform(0.2, 2.5) / 0.001)] + rng.uniform(-0.12, 0.12, 3)
        if np.linalg.norm(centre - path[0]) > 0.22:
            break
    m = _run("energy", gamma=gamma, condition="discrete", gravity_compensation=gc,
             obstacle=tuple(float(x) for x in centre), duration=2.6)
    assert m["h_min"] >= -5e-6 and m["infeasible_steps"] == 0


def test_continuous_energy_cbf_holds_while_gamma_dt_is_small():
    """The text: in the article's scene the continuous condition keeps the wrist clear (within
    the tolerance) for γ up to 50, with or without gravity compensation."""
    for g in (1.0, 10.0, 50.0):
        assert not TOL.violated(_gap("energy", gamma=g)), g
        assert not TOL.violated(_gap("energy", gamma=g, gravity_compensation=False,
                                     obstacle=SAG_OBSTACLE)), g


def test_continuous_energy_cbf_dips_a_hundredth_of_a_millimetre_at_large_gamma():
    """The text (claim ec-dips): at γ of a few hundred the held command makes the wrist dip
    about a hundredth of a millimetre in the article's scene, the order of the lesson's
    0.02 mm tolerance; the discrete condition does not dip beyond it."""
    worst = min(_gap("energy", gamma=g) for g in (200.0, 500.0, 1000.0))
    assert -0.03 < worst < -0.005
    assert all(not TOL.violated(_gap("energy", gamma=g, condition="discrete"))
               for g in (200.0, 500.0, 1000.0))


@pytest.mark.parametrize("gamma_e", [300.0, 1500.0, 10000.0])
def test_discrete_energy_cbf_safe_for_several_gamma_e(gamma_e):
    for g in (20.0, 200.0):
        assert _run("energy", gamma=g, gamma_e=gamma_e, condition="discrete")["h_min"] >= -5e-6


def test_continuous_dip_grows_as_gamma_e_shrinks_and_shrinks_with_dt():
    """The text: how much the held command loses depends on how fast h_D changes in a step:
    with γ_e = 300 the continuous condition lets the wrist in by most of a millimetre even at
    γ = 5, a quarter of the step cuts that by more than half; γ_e = 1500 stays clear there."""
    small = _gap("energy", gamma=5.0, gamma_e=300.0)
    assert -1.0 < small < -0.5
    assert _gap("energy", gamma=5.0, gamma_e=300.0, dt=0.00025) > 0.5 * small
    assert not TOL.violated(_gap("energy", gamma=5.0, gamma_e=1500.0))


def test_sag_scene_needs_the_filter():
    """Without gravity compensation the arm sags into the obstacle unless filtered."""
    assert _gap("kinematic", gravity_compensation=False, obstacle=SAG_OBSTACLE,
                gamma=20.0) < 0


def test_continuous_dip_at_large_gamma_shrinks_with_dt():
    """The text: a smaller dt shrinks the continuous condition's dip at large γ too (γ = 200:
    the sum of the worst overlaps over three scenes at a quarter of the step)."""
    scenes = [(0.0, 0.55, 0.55), (0.1, 0.5, 0.45), (0.3, 0.4, 0.5)]
    coarse = sum(min(0.0, _gap("energy", gamma=200.0, obstacle=o)) for o in scenes)
    fine = sum(min(0.0, _gap("energy", gamma=200.0, obstacle=o, dt=0.00025)) for o in scenes)
    assert coarse < 0 and fine > 0.5 * coarse


@pytest.mark.parametrize("gravity_compensation", [True, False])
def test_energy_derivative_matches_finite_difference(gravity_compensation):
    """ḣ_D from the closed form (for the torque law simulated) against the central difference
    of h_D along a simulated trajectory."""
    dt = 1e-4
    L = EnergyCBF(mode="energy", ghosts=False, gamma=50.0, dt=dt, duration=0.6,
                  gravity_compensation=gravity_compensation,
                  obstacle=(0.0, 0.55, 0.55) if gravity_compensation else SAG_OBSTACLE)
    formula = []
    while L.step():
        row, res = L.live.rows[0], L.live.result
        formula.append(row.hdot(res.u))
    h_D = L.history["h_D"]
    fd = (h_D[2:] - h_D[:-2]) / (2 * dt)
    f = np.array(formula)[1:-1]
    scale = np.abs(f).max()
    assert scale > 1.0  # the barrier really moves in this window
    assert np.abs(fd - f).max() < 2e-3 * scale


def test_the_stacked_model_is_three_independent_pumas():
    """One pass over the stacked model gives each arm exactly what its own model gives."""
    team, one = PumaTeam(3), Puma560(with_armature=True)
    rng = np.random.default_rng(0)
    Q, V = rng.uniform(-2, 2, (3, 6)), rng.uniform(-1, 1, (3, 6))
    tau = rng.normal(size=(3, 6)) * 10
    team.update(Q, V)
    acc, P, J = team.accelerations(tau), team.wrists(), team.jacobians()
    for i in range(3):
        np.testing.assert_allclose(acc[i], one.forward_dynamics(Q[i], V[i], tau[i]), atol=1e-9)
        p, Ji = one.wrist_kinematics(Q[i])
        np.testing.assert_allclose(P[i], p, atol=1e-12)
        np.testing.assert_allclose(J[i], Ji, atol=1e-12)
        np.testing.assert_allclose(team.mass_block(i), one.mass_matrix(Q[i]), atol=1e-12)
        np.testing.assert_allclose(team.gravity()[i], one.gravity(Q[i]), atol=1e-9)


def test_ghosts_run_side_by_side_like_solo_arms():
    L = EnergyCBF(gamma=20.0, duration=1.5)
    L.run()
    m = L.metrics()
    assert {"h_min_none", "h_min_kinematic", "h_min_energy"} <= set(m)
    names = L.scene().by_name()
    assert {"robot_none", "robot_kinematic", "robot_energy"} <= set(names)
    assert m["h_min"] == m["h_min_energy"]  # the solid robot runs the selected mode
    solo = EnergyCBF(mode="kinematic", ghosts=False, gamma=20.0, duration=1.5)
    solo.run()
    assert m["h_min_kinematic"] == pytest.approx(solo.metrics()["h_min"], abs=1e-9)
    assert L.history["gap_mm"].min() == pytest.approx(m["gap_min_mm"])


def test_mode_and_condition_switch_live():
    L = EnergyCBF(ghosts=False, mode="energy", duration=0.4)
    for _ in range(100):
        L.step()
    L.set(condition="discrete")
    for _ in range(100):
        L.step()
    assert L.filters["energy"].k == 0 and L.live.rows[0].name == "h_D"
    L.set(mode="kinematic")  # with ghosts off, that arm starts where it is asked to
    L.run()
    assert np.isfinite(L.history["h_kinematic"][200:]).all()
    assert np.isnan(L.history["h_kinematic"][:200]).all()
