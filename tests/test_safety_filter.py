"""The safety filter against independent QP solutions (active-set enumeration and quadprog),
feasible and infeasible, one-off and in slowly varying sequences (warm state)."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from lessons.core.safety_filter import (
    INFEASIBLE,
    INVALID,
    SHORTCUT,
    SOLVED,
    STATUSES,
    UNCERTIFIED,
    ClarabelQP,
    SafetyFilter,
)
from tests.qp_reference import (
    box_rows,
    fallback_reference,
    feasibility_margin,
    solve_qp_enumerate,
    solve_qp_oracle,
)

EXACT = 1e-8  # the filter's promise on every certified answer


def _random_problem(rng, m, k):
    A = rng.normal(size=(k, m))
    u_des = rng.normal(scale=2.0, size=m)
    b = A @ u_des + rng.normal(scale=1.5, size=k)  # some rows violated by u_des, some not
    lo, hi = -rng.uniform(0.5, 3, size=m), rng.uniform(0.5, 3, size=m)
    return A, b, u_des, lo, hi


def _feasible_lp(A, b, lo, hi) -> bool:
    res = linprog(np.zeros(A.shape[1]), A_ub=-A, b_ub=-b, bounds=list(zip(lo, hi, strict=True)),
                  method="highs")
    return res.status == 0


@pytest.mark.parametrize("m,k", [(1, 1), (1, 4), (2, 1), (2, 3), (3, 2), (6, 1), (4, 4)])
def test_matches_enumerated_optimum(m, k):
    rng = np.random.default_rng(100 * m + k)
    checked = 0
    for _ in range(60):
        A, b, u_des, lo, hi = _random_problem(rng, m, k)
        W = rng.uniform(0.5, 2.0, size=m)
        f = SafetyFilter(m, k, lo, hi, weights=W)
        res = f.solve(u_des, A, b)
        assert np.all(np.isfinite(res.u))
        assert np.all(res.u >= lo - 1e-9) and np.all(res.u <= hi + 1e-9)
        if not _feasible_lp(A, b, lo, hi):
            assert res.status == INFEASIBLE
            continue
        Cb, db = box_rows(lo, hi)
        ref = solve_qp_enumerate(np.diag(W), u_des, np.vstack([A, Cb]), np.concatenate([b, db]))
        assert ref is not None
        assert res.status in (SHORTCUT, SOLVED)
        np.testing.assert_allclose(res.u, ref, atol=EXACT)
        checked += 1
    assert checked >= 10


def test_general_hessian_matches_enumeration():
    rng = np.random.default_rng(7)
    for _ in range(40):
        m, k = 3, 2
        A, b, u_ref, lo, hi = _random_problem(rng, m, k)
        L = rng.normal(size=(m, m))
        H = L @ L.T + 0.5 * np.eye(m)
        f = SafetyFilter(m, k, lo, hi)
        res = f.solve(u_ref, A, b, H=H)
        if not _feasible_lp(A, b, lo, hi):
            assert res.status == INFEASIBLE
            continue
        Cb, db = box_rows(lo, hi)
        ref = solve_qp_enumerate(H, u_ref, np.vstack([A, Cb]), np.concatenate([b, db]))
        np.testing.assert_allclose(res.u, ref, atol=EXACT)


def test_shortcut_and_clarabel_agree():
    """Whenever the shortcut answers, clarabel on the same data gives the same u."""
    rng = np.random.default_rng(3)
    n_short = 0
    for _ in range(200):
        A, b, u_des, lo, hi = _random_problem(rng, 2, 2)
        f = SafetyFilter(2, 2, lo, hi)
        res = f.solve(u_des, A, b)
        if res.status != SHORTCUT:
            continue
        n_short += 1
        forced = f.solve(u_des, A, b, use_shortcut=False)
        assert forced.status == SOLVED
        np.testing.assert_allclose(res.u, forced.u, atol=EXACT)
    assert n_short > 30


def test_single_row_closed_form():
    """One row, box inactive: u* = u_des + max(0, b - a·u_des) a / ‖a‖² (KKT, eq. 8)."""
    rng = np.random.default_rng(11)
    f = SafetyFilter(2, 1, -100, 100)
    for _ in range(100):
        a, u_des = rng.normal(size=2), rng.normal(size=2)
        b = float(a @ u_des + rng.normal())
        expected = u_des + max(0.0, b - a @ u_des) * a / (a @ a)
        np.testing.assert_allclose(f.solve(u_des, a[None], [b]).u, expected, atol=1e-9)


def test_infeasible_fallback_is_finite_and_documented():
    f = SafetyFilter(1, 2, -5, 5)
    res = f.solve([0.0], [[1.0], [-1.0]], [3.0, -1.0])  # u >= 3 and u <= 1: impossible
    assert res.status == INFEASIBLE
    assert np.isfinite(res.u).all() and -5 <= res.u[0] <= 5
    assert res.u[0] == pytest.approx(2.0, abs=1e-4)  # equal slack on both unit-normal rows
    assert res.slack.max() > 0.9
    res = f.solve([0.0], [[1.0], [1.0]], [7.0, 6.0])  # the box forbids what the rows demand
    assert res.status == INFEASIBLE and res.u[0] == pytest.approx(5.0, abs=1e-5)


def test_non_finite_input_never_raises():
    f = SafetyFilter(2, 1, -1, 1)
    for bad in ([np.nan, 0.0], [np.inf, 0.0]):
        res = f.solve(bad, [[1.0, 0.0]], [0.0])
        assert res.status == INVALID and np.isfinite(res.u).all()
    res = f.solve([0.0, 0.0], [[np.nan, 0.0]], [0.0])
    assert res.status == INVALID


def test_reports_active_rows_and_time():
    f = SafetyFilter(2, 2, -10, 10)
    res = f.solve([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [1.0, -1.0])
    assert res.active.tolist() == [True, False]
    assert res.time_us > 0


def test_zero_row_keeps_pattern():
    """A row that is exactly zero this step must not break clarabel's update()."""
    f = SafetyFilter(2, 2, -1, 1)
    f.solve([0.9, 0.9], [[1.0, 1.0], [1.0, -1.0]], [1.5, 0.5])  # builds the solver
    res = f.solve([0.9, 0.9], [[0.0, 0.0], [-1.0, -1.0]], [-1.0, -0.4])
    assert res.status in (SHORTCUT, SOLVED)
    np.testing.assert_allclose(res.u, [0.2, 0.2], atol=1e-6)


def test_bad_box_rejected():
    with pytest.raises(ValueError):
        SafetyFilter(1, 1, 2.0, 1.0)
    with pytest.raises(ValueError):
        SafetyFilter(1, 1, -np.inf, 1.0)


def test_setting_the_same_box_again_keeps_it_and_a_new_one_takes_effect():
    """Lesson 5 sets its box every step: the same values again change nothing, new values (or
    bad ones) are taken (or refused) as on the first call."""
    f = SafetyFilter(2, 1, -1.0, 1.0)
    f.set_box(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert f.solve([5.0, 0.0], [[0.0, 1.0]], [-10.0]).u.tolist() == [1.0, 0.0]
    f.set_box(np.array([-1.0, -1.0]), np.array([2.0, 1.0]))
    assert f.solve([5.0, 0.0], [[0.0, 1.0]], [-10.0]).u.tolist() == [2.0, 0.0]
    for lo, hi in (([np.nan, -1.0], [2.0, 1.0]), ([-1.0, -1.0], [2.0, np.inf]),
                   ([3.0, -1.0], [2.0, 1.0])):
        with pytest.raises(ValueError):
            f.set_box(np.array(lo), np.array(hi))


@pytest.mark.parametrize("shortcut", [True, False])
def test_only_the_upper_triangle_of_h_is_read(shortcut):
    """The docstring's promise: H's lower triangle is never read (LAPACK's Cholesky reads the
    upper one), on feasible, hard and infeasible steps alike."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        A, b, u_ref, lo, hi, H, _ = _problem(int(rng.integers(1 << 30)), 4, 6, True, 1.5)
        garbled = H.copy()
        garbled[np.tril_indices(4, -1)] = rng.normal(size=6) * 10.0
        f, g = SafetyFilter(4, 6, lo, hi), SafetyFilter(4, 6, lo, hi)
        r1 = f.solve(u_ref, A, b, H=H, use_shortcut=shortcut)
        r2 = g.solve(u_ref, A, b, H=garbled, use_shortcut=shortcut)
        assert r1.status == r2.status
        np.testing.assert_allclose(r1.u, r2.u, atol=EXACT)


# -- property tests against quadprog ----------------------------------------------------------
def _problem(seed: int, m: int, k: int, general: bool, spread: float):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(k, m)) * rng.uniform(0.1, 3.0, size=(k, 1))
    A[rng.random(k) < 0.15] = 0.0  # rows with no authority, as lesson 5's opening gaps
    u_ref = rng.normal(scale=2.0, size=m)
    b = A @ u_ref + rng.normal(scale=spread, size=k)
    lo, hi = -rng.uniform(0.2, 3, size=m), rng.uniform(0.2, 3, size=m)
    if general:
        L = rng.normal(size=(m, m))
        H = L @ L.T + rng.uniform(1e-3, 1.0) * np.eye(m)
        W = None
    else:
        H, W = None, rng.uniform(0.3, 3.0, size=m)
    return A, b, u_ref, lo, hi, H, W


def _check(res, A, b, u_ref, lo, hi, H, W):
    """Status honest: certified answers exact, infeasible exactly where the oracle says so,
    the fallback answer the documented one."""
    m = A.shape[1]
    assert res.status in STATUSES and np.isfinite(res.u).all()
    assert (res.u >= lo - 1e-12).all() and (res.u <= hi + 1e-12).all()
    Hm = np.diag(np.ones(m) if W is None else W) if H is None else H
    Cb, db = box_rows(lo, hi)
    C, d = np.vstack([A, Cb]), np.concatenate([b, db])
    ref = solve_qp_oracle(Hm, u_ref, C, d)
    t = feasibility_margin(A, b, lo, hi)
    if abs(t) < 1e-6:
        return "borderline"  # feasible or not within round-off: either status is honest
    if t < 0:
        assert ref is None
        assert res.status == INFEASIBLE
        np.testing.assert_allclose(res.u, fallback_reference(Hm, u_ref, A, b, lo, hi),
                                   atol=1e-6)
        return "infeasible"
    assert ref is not None
    assert res.status != INFEASIBLE
    if res.status in (SHORTCUT, SOLVED):
        np.testing.assert_allclose(res.u, ref, atol=EXACT, rtol=0)
    else:
        assert res.status == UNCERTIFIED
    return res.status


dims = st.tuples(st.integers(1, 6), st.integers(1, 14))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), mk=dims, general=st.booleans(),
       spread=st.sampled_from([0.3, 1.5, 4.0]), shortcut=st.booleans())
def test_random_qps_match_oracle(seed, mk, general, spread, shortcut):
    m, k = mk
    A, b, u_ref, lo, hi, H, W = _problem(seed, m, k, general, spread)
    f = SafetyFilter(m, k, lo, hi, weights=W)
    res = f.solve(u_ref, A, b, H=H, use_shortcut=shortcut)
    _check(res, A, b, u_ref, lo, hi, H, W)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), mk=dims, general=st.booleans())
def test_slowly_varying_sequences_match_oracle(seed, mk, general):
    """A lesson's QPs drift step to step; the warm active set (stage 2) and clarabel's working
    set carry over. Every step must still be exact, whatever was remembered."""
    m, k = mk
    A, b, u_ref, lo, hi, H, W = _problem(seed, m, k, general, 1.5)
    rng = np.random.default_rng(seed + 1)
    f = SafetyFilter(m, k, lo, hi, weights=W)
    g = SafetyFilter(m, k, lo, hi, weights=W)
    seen = set()
    for _ in range(12):
        A = A + 0.05 * rng.normal(size=A.shape)
        b = b + 0.05 * rng.normal(size=b.shape)
        u_ref = u_ref + 0.1 * rng.normal(size=m)
        for filt, sc in ((f, True), (g, False)):
            seen.add(_check(filt.solve(u_ref, A, b, H=H, use_shortcut=sc), A, b, u_ref, lo, hi,
                            H, W))
    assert seen <= {SHORTCUT, SOLVED, "infeasible", "borderline", UNCERTIFIED}


def test_degenerate_vertex_is_exact():
    """Two identical rows active together, and a row parallel to a box side (dependent
    active constraints): the polish drops the dependent one and still certifies."""
    f = SafetyFilter(2, 3, -1.0, 1.0)
    A = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    b = np.array([1.5, 1.5, 1.0])
    for sc in (True, False):
        res = f.solve([0.0, 0.0], A, b, use_shortcut=sc)
        assert res.status in (SHORTCUT, SOLVED)
        np.testing.assert_allclose(res.u, [1.0, 0.5], atol=EXACT)
    g = SafetyFilter(1, 4, -2.0, 2.0)  # m = 1, rows coinciding with the box
    res = g.solve([0.0], [[1.0], [2.0], [1.0], [-1.0]], [2.0, 4.0, -5.0, -5.0],
                  use_shortcut=False)
    assert res.status == SOLVED and res.u[0] == pytest.approx(2.0, abs=EXACT)


def test_infeasible_found_without_a_qp_and_by_farkas():
    """One row no input in the box can meet (found before any QP), and two rows that
    contradict each other only jointly (clarabel's dual unbounded, certificate checked)."""
    f = SafetyFilter(2, 2, -1.0, 1.0)
    res = f.solve([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [3.0, 0.0])
    assert res.status == INFEASIBLE and res.u[0] == pytest.approx(1.0, abs=1e-9)
    res = f.solve([0.0, 0.0], [[1.0, 0.0], [-1.0, 0.0]], [0.5, -0.2], use_shortcut=False)
    assert res.status == INFEASIBLE
    assert res.u[0] == pytest.approx(0.35, abs=1e-6)  # equal unit-normal slacks
    assert res.slack.max() == pytest.approx(0.15, abs=1e-6)


@pytest.mark.parametrize("general", [False, True])
@pytest.mark.parametrize("shortcut", [True, False])
def test_a_step_infeasible_by_a_hair_is_called_infeasible(general, shortcut):
    """Found by the sequence test: rows that no input meets by 5e-6 (the least violation over
    the box), which neither the working set nor clarabel's primal could certify either way. The
    LP of the least violation proves it infeasible, and the answer is the documented fallback."""
    A, b, u_ref, lo, hi, H, W = _problem(790, 3, 5, general, 1.5)
    rng = np.random.default_rng(791)
    f = SafetyFilter(3, 5, lo, hi, weights=W)
    for _ in range(2):
        A = A + 0.05 * rng.normal(size=A.shape)
        b = b + 0.05 * rng.normal(size=b.shape)
        u_ref = u_ref + 0.1 * rng.normal(size=3)
        res = f.solve(u_ref, A, b, H=H, use_shortcut=shortcut)
    Hm = np.diag(W) if H is None else H
    Cb, db = box_rows(lo, hi)
    assert solve_qp_oracle(Hm, u_ref, np.vstack([A, Cb]), np.concatenate([b, db])) is None
    assert res.status == INFEASIBLE
    np.testing.assert_allclose(res.u, fallback_reference(Hm, u_ref, A, b, lo, hi), rtol=1e-7,
                               atol=1e-6)


def test_clarabel_wrapper_takes_cone_blocks():
    """The wrapper is not tied to nonnegative rows: a second-order cone block plugs in the
    same way (the sampled-data issue's energy row). min ½‖x - r‖² s.t. x1 >= -5, ‖x‖ <= 1."""
    n = 2
    A0 = np.array([[-1.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [0.0, -1.0]])
    qp = ClarabelQP(np.eye(n, dtype=bool), A0 != 0, [clarabel.NonnegativeConeT(1),
                                                     clarabel.SecondOrderConeT(3)],
                    P0=np.eye(n), A0=A0, b0=np.array([5.0, 1.0, 0.0, 0.0]), tol=1e-10)
    r = np.array([3.0, 4.0])
    sol = qp.solve(q=-r)
    assert sol.status == clarabel.SolverStatus.Solved
    # An interior point meets a curved boundary only to ~√tol: a cone row will need its own
    # polish (a Newton step on ‖x‖ = 1 with its multiplier) before it can be certified.
    np.testing.assert_allclose(sol.x, r / 5.0, atol=1e-4)
