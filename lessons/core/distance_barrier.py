"""The second-order distance barrier of eq. (17), for many control points at once.

    h(d, ḋ) = d                  if ḋ > 0   (moving apart: only the distance counts)
              d - ḋ²/(2 a_max)   otherwise  (closing in: keep the room to brake at a_max)

d_i = ‖P_i - p_obs‖ - ρ_i is the gap between control point i (a sphere of radius ρ_i) and the
obstacle point. With the arm's second-order kinematics (eq. 16), P̈ = J q̈ + J̇q̇, and the
obstacle's estimated velocity and acceleration, the closing branch has

    ḣ = ḋ - (ḋ/a_max) d̈,   d̈ = nᵀ(J q̈ + J̇q̇ - a_obs) + (‖v_rel‖² - ḋ²)/‖P - p_obs‖,

linear in q̈: one row a·q̈ >= b per point. On the opening branch ḣ = ḋ > 0 has no q̈ in it: the
row has no control authority. It holds whenever h >= 0; where h < 0 (the estimate says the gap
is inside the margin) no input can change it, while the barrier rises by itself, so imposing it
would only make the QP infeasible for nothing. Such a row is kept (for the equation panel, with
its true value) but asks the filter only for 0 >= min(b, 0) (``RowBlock.relax``);
``uncontrolled`` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .barriers import RowBlock
from .conditions import Condition


@dataclass(frozen=True)
class DistanceTerms:
    """Per control point: gap d, its rate ḋ, the barrier h, and the rows (as a RowBlock)."""

    d: np.ndarray
    ddot: np.ndarray
    h: np.ndarray
    rows: RowBlock | None
    uncontrolled: int = 0


@dataclass(frozen=True)
class BrakingDistance:
    """h(d, ḋ) of eq. (17) for control points with radii ``radii`` and braking a_max."""

    names: tuple[str, ...]
    radii: np.ndarray
    a_max: float

    def gaps(self, P: np.ndarray, vel: np.ndarray, p_o: np.ndarray, v_o: np.ndarray,
             margin: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                           np.ndarray]:
        """(d, ḋ, unit normals n, distances ‖P - p_obs‖, relative velocities)."""
        r = P - p_o
        dist = np.sqrt(np.einsum("ij,ij->i", r, r)) + 1e-12
        n = r / dist[:, None]
        v_rel = vel - v_o
        return dist - (self.radii + margin), np.einsum("ij,ij->i", n, v_rel), n, dist, v_rel

    def values(self, P: np.ndarray, vel: np.ndarray, p_o: np.ndarray, v_o: np.ndarray,
               margin: float = 0.0) -> DistanceTerms:
        """d, ḋ and h without rows (scoring against the truth). Leading axes batch: P, vel
        (..., k, 3) with p_o, v_o (..., 1, 3) score many instants in one go."""
        r = P - p_o
        dist = np.sqrt(np.einsum("...j,...j->...", r, r)) + 1e-12
        d = dist - (self.radii + margin)
        ddot = np.einsum("...j,...j->...", r, vel - v_o) / dist
        return DistanceTerms(d, ddot, d - self._braking(ddot), None)

    def _braking(self, ddot: np.ndarray) -> np.ndarray:
        """d - h on both branches at once: min(ḋ, 0)² is ḋ² while closing, 0 moving apart."""
        return np.minimum(ddot, 0.0) ** 2 * (0.5 / self.a_max)

    def rows(self, P: np.ndarray, J: np.ndarray, drift: np.ndarray, vel: np.ndarray,
             p_o: np.ndarray, v_o: np.ndarray, a_o: np.ndarray, cond: Condition,
             margin: float = 0.0) -> DistanceTerms:
        """The condition for every point, as rows in q̈: continuous ḣ >= -α(h), or discrete
        h(d_{k+1}, ḋ_{k+1}) >= floor (``_discrete``). Every control point at once, in as few
        numpy calls as it takes: on 14 points each call costs more than its arithmetic."""
        # Offsets of position, velocity and acceleration in one subtraction, and every dot
        # product with r = P - p_obs in one more: r·r, r·v_rel, r·(P̈₀ - a_obs).
        R = np.array((P, vel, drift)) - np.array((p_o, v_o, a_o))[:, None, :]
        r, v_rel = R[0], R[1]
        dots = np.einsum("ij,kij->ki", r, R)
        dist = np.sqrt(dots[0]) + 1e-12
        inv = 1.0 / dist
        d = dist - (self.radii + margin)
        ddot = dots[1] * inv
        brake = self._braking(ddot)
        h = d - brake
        c = (dots[2] + np.einsum("ij,ij->i", v_rel, v_rel) - ddot * ddot) * inv
        nJ = (r[:, None, :] @ J)[:, 0] * inv[:, None]  # d̈ = c + nᵀJ q̈
        if cond.discrete:
            return self._discrete(d, ddot, h, brake, c, nJ, cond)
        closing = ddot <= 0
        k = np.where(closing, -ddot / self.a_max, 0.0)  # >= 0: pushing d̈ up raises ḣ
        A = k[:, None] * nJ
        lf = np.where(closing, ddot + k * c, ddot)
        alpha = cond.allowance_many(h)
        stuck = ~closing & (lf + alpha < 0.0)  # no authority, outside, rising by itself
        return DistanceTerms(d, ddot, h, RowBlock(self.names, h, lf, A, alpha,
                                                  stuck if stuck.any() else None),
                             int(stuck.sum()))

    def _discrete(self, d, ddot, h, brake, c, nJ, cond: Condition) -> DistanceTerms:
        """h(d_{k+1}, ḋ_{k+1}) >= floor with the step's own integration, ḋ_{k+1} = ḋ + T d̈ and
        d_{k+1} = d + T ḋ_{k+1} (d̈ linearised in q̈ over the step). In the one number ḋ_{k+1}
        the next h, d + Tḋ' - (ḋ'₋)²/(2a_max), is concave and increasing, so the condition is
        exactly ḋ_{k+1} >= r: one row per point, whose input coefficient T nᵀJ does not vanish
        as ḋ -> 0 (the continuous row's -ḋ/a_max nᵀJ does)."""
        T, a = cond.period, self.a_max
        alpha = cond.allowance_many(h)  # (h - floor)/T
        room = brake + T * alpha  # d - floor
        # room >= 0: r = r₋ <= 0 solves d + T r - r²/(2a) = floor; room < 0: r = -room/T > 0
        # (then r₋ = -0). Both as one sum, no np.where.
        up = np.maximum(room, 0.0)
        r_neg = (-2.0 * a) * up / (a * T + np.sqrt((a * T) ** 2 + (2.0 * a) * up))
        r = r_neg + np.minimum(room, 0.0) * (-1.0 / T)
        slope = 1.0 - r_neg / (a * T)  # (dh'/dḋ' at r)/T, >= 1
        lf = slope * (ddot - r + T * c) - alpha
        return DistanceTerms(d, ddot, h, RowBlock(self.names, h, lf, (T * slope)[:, None] * nJ,
                                                  alpha))
