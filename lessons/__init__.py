"""CBF Lab lessons: the science, with no UI code. ``REGISTRY`` maps a lesson id to its class."""

from __future__ import annotations

from .core.lesson import Lesson
from .disk_2d import Disk2D
from .energy_cbf import EnergyCBF
from .human_replay import HumanReplay
from .iso_15066 import Iso15066
from .many_obstacles import ManyObstacles
from .phase_plane import PhasePlane
from .puma_wrist import PumaWrist
from .robust_margins import RobustMargins
from .sampled_data import SampledData

REGISTRY: dict[str, type[Lesson]] = {
    cls.id: cls for cls in (PhasePlane, Disk2D, PumaWrist, EnergyCBF, HumanReplay, SampledData,
                            ManyObstacles, RobustMargins, Iso15066)
}


def get_lesson(lesson_id: str) -> type[Lesson]:
    """The lesson class for an id; KeyError names the known ones."""
    try:
        return REGISTRY[lesson_id]
    except KeyError:
        raise KeyError(f"unknown lesson {lesson_id!r}; known: {', '.join(REGISTRY)}") from None
