"""High-order CBFs for a barrier of relative degree two on the cart (Xiao & Belta 2019).

The position-only barrier h = p_M - p of lesson 1 does not contain the input in ḣ = -v, so
its row has no authority. The high-order construction chains two class-K terms:

    ψ₀ = h,   ψ₁ = ψ̇₀ + α₁ψ₀ = α₁(p_M - p) - v,   ψ₂ = ψ̇₁ + α₂ψ₁ = -u - α₁v + α₂ψ₁ >= 0.

For the double integrator ψ₁ is affine in the state, so the HOCBF is exactly the affine barrier
ψ₁ imposed with the gain α₂ (continuous: ψ̇₁ >= -α₂ψ₁; discrete: ψ₁(x_{k+1}) >= (1 - α₂T)ψ₁,
exact through the zero-order hold), and the barrier objects below are just that. Keeping
ψ₁ >= 0 and ψ₀ >= 0 keeps the cart off the wall.

With linear class-K terms this is the exponential CBF of Nguyen and Sreenath (2016) too:
ψ₂ = ḧ + (α₁ + α₂)ḣ + α₁α₂h >= 0 is their ḧ >= -k₁h - k₂ḣ with k₁ = α₁α₂, k₂ = α₁ + α₂.

Unlike eq. (5)'s braking barrier, ψ₁ knows nothing of the input bound: the row asks for
u <= -α₁v + α₂ψ₁, which is below u_m (no admissible input) wherever

    (α₁ + α₂) v - α₁α₂ (p_M - p) > |u_m|                       (``infeasible_upper``)

and inside the set ψ₁ >= 0 such states exist once the wall is farther than |u_m|/α₁²: there
the line v = α₁(p_M - p) allows speeds from which full braking no longer stops in time (the
braking parabola v² = 2|u_m|(p_M - p) lies below it beyond 2|u_m|/α₁²).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .barriers import Barrier
from .inset import clip_half_plane


@dataclass(frozen=True)
class UpperPositionHOCBF(Barrier):
    """ψ₁ = α₁(p_M - p) - v for h = p_M - p (use it with the gain α₂)."""

    p_max: float
    alpha1: float
    name: str = "h1"
    curvature: str = "affine"

    def value(self, x: np.ndarray) -> float:
        return self.alpha1 * (self.p_max - x[0]) - x[1]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return np.array([-self.alpha1, -1.0])

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        return self.alpha1 * (self.p_max - x[0]) - x[1], [-self.alpha1, -1.0]


@dataclass(frozen=True)
class LowerPositionHOCBF(Barrier):
    """ψ₁ = α₁(p - p_m) + v for h = p - p_m (the mirror image)."""

    p_min: float
    alpha1: float
    name: str = "h2"
    curvature: str = "affine"

    def value(self, x: np.ndarray) -> float:
        return self.alpha1 * (x[0] - self.p_min) + x[1]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return np.array([self.alpha1, 1.0])

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        return self.alpha1 * (x[0] - self.p_min) + x[1], [self.alpha1, 1.0]


def infeasible_upper(p: np.ndarray, v: np.ndarray, p_max: float, u_min: float,
                     alpha1: float, alpha2: float) -> np.ndarray:
    """True where the continuous HOCBF row of the upper wall admits no u >= u_min < 0."""
    return (alpha1 + alpha2) * v - alpha1 * alpha2 * (p_max - p) > -u_min


def first_infeasible_distance(u_min: float, alpha1: float) -> float:
    """The distance to the wall beyond which the set ψ₁ >= 0 holds states the bounded row
    cannot keep: |u_m|/α₁²."""
    return -u_min / alpha1**2


def safe_polygon(p_min: float, p_max: float, v_min: float, v_max: float,
                 alpha1: float) -> np.ndarray:
    """The set where both walls' ψ₁ >= 0, inside the velocity bounds, as a polygon in (p, v)."""
    box = np.array([[p_min, v_min], [p_max, v_min], [p_max, v_max], [p_min, v_max]], float)
    upper = clip_half_plane(box, np.array([-alpha1, -1.0]), -alpha1 * p_max)
    return clip_half_plane(upper, np.array([alpha1, 1.0]), alpha1 * p_min)


def infeasible_polygons(p_min: float, p_max: float, v_min: float, v_max: float,
                        u_min: float, u_max: float, alpha1: float, alpha2: float
                        ) -> list[np.ndarray]:
    """The states inside both ψ₁ >= 0 where a wall's bounded HOCBF row admits no input
    (``infeasible_upper`` and its mirror image), as convex polygons in (p, v). This is the
    continuous condition's region; the discrete row (over one held period T) differs by O(T)."""
    safe = safe_polygon(p_min, p_max, v_min, v_max, alpha1)
    s = alpha1 + alpha2
    k = alpha1 * alpha2
    # upper: s·v + k·p > -u_min + k·p_M ; lower (mirror): -s·v - k·p > u_max - k·p_min
    upper = clip_half_plane(safe, np.array([k, s]), -u_min + k * p_max)
    lower = clip_half_plane(safe, np.array([-k, -s]), u_max - k * p_min)
    return [poly for poly in (upper, lower) if len(poly) >= 3]


__all__ = ["LowerPositionHOCBF", "UpperPositionHOCBF", "first_infeasible_distance",
           "infeasible_polygons", "infeasible_upper", "safe_polygon"]
