"""Round numbers shared by the scene and the widgets: 1-2-5 steps (slider steps, grid
cells, tick spacing) and tick labels. Pure numpy, so it is tested without a scene. (Long runs
reach the charts through ``decimate.py`` and the 3-D view through ``scene/trails.py``.)
"""

from __future__ import annotations

import math

import numpy as np


def nice_step(span: float, target_count: int = 8) -> float:
    """A 1-2-5 step giving about ``target_count`` intervals over ``span``."""
    if not math.isfinite(span) or span <= 0:
        return 1.0
    raw = span / target_count
    base = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if m * base >= raw:
            return m * base
    return 10 * base


def ticks(lo: float, hi: float, target_count: int = 8) -> np.ndarray:
    """Round tick positions in [lo, hi]."""
    step = nice_step(hi - lo, target_count)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return np.round(np.arange(first, last + 1) * step, 10)


def fmt_tick(x: float) -> str:
    return f"{x:g}" if abs(x) > 1e-12 else "0"
