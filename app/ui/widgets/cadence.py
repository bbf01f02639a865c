"""How often the widgets show the live run.

Three kinds of refresh, each on its own clock (``time.monotonic`` seconds):

- the clock and the timeline: five times a second (a few hundred bytes; each push costs the
  server more in viser's property checks than in bytes);
- the charts: on a *byte budget*. viser resends a chart's every series whole on each push
  (as float64; there is no append), so a push of B bytes makes the next one due after
  ``B / PLOT_BYTES_PER_S`` seconds, at least ``PLOT_PERIOD`` and at most ``PLOT_MAX_PERIOD``.
  Short runs and the start of long ones refresh twice a second (each push rebuilds every
  series from the history: four a second were a tenth of a playing tab's server CPU); a
  tab's charts cost about ``PLOT_BYTES_PER_S`` at most, however many series a lesson plots
  (a push bigger than ``PLOT_MAX_PERIOD``'s worth, many series near the end of a long run,
  still waits no longer);
- HTML read-outs (QP table, metrics, legend): three times a second; viser drops an unchanged
  text, so a paused tab sends nothing.
"""

from __future__ import annotations

CLOCK_PERIOD = 0.2
PLOT_PERIOD = 0.5
PLOT_MAX_PERIOD = 2.5
PLOT_BYTES_PER_S = 50_000
TEXT_PERIOD = 0.33
TEXT_AFTER_REDRAW = 0.05  # a redrawn scene gets its legend and read-outs this soon


class Cadence:
    """Due times of the widget refreshes."""

    def __init__(self) -> None:
        self._next_clock = self._next_plot = self._next_text = 0.0

    def redrawn(self, now: float) -> None:
        self._next_text = min(self._next_text, now + TEXT_AFTER_REDRAW)

    def clock_due(self, now: float, force: bool = False) -> bool:
        if force or now >= self._next_clock:
            self._next_clock = now + CLOCK_PERIOD
            return True
        return False

    def plots_now(self) -> None:
        """The user acted (pause, seek, an edit): the charts follow on the next frame, not
        when the budget would next allow."""
        self._next_plot = 0.0

    def plots_due(self, now: float, force: bool = False) -> bool:
        return force or now >= self._next_plot

    def plots_sent(self, now: float, sent: int) -> None:
        """``sent`` bytes of chart data just left (0: nothing had changed, ask again soon)."""
        wait = min(max(PLOT_PERIOD, sent / PLOT_BYTES_PER_S), PLOT_MAX_PERIOD)
        self._next_plot = now + (wait if sent else CLOCK_PERIOD)

    def text_due(self, now: float, force: bool = False) -> bool:
        if force or now >= self._next_text:
            self._next_text = now + TEXT_PERIOD
            return True
        return False
