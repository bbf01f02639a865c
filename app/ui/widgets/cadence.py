"""How often the widgets show the live run: HTML and uPlot updates are not free for the
browser, so plots go out ten times a second and text five times, whatever the frame rate.

Leaner plot updates (decimated further, or only the samples added since the last push) would
change what ``LessonPanels.show_run`` sends; this only decides when.
"""

from __future__ import annotations

PLOT_PERIOD = 0.1
TEXT_PERIOD = 0.2
TEXT_AFTER_REDRAW = 0.05  # a redrawn scene gets its legend and read-outs this soon


class Cadence:
    """Due times of the two kinds of widget refresh (``time.monotonic`` seconds)."""

    def __init__(self) -> None:
        self._next_plot = self._next_text = 0.0

    def redrawn(self, now: float) -> None:
        self._next_text = min(self._next_text, now + TEXT_AFTER_REDRAW)

    def plots_due(self, now: float, force: bool = False) -> bool:
        if force or now >= self._next_plot:
            self._next_plot = now + PLOT_PERIOD
            return True
        return False

    def text_due(self, now: float, force: bool = False) -> bool:
        if force or now >= self._next_text:
            self._next_text = now + TEXT_PERIOD
            return True
        return False
