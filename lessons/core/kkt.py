"""Exact answers from an active set: the KKT system of the constraints held with equality,
solved and certified (primal feasible, multipliers nonnegative), and the infeasibility proofs.

Every answer the filter calls ``shortcut`` or ``solved`` passes through here: for a guessed
active set S, u = u_ref + H⁻¹C_Sᵀλ with (C_S H⁻¹ C_Sᵀ) λ = d_S − C_S u_ref, kept only when it
meets every constraint and λ ≥ 0, so it is the optimum up to the round-off of that solve.
"""

from __future__ import annotations

import numpy as np

from .filter_result import DUAL_TOL, FEAS_TOL


def symmetric(P: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle is P's: what LAPACK's Cholesky reads of H,
    for the few stages that multiply by it."""
    return np.triu(P) + np.triu(P, 1).T


def polish(act, lam, G, Gl, gl, X, u_ref, lay, W):
    """Certify the KKT point on the active set ``act`` (positions in the working set W;
    G = C_W P⁻¹ C_Wᵀ, plus the fallback's ρ⁻¹ on rows, also as nested lists ``Gl``; ``gl``
    = C_W u_ref - d_W). Returns (u, act_used, gap) when certified; (None, None, gap) when
    u violates some constraint (``gap`` = C u - d, for the caller's working set);
    (None, None, None) when no subset certifies. Degenerate vertices (dependent active
    rows, |act| > m) shed their smallest multipliers until the system is regular. One or
    two active constraints (the common case) are solved in plain floats."""
    C, d, tol, _, reg = lay
    order = None
    n = len(act)
    while n >= 0:
        S = act if order is None else order[:n]
        lam_S = None
        if not S:
            u = u_ref
        elif len(S) == 1:
            i = S[0]
            g = Gl[i][i]
            lam1 = -gl[i] / g if g > 1e-300 else -1.0
            if lam1 >= -DUAL_TOL * (1.0 + abs(lam1)):
                u = u_ref + X[:, i] * lam1
                lam_S = lam1
            else:
                u = None
        elif len(S) == 2:
            i, j = S
            a, b_, e = Gl[i][i], Gl[i][j], Gl[j][j]
            det = a * e - b_ * b_
            u = None
            if det > 1e-13 * a * e:
                l0 = (-e * gl[i] + b_ * gl[j]) / det
                l1 = (-a * gl[j] + b_ * gl[i]) / det
                if min(l0, l1) >= -DUAL_TOL * (1.0 + max(abs(l0), abs(l1))):
                    u = u_ref + X[:, i] * l0 + X[:, j] * l1
                    lam_S = np.array([l0, l1])
        else:
            lam_S = small_solve(G[S][:, S], -np.array([gl[i] for i in S]))
            good = lam_S is not None and nonnegative(lam_S)
            u = u_ref + X[:, S] @ lam_S if good else None
        if u is not None:
            gap_u = C @ u - d
            tol_u = tol
            if reg is not None and S:
                # s = λ/ρ on the relaxed rows: C_S u + s = d_S, up to the round-off of
                # the (large) terms that cancel there
                # the (large) terms that cancel there; and u = u_ref + X λ carries the
                # round-off of terms far larger than itself when λ is large
                WS = W[S]
                rs = reg[WS] * lam_S
                gap_u[WS] += rs
                big = np.abs(X[:, S]) @ np.abs(np.atleast_1d(lam_S))
                tol_u = tol + 1e-13 * (np.abs(C) @ big)
                tol_u[WS] += 1e-9 * np.abs(rs)
            if (gap_u >= -tol_u).all():
                return u, S, gap_u
            if len(S) == len(act):
                return None, None, gap_u
        if order is None:
            order = sorted(act, key=lambda i: -lam[i])
        n -= 1
    return None, None, None


def penalised_newton(S: np.ndarray, lower: np.ndarray, upper: np.ndarray, P: np.ndarray,
                      r: np.ndarray, An: np.ndarray, bn: np.ndarray, lo: np.ndarray,
                      hi: np.ndarray, rho: float, rounds: int = 8):
    """The fallback's optimum  min ½(u-r)ᵀP(u-r) + ½ρ Σ max(0, bn_i - An_i u)²  over the box,
    in the primal, from a guess of the rows S left violated and the box sides held (bool masks
    ``lower``, ``upper``). The objective is C¹ and piecewise quadratic, so a guess fixes one
    linear system; the answer is certified when every row in S is violated (or just met), every
    other row holds, free inputs lie in the box and the gradient pushes each held input
    outwards. A failed guess is corrected from its own answer (a semismooth Newton step) for a
    few ``rounds``. Returns u, or None when nothing certifies."""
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
        gtol = 1e-10 * (np.abs(M) @ np.abs(u) + np.abs(rhs))  # its round-off, per component
        rows_ok = not ((viol[inS] < -scale[inS]).any() or (viol[~inS] > scale[~inS]).any())
        box_ok = not ((u[free] < lo_t[free]).any() or (u[free] > hi_t[free]).any())
        sign_ok = not ((g[lower] < -gtol[lower]).any() or (g[upper] > gtol[upper]).any())
        if rows_ok and box_ok and sign_ok:
            return np.minimum(np.maximum(u, lo), hi)
        inS = viol > 0.0
        lower = (free & (u < lo)) | (lower & (g >= 0.0))
        upper = (free & (u > hi)) | (upper & (g <= 0.0))
    return None


def farkas(delta: np.ndarray, C_W: np.ndarray, d_W: np.ndarray, lo: np.ndarray,
            hi: np.ndarray) -> bool:
    """δ >= 0 proves that no u in the box meets C_W u >= d_W when d_Wᵀδ exceeds the largest
    value of δᵀC_W u over the box (a Farkas certificate, checked exactly here)."""
    if delta.shape != d_W.shape or not np.isfinite(delta).all():
        return False
    delta = np.maximum(delta, 0.0)
    c = C_W.T @ delta
    best = float(np.maximum(c * lo, c * hi).sum())
    gain = float(d_W @ delta)
    return gain - best > FEAS_TOL * float(delta @ (1.0 + np.abs(d_W)))


def nonnegative(lam: np.ndarray) -> bool:
    """Multipliers >= 0 up to round-off relative to the largest."""
    vals = lam.tolist()
    return min(vals) >= -DUAL_TOL * (1.0 + max(abs(v) for v in vals))


def small_solve(G: np.ndarray, c: np.ndarray) -> np.ndarray | None:
    """G λ = c for the few active constraints: closed form up to 2×2 (numpy's solve costs
    ~5 µs of overhead), numpy beyond. None when G is singular to working precision."""
    n = len(c)
    if n == 1:
        g = float(G[0, 0])
        return np.array([float(c[0]) / g]) if g > 1e-300 else None
    if n == 2:
        a, b_, c_, e = G.ravel().tolist()
        det = a * e - b_ * c_
        if abs(det) <= 1e-13 * abs(a * e):
            return None
        c0, c1 = c.tolist()
        return np.array([(e * c0 - b_ * c1) / det, (a * c1 - c_ * c0) / det])
    try:
        lam = np.linalg.solve(G, c)
    except np.linalg.LinAlgError:
        return None
    if not np.isfinite(lam).all() or np.abs(G @ lam - c).max() > 1e-9 * (
            1.0 + float(np.abs(c).max())):
        return None
    return lam
