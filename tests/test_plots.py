"""Every barrier plot reads a millimetre's dip next to a metre of room (symmetric-log), the
comparison chart ("h for several γ") inherits it, and a QP-time chart is not flattened by a
loaded machine's spikes (issue 23: lesson 6's h and gap plots and lesson 4's Fig. 8 chart were
linear)."""

from __future__ import annotations

import numpy as np
import pytest

from app.ui.widgets.comparison_plot import signal_plot
from app.ui.widgets.live_plots import y_scale
from lessons import REGISTRY

BARRIER = ("h", "gap", "d_min")


def _is_barrier(series: str) -> bool:
    return series.startswith(BARRIER) and not series.startswith("h_D")


@pytest.mark.parametrize("lesson_id", list(REGISTRY))
def test_barrier_plots_are_symmetric_log(lesson_id):
    cls = REGISTRY[lesson_id]
    for plot in cls.plots:
        if any(_is_barrier(s) for s in plot.series):
            assert plot.symlog > 0, (lesson_id, plot.title)
            assert y_scale(plot)["distr"] == 4


@pytest.mark.parametrize("lesson_id", [k for k, c in REGISTRY.items() if c.compare_signal])
def test_comparison_chart_keeps_the_signals_axis(lesson_id):
    cls = REGISTRY[lesson_id]
    lesson = cls.__new__(cls)  # signal_plot reads class attributes only
    assert signal_plot(lesson).symlog > 0, lesson_id


def test_qp_time_is_on_a_log_axis():
    for cls in REGISTRY.values():
        for plot in cls.plots:
            if "filter_us" in plot.series:
                assert plot.log_y, cls.id


def test_no_comparison_trail_takes_the_obstacles_red():
    from lessons.core.scene import RED, comparison_trails

    runs = [(float(i), np.zeros((2, 3))) for i in range(8)]
    assert all(line.color != RED for line in comparison_trails(runs))


def test_the_legend_lists_only_the_trails_that_are_drawn():
    from app.ui.scene.elements import legend_entries
    from lessons.core.scene import BLUE, Polyline, Scene

    scene = Scene([Polyline("path", BLUE, label="path", trail=True),
                   Polyline("bounds", BLUE, label="bounds")])
    assert [n for n, _ in legend_entries(scene)] == ["path", "bounds"]
    assert [n for n, _ in legend_entries(scene, show_trails=False)] == ["bounds"]
