"""Guided study: every exercise's answer is computed by its lesson, and the answers the lesson
texts and the article promise come out (a prediction is judged against those numbers)."""

from __future__ import annotations

import math

import pytest

from lessons import REGISTRY
from lessons.study import GUIDES, PredictionError, check

# What the article and the lesson texts claim; a check that disagrees is a wrong text or a
# broken lesson.
EXPECTED = {
    ("phase-plane", "closer"): "γ = 25",
    ("phase-plane", "p_d"): "away from p_m",
    ("phase-plane", "margin"): "0.03–0.3 mm",
    ("disk-2d", "form"): "squared (eq. 6)",
    ("disk-2d", "gamma"): "it shrinks",
    ("puma-wrist", "gap"): "less than 0.03 mm",
    ("puma-wrist", "joints"): "joints 1–3",
    ("energy-cbf", "energy"): "it stays clear",
    ("energy-cbf", "condition"): "only the discrete one",
    ("sampled-data", "defaults"): "it goes through the wall",
    ("sampled-data", "delay"): "only the discrete one",
    ("human-replay", "predictor"): "it collides",
    ("human-replay", "clearance"): "γ = 1",
    ("iso-15066", "more"): "the CBF",
    ("iso-15066", "still"): "it is broken",
    ("iso-15066", "chest"): "it keeps clear",
}
CHEAP = [k for k in EXPECTED if k[0] not in ("human-replay",)]


def test_every_lesson_has_a_guide_with_notices_and_exercises():
    assert set(GUIDES) <= set(REGISTRY)
    for lesson_id, guide in GUIDES.items():
        params = {p.name for p in REGISTRY[lesson_id].PARAMS}
        assert 2 <= len(guide.notices) <= 4 and 2 <= len(guide.exercises) <= 3
        for n in guide.notices:
            assert n.cite and n.text and n.control
            named = [c.strip() for c in n.control.split(",")]
            assert all(c in params or " " in c or c[0].isupper() for c in named), n.control
        for e in guide.exercises:
            assert e.kind in ("choice", "number") and e.cite and e.prompt.endswith("?")
            assert (e.kind == "choice") == bool(e.choices)


@pytest.mark.parametrize("key", CHEAP)
def test_choice_answers_are_what_the_texts_claim(key):
    lesson_id, exercise_id = key
    right = check(lesson_id, exercise_id, EXPECTED[key])
    assert right.correct and right.answer == EXPECTED[key] and right.detail
    other = next(c for c in GUIDES[lesson_id].exercise(exercise_id).choices
                 if c != EXPECTED[key])
    wrong = check(lesson_id, exercise_id, other)
    assert not wrong.correct and wrong.answer == EXPECTED[key]


@pytest.mark.slow
@pytest.mark.parametrize("key", [k for k in EXPECTED if k not in CHEAP])
def test_replay_answers_are_what_the_texts_claim(key):
    lesson_id, exercise_id = key
    assert check(lesson_id, exercise_id, EXPECTED[key]).correct


def _every_exercise(cheap: bool) -> list[tuple[str, str]]:
    return [(lid, e.id) for lid, g in GUIDES.items() for e in g.exercises
            if (lid != "human-replay") == cheap]


def _any_prediction(exercise) -> object:
    return exercise.choices[0] if exercise.kind == "choice" else exercise.high


def _assert_decided_with_margin(lesson_id: str, exercise_id: str) -> None:
    exercise = GUIDES[lesson_id].exercise(exercise_id)
    outcome = exercise.check(_any_prediction(exercise))
    assert outcome.margins, f"{lesson_id}/{exercise_id} reports no deciding quantity"
    weak = [m.describe() for m in outcome.margins if not m.clear]
    assert not weak, f"{lesson_id}/{exercise_id} is decided by a hair: {weak}"


@pytest.mark.parametrize("key", _every_exercise(cheap=True))
def test_every_exercise_is_decided_with_margin(key):
    """A verdict 3 tolerances past its edge (a hold: dipping at most a third of it), a
    comparison or band 20 % from its boundary: a library's round-off cannot flip the grade."""
    _assert_decided_with_margin(*key)


@pytest.mark.slow
@pytest.mark.parametrize("key", _every_exercise(cheap=False))
def test_every_replay_exercise_is_decided_with_margin(key):
    _assert_decided_with_margin(*key)


def test_a_verdict_by_a_hair_is_refused():
    """The margin itself can fail: lesson 4's old exercise (γ = 200 at dt = 1 ms) sat 0.008 mm
    from its edge, and a close comparison sits within 20 %."""
    from lessons.core.verdict import compared
    from lessons.energy_cbf import EnergyCBF

    tol = EnergyCBF.tolerance
    assert not tol.margin(-0.012, "continuous, γ = 200").clear  # dips 0.6 of the tolerance
    assert not tol.margin(-0.03, "continuous").clear  # beyond the edge by half a tolerance
    assert tol.margin(-0.1623, "continuous, dt = 5 ms").clear
    assert tol.margin(0.008, "discrete").clear and tol.margin(-0.005, "dips a quarter").clear
    assert not compared(1.0, 0.9, "close").clear and compared(1.0, 0.7, "apart").clear


def test_the_continuous_condition_breaks_from_50_ms():
    """Lesson 6's claim: below 50 ms the continuous condition holds at the defaults, from 50 ms
    on the cart goes through the wall."""
    ok = check("sampled-data", "period", 50)
    assert ok.correct and "between 20 and 50 ms" in ok.answer
    assert not check("sampled-data", "period", 10).correct


def test_the_kinematic_filter_breaks_where_the_article_says():
    """Fig. 8: γ = 2 holds, γ = 5 collides on the dynamic arm (3 is not decisive)."""
    ok = check("energy-cbf", "breaks", 5)
    assert ok.correct and "and 5 1/s" in ok.answer
    assert not check("energy-cbf", "breaks", 2).correct
    assert not check("energy-cbf", "breaks", 20).correct


@pytest.mark.parametrize("bad", ["", "maybe", None, math.nan, math.inf, True, [1], 1e9])
def test_predictions_from_a_browser_are_validated(bad):
    exercises = [GUIDES["disk-2d"].exercise("form"), GUIDES["energy-cbf"].exercise("breaks")]
    for e in exercises:
        with pytest.raises(PredictionError):
            e.parse(bad)
