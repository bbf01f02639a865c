"""Robust margins on a barrier row, and the bounded disturbances they are meant for.

The rows of ``barriers.py`` assume the model is right: ḣ = L_f h + L_g h·u. With an input
disturbance, x' = f(x) + g(x)(u + d), the true rate is ḣ = L_f h + L_g h·(u + d), and the term
L_g h·d is what the nominal row never sees. Two ways to cover it, both a change of the row's
right-hand side only (the row a = L_g h stays, so the filter and the equation panel read it as
every other row: lf_h + lg_h·u >= -alpha_h):

* ``worst-case``: L_f h + L_g h·u >= -α(h) + ‖L_g h‖·d_max. By Cauchy-Schwarz L_g h·d >=
  -‖L_g h‖·d_max whenever ‖d‖ <= d_max, so the true ḣ >= -α(h): the nominal guarantee back,
  for every disturbance within the bound (a robust CBF; Jankovic 2018 calls it that).
* ``issf``: L_f h + L_g h·u >= -α(h) + ‖L_g h‖²/ε, the input-to-state-safe condition of
  Kolathaya and Ames (2019). It needs no bound: a·a/ε - a·D >= -εD²/4 for every a >= 0, so the
  true ḣ >= -α(h) - ε‖d‖²_∞/4, and with α = γh the state stays in the larger set
  h >= -ε‖d‖²_∞/(4γ) (``issf_floor``). Smaller ε: a smaller excursion, a larger margin.

Both are continuous-time statements (the article's eq. 2 with a margin). The disturbances are
held over each simulation step like the input, so a linear plant is still integrated exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .barriers import Row

NONE, WORST_CASE, ISSF = "none", "worst-case", "issf"
MARGINS = (NONE, WORST_CASE, ISSF)
MARGIN_LATEX = {NONE: "", WORST_CASE: r"\|L_g h\|\, d_{max}", ISSF: r"\|L_g h\|^2/\varepsilon"}
CONSTANT, SINUSOID, RANDOM = "constant", "sinusoid", "random"
KINDS = (CONSTANT, SINUSOID, RANDOM)


@dataclass(frozen=True)
class RobustMargin:
    """The extra the row must hold beyond the nominal condition: ``of(lg_h)`` >= 0."""

    kind: str = NONE
    d_max: float = 0.0
    epsilon: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in MARGINS:
            raise ValueError(f"margin must be one of {', '.join(MARGINS)}, not {self.kind!r}")
        if self.kind == ISSF and not self.epsilon > 0.0:
            raise ValueError("the ISSf margin needs ε > 0")

    def of(self, lg_h: np.ndarray | Sequence[float]) -> float:
        """‖L_g h‖·d_max, ‖L_g h‖²/ε, or 0 (``lg_h`` an array or a row's plain floats)."""
        if self.kind == NONE:
            return 0.0
        a = lg_h.reshape(-1).tolist() if isinstance(lg_h, np.ndarray) else lg_h
        n = math.sqrt(sum([x * x for x in a]))
        return n * self.d_max if self.kind == WORST_CASE else n * n / self.epsilon

    def apply(self, row: Row) -> Row:
        """The same row with the margin on its right-hand side: lf_h + lg_h·u >= -α(h) + m."""
        m = self.of(row.lg)
        return row if m == 0.0 else row.with_alpha(row.alpha_h - m)


def issf_floor(epsilon: float, d_bound: float, gamma: float) -> float:
    """The lowest h the ISSf condition lets a disturbance of size d_bound reach, α = γh."""
    return -epsilon * d_bound * d_bound / (4.0 * gamma)


@dataclass(frozen=True)
class Disturbance:
    """A bounded input disturbance d(t), ‖d‖ <= amplitude at every step, along ``direction``
    (a unit vector in input space; the random kind draws its own direction in 2-D).

    constant: amplitude·direction. sinusoid: amplitude·sin(2πft)·direction. random: a new
    uniform draw every 1/f seconds (held in between), from a seeded generator, so a run
    repeats exactly."""

    kind: str
    amplitude: float
    direction: tuple[float, ...]
    frequency: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"disturbance kind must be one of {', '.join(KINDS)}")

    def samples(self, t: np.ndarray) -> np.ndarray:
        """d at the times t (one row per time): computed once per run, so the 1 kHz step only
        reads a row."""
        e = np.asarray(self.direction, float)
        if self.kind == CONSTANT:
            return np.outer(np.full(len(t), self.amplitude), e)
        if self.kind == SINUSOID:
            return np.outer(self.amplitude * np.sin(2 * math.pi * self.frequency * t), e)
        slot = np.floor(t * self.frequency + 1e-9).astype(int)
        rng = np.random.default_rng(self.seed)
        n = int(slot.max()) + 1 if len(t) else 0
        if len(e) == 1:
            draws = rng.uniform(-1.0, 1.0, (n, 1))
        else:  # uniform in the disk of radius 1
            r, a = np.sqrt(rng.uniform(0.0, 1.0, n)), rng.uniform(0.0, 2 * math.pi, n)
            draws = np.column_stack([r * np.cos(a), r * np.sin(a)])
        return self.amplitude * draws[slot]


__all__ = ["CONSTANT", "ISSF", "KINDS", "MARGINS", "MARGIN_LATEX", "NONE", "RANDOM", "SINUSOID",
           "WORST_CASE", "Disturbance", "RobustMargin", "issf_floor"]
