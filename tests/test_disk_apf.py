"""Lesson 2's potential field (filter = apf) against closed forms: the push is −∇U (finite
differences), zero beyond ρ₀; on the diagonal the point comes to rest where the push cancels
the attraction, the root of K·d_tgt(ρ) = η(1/ρ − 1/ρ₀)/ρ²."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lessons.core.potential import RepulsiveDisk
from lessons.disk_2d import Disk2D


def test_the_push_is_minus_the_gradient_of_the_potential():
    field = RepulsiveDisk(np.array([1.0, 1.0]), 0.3, eta=0.02, rho0=0.5)
    eps = 1e-7
    for x in ([1.5, 1.2], [0.7, 0.6], [1.0, 1.45], [1.31, 1.0]):
        x = np.array(x)
        grad = np.array([(field.potential(x + e) - field.potential(x - e)) / (2 * eps)
                         for e in (np.array([eps, 0.0]), np.array([0.0, eps]))])
        assert field.force(x) == pytest.approx(-grad, rel=1e-5, abs=1e-9)
    far = np.array([1.0, 1.0 + 0.3 + 0.5 + 1e-6])
    assert not field.force(far).any() and field.potential(far) == 0.0


def _balance(K: float, to_target: float, R: float, eta: float, rho0: float) -> float:
    """ρ where K (to_target + R + ρ) = η (1/ρ − 1/ρ₀)/ρ², by bisection."""
    lo, hi = 1e-9, rho0
    f = lambda r: eta * (1 / r - 1 / rho0) / r**2 - K * (to_target + R + r)  # noqa: E731
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_the_potential_fields_local_minimum_is_where_the_forces_balance():
    L = Disk2D(filter="apf", obstacle=(1.25, 1.25), target=(2.5, 2.5))
    L.run()
    p = L.p
    rho = math.dist(L.x, p["obstacle"]) - p["radius"]
    expected = _balance(p["k"], math.dist(p["target"], p["obstacle"]), p["radius"], p["eta"],
                        p["rho0"])
    assert rho == pytest.approx(expected, abs=1e-6)
    assert np.abs(L.u).max() < 1e-9 and L.metrics()["final_error"] > 2.0


def test_the_filter_switches_live_and_the_field_solves_no_constraint():
    L = Disk2D(duration=2.0)
    for _ in range(500):
        L.step()
    assert L.set(filter="apf") is False  # live: the run goes on
    L.run()
    assert set(L.history.status[500:]) == {"shortcut"}  # only the box clips
    scene = L.scene().by_name()
    ring = scene["apf_influence"].points
    c = np.array([*L.p["obstacle"], 0.0])
    assert np.linalg.norm(ring - c, axis=1) == pytest.approx(L.p["radius"] + L.p["rho0"])
    assert "apf_influence" not in Disk2D(duration=0.1).scene().by_name()


def test_path_measures_of_the_unobstructed_run_are_its_own():
    """An obstacle far off the path: neither filter acts, the path is the nominal one."""
    lengths = []
    for f in ("cbf", "apf"):
        L = Disk2D(filter=f, obstacle=(-3.0, 4.0), duration=4.0)
        L.run()
        m = L.metrics()
        assert m["deviation_max"] < 1e-12 and "acts_from" not in m
        lengths.append(m["path_length"])
    # the box clips u_des to the diagonal first: longer than the straight line, the same
    assert lengths[0] == pytest.approx(lengths[1], rel=1e-12)
    assert lengths[0] > math.dist((0, 0), (2, 2.5))


def test_the_study_says_the_cbf_acts_farther_out():
    from lessons.study import check

    wrong = check("disk-2d", "field", "the potential field")
    assert not wrong.correct and wrong.answer == "the CBF" and wrong.clear
