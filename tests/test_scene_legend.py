"""A comparison run at the live run's own value follows the live trail and ends hidden under
it; its legend entry must say so instead of naming a colour nobody sees (issue 23)."""

from __future__ import annotations

import pytest

from lessons import REGISTRY

CASES = [("disk-2d", "γ"), ("phase-plane", "γ"), ("sampled-data", "T"), ("human-replay", "γ")]


@pytest.mark.parametrize("lesson_id,symbol", CASES)
def test_the_comparison_at_the_live_value_is_labelled_as_this_runs(lesson_id, symbol):
    cls = REGISTRY[lesson_id]
    lesson = cls(duration=0.2)
    live = lesson.live_compare()
    others = [v for v in cls.compare_values if v != live][:1]
    runs = lesson.comparison([live, *others])
    labels = [e.label for e in lesson.scene(runs).elements if e.name.startswith("compare_")]
    assert labels[0] == f"{symbol} = {live:g} (this run's, under its trail)"
    assert labels[1:] == [f"{symbol} = {v:g}" for v in others]


def test_the_live_qp_panel_says_what_the_robust_margin_adds():
    """Lesson 8's rows carry a margin the plain form ḣ + α(h) ≥ 0 does not show: the panel
    says which, and says nothing for the nominal row."""
    from app.ui.widgets.readouts import equation_html

    for margin, words in (("worst-case", "‖L_g h‖·d_max"), ("issf", "‖L_g h‖²/ε"),
                          ("none", None)):
        lesson = REGISTRY["robust-margins"](margin=margin, duration=0.05)
        lesson.run()
        page = equation_html(lesson.live.rows, lesson.live.result, None,
                             note=lesson.live_note())
        assert (words in page) if words else ("cbf-note" not in page), margin
