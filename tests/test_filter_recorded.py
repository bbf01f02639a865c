"""The filter on the QPs the lessons really pose (recorded by ``bench/record_qps.py`` into
``tests/data/lesson_qps.npz``: the runs of ``bench.qp_record.RUNS``, every lesson's default run
and a few that stress the filter; of each, its hard cases — the steps the original shortcut
could not settle, infeasible ones included — and a sample of its easy steps, in order).

Each run is replayed in order through one filter per lesson filter (so warm state carries over
as in the lesson), with and without the shortcuts, and every answer is checked against quadprog
(its active set solved exactly) and, where the problem is small, against exhaustive active-set
enumeration: certified answers within 1e-8, ``infeasible`` exactly where the oracle finds no
solution, the fallback's answer the documented one, and no ``uncertified`` step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.qp_record import load
from lessons.core.safety_filter import INFEASIBLE, SHORTCUT, SOLVED, SafetyFilter
from tests.qp_reference import (
    box_rows,
    fallback_reference,
    feasibility_margin,
    solve_qp_enumerate,
    solve_qp_oracle,
)

DATA = Path(__file__).parent / "data" / "lesson_qps.npz"
SETS = load(DATA)
EXACT = 1e-8


def test_fixture_covers_the_hard_cases():
    assert DATA.stat().st_size < 1_000_000
    labels = {qs.label.split()[0] for qs in SETS}
    assert labels == {"phase-plane", "disk-2d", "puma-wrist", "energy-cbf", "human-replay"}
    hard = sum(int(np.sum(qs.meta["hard"])) for qs in SETS)
    weighted = [qs for qs in SETS if qs.H is not None]
    assert hard > 600 and weighted and int(np.sum(weighted[0].meta["hard"])) > 100


@pytest.mark.parametrize("use_shortcut", [True, False], ids=["filter", "clarabel-path"])
@pytest.mark.parametrize("qs", SETS, ids=[qs.label for qs in SETS])
def test_recorded_qps_exact_and_honest(qs, use_shortcut):
    filters = qs.filters()
    small = qs.k + 2 * qs.m <= 6
    n_inf = n_exact = 0
    for i in range(len(qs)):
        u_ref, A, b, H, lo, hi = qs.qp(i)
        f = filters[int(qs.stream[i])]
        f.set_box(lo, hi)
        res = f.solve(u_ref, A, b, H=H, use_shortcut=use_shortcut)
        assert np.isfinite(res.u).all()
        assert (res.u >= lo - 1e-12).all() and (res.u <= hi + 1e-12).all()
        Hm = np.diag(qs.W) if H is None else H
        Cb, db = box_rows(lo, hi)
        C, d = np.vstack([A, Cb]), np.concatenate([b, db])
        ref = solve_qp_oracle(Hm, u_ref, C, d)
        if ref is None or res.status == INFEASIBLE:
            t = feasibility_margin(A, b, lo, hi)
            if ref is None and res.status == INFEASIBLE:
                np.testing.assert_allclose(res.u, fallback_reference(Hm, u_ref, A, b, lo, hi),
                                           atol=1e-6)
                n_inf += 1
                continue
            # they disagree: only allowed where feasibility is decided by round-off
            assert abs(t) < 1e-6, (i, res.status, t)
            continue
        assert res.status in (SHORTCUT, SOLVED), (i, res.status)
        np.testing.assert_allclose(res.u, ref, atol=EXACT, rtol=0, err_msg=f"QP {i}")
        if small:
            enum = solve_qp_enumerate(Hm, u_ref, C, d)
            np.testing.assert_allclose(res.u, enum, atol=EXACT, rtol=0)
        n_exact += 1
    assert n_exact + n_inf >= len(qs) - 3


@pytest.mark.parametrize("i", [57, 106, 108, 109, 114])
def test_fallback_active_set_iteration_does_not_cycle(i):
    """Infeasible lesson 5 steps (γ = 12) on which the fallback's all-at-once active-set
    exchanges cycled, so that clarabel had to settle them (35–54 iterations): with the
    least-index safeguard the exchanges certify the documented answer themselves."""
    qs = next(q for q in SETS if q.label == "human-replay gamma=12")
    u_ref, A, b, H, lo, hi = qs.qp(i)
    res = SafetyFilter(qs.m, qs.k, lo, hi, weights=qs.W).solve(u_ref, A, b, H=H)
    assert res.status == INFEASIBLE and res.iterations == 0
    np.testing.assert_allclose(res.u, fallback_reference(H, u_ref, A, b, lo, hi), atol=1e-6)


@pytest.mark.parametrize("qs", [q for q in SETS if q.label.startswith("human-replay")],
                         ids=lambda q: q.label)
def test_infeasible_runs_proved_without_clarabel(qs):
    """Inside a run of infeasible steps, a step whose rows can each hold but not all at once
    is proved infeasible by the fallback's own slacks (a Farkas certificate), not by clarabel."""
    filters = qs.filters()
    last: dict[int, str] = {}
    n_run = 0
    for i in range(len(qs)):
        u_ref, A, b, H, lo, hi = qs.qp(i)
        sid = int(qs.stream[i])
        f = filters[sid]
        f.set_box(lo, hi)
        res = f.solve(u_ref, A, b, H=H)
        if res.status == INFEASIBLE and last.get(sid) == INFEASIBLE:
            n_run += 1
            assert res.iterations == 0, i
        last[sid] = res.status
    assert n_run >= 15


@pytest.mark.parametrize(("label", "most"), [("human-replay", 15), ("human-replay gamma=12", 5),
                                             ("human-replay condition=continuous", 4)])
def test_degenerate_warm_sets_settled_without_clarabel(label, most):
    """Lesson 5's 14 control points give nearly parallel rows, so the corrected warm set is
    often dependent (a degenerate vertex, its Gram matrix singular). The all-at-once
    correction then takes the least-norm multipliers and certifies u itself, instead of
    handing the step to clarabel; and a constraint that has lost its gradient since it was
    active (the continuous CBF's rows near ḋ = 0) leaves the set. Of these recordings'
    feasible steps, clarabel settled 33, 7 and 20 before, 13, 4 and 2 now."""
    qs = next(q for q in SETS if q.label == label)
    filters = qs.filters()
    by_clarabel = 0
    for i in range(len(qs)):
        u_ref, A, b, H, lo, hi = qs.qp(i)
        f = filters[int(qs.stream[i])]
        f.set_box(lo, hi)
        res = f.solve(u_ref, A, b, H=H)
        by_clarabel += res.status == SOLVED and res.iterations > 0
    assert by_clarabel <= most
