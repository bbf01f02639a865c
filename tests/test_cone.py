"""The quadratic cone (lesson 4's discrete energy condition) and the filter step that keeps it:
the cone as clarabel sees it, the exact projection, the QP against clarabel and an independent
solver, and the energy cone against the simulated arm's true next step."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from lessons.core.cone import QuadraticCone, project
from lessons.core.safety_filter import INFEASIBLE, SHORTCUT, SOLVED, SafetyFilter
from lessons.energy_cbf import EnergyCBF


def _cone(rng, m=6, p=6, flat=False) -> QuadraticCone:
    M = rng.normal(size=(p, m)) * 0.3
    if flat:
        M[:, 2] = 0.0  # an input the kinetic term does not see
    return QuadraticCone(rng.normal(size=p), M, rng.uniform(0.0, 3.0), rng.normal(size=m))


def test_the_rotated_cone_is_clarabels_second_order_cone():
    """b - A u = (s + ½, y, s - ½): t² - ‖z‖² = 2 (s - ½‖y‖²), so it lies in the cone exactly
    when the margin is nonnegative."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        cone, u = _cone(rng), rng.normal(size=6) * 3
        A, b = cone.soc()
        w = b - A @ u
        t, z = w[0], w[1:]
        assert t * t - z @ z == pytest.approx(2 * cone.margin(u), rel=1e-9, abs=1e-9)
        assert (t >= np.linalg.norm(z)) == (cone.margin(u) >= 0)


@pytest.mark.parametrize("seed", range(12))
def test_projection_satisfies_kkt_and_beats_an_independent_solver(seed):
    rng = np.random.default_rng(seed)
    cone, r = _cone(rng, flat=seed % 3 == 0), rng.normal(size=6) * 5
    w = rng.uniform(0.5, 2.0, 6)
    found = project(cone, r, w)
    if found is None:  # an empty set: no point meets the cone at all
        res = minimize(lambda u: -cone.margin(u), np.zeros(6))
        assert -res.fun < 0
        return
    u, mu = found
    grad_c = cone.M.T @ (cone.y0 + cone.M @ u) - cone.g  # ∇(½‖y‖² - s)
    assert mu >= 0 and cone.margin(u) >= -1e-9 * cone.scale()
    np.testing.assert_allclose(w * (u - r) + mu * grad_c, 0.0, atol=1e-8 * (1 + np.abs(r).max()))
    assert mu == 0 or abs(cone.margin(u)) <= 1e-9 * cone.scale()
    ref = minimize(lambda x: 0.5 * w @ (x - r) ** 2, r * 0, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cone.margin}],
                   options={"ftol": 1e-14, "maxiter": 500})
    assert 0.5 * w @ (u - r) ** 2 <= ref.fun + 1e-7 * (1 + ref.fun)


def test_filter_with_a_cone_matches_clarabel_and_marks_infeasible_steps():
    """Over random problems with the box active: the exact shortcuts and the polished clarabel
    path agree to 1e-8, every answer meets the cone and the box, and a step is infeasible
    exactly when no input in the box meets the cone."""
    rng = np.random.default_rng(1)
    f = SafetyFilter(6, 0, -3.0, 3.0)
    none = (np.zeros((0, 6)), np.zeros(0))
    seen = set()
    for _ in range(300):
        cone, r = _cone(rng), rng.normal(size=6) * 5
        a = f.solve(r, *none, cone=cone)
        b = f.solve(r, *none, cone=cone, use_shortcut=False)
        seen.add(a.status)
        assert np.all(np.abs(a.u) <= 3.0 + 1e-12)
        if a.status == INFEASIBLE:
            best = minimize(lambda u, c=cone: -c.margin(u), np.zeros(6), bounds=[(-3, 3)] * 6)
            assert -best.fun < 1e-6 and b.status == INFEASIBLE
            continue
        assert a.status in (SHORTCUT, SOLVED) and b.status == SOLVED
        assert cone.margin(a.u) >= -1e-9 * cone.scale()
        np.testing.assert_allclose(a.u, b.u, atol=1e-8)
    assert {SHORTCUT, SOLVED, INFEASIBLE} <= seen


def test_the_energy_cone_predicts_the_arms_next_step():
    """Lesson 4's cone (D and h linearised over one step) against the simulated arm: for
    commands around the filter's, the predicted h_D(x_{k+1}) (margin + floor) matches the true
    next h_D to second order in dt, and the answer the filter picks keeps the true one above
    the floor up to that error."""
    L = EnergyCBF(mode="energy", ghosts=False, condition="discrete", gamma=200.0)
    while L.k < 1400 and L.step():  # riding the obstacle by then
        pass
    L._pass()
    arm = L.arm_state(0, True)
    cone = L.energy.cone(arm, L.condition)
    h_D = L.energy.values(arm)[0]
    floor = L.condition.floor(h_D)
    assert abs(h_D) < 1.0  # close to the boundary: the cone is what decides
    rng = np.random.default_rng(2)
    for scale in (0.0, 0.1, 1.0):
        u = L.qdot_des + scale * rng.normal(size=6)
        Q, V, U = L.Q.copy(), L.V.copy(), L.U.copy()
        L.U[0] = u
        L._advance()
        L._pass()
        true_next = L.energy.values(L.arm_state(0, False))[0]
        L.Q, L.V, L.U = Q, V, U
        L._pass()
        assert cone.margin(u) + floor == pytest.approx(true_next, abs=1e-5)  # J; h_D ~ 1e-5
    res = L.filters["energy"].enforce(L.qdot_des, [], cone=cone)
    assert res.ok and cone.margin(res.u) >= -1e-9 * cone.scale()
