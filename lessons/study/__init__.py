"""Guided study: for each lesson, what to notice and exercises the lesson answers itself.

    model.py    Notice, Exercise, Outcome and the judging helpers
    planar.py   lessons 1 and 2    arms.py   lessons 3 and 4    replay.py   lesson 5
    sampled.py  lesson 6           robust.py   lesson 8           iso.py   lesson 9

``check(lesson_id, exercise_id, prediction)`` is a plain function of plain values, so a face
can run it in a worker process; it raises ``PredictionError`` for a malformed prediction.
"""

from __future__ import annotations

from typing import Any

from .arms import ENERGY_CBF, PUMA_WRIST
from .iso import ISO_15066
from .model import Exercise, Guide, Notice, Outcome, PredictionError
from .obstacles import MANY_OBSTACLES
from .planar import DISK_2D, PHASE_PLANE
from .replay import HUMAN_REPLAY
from .robust import ROBUST_MARGINS
from .sampled import SAMPLED_DATA

GUIDES: dict[str, Guide] = {"phase-plane": PHASE_PLANE, "disk-2d": DISK_2D,
                            "puma-wrist": PUMA_WRIST, "energy-cbf": ENERGY_CBF,
                            "human-replay": HUMAN_REPLAY, "sampled-data": SAMPLED_DATA,
                            "many-obstacles": MANY_OBSTACLES, "robust-margins": ROBUST_MARGINS,
                            "iso-15066": ISO_15066}


def check(lesson_id: str, exercise_id: str, prediction: Any) -> Outcome:
    """Run one exercise's check; KeyError for an unknown lesson or exercise."""
    return GUIDES[lesson_id].exercise(exercise_id).check(prediction)


__all__ = ["GUIDES", "Exercise", "Guide", "Notice", "Outcome", "PredictionError", "check"]
