"""An infeasible step's reason is named in words in every lesson that records one (lesson 5
showed "infeasible reason (code) 2"; lessons 1 and 6 showed nothing), and the run's verdict
reads as the lesson's words, not as ``within_tolerance 1``."""

from __future__ import annotations

import pytest

from app.ui.widgets.readouts import equation_html, metrics_html
from lessons import get_lesson
from lessons.core.diagnosis import REASONS
from lessons.core.safety_filter import BAD


@pytest.mark.parametrize("lesson_id,values", [
    ("phase-plane", {"u_des": 5.0}),
    ("sampled-data", {}),
])
def test_infeasible_steps_are_explained_in_words(lesson_id, values):
    lesson = get_lesson(lesson_id)(**values)
    seen = 0
    while lesson.step():
        if lesson.history.status[-1] in BAD:
            reason = lesson.live_reason()
            assert reason in REASONS.values() and reason
            page = equation_html(lesson.live.rows, lesson.live.result, None,
                                 reason=reason)
            assert f"why infeasible: {reason}" in page
            seen += 1
        else:
            assert lesson.live_reason() == ""
    assert seen > 0


def test_lesson5_shows_no_reason_code():
    lesson = get_lesson("human-replay")(duration=0.2)
    lesson.run()
    assert not any("code" in k for k in lesson.live.extra)


def test_the_verdict_metric_reads_as_the_lessons_verdict():
    lesson = get_lesson("sampled-data")()
    lesson.run()
    page = metrics_html(lesson.metrics())
    assert "within_tolerance" not in page and "violated" in page  # -1.36 mm at the defaults


@pytest.mark.parametrize("condition", ["continuous", "discrete"])
def test_live_qp_header_names_the_condition_its_rows_enforce(condition):
    from app.ui.widgets.panels import _discrete

    lesson = get_lesson("phase-plane")(condition=condition, duration=0.01)
    lesson.run()
    page = equation_html(lesson.live.rows, lesson.live.result, None,
                         discrete=_discrete(lesson))
    if condition == "discrete":
        assert "held step" in page and "ref. [10]" in page and "L<sub>f</sub>h" not in page
    else:
        assert "L<sub>f</sub>h = ∂h/∂x·f(x)" in page and "held step" not in page


def test_the_summary_words_its_metrics():
    lesson = get_lesson("phase-plane")()
    lesson.run()
    page = metrics_html(lesson.metrics())
    assert "input jumps per second" in page and "u_variation_per_s" not in page
    assert "closest to p_m [m]" in page
