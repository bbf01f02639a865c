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
        """d, ḋ and h without rows (scoring against the truth)."""
        d, ddot, _, _, _ = self.gaps(P, vel, p_o, v_o, margin)
        return DistanceTerms(d, ddot, self._h(d, ddot), None)

    def _h(self, d: np.ndarray, ddot: np.ndarray) -> np.ndarray:
        """Both branches at once: min(ḋ, 0)² is ḋ² while closing and 0 while moving apart."""
        return d - np.minimum(ddot, 0.0) ** 2 * (0.5 / self.a_max)

    def rows(self, P: np.ndarray, J: np.ndarray, drift: np.ndarray, vel: np.ndarray,
             p_o: np.ndarray, v_o: np.ndarray, a_o: np.ndarray, cond: Condition,
             margin: float = 0.0) -> DistanceTerms:
        """The condition for every point, as rows in q̈: continuous ḣ >= -α(h), or discrete
        h(d_{k+1}, ḋ_{k+1}) >= floor (``_discrete``)."""
        d, ddot, n, dist, v_rel = self.gaps(P, vel, p_o, v_o, margin)
        h = self._h(d, ddot)
        c = np.einsum("ij,ij->i", n, drift - a_o) + (np.einsum("ij,ij->i", v_rel, v_rel)
                                                     - ddot**2) / dist
        nJ = np.einsum("ki,kij->kj", n, J)  # d̈ = c + nᵀJ q̈
        if cond.discrete:
            return self._discrete(d, ddot, h, c, nJ, cond)
        closing = ddot <= 0
        k = np.where(closing, -ddot / self.a_max, 0.0)  # >= 0: pushing d̈ up raises ḣ
        A = k[:, None] * nJ
        lf = np.where(closing, ddot + k * c, ddot)
        alpha = cond.allowance_many(h)
        stuck = ~closing & (lf + alpha < 0.0)  # no authority, outside, rising by itself
        return DistanceTerms(d, ddot, h, RowBlock(self.names, h, lf, A, alpha,
                                                  stuck if stuck.any() else None),
                             int(stuck.sum()))

    def _discrete(self, d, ddot, h, c, nJ, cond: Condition) -> DistanceTerms:
        """h(d_{k+1}, ḋ_{k+1}) >= floor with the step's own integration, ḋ_{k+1} = ḋ + T d̈ and
        d_{k+1} = d + T ḋ_{k+1} (d̈ linearised in q̈ over the step). In the one number ḋ_{k+1}
        the next h, d + Tḋ' - (ḋ'₋)²/(2a_max), is concave and increasing, so the condition is
        exactly ḋ_{k+1} >= r: one row per point, whose input coefficient T nᵀJ does not vanish
        as ḋ -> 0 (the continuous row's -ḋ/a_max nᵀJ does)."""
        T, a = cond.period, self.a_max
        drop = T * cond.allowance_many(h)  # h - floor
        room = d - h + drop  # d - floor
        up = np.maximum(room, 0.0)
        # room >= 0: r <= 0 solves d + T r - r²/(2a) = floor; room < 0: r = -room/T > 0.
        r = np.where(room >= 0, (-2.0 * a) * up / (a * T + np.sqrt((a * T) ** 2 + 2.0 * a * up)),
                     room * (-1.0 / T))
        slope = T - np.minimum(r, 0.0) / a  # dh'/dḋ' at r, >= T
        lf = (slope * (ddot + T * c - r) - drop) / T
        return DistanceTerms(d, ddot, h, RowBlock(self.names, h, lf, slope[:, None] * nJ,
                                                  drop / T))
