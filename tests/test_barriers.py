"""Barrier objects, conditions and the exact zero-order hold, against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lessons.core.barriers import (
    AxisLower,
    AxisUpper,
    Distance,
    LowerPositionBraking,
    Row,
    RowBlock,
    SquaredDistance,
    UpperPositionBraking,
    braking_bound,
    stack,
)
from lessons.core.conditions import Condition, class_k
from lessons.core.diagnosis import CONFLICT, NO_AUTHORITY, NONE, infeasible_reason
from lessons.core.safety_filter import SafetyFilter
from lessons.core.systems import DoubleIntegrator, LinearSystem, SingleIntegrator

RNG = np.random.default_rng(7)


def test_zero_order_hold_matches_integration_of_the_ode():
    """Φ, Γ from the matrix exponential equal the ODE solved with u held (an oscillator, so
    every entry matters), and the double integrator's closed form."""
    sys = LinearSystem([[0.0, 1.0], [-4.0, -0.3]], [[0.0], [2.0]])
    x0, u, dt = np.array([0.3, -1.0]), np.array([0.7]), 0.05
    ode = solve_ivp(lambda t, x: sys.A @ x + sys.B @ u, (0, dt), x0, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sys.step(x0, u, dt), ode.y[:, -1], atol=1e-10)
    di = DoubleIntegrator()
    phi, gamma = di.zoh(dt)
    np.testing.assert_allclose(phi, [[1, dt], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(gamma[:, 0], [dt * dt / 2, dt], atol=1e-15)
    for _ in range(20):
        x, a = RNG.normal(size=2), RNG.normal(size=1)
        np.testing.assert_allclose(di.step(x, a, dt), phi @ x + gamma @ a, atol=1e-14)
    si = SingleIntegrator(3)
    x, v = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(si.step(x, v, dt), si.zoh(dt)[0] @ x + si.zoh(dt)[1] @ v)


def test_discrete_allowance_is_clipped_so_h_never_crosses_zero():
    cond = Condition.make("discrete", "linear", 10.0, 0.05)
    assert cond.floor(2.0) == pytest.approx(1.0)  # (1 - γT) h with γT = 0.5
    big = Condition.make("discrete", "linear", 1000.0, 0.05)
    assert big.floor(2.0) == 0.0 and big.floor(-2.0) == 0.0  # rate capped at 1
    cont = Condition.make("continuous", "linear", 10.0, 0.05)
    assert cont.allowance(2.0) == 20.0  # plain α(h)
    with pytest.raises(ValueError, match="condition"):
        Condition("sideways", class_k("linear", 1.0))


def test_continuous_rows_are_eq_2():
    """Row = (∂h/∂x f, ∂h/∂x g, α(h)) for every barrier of eq. (5) and (6)."""
    di = DoubleIntegrator()
    cond = Condition.make("continuous", "linear", 3.0, 1e-3)
    x = np.array([0.4, 0.6])
    h1 = UpperPositionBraking(1.0, -5.0)
    row = h1.row(di, x, cond)
    assert row.h == pytest.approx(1.0 - 0.4 - 0.36 / 10)
    assert row.lf_h == pytest.approx(-0.6) and row.lg_h[0] == pytest.approx(0.6 / -5.0)
    assert row.alpha_h == pytest.approx(3.0 * row.h)
    disk = SquaredDistance(np.array([1.0, 1.0]), 0.3)
    p = np.array([0.2, 0.5])
    r = disk.row(SingleIntegrator(2), p, cond)
    np.testing.assert_allclose(r.lg_h, 2 * (p - disk.center))
    assert r.lf_h == 0.0 and r.b == pytest.approx(-3.0 * disk.value(p))


def test_discrete_rows_of_affine_barriers_are_exact():
    di = DoubleIntegrator()
    T = 0.02
    cond = Condition.make("discrete", "linear", 7.0, T)
    for barrier in (AxisUpper(1, 1.0, "h3"), AxisLower(1, -1.0, "h4")):
        for _ in range(10):
            x, u = RNG.uniform(-0.9, 0.9, 2), RNG.uniform(-5, 5, 1)
            row = barrier.row(di, x, cond)
            after = barrier.value(di.step(x, u, T))
            assert row.hdot(u) == pytest.approx((after - row.h) / T, abs=1e-9)


def _brute_bound(room, v, brake, T, floor, n=4001):
    """The largest u (bisection) with h >= floor at n instants of the period."""
    s = np.linspace(0.0, T, n)

    def ok(u):
        p = v * s + 0.5 * u * s * s
        vel = v + u * s
        h = room - p - np.maximum(vel, 0.0) ** 2 / (2 * brake)
        return bool((h >= floor - 1e-12).all())

    lo, hi = -1e4, 1e4
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("seed", range(40))
def test_braking_bound_keeps_every_instant_of_the_period(seed):
    """braking_bound against a brute-force check of h along the held period, including carts
    that stop inside it."""
    rng = np.random.default_rng(seed)
    brake, T = rng.uniform(0.5, 10), rng.choice([0.001, 0.02, 0.1, 0.3])
    v = rng.uniform(-2, 3)
    room = max(v, 0) ** 2 / (2 * brake) + rng.uniform(0, 0.5)  # h >= 0
    h = room - max(v, 0) ** 2 / (2 * brake)
    floor = (1 - min(rng.uniform(0, 30) * T, 1)) * h
    u, slope = braking_bound(room, v, brake, T, floor)
    assert u == pytest.approx(_brute_bound(room, v, brake, T, floor), abs=2e-3 * (1 + abs(u)))
    assert slope < 0
    assert u >= -brake - 1e-9  # full braking always qualifies


def test_discrete_braking_rows_give_the_exact_next_h():
    """For h1 and h2 the admissible input interval's edge lands h(x_{k+1}) on the floor."""
    di = DoubleIntegrator()
    T = 0.001
    cond = Condition.make("discrete", "linear", 25.0, T)
    for _ in range(50):
        x = np.array([RNG.uniform(-0.5, 0.5), RNG.uniform(-1, 1)])
        for barrier, sign in ((UpperPositionBraking(1.0, -5.0), 1), (LowerPositionBraking(
                -1.0, 5.0), -1)):
            row = barrier.row(di, x, cond)
            edge = np.array([row.b / row.lg_h[0]])
            after = barrier.value(di.step(x, edge, T))
            v, u = sign * x[1], sign * edge[0]  # the cart as its own wall sees it
            stops_inside = v > 0 > u and v / -u < T
            assert after >= cond.floor(row.h) - 1e-12
            if not stops_inside:  # then the end of the step is the lowest instant: on the floor
                assert after == pytest.approx(cond.floor(row.h), abs=1e-12)
            assert np.sign(row.lg_h[0]) == -sign  # h1 bounds u from above, h2 from below


def test_convex_barrier_tangent_row_is_sufficient():
    """The disk's discrete row is its tangent: wherever the row holds, the next h is at
    least the floor (h convex)."""
    si = SingleIntegrator(2)
    cond = Condition.make("discrete", "linear", 5.0, 0.05)
    for barrier in (SquaredDistance(np.zeros(2), 0.5), Distance(np.zeros(2), 0.5)):
        for _ in range(200):
            x = RNG.uniform(-2, 2, 2)
            if barrier.value(x) < 0:
                continue
            u = RNG.uniform(-3, 3, 2)
            row = barrier.row(si, x, cond)
            if row.hdot(u) + row.alpha_h >= 0:
                assert barrier.value(si.step(x, u, 0.05)) >= cond.floor(row.h) - 1e-12


def test_rows_and_blocks_stack_in_order_and_relax_only_marked_rows():
    r = Row("a", 0.1, 0.2, np.array([1.0, 0.0]), 0.5)
    block = RowBlock(("b", "c"), np.zeros(2), np.array([-1.0, 0.0]), np.zeros((2, 2)),
                     np.array([0.0, 0.3]), relax=np.array([True, False]))
    A, b = stack([r, block])
    np.testing.assert_allclose(A, [[1, 0], [0, 0], [0, 0]])
    np.testing.assert_allclose(b, [-0.7, 0.0, -0.3])  # the relaxed row asks 0 >= min(1, 0)
    assert [x.name for x in block.rows()] == ["b", "c"]


def test_infeasible_reason_tells_authority_from_conflict():
    f = SafetyFilter(1, 2, -1.0, 1.0)
    res = f.solve([0.0], np.array([[0.0], [1.0]]), np.array([0.5, 0.0]))  # 0·u >= 0.5
    assert infeasible_reason(np.array([[0.0], [1.0]]), res) == NO_AUTHORITY
    res = f.solve([0.0], np.array([[1.0], [-1.0]]), np.array([0.6, 0.6]))  # u >= .6, u <= -.6
    assert infeasible_reason(np.array([[1.0], [-1.0]]), res) == CONFLICT
    res = f.solve([0.0], np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert infeasible_reason(np.array([[1.0], [-1.0]]), res) == NONE
    assert math.isfinite(res.u[0])


@pytest.mark.parametrize("alpha", ["linear", "cubic", "atan"])
def test_many_rows_at_once_get_the_same_allowance(alpha):
    h = np.array([-2.0, -0.1, 0.0, 0.3, 5.0])
    for kind in ("continuous", "discrete"):
        cond = Condition.make(kind, alpha, 30.0, 0.05)
        np.testing.assert_allclose(cond.allowance_many(h), [cond.allowance(x) for x in h],
                                   atol=1e-12)
        if kind == "discrete":
            np.testing.assert_allclose(cond.floor_many(h), [cond.floor(x) for x in h], atol=1e-12)


def test_braking_distance_barrier_is_eq_17_on_both_branches():
    from lessons.core.distance_barrier import BrakingDistance

    barrier = BrakingDistance(("a", "b", "c"), np.array([0.1, 0.1, 0.1]), a_max=2.0)
    P = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    vel = np.array([[0.5, 0.0, 0.0], [0.0, -0.8, 0.0], [0.0, 0.0, 0.0]])  # away, toward, still
    t = barrier.values(P, vel, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(t.d, [0.9, 0.9, 1.9])
    np.testing.assert_allclose(t.ddot, [0.5, -0.8, 0.0])
    np.testing.assert_allclose(t.h, [0.9, 0.9 - 0.64 / 4.0, 1.9])
