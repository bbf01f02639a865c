"""The energy-based barrier of eq. (14) for an arm under a velocity loop, as QP rows or a cone.

    h_D(q, q̇) = -½ q̇ᵀD(q)q̇ + γ_e h(q),   h(q) = ‖p(q) - p_obs‖² - r²   (eq. 9)

The simulated arm runs D q̈ + C q̇ + G = τ with τ = -K(q̇ - u) [+ G(q)], u the filter's velocity
command q̇_d, integrated with semi-implicit Euler at dt (v first, then q with the new v).

continuous (the article's constraint after eq. 14): power balance and the skew symmetry of
Ḋ - 2C give d/dt(½q̇ᵀDq̇) = q̇ᵀ(τ - G), so

    ḣ_D = γ_e J_h q̇ + q̇ᵀK q̇ - q̇ᵀK u + G(q)ᵀq̇    (without gravity compensation; with it, no G),

linear in u: one row a·u >= b with a = -K q̇.

discrete: the next velocity is exactly affine in u, v' = w + B u with B = dt D⁻¹K and
w = v + dt D⁻¹(τ(0) - C q̇ - G). With D and h linearised over the step (D(q') ≈ D(q),
h(q') ≈ h(q) + dt J_h v'), h_D(x_{k+1}) >= floor becomes

    ½‖Lᵀ(w + B u)‖² <= γ_e h + γ_e dt J_h (w + B u) - floor,     D = L Lᵀ,

a convex quadratic below an affine function of u: a rotated second-order cone (``cone.py``).
Here L comes from Pinocchio's factorisation D = U diag(d) Uᵀ as Lᵀ = diag(d)^½ Uᵀ, and
Lᵀ B = dt diag(d)^½ Uᵀ D⁻¹ K.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .barriers import Row, SquaredDistance
from .conditions import Condition
from .cone import QuadraticCone


class ArmState:
    """One arm at one instant, as one Pinocchio pass gives it: joint state, wrist centre p and
    its Jacobian J (3, nv), inertia D, nonlinear effects C q̇ + G, gravity G; for the discrete
    condition also D⁻¹ and the factor U, d of D = U diag(d) Uᵀ. ``h``, ``J_h`` (the clearance
    and its gradient) and ``kinetic`` (½q̇ᵀDq̇) when the pass computed them already; D may
    then be None. A plain slotted object: one is built per arm and step on the 1 kHz path."""

    __slots__ = ("q", "v", "p", "J", "D", "nle", "G", "D_inv", "U", "d", "h", "J_h",
                 "kinetic", "_values", "_terms")

    def __init__(self, q: np.ndarray, v: np.ndarray, p: np.ndarray, J: np.ndarray,
                 D: np.ndarray | None, nle: np.ndarray, G: np.ndarray,
                 D_inv: np.ndarray | None = None, U: np.ndarray | None = None,
                 d: np.ndarray | None = None, h: float | None = None,
                 J_h: np.ndarray | None = None, kinetic: float | None = None) -> None:
        self.q, self.v, self.p, self.J, self.D, self.nle, self.G = q, v, p, J, D, nle, G
        self.D_inv, self.U, self.d, self.h, self.J_h, self.kinetic = D_inv, U, d, h, J_h, kinetic
        self._values: tuple[float, float, float, np.ndarray] | None = None
        self._terms: dict[str, float] | None = None


@dataclass(frozen=True)
class EnergyBarrier:
    """h_D of eq. (14) over the clearance h of eq. (9), for the torque law being simulated."""

    clearance: SquaredDistance
    gamma_e: float
    K: np.ndarray  # diagonal of K_vel
    gravity_compensation: bool
    dt: float
    name: str = "h_D"

    def values(self, arm: ArmState) -> tuple[float, float, float, np.ndarray]:
        """(h_D, kinetic energy, h, J_h), computed once per state."""
        found = arm._values
        if found is None:
            if arm.h is None or arm.J_h is None:
                d = arm.p - self.clearance.center
                h, J_h = float(d @ d) - self.clearance.radius**2, 2.0 * d @ arm.J
            else:
                h, J_h = arm.h, arm.J_h
            kinetic = arm.kinetic
            if kinetic is None:
                v = arm.v
                kinetic = 0.5 * float(v @ arm.D @ v)
            found = arm._values = (-kinetic + self.gamma_e * h, kinetic, h, J_h)
        return found

    def terms(self, arm: ArmState, Kv: np.ndarray | None = None) -> dict[str, float]:
        """The input-free terms of ḣ_D, one by one, for the equation panel (``Kv``: K q̇,
        when the caller has it)."""
        found = arm._terms
        if found is None:
            v, J_h = arm.v, self.values(arm)[3]
            found = arm._terms = {
                "γ_e J_h q̇": self.gamma_e * float(J_h @ v),
                "q̇ᵀK q̇": float(v @ (self.K * v if Kv is None else Kv)),
                "Gᵀq̇": 0.0 if self.gravity_compensation else float(arm.G @ v)}
        return found

    def row(self, arm: ArmState, cond: Condition) -> Row:
        """The continuous condition ḣ_D >= -α(h_D) as one row in u: a = -K q̇."""
        h_D = self.values(arm)[0]
        Kv = self.K * arm.v
        lf = sum(self.terms(arm, Kv).values())
        return Row(self.name, h_D, lf, np.negative(Kv, out=Kv), cond.allowance(h_D))

    def cone(self, arm: ArmState, cond: Condition) -> QuadraticCone:
        """The discrete condition h_D(x_{k+1}) >= floor over one step, as a cone in u."""
        if arm.D_inv is None or arm.U is None or arm.d is None:
            raise ValueError("the discrete energy condition needs D⁻¹ and D's factor")
        dt, K = self.dt, self.K
        h_D, _, h, J_h = self.values(arm)
        floor = cond.floor(h_D)
        tau0 = arm.G - K * arm.v if self.gravity_compensation else -(K * arm.v)
        w = arm.v + dt * (arm.D_inv @ (tau0 - arm.nle))
        Lt = (arm.U * np.sqrt(arm.d)).T  # Lᵀ with D = L Lᵀ
        B = arm.D_inv * (dt * K)  # B = dt D⁻¹K (columns scaled), the command's effect on v'
        g = (self.gamma_e * dt) * (J_h @ B)
        s0 = self.gamma_e * (h + dt * float(J_h @ w)) - floor
        return QuadraticCone(Lt @ w, Lt @ B, s0, g, self.name)

    def cone_row(self, cone: QuadraticCone, arm_h_D: float, u: np.ndarray,
                 cond: Condition) -> Row:
        """The cone's tangent at the answer u, written as a row of the discrete condition
        ((h_D' - h_D)/dt >= -(h_D - floor)/dt) for the equation panel."""
        y = cone.y0 + cone.M @ u
        grad = cone.g - cone.M.T @ y
        floor = cond.floor(arm_h_D)
        lf = (cone.margin(u) - float(grad @ u) + floor - arm_h_D) / self.dt
        return Row(self.name, arm_h_D, lf, grad / self.dt, (arm_h_D - floor) / self.dt)
