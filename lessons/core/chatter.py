"""How much a sampled command chatters: its total variation per second over a window.

Why: a filter that holds each command for one step can keep a state at a boundary only by
switching its input from step to step (lesson 1's cart at the wall, lesson 4's arm stalled at
the obstacle). Plots at a few hundred pixels show this as a solid band, so the lessons measure
it instead: the summed size of the input's jumps, per second, over the run's last ``window``
seconds (0 for a command that settled, thousands for one that flips every step).
"""

from __future__ import annotations

import numpy as np


def variation_per_s(t: np.ndarray, u: np.ndarray, window: float = 1.0) -> float:
    """Σ|Δu| per second over the last ``window`` seconds; ``u`` is (N,) or (N, m), where
    the jumps of every column add up. NaN for a run shorter than two steps."""
    t = np.asarray(t, float)
    if len(t) < 2:
        return float("nan")
    keep = t >= t[-1] - window
    u = np.asarray(u, float)[keep]
    span = float(t[keep][-1] - t[keep][0])
    if span <= 0.0:
        return float("nan")
    return float(np.abs(np.diff(u, axis=0)).sum() / span)
