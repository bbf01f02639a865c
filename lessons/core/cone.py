"""A convex quadratic barrier condition, ½‖y₀ + M u‖² <= s₀ + gᵀu, and the QP that keeps it.

Lesson 4's discrete energy condition has this shape: the predicted kinetic energy is a convex
quadratic in the command, so "h_D(x_{k+1}) >= floor" bounds a convex quadratic by an affine
function. That is a rotated second-order cone; with s = s₀ + gᵀu and y = y₀ + M u,

    ½‖y‖² <= s   <=>   ‖(y, s - ½)‖ <= s + ½,

a standard second-order cone of dimension p + 2, which clarabel takes as a cone block beside the
nonnegative rows (``ClarabelQP``). ``ConeQP`` solves min ½(u - r)ᵀW(u - r) over rows, box and
the cone, with the same exactness rule as the rest of the filter:

1. the clipped u_ref meets everything: it is the optimum (while the cone held the last
   answer, u_ref in the box is tested by the projection's own φ(0), to the same tolerance);
2. the W-projection onto the cone alone (a scalar secular equation in the multiplier μ, solved
   by safeguarded Newton in the eigenbasis of W^-½MᵀMW^-½, started where the last two steps'
   multipliers extrapolate to)
   lands in the box and meets every row: the optimum of a relaxation that is feasible, hence
   the optimum;
3. otherwise clarabel's primal (rows and box nonnegative, plus the cone), its answer checked
   against every constraint before it is called solved;
4. no input meets everything: the cone's and the rows' violations get nonnegative slacks with a
   large linear penalty while the box stays hard; applied, and reported ``infeasible``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import clarabel
import numpy as np
from scipy.linalg.lapack import dsyev

from .clarabel_qp import ClarabelQP
from .filter_result import INFEASIBLE, SHORTCUT, SOLVED, UNCERTIFIED

_FEAS = 1e-9
_PENALTY = 1e6
_OK = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
_INF = (clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible)


@dataclass(frozen=True)
class QuadraticCone:
    """½‖y0 + M u‖² <= s0 + g·u, with M (p, m); ``name`` and ``h`` for the equation panel."""

    y0: np.ndarray
    M: np.ndarray
    s0: float
    g: np.ndarray
    name: str = "cone"
    yy: float = field(init=False, repr=False, compare=False)  # ‖y0‖², read by every solve

    def __post_init__(self) -> None:
        object.__setattr__(self, "yy", float(self.y0 @ self.y0))

    def margin(self, u: np.ndarray) -> float:
        """s0 + g·u - ½‖y0 + M u‖²: >= 0 where the condition holds."""
        y = self.y0 + self.M @ u
        return self.s0 + float(self.g @ u) - 0.5 * float(y @ y)

    def scale(self) -> float:
        """The size of the terms, for a relative tolerance."""
        return 1.0 + abs(self.s0) + 0.5 * self.yy

    def soc(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_c, b_c) with b_c - A_c u = (s + ½, y, s - ½) in the second-order cone."""
        p, m = self.M.shape
        A = np.empty((p + 2, m))
        A[0] = -self.g
        A[1:p + 1] = -self.M
        A[p + 1] = -self.g
        b = np.empty(p + 2)
        b[0] = self.s0 + 0.5
        b[1:p + 1] = self.y0
        b[p + 1] = self.s0 - 0.5
        return A, b


def project(cone: QuadraticCone, r: np.ndarray, w: np.ndarray | None, mu0: float = 0.0,
            violated: bool = False, slack: float = 0.0) -> tuple[np.ndarray, float] | None:
    """argmin ½(u - r)ᵀdiag(w)(u - r) subject to the cone alone, and its multiplier μ
    (``w`` None: unit weights).

    Stationarity gives (W + μMᵀM) u = W r + μ(g - Mᵀy0); in ũ = W^½u and the eigenbasis of
    M̃ᵀM̃ (M̃ = M W^-½) every coordinate is z_i(μ) = (ρ_i - μe_i)/(1 + μλ_i), and the cone's
    violation φ(μ) = Σ ½λ_i z_i² + e_i z_i + κ is convex and falls monotonically in μ, so
    Newton's method from a point left of the root climbs to it without overshooting, and one
    Newton step from a point right of it lands left of it (a bracket guards the rest), so
    Newton starts at the caller's guess μ0 on either side. The few numbers are iterated as
    plain floats: numpy's per-call cost would dominate. ``violated``: the caller has seen r
    violate the cone (φ(0) > 0), so φ(0) is not evaluated again; ``slack``: r counts as meeting
    the cone when φ(0) <= slack (the caller's tolerance). None when no point meets the cone."""
    unit = w is None
    s = 1.0 if unit else 1.0 / np.sqrt(w)
    Mt = cone.M if unit else cone.M * s
    lam_a, V, info = dsyev(Mt.T @ Mt)  # LAPACK directly: under half numpy.linalg.eigh's cost
    if info != 0:
        return None
    y0 = cone.y0
    rho = (r if unit else r / s) @ V
    e = (y0 @ Mt - (cone.g if unit else cone.g * s)) @ V
    kappa = 0.5 * cone.yy - cone.s0
    sec = _Secular(lam_a.tolist(), rho.tolist(), e.tolist(), kappa)
    mu = sec.root(mu0, violated, slack)
    if mu is None:
        return None
    if mu == 0.0:
        return r.copy(), 0.0
    u = V @ np.array(sec.z(mu))
    return (u if unit else u * s), mu


class _Secular:
    """φ(μ) in the eigen-coordinates, as plain floats: per coordinate (λ_i, ρ_i, e_i, c_i) with
    λ clipped at 0 (round-off) and c_i = e_i + λ_iρ_i the factor of φ'(μ) = -Σ c_i²/(1+μλ_i)³,
    gathered in one pass with the root's tolerance and φ(∞), the least violation any point
    reaches (-∞ when a flat coordinate with e_i ≠ 0 sends φ down without bound)."""

    def __init__(self, lam: list[float], rho: list[float], e: list[float],
                 kappa: float) -> None:
        small = 1e-14 * max(lam[-1], 0.0)  # LAPACK returns the eigenvalues in ascending order
        terms, scale, least = [], 0.0, kappa
        for li, ri, ei in zip(lam, rho, e, strict=True):
            li = li if li > 0.0 else 0.0
            terms.append((li, ri, ei, ei + li * ri))
            scale += abs(ei * ri)
            if li > small:
                least -= 0.5 * ei * ei / li
            elif ei != 0.0:
                least = -math.inf
        self.terms, self.kappa, self.least = terms, kappa, least
        self.tol = 1e-13 * (1.0 + abs(kappa) + scale)

    def phi(self, mu: float) -> tuple[float, float]:
        """φ(μ) and φ'(μ)."""
        val, der = self.kappa, 0.0
        for li, ri, ei, ci in self.terms:
            q = 1.0 / (1.0 + mu * li)
            z = (ri - mu * ei) * q
            val += z * (0.5 * li * z + ei)
            der -= ci * ci * q * q * q
        return val, der

    def z(self, mu: float) -> list[float]:
        """The eigen-coordinates of the point at multiplier μ."""
        return [(ri - mu * ei) / (1.0 + mu * li) for li, ri, ei, _ in self.terms]

    def root(self, mu0: float, violated: bool = False, slack: float = 0.0) -> float | None:
        """The multiplier μ >= 0 with φ(μ) = 0 (0 when φ(0) <= slack), or None when no μ
        reaches it (φ(∞) > 0: the cone is empty) or the iteration fails. Newton starts at μ0;
        φ(0) is evaluated only when neither ``violated`` nor φ(μ0) > slack (φ falls in μ) says
        it is too large."""
        phi, tol = self.phi, self.tol
        lo, hi, mu = 0.0, math.inf, 0.0
        if mu0 > 0.0:
            mu, (val, der) = mu0, phi(mu0)
            if val > 0.0:
                lo = mu0
            else:
                hi = mu0
            if val <= slack and not violated and phi(0.0)[0] <= slack:
                return 0.0
        else:
            val, der = phi(0.0)
            if val <= slack:
                return 0.0
        if hi == math.inf and self.least > 0.0:  # no bracket, and no point meets the cone
            return None
        for _ in range(100):
            if abs(val) <= tol or der >= 0.0 or mu > 1e150:
                break
            step = mu - val / der
            if not lo <= step <= hi or step == mu:
                step = 0.5 * (lo + hi) if math.isfinite(hi) else max(2.0 * mu, 1.0)
            mu = step
            val, der = phi(mu)
            if val > 0.0:
                lo = mu
            else:
                hi = mu
            if math.isfinite(hi) and hi - lo <= 1e-15 * hi:
                break
        if not (math.isfinite(mu) and abs(val) <= 1e3 * tol):
            return None
        return mu


def _fit(u: np.ndarray, lo: list[float], hi: list[float], slack: float) -> np.ndarray | None:
    """u itself when lo <= u <= hi, its clip when it leaves the box by at most ``slack``,
    None when by more; compared as plain floats (cheaper than numpy's calls)."""
    inside = True
    for x, a, c in zip(u.tolist(), lo, hi, strict=True):
        if not a <= x <= c:
            if not a - slack <= x <= c + slack:
                return None
            inside = False
    return u if inside else np.minimum(np.maximum(u, np.array(lo)), np.array(hi))


class ConeQP:
    """The filter's QP with one quadratic cone beside its k rows and the input box."""

    def __init__(self, m: int, k: int, p: int) -> None:
        self.m, self.k, self.p = m, k, p
        self._mu = self._mu_before = 0.0  # the multipliers of the last two projections
        self._active = False  # the last answer was a projection onto the cone
        self._w: np.ndarray | None = None
        self._w_unit = False
        self._qp: ClarabelQP | None = None
        self._relaxed: ClarabelQP | None = None

    def solve(self, r: np.ndarray, w: np.ndarray, A: np.ndarray, b: np.ndarray,
              lo: np.ndarray, hi: np.ndarray, cone: QuadraticCone,
              shortcut: bool = True) -> tuple[np.ndarray, str]:
        """(u, status) for min ½(u - r)ᵀdiag(w)(u - r) s.t. A u >= b, lo <= u <= hi, cone.
        ``shortcut=False`` goes straight to clarabel (benchmarks, cross-checks)."""
        tol_rows = _FEAS * (1.0 + np.abs(b)) if len(b) else b
        tol_cone = _FEAS * cone.scale()
        if not shortcut:
            return self._clarabel(r, w, A, b, lo, hi, cone, tol_rows, tol_cone)
        box = lo.tolist(), hi.tolist()
        inside = _fit(r, *box, 0.0) is r  # then the clip is r, and if it fails, φ(0) > 0
        weights = None if self._unit(w) else w
        if inside and self._active and self._holds(r, A, b, tol_rows):
            # The cone held the last answer: project first, and let the projection tell (from
            # φ(0), to the same tolerance) whether r meets it, instead of a margin beforehand.
            found = project(cone, r, weights, self._guess(), slack=tol_cone)
        else:
            u0 = r.copy() if inside else np.minimum(np.maximum(r, lo), hi)
            if self._holds(u0, A, b, tol_rows) and cone.margin(u0) >= -tol_cone:
                self._active = False
                return u0, SHORTCUT
            found = project(cone, r, weights, self._guess(), violated=inside)
        if found is not None:
            u1, mu = found
            u1 = _fit(u1, *box, 1e-12)
            if u1 is not None and self._holds(u1, A, b, tol_rows):
                self._keep(mu)
                self._active = mu > 0.0  # μ = 0: r itself (it met the cone after all)
                return u1, SHORTCUT
        self._active = False
        return self._clarabel(r, w, A, b, lo, hi, cone, tol_rows, tol_cone)

    def _guess(self) -> float:
        """Where Newton starts: the multiplier moves smoothly from step to step, so the last
        two extrapolate to within a fraction of the change (one Newton step fewer, usually)."""
        mu, before = self._mu, self._mu_before
        return max(2.0 * mu - before, 0.0) if before > 0.0 else mu

    def _keep(self, mu: float) -> None:
        self._mu, self._mu_before = mu, self._mu

    def _unit(self, w: np.ndarray) -> bool:
        if self._w is not w:  # the filter's weight array: checked once
            self._w, self._w_unit = w, bool((w == 1.0).all())
        return self._w_unit

    @staticmethod
    def _holds(u, A, b, tol) -> bool:
        return A.shape[0] == 0 or bool((A @ u - b >= -tol).all())

    def _clarabel(self, r, w, A, b, lo, hi, cone, tol_rows, tol_cone) -> tuple[np.ndarray, str]:
        m, k, p = self.m, self.k, self.p
        Ac, bc = cone.soc()
        nl = k + 2 * m
        C = np.vstack([-A, np.eye(m), -np.eye(m), Ac])
        d = np.concatenate([-b, hi, -lo, bc])
        if self._qp is None:
            self._qp = ClarabelQP(np.eye(m, dtype=bool), np.ones((nl + p + 2, m), bool),
                                  [clarabel.NonnegativeConeT(nl), clarabel.SecondOrderConeT(p + 2)],
                                  tol=1e-8, P0=np.diag(w))
        sol = self._qp.solve(P=np.diag(w), q=-w * r, A=C, b=d)
        x = np.array(sol.x)
        # Even an unfinished solve (InsufficientProgress, NumericalError: the cone's scale
        # differs from the box's by orders) usually names the right active set: polish it.
        if sol.status not in _INF and x.shape == (m,) and np.isfinite(x).all():
            polished = self._polish(sol, r, w, A, b, lo, hi, cone, tol_rows, tol_cone)
            if polished is not None:
                return polished, SOLVED
            if sol.status in _OK:
                return np.minimum(np.maximum(x, lo), hi), UNCERTIFIED
        return self._fallback(r, w, A, b, lo, hi, cone, tol_rows, tol_cone)

    def _polish(self, sol, r, w, A, b, lo, hi, cone, tol_rows, tol_cone) -> np.ndarray | None:
        """clarabel's answer is only as exact as its tolerance (1e-4 off on these problems):
        take the box sides its multipliers hold, project exactly onto the cone in the other
        coordinates, and certify the result (feasible, every held side pushed outward by the
        gradient), correcting the guess of held sides from the result a few times. Answers with
        an active row are not polished (no lesson has rows and a cone at once)."""
        m, k = self.m, self.k
        x = np.minimum(np.maximum(np.array(sol.x), lo), hi)
        z, sl = np.array(sol.z), np.array(sol.s)
        if k and (z[:k] > sl[:k]).any():
            return None
        at_hi = z[k:k + m] > sl[k:k + m]
        at_lo = z[k + m:k + 2 * m] > sl[k + m:k + 2 * m]
        for _ in range(m + 1):
            fixed = at_lo | at_hi
            free = ~fixed
            u = np.where(at_lo, lo, np.where(at_hi, hi, x))
            mu = 0.0
            if free.any():
                sub = QuadraticCone(cone.y0 + cone.M[:, fixed] @ u[fixed], cone.M[:, free],
                                    cone.s0 + float(cone.g[fixed] @ u[fixed]), cone.g[free])
                found = project(sub, r[free], w[free], self._mu)
                if found is None:
                    return None
                u[free], mu = found
            grad = w * (u - r) + mu * (cone.M.T @ (cone.y0 + cone.M @ u) - cone.g)
            gtol = 1e-9 * (1.0 + np.abs(w * (u - r)))
            below = free & (u < lo - 1e-12)
            above = free & (u > hi + 1e-12)
            wrong_lo = at_lo & (grad < -gtol)
            wrong_hi = at_hi & (grad > gtol)
            if not (below.any() or above.any() or wrong_lo.any() or wrong_hi.any()):
                u = np.minimum(np.maximum(u, lo), hi)
                if cone.margin(u) < -tol_cone or not self._holds(u, A, b, tol_rows):
                    return None
                self._keep(mu)
                return u
            at_lo = (at_lo & ~wrong_lo) | below
            at_hi = (at_hi & ~wrong_hi) | above
        return None

    def _fallback(self, r, w, A, b, lo, hi, cone, tol_rows, tol_cone) -> tuple[np.ndarray, str]:
        """Slacks σ >= 0 on the cone (½‖y‖² <= s + σ₀) and on each row (a u + σ_i >= b_i),
        penalised linearly so that any input that meets them is preferred; the box stays hard."""
        m, k, p = self.m, self.k, self.p
        n = m + 1 + k
        nl = k + 2 * m + 1 + k
        Ac, bc = cone.soc()
        C = np.zeros((nl + p + 2, n))
        C[:k, :m] = -A
        C[:k, m + 1:] = -np.eye(k)
        C[k:k + m, :m] = np.eye(m)
        C[k + m:k + 2 * m, :m] = -np.eye(m)
        C[k + 2 * m:nl, m:] = -np.eye(1 + k)
        C[nl:, :m] = Ac
        C[nl, m] = C[nl + p + 1, m] = -1.0  # s + σ₀ in both linear entries of the cone
        d = np.concatenate([-b, hi, -lo, np.zeros(1 + k), bc])
        P = np.zeros((n, n))
        P[:m, :m] = np.diag(w)
        q = np.concatenate([-w * r, np.full(1 + k, _PENALTY)])
        if self._relaxed is None:
            self._relaxed = ClarabelQP(P != 0, np.ones_like(C, bool),
                                       [clarabel.NonnegativeConeT(nl),
                                        clarabel.SecondOrderConeT(p + 2)], tol=1e-9, P0=P)
        sol = self._relaxed.solve(P=P, q=q, A=C, b=d)
        x = np.array(sol.x)
        if x.shape != (n,) or not np.isfinite(x).all():
            return np.minimum(np.maximum(r, lo), hi), INFEASIBLE
        u = np.minimum(np.maximum(x[:m], lo), hi)
        ok = self._holds(u, A, b, 10 * tol_rows) and cone.margin(u) >= -10 * tol_cone
        return u, UNCERTIFIED if ok else INFEASIBLE  # feasible after all, but not certified
