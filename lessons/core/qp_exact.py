"""Exact certificates for the safety filter's small QPs (numpy only, no solver).

The filter's QP, with the input box written as rows, is

    minimise ½ (u - r)ᵀ P (u - r)   subject to   C u >= d        (C = [A; I; -I], d = [b; lo; -hi]).

Given a guess S of the constraints that hold with equality, the KKT conditions of the problem
restricted to S are linear: u = r + P⁻¹ C_Sᵀ λ with (C_S P⁻¹ C_Sᵀ) λ = d_S - C_S r. If that λ is
nonnegative and u meets every constraint, u satisfies the KKT conditions of the whole convex
problem, so it *is* the optimum (P is positive definite, the optimum is unique), exactly up to
the round-off of one small linear solve. Every answer the filter calls ``solved`` or
``shortcut`` passes this test (``SafetyFilter._certify`` / ``_polish``); the test does not trust
whoever produced S (the previous step, or clarabel's duals).

The fallback's penalised problem (``fallback_on_set``, here) has the same structure: with S the
rows left violated and the box sides held, its optimum solves one linear system, and the signs
of residuals and box gradients certify it.
"""

from __future__ import annotations

import numpy as np

FEAS_TOL = 1e-9  # relative primal tolerance: a row "holds" when C u - d >= -FEAS_TOL (1 + |d|)
DUAL_TOL = 1e-9  # relative multiplier tolerance: λ >= -DUAL_TOL (1 + max |λ|)
_TIGHT_TOL = 1e-7  # |C_S u - d_S| beyond this (relative) means the solve itself was singular


def fallback_on_set(S: np.ndarray, lower: np.ndarray, upper: np.ndarray, P: np.ndarray,
                    r: np.ndarray, An: np.ndarray, bn: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray, rho: float, rounds: int = 6):
    """Exact optimum of the fallback  min ½(u-r)ᵀP(u-r) + ½ρ Σ max(0, bn_i - An_i u)²  over the
    box, from a guess of the rows S that stay violated and the box sides held (bool masks
    ``lower``, ``upper``). The penalised objective is C¹ and piecewise quadratic, so a guess
    fixes one linear system; the answer is certified when every row in S is violated (or just
    met), every other row holds, free inputs lie in the box and the gradient pushes each held
    input outwards. A guess that fails is corrected from its own answer (rows by the sign of
    their violation, inputs by box and gradient sign: a semismooth Newton step) for a few
    ``rounds``. Returns (u, S, lower, upper), or None when nothing certifies."""
    scale = FEAS_TOL * (1.0 + np.abs(bn))
    lo_t, hi_t = lo - FEAS_TOL * (1 + np.abs(lo)), hi + FEAS_TOL * (1 + np.abs(hi))
    inS = np.zeros(len(bn), bool)
    inS[S] = True
    for _ in range(rounds):
        A_S = An[inS]
        M = P + rho * (A_S.T @ A_S)
        rhs = P @ r + rho * (A_S.T @ bn[inS])
        fixed = lower | upper
        u = np.where(lower, lo, np.where(upper, hi, 0.0))
        free = ~fixed
        if free.any():
            try:
                u[free] = np.linalg.solve(M[np.ix_(free, free)],
                                          rhs[free] - M[np.ix_(free, fixed)] @ u[fixed])
            except np.linalg.LinAlgError:
                return None
        viol = bn - An @ u  # > 0 where a row stays violated
        g = M @ u - rhs  # gradient of the penalised objective for this S
        # round-off in each gradient component, from the terms that make it up
        gtol = 1e-10 * (np.abs(M) @ np.abs(u) + np.abs(rhs))
        rows_ok = not ((viol[inS] < -scale[inS]).any() or (viol[~inS] > scale[~inS]).any())
        box_ok = not ((u[free] < lo_t[free]).any() or (u[free] > hi_t[free]).any())
        sign_ok = not ((g[lower] < -gtol[lower]).any() or (g[upper] > gtol[upper]).any())
        if rows_ok and box_ok and sign_ok:
            return np.minimum(np.maximum(u, lo), hi), np.flatnonzero(inS), lower, upper
        # Correct the guess from this answer.
        inS = viol > 0.0
        lower = (free & (u < lo)) | (lower & (g >= 0.0))
        upper = (free & (u > hi)) | (upper & (g <= 0.0))
    return None
