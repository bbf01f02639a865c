"""A position barrier for a point that is driven by acceleration: relative degree two.

For a point p with velocity v and input u = p̈ (x = (p, v)), a barrier h(p) does not see u in
its first derivative, ḣ = ∇h·v. The second-order (exponential) barrier of Nguyen and Sreenath
(2016) puts both of its poles at −γ:

    ψ(x) = ḣ + γ h,        ψ̇ >= −γ ψ   i.e.   ∇h·u >= −vᵀ∇²h v − 2γ ḣ − γ² h,

and keeping ψ >= 0 keeps h >= 0 (ḣ >= −γh). ψ is itself a ``Barrier`` of the state, so its QP
row comes from ``Barrier.row`` like every other one: with f = (v, 0) and g = (0, I),
L_f ψ = vᵀ∇²h v + γ ḣ and L_g ψ = ∇h. Near an obstacle at speed the row asks for a braking
acceleration that the input box may not allow, and two such rows may ask for opposite ones:
that is where a CBF-QP under input limits becomes infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .barriers import Barrier, SquaredDistance


@dataclass(frozen=True)
class SecondOrder(Barrier):
    """ψ = ∇h(p)·v + γ h(p) for ``inner`` = h on the position half p = x[:d] of x = (p, v)."""

    inner: SquaredDistance
    gamma: float
    name: str = "ψ"
    curvature: str = "indefinite"  # no discrete row: the lesson uses the continuous condition

    def _split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = len(x) // 2
        return x[:d], x[d:]

    def value(self, x: np.ndarray) -> float:
        p, v = self._split(x)
        return float(self.inner.gradient(p) @ v) + self.gamma * self.inner.value(p)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        p, v = self._split(x)
        grad = self.inner.gradient(p)
        # ∇²h = 2I for the squared distance
        return np.concatenate([2.0 * v + self.gamma * grad, grad])

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        """ψ and its gradient in plain floats (``value`` and ``gradient`` written out)."""
        d = len(x) // 2
        c = self.inner.center.tolist()
        e = [a - b for a, b in zip(x[:d], c, strict=True)]
        grad = [2.0 * a for a in e]
        v = x[d:]
        h = (sum([g * w for g, w in zip(grad, v, strict=True)])
             + self.gamma * (sum([a * a for a in e]) - self.inner.radius**2))
        return h, [2.0 * w + self.gamma * g for w, g in zip(v, grad, strict=True)] + grad
