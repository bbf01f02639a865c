"""Round numbers and sample picking shared by the scene and the widgets.

1-2-5 steps (slider steps, grid cells, tick spacing) and power-of-two downsampling (trails
and charts both show long runs through at most a few thousand samples). Pure numpy, so it is
tested without a scene; the place where leaner, decimated plot and trail updates start.
"""

from __future__ import annotations

import math

import numpy as np


def stable_stride(n: int, limit: int) -> int:
    """A power-of-two stride that keeps ``n`` samples under ``limit``. Powers of two keep the
    chosen samples fixed while a trail grows, so a live line does not shimmer."""
    stride = 1
    while n > stride * limit:
        stride *= 2
    return stride


def downsample_indices(n: int, limit: int) -> np.ndarray:
    """Indices of at most ~``limit`` samples of ``n``, always including the last one."""
    if n <= limit:
        return np.arange(n)
    idx = np.arange(0, n, stable_stride(n, limit))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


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
