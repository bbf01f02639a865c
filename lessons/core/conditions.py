"""How a barrier becomes a constraint: the class-K function α and the condition it is used in.

``continuous`` is the article's condition (eq. 2): ḣ(x, u) >= -α(h(x)), a statement about one
instant. A digital filter evaluates it at a sample and then holds u for a whole period T, so it
promises h >= 0 only in the limit T -> 0.

``discrete`` is the discrete-time CBF condition of the article's ref. [10]: over one period,
h(x_{k+1}) >= h(x_k) - δ(h(x_k)) with δ = T·α(h), where x_{k+1} is predicted with the same
discretization the plant follows. For α = γh it reads h(x_{k+1}) >= (1 - γT) h(x_k). The
decrement is clipped to |δ| <= |h| (for the linear α: the rate γT is capped at 1), the
requirement of [10] that keeps h_{k+1} on the same side of zero as h_k: without it a large γT
would ask the next sample for a negative h.

Either way a barrier's QP row keeps one meaning for the live equation panel: lf_h + lg_h·u >=
-alpha_h, with ḣ (continuous) or the difference quotient (h_{k+1} - h_k)/T (discrete) on the
left.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

ALPHAS = ("linear", "cubic", "atan")
ALPHA_LATEX = {"linear": r"\gamma h", "cubic": r"\gamma h^3", "atan": r"\gamma \arctan h"}
CONTINUOUS = "continuous"
DISCRETE = "discrete"
CONDITIONS = (CONTINUOUS, DISCRETE)


def class_k(kind: str, gamma: float) -> Callable[[float], float]:
    """Extended class-K function α; the article names γh, γh³ and γ·atan(h)."""
    if kind == "linear":
        return lambda h: gamma * h
    if kind == "cubic":
        return lambda h: gamma * h * h * h
    if kind == "atan":
        return lambda h: gamma * math.atan(h)
    raise ValueError(f"alpha must be one of {', '.join(ALPHAS)}, not {kind!r}")


def class_k_many(kind: str, gamma: float) -> Callable[[np.ndarray], np.ndarray]:
    """The same α, elementwise over an array of barrier values."""
    if kind == "atan":
        return lambda h: gamma * np.arctan(h)
    return class_k(kind, gamma)


@dataclass(frozen=True)
class Condition:
    """The condition a barrier is turned into, with its α and, for ``discrete``, the period T
    over which the prediction runs (the control period)."""

    kind: str
    alpha: Callable[[float], float]
    period: float = 0.0
    alpha_many: Callable[[np.ndarray], np.ndarray] | None = None
    gamma: float | None = None  # set when α = γh: the discrete rate is then min(γT, 1)
    # kind == "discrete", kept as a field: every row of every step reads it
    discrete: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in CONDITIONS:
            raise ValueError(f"condition must be one of {', '.join(CONDITIONS)}, "
                             f"not {self.kind!r}")
        if self.kind == DISCRETE and not self.period > 0.0:
            raise ValueError("the discrete condition needs a positive period")
        object.__setattr__(self, "discrete", self.kind == DISCRETE)

    @classmethod
    def make(cls, kind: str, alpha: str, gamma: float, period: float) -> Condition:
        return cls(kind, class_k(alpha, gamma), period, class_k_many(alpha, gamma),
                   gamma if alpha == "linear" else None)

    def allowance(self, h: float) -> float:
        """The right-hand side's α term in the row's units: α(h) (continuous), or the clipped
        decrement δ/T (discrete), so that the row reads lf_h + lg_h·u >= -allowance."""
        a = self.alpha(h)
        if not self.discrete:
            return a
        delta = self.period * a
        if abs(delta) > abs(h):  # rate capped: never ask h_{k+1} to cross zero
            delta = h
        return delta / self.period

    def floor(self, h: float) -> float:
        """Discrete only: the least h(x_{k+1}) allowed, h - δ (= (1 - min(γT, 1)) h)."""
        return h - self.period * self.allowance(h)

    def allowance_many(self, h: np.ndarray) -> np.ndarray:
        """``allowance`` for an array of barrier values (many rows at once)."""
        if self.gamma is not None:  # α = γh: γh, or the capped rate min(γT, 1)/T times h
            return (min(self.gamma * self.period, 1.0) / self.period if self.discrete
                    else self.gamma) * h
        alpha = self.alpha_many or np.vectorize(self.alpha, otypes=[float])
        a = alpha(h)
        if not self.discrete:
            return a
        delta = self.period * a
        return np.where(np.abs(delta) > np.abs(h), h, delta) / self.period

    def floor_many(self, h: np.ndarray) -> np.ndarray:
        return h - self.period * self.allowance_many(h)
