"""Lesson 1's `barrier = hocbf`: the position-only barrier as a high-order CBF. Its bounded row
is infeasible exactly where its closed form says; eq. (5)'s braking barrier never is inside its
safe set; the HOCBF runs under both conditions."""

from __future__ import annotations

import numpy as np
import pytest

from lessons.core.barriers import UpperPositionBraking
from lessons.core.conditions import Condition
from lessons.core.hocbf import (
    UpperPositionHOCBF,
    first_infeasible_distance,
    infeasible_upper,
)
from lessons.core.safety_filter import BAD, SafetyFilter
from lessons.core.systems import DoubleIntegrator
from lessons.phase_plane import PhasePlane

SYSTEM = DoubleIntegrator()
U_MIN, U_MAX, P_MAX = -5.0, 5.0, 1.0


@pytest.mark.parametrize(("a1", "a2"), [(2.0, 5.0), (5.0, 5.0), (10.0, 1.0)])
def test_hocbf_row_is_infeasible_exactly_where_its_formula_says(a1, a2):
    barrier = UpperPositionHOCBF(P_MAX, a1)
    cond = Condition.make("continuous", "linear", a2, 0.001)
    qp = SafetyFilter(1, 1, U_MIN, U_MAX)
    seen = 0
    for p in np.linspace(-1.0, 0.99, 23):
        for v in np.linspace(-1.0, 8.0, 37):
            x = np.array([p, v])
            lhs = (a1 + a2) * v - a1 * a2 * (P_MAX - p)
            if abs(lhs + U_MIN) < 1e-3:  # on the edge itself: either answer is round-off
                continue
            bad = qp.enforce(np.array([0.0]), [barrier.row(SYSTEM, x, cond)]).status in BAD
            assert bad == bool(infeasible_upper(p, v, P_MAX, U_MIN, a1, a2)), (p, v)
            inside = barrier.value(x) >= 0.0
            if bad and inside:  # only beyond |u_m|/α₁² from the wall
                assert P_MAX - p > first_infeasible_distance(U_MIN, a1)
                seen += 1
    assert seen > 0  # the region inside ψ₁ >= 0 is not empty on this grid


def test_braking_barrier_row_is_feasible_wherever_h_holds():
    barrier = UpperPositionBraking(P_MAX, U_MIN)
    qp = SafetyFilter(1, 1, U_MIN, U_MAX)
    for kind in ("continuous", "discrete"):
        cond = Condition.make(kind, "linear", 5.0, 0.001)
        for p in np.linspace(-1.0, 0.999, 21):
            for v in np.linspace(-2.0, 4.0, 31):
                x = np.array([p, v])
                if barrier.value(x) < 1e-9:
                    continue
                res = qp.enforce(np.array([U_MAX]), [barrier.row(SYSTEM, x, cond)])
                assert res.status not in BAD, (kind, p, v)


@pytest.mark.parametrize("condition", ["continuous", "discrete"])
def test_hocbf_keeps_the_cart_inside_under_both_conditions(condition):
    L = PhasePlane(barrier="hocbf", condition=condition, u_des=5.0, duration=3.0)
    L.run()
    m = L.metrics()
    assert m["infeasible_steps"] == 0 and m["h_min"] >= -L.tolerance.value
    assert 0.0 <= m["margin_to_p_max"] < 0.01  # it reaches the wall and stays off it


def test_hocbf_lets_in_a_state_it_cannot_save_and_the_braking_barrier_says_so():
    """From p = 0, v = -3.5 (wall p_m = -1, |u_M| = 5): ψ₁ = 1.5 >= 0, yet stopping takes
    3.5²/10 = 1.225 m > 1 m; eq. (5)'s h2 is already negative there."""
    kw = dict(barrier="hocbf", alpha1=5.0, alpha2=5.0, v_min=-4.0, v_max=4.0, p0=0.0,
              v0=-3.5, u_des=0.0, duration=1.5)
    L = PhasePlane(**kw)
    L.run()
    m = L.metrics()
    assert L.barriers[1].value(np.array([0.0, -3.5])) == pytest.approx(1.5)
    assert m["infeasible_steps"] > 0 and m["p_min_reached"] < -1.0 - 0.1
    braking = PhasePlane(**{**kw, "barrier": "braking"})
    assert braking.barriers[1].value(np.array([0.0, -3.5])) < 0.0


def test_the_drawn_infeasible_region_is_the_formula_inside_the_hocbf_set():
    """The phase plane draws, for barrier = hocbf, where the bounded row admits no input; every
    vertex-weighted interior point of those polygons satisfies the closed form, and the lost
    start of the claim lies in the lower one. With the default bounds there is none: |v| <= 1
    keeps the cart below the speeds that need more than u_m."""
    kw = dict(barrier="hocbf", alpha1=5.0, alpha2=5.0, v_min=-4.0, v_max=4.0, duration=0.01)
    polys = [e.polygon for e in PhasePlane(**kw).scene().elements
             if e.name.startswith("hocbf_infeasible") and len(e.polygon)]
    assert len(polys) == 2
    rng = np.random.default_rng(0)
    for poly in polys:
        for w in rng.dirichlet(np.ones(len(poly)), 50):
            p, v = w @ poly
            assert infeasible_upper(p, v, P_MAX, U_MIN, 5.0, 5.0) or infeasible_upper(
                -p, -v, P_MAX, -U_MAX, 5.0, 5.0)  # the lower wall is the mirror image
    lower = polys[1]
    start = np.array([0.0, -3.5])
    inside = [(b - a)[0] * (start - a)[1] - (b - a)[1] * (start - a)[0] >= 0
              for a, b in zip(lower, np.roll(lower, -1, axis=0), strict=True)]
    assert all(inside) or not any(inside)
    default = PhasePlane(barrier="hocbf", duration=0.01).scene().by_name()
    assert not len(default["hocbf_infeasible_0"].polygon)


def test_the_legend_names_the_infeasible_region_only_where_one_is_drawn():
    """At the default bounds (and with the braking barrier) no state is lost, so the legend
    must not list a red "HOCBF row infeasible" entry for a region that is not there."""
    from app.ui.scene.elements import legend_entries

    def labels(**kw):
        return [name for name, _ in legend_entries(PhasePlane(duration=0.01, **kw).scene())
                if "HOCBF" in name]
    assert labels() == [] and labels(barrier="hocbf") == []
    wide = dict(barrier="hocbf", alpha1=5.0, alpha2=5.0, v_min=-4.0, v_max=4.0)
    assert labels(**wide) == ["HOCBF row infeasible (continuous)"]


def test_the_legend_names_the_red_infeasible_marks_only_when_there_are_some():
    """The text says the red marks show the infeasible steps: the legend names them, and only
    in a run that has some (pushing into the wall at the input limit, continuous condition)."""
    from app.ui.scene.elements import legend_entries

    def names(**kw):
        lesson = PhasePlane(**kw)
        lesson.run()
        return [name for name, _ in legend_entries(lesson.scene())]
    assert "infeasible step" not in names(duration=1.0)
    assert "infeasible step" in names(u_des=5.0, duration=3.0)
