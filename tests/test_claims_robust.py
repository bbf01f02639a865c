"""A claim must not hang on the last digits of one run. A sampled filter that chatters on a
boundary (lesson 1's cart at the wall, lesson 4's arm at the obstacle, lesson 5's continuous
form near ḋ = 0) is sensitive: moving γ by one part in 10¹⁵, less than another machine's
round-off can do, moved lesson 4's gap at γ = 50 from +0.003 to -0.005 mm, lesson 5's count of
infeasible steps from 40 to 34 and its clearance from 19.8 to 24.8 mm. A sentence that printed
those digits was true on one machine only. Here every claim is checked again on runs nudged
by round-off: it must hold with margin and read, word for word, as the recorded sentence the
lesson text shows."""

from __future__ import annotations

import numpy as np
import pytest

from app.claims_cli import pooled, run_claims
from lessons import get_lesson
from lessons.claims import recorded
from lessons.core.claims import Run, Runs, check
from lessons.core.params import ParamError

NUDGE = 1e-15


def _nudge_gamma(r: Run) -> Run:
    """The same run with γ one part in 10¹⁵ lower (higher at the bottom of its range)."""
    cls = get_lesson(r.lesson)
    values = r.params()
    gamma = values.get("gamma", cls().p.get("gamma") if "gamma" in cls().p else None)
    if gamma is None:
        return r
    for g in (gamma * (1 - NUDGE), gamma * (1 + NUDGE)):
        try:
            cls(**{**values, "gamma": g})
        except ParamError:
            continue
        return Run(r.lesson, tuple(sorted({**values, "gamma": g}.items())))
    return r


def _nudged_start(runs: list[Run]) -> list[dict[str, float]]:
    """Lesson 4's runs from a start posture moved by 1e-15 rad on the second joint."""
    out = []
    for r in runs:
        cls = get_lesson(r.lesson)
        q0 = np.array(cls(**r.params()).p["q0"], float)
        q0[1] += NUDGE
        lesson = cls(**{**r.params(), "q0": tuple(q0)})
        lesson.run()
        out.append(lesson.metrics())
    return out


def _read_the_same(results) -> None:
    for r in results:
        assert r.holds and r.clear, f"{r.claim.id}: {r.sentence}"
        assert r.sentence == r.claim.sentence(recorded.NUMBERS[r.claim.id]), (
            f"{r.claim.id} reads differently after a round-off nudge:\n  {r.sentence}")


def test_every_claim_reads_the_same_with_gamma_nudged_by_round_off():
    _read_the_same(run_claims(runs=Runs(lambda runs: pooled([_nudge_gamma(r)
                                                             for r in runs]))))


def test_energy_claims_read_the_same_from_a_start_nudged_by_round_off():
    _read_the_same(check(get_lesson("energy-cbf").claims, Runs(_nudged_start)))


def test_the_nudges_reach_the_runs():
    """The tests above could pass by nudging nothing: a chattering run's numbers must move."""
    from lessons.claims.arms import EE

    plain = get_lesson("energy-cbf")(**EE[20.0].params())
    plain.run()
    assert (_nudged_start([EE[20.0]])[0]["cmd_variation_per_s"]
            != plain.metrics()["cmd_variation_per_s"])
    nudged = _nudge_gamma(EE[20.0])
    assert nudged != EE[20.0] and nudged.params()["gamma"] != 20.0


@pytest.mark.parametrize("lesson_id", ["phase-plane"])
def test_a_nudge_at_the_end_of_gamma_stays_in_range(lesson_id):
    cls = get_lesson(lesson_id)
    top = next(p for p in cls.PARAMS if p.name == "gamma").max
    r = _nudge_gamma(Run(lesson_id, (("gamma", top),)))
    assert r.params()["gamma"] < top
