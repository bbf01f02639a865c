"""The replay timeline: a time slider that follows the run and asks to seek when moved.

The seek itself is the playback's job (``playback.Seeker``: sliced, on the loop thread). The
slider follows the live time ten times a second, except while the user is moving it or a
seek is under way, so the two never fight.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import viser

from ..numeric import nice_step

USER_QUIET_S = 0.6  # after a user edit the slider is left alone this long


def slider_step(duration: float, dt: float) -> float:
    return max(float(dt), nice_step(duration, 600))


class Timeline:
    """The time slider of one lesson; reports user moves to ``on_seek(t)``."""

    def __init__(self, gui: viser.GuiApi, duration: float, dt: float,
                 on_seek: Callable[[float], None]) -> None:
        self.on_seek = on_seek
        self._quiet = False
        self._user_at = -1e9
        self.slider = gui.add_slider(
            "t [s]", 0.0, float(duration), slider_step(duration, dt), 0.0,
            hint="Drag to replay any instant of the run (recomputed: runs are deterministic)")
        self.slider.on_update(self._moved)

    def _moved(self, event: viser.GuiEvent) -> None:
        if self._quiet:
            return
        self._user_at = time.monotonic()
        self.on_seek(float(event.target.value))

    @property
    def user_active(self) -> bool:
        return time.monotonic() - self._user_at < USER_QUIET_S

    def follow(self, t: float) -> None:
        """Show the live time (not while the user drags the slider)."""
        if self.user_active:
            return
        step = float(self.slider.step)
        value = min(max(round(t / step) * step, 0.0), float(self.slider.max))
        if abs(float(self.slider.value) - value) >= 0.5 * step:
            self._set_quietly(value)

    def set_duration(self, duration: float, dt: float) -> None:
        self._quiet = True
        try:
            self.slider.max = float(duration)
            self.slider.step = slider_step(duration, dt)
        finally:
            self._quiet = False

    def _set_quietly(self, value: float) -> None:
        self._quiet = True
        try:
            self.slider.value = value
        finally:
            self._quiet = False

    def remove(self) -> None:
        self.slider.remove()
