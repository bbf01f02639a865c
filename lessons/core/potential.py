"""Khatib's repulsive artificial potential field (Khatib 1986) around a disk.

With ρ = ‖x − c‖ − R the distance to the disk's surface and ρ₀ the influence distance,

    U(x) = ½ η (1/ρ − 1/ρ₀)²   for ρ < ρ₀,   0 beyond,

and the repulsive velocity is its negative gradient,

    F(x) = −∇U = η (1/ρ − 1/ρ₀) ρ⁻² (x − c)/‖x − c‖   for ρ < ρ₀.

A potential-field controller adds F to the nominal input; it has no constraint to solve, so no
QP: only the input box clips the sum. Lesson 2 runs it on the CBF's scene (``filter = apf``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RepulsiveDisk:
    center: np.ndarray
    radius: float
    eta: float  # gain η [m⁴/s]: F has units of velocity
    rho0: float  # influence distance ρ₀ [m]

    def surface_distance(self, x: np.ndarray) -> float:
        return math.dist(x, self.center) - self.radius

    def potential(self, x: np.ndarray) -> float:
        rho = self.surface_distance(x)
        if rho >= self.rho0:
            return 0.0
        if rho <= 0.0:
            return math.inf
        return 0.5 * self.eta * (1.0 / rho - 1.0 / self.rho0) ** 2

    def force(self, x: np.ndarray) -> np.ndarray:
        """−∇U at x (zero outside the influence distance; at or inside the surface the push
        is capped at ρ = 1e-9 m, pointing outward)."""
        d = np.asarray(x, float) - self.center
        n = float(np.hypot(d[0], d[1])) if d.shape == (2,) else float(np.linalg.norm(d))
        rho = n - self.radius
        if rho >= self.rho0 or n == 0.0:
            return np.zeros_like(d)
        rho = max(rho, 1e-9)
        return (self.eta * (1.0 / rho - 1.0 / self.rho0) / (rho * rho * n)) * d
