"""What the lesson texts say, against the defects a walkthrough found (issue 23): sentences
that contradicted the lesson's own numbers, equations shown as raw LaTeX, a colour named
wrong. The numbers themselves are checked by the claims (tests/test_claims.py); these tests
pin the wording around them."""

from __future__ import annotations

import re

import pytest

from app.ui.widgets.mathml import markdown_with_math
from lessons import REGISTRY
from lessons.core.scene import BLACK
from lessons.disk_2d import Disk2D
from lessons.study import GUIDES


@pytest.mark.parametrize("lesson_id", list(REGISTRY))
def test_no_equation_shows_raw_latex(lesson_id):
    page = markdown_with_math(REGISTRY[lesson_id].text)
    raw = re.findall(r">\s*\\[A-Za-z]+", page)
    assert not raw, raw  # e.g. lesson 4's \big\lVert came out as text "\lVert"
    guide = GUIDES.get(lesson_id)
    notices = " ".join(n.text for n in guide.notices) if guide else ""
    assert not re.findall(r">\s*\\[A-Za-z]+", markdown_with_math(notices))


def test_lesson1_states_alpha_and_explains_its_chattering():
    text = REGISTRY["phase-plane"].text
    assert r"\alpha(h) = \gamma h" in text
    assert "Chattering" in text and "never comes to rest" in text
    assert "most\nsteps are marked infeasible" not in text and "creeps" not in text


def test_lesson2_projection_is_onto_box_and_half_plane_and_the_box_is_black():
    text = Disk2D.text
    assert "With one barrier row the answer is a projection" not in text
    assert "box ∩ half-plane" in text and "black square is the input box" in text
    assert "grey box" not in text
    lesson = Disk2D()
    box = next(e for e in lesson.scene().elements if e.name == "inset_box")
    assert box.color == BLACK
    notice = GUIDES["disk-2d"].notices[0].text
    assert "clipped to the input box" not in notice and "box ∩ half-plane" in notice


def test_lesson4_names_its_stall_and_no_hairline_verdict():
    text = REGISTRY["energy-cbf"].text
    assert "stalls" in text and "chattering" in text
    assert "inside the lesson's tolerance" not in text  # 0.012 of 0.02 mm: not a verdict
    assert "about half a millimetre" not in text  # it is 0.65 mm


def test_lesson5_reasons_follow_the_labels():
    text = REGISTRY["human-replay"].text
    assert "the many at other $\\gamma$, are conflicts" not in text
    assert "without authority" in text and "conflicts with the joint" in text
    assert "1.4 cm typically" not in text  # a number no claim checks


def test_lesson6_credits_and_outcomes():
    text = REGISTRY["sampled-data"].text
    assert "at\n$T = 50$ ms it lets the cart run past the wall" not in text
    assert "more\nconservative" not in text and "more conservative" not in text
    assert "Agrawal and Sreenath, 2017" in text and "Singletary, Chen and Ames, 2020" in text
    assert "between samples it says\nnothing" in text  # [10] is a condition on samples
    assert "recursive feasibility" in text and "induction" in text


def test_lesson5_says_the_drawn_box_is_not_guarded():
    text = REGISTRY["human-replay"].text
    assert "Only the tracked corner is an obstacle to the filter" in text
    lesson = REGISTRY["human-replay"](duration=0.1)
    labels = [getattr(e, "label", "") or "" for e in lesson.scene().elements]
    assert any("drawn only" in label for label in labels)


def test_lesson4_says_which_mode_the_comparison_chart_shows():
    text = REGISTRY["energy-cbf"].text
    assert "set the mode to *kinematic* to see Figure 8" in text
    assert REGISTRY["energy-cbf"].compare_signal == "h"
