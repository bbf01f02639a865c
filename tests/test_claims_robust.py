"""A claim must not hang on the last digits of one run. Lesson 4's continuous energy filter
chatters at the obstacle, and a chattering run is sensitive: moving the start posture by
1e-15 rad (less than another machine's round-off can do) moved the gap it reached at γ = 50
from +0.003 to -0.005 mm and its command's chatter from 2684 to 2742 rad/s per second, so a
sentence that printed those digits was true on one machine only. Here each claim of the
lessons whose runs can chatter is checked again on runs started 1e-15 rad away: it must hold
with margin and read, word for word, as the recorded sentence the lesson text shows."""

from __future__ import annotations

import numpy as np
import pytest

from lessons import get_lesson
from lessons.claims import recorded
from lessons.core.claims import Run, Runs, check

NUDGE = 1e-15  # rad, on the second joint


def _nudged(runs: list[Run], nudge: float) -> list[dict[str, float]]:
    out = []
    for r in runs:
        cls = get_lesson(r.lesson)
        q0 = np.array(cls(**r.params()).p["q0"], float)
        q0[1] += nudge
        lesson = cls(**{**r.params(), "q0": tuple(q0)})
        lesson.run()
        out.append(lesson.metrics())
    return out


@pytest.mark.parametrize("nudge", [NUDGE, -NUDGE])
def test_energy_claims_read_the_same_from_a_start_nudged_by_round_off(nudge):
    cls = get_lesson("energy-cbf")
    results = check(cls.claims, Runs(compute=lambda runs: _nudged(runs, nudge)))
    for r in results:
        assert r.holds and r.clear, r.claim.id
        assert r.sentence == r.claim.sentence(recorded.NUMBERS[r.claim.id]), r.claim.id


def test_the_nudge_reaches_the_run():
    """The test above could pass by nudging nothing: the nudged start must move a chattering
    run's numbers (while its sentence stays the same)."""
    from lessons.claims.arms import EE

    plain, nudged = get_lesson("energy-cbf")(**EE[20.0].params()), None
    plain.run()
    nudged = _nudged([EE[20.0]], NUDGE)[0]
    assert nudged["cmd_variation_per_s"] != plain.metrics()["cmd_variation_per_s"]
