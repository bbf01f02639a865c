"""What an accepted edit does to the run on screen: results follow every edit.

A run that has finished, or is paused, shows results computed with the old parameters; after
an edit they would stay stale until Play. So the run is *recomputed*: restarted and replayed
(in slices, ``playback.Seeker``) to where it was (a finished run: to its new end). A playing
run keeps going with the new value from now on (that is what live parameters are for),
except when the edit moved something drawn in the scene (an obstacle, a target: a parameter
an element's ``drag`` names): the path so far would cross the moved object, so it is
recomputed up to now too. A start parameter restarts the run; a playing run then plays
from the start, a finished or paused one is recomputed like any other edit.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from lessons.core.lesson import MAX_STEPS, Lesson
from lessons.core.params import ParamError, ParamSet
from lessons.core.scene import Element

from ..api.limits import SERVED_RUN_STEPS


def check_budget(cls: type[Lesson], values: Mapping[str, Any],
                 budget: int = SERVED_RUN_STEPS) -> None:
    """Refuse (``ParamError`` on ``duration``) values whose run would take more steps than a
    served run may: a link with ``duration=100&dt=0.0001`` or an hour-long recording used to
    cost a tab hundreds of MB and minutes of CPU. Values invalid otherwise are left for the
    lesson to refuse, with its own message."""
    try:
        steps = cls.planned_steps(ParamSet(cls.PARAMS, dict(values)).values)
    except (ParamError, KeyError, ValueError, TypeError):
        return
    if steps > budget:
        raise ParamError("duration", f"{steps} steps of dt = {values['dt']:g} s exceed the "
                         f"{budget} a run in the browser may take; shorten duration or "
                         f"enlarge dt (cbf-lab run allows up to {MAX_STEPS})")


@dataclass(frozen=True)
class Before:
    """The run as it was just before the edit."""

    finished: bool  # over, or being recomputed to its end
    playing: bool
    target: float  # where it was, or where a pending seek was taking it


def recompute_to(before: Before, restarted: bool, moves_scene: bool,
                 duration: float) -> float | None:
    """The time to recompute the run to after an edit, or None: nothing to recompute (a
    playing run goes on; a restarted one plays from the start)."""
    if before.finished:
        return duration
    if not before.playing:
        return min(before.target, duration)
    if moves_scene and not restarted:
        return before.target
    return None


def scene_params(elements: Iterable[Element]) -> frozenset[str]:
    """The parameters that dragging some element writes (they place things in the scene)."""
    names: set[str] = set()
    for el in elements:
        if isinstance(el.drag, str):
            names.add(el.drag)
        elif el.drag:
            names.update(el.drag)
    return frozenset(names)
