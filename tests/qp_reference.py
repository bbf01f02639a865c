"""An independent small-QP solver for the tests: exhaustive active-set enumeration.

For min ½(u-r)ᵀH(u-r) s.t. C u >= d, the optimum is the unique KKT point; with few constraints
we can try every active set, solve its equality-constrained problem exactly, and keep the one
that is primal feasible with nonnegative multipliers. No shared code with the product.
"""

from __future__ import annotations

import itertools

import numpy as np

from bench.qp_record import polish_active


def solve_qp_enumerate(H: np.ndarray, r: np.ndarray, C: np.ndarray, d: np.ndarray,
                       tol: float = 1e-9) -> np.ndarray | None:
    m = len(r)
    n_con = len(d)
    opposite = np.array([[np.array_equal(ci, -cj) for cj in C] for ci in C]).reshape(n_con, -1)
    best = None
    for size in range(0, min(m, n_con) + 1):
        combos = list(itertools.combinations(range(n_con), size))
        sets = np.array(combos, dtype=int).reshape(len(combos), size)
        # a lower and an upper bound of one input both active: a singular KKT matrix
        pairs = [opposite[sets[:, a], sets[:, b]]
                 for a, b in itertools.combinations(range(size), 2)]
        if pairs:
            sets = sets[~np.any(pairs, axis=0)]
        if len(sets) == 0:
            continue
        U, lam = _kkt_points(H, r, C, d, sets)
        ok = np.all(U @ C.T - d >= -tol * (1 + np.abs(d)), axis=1) & np.all(lam >= -tol, axis=1)
        for u in U[ok]:
            cost = 0.5 * (u - r) @ H @ (u - r)
            if best is None or cost < best[0] - 1e-12:
                best = (cost, u)
    return None if best is None else best[1]


def _kkt_points(H, r, C, d, sets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The equality-constrained optimum (u, multipliers) of every active set of one size,
    solved as one batch of KKT systems; a singular system gives NaN (never feasible)."""
    m, size = len(r), sets.shape[1]
    Ca = C[sets]  # (n, size, m)
    K = np.zeros((len(sets), m + size, m + size))
    K[:, :m, :m] = H
    K[:, :m, m:] = -np.swapaxes(Ca, 1, 2)
    K[:, m:, :m] = Ca
    rhs = np.concatenate([np.broadcast_to(H @ r, (len(sets), m)), d[sets]], axis=1)
    try:
        x = np.linalg.solve(K, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.array([_solve_or_nan(Ki, bi) for Ki, bi in zip(K, rhs, strict=True)])
    return x[:, :m], x[:, m:]


def _solve_or_nan(K: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        return np.full(len(rhs), np.nan)


def box_rows(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = len(lo)
    return np.vstack([np.eye(m), -np.eye(m)]), np.concatenate([lo, -hi])


def solve_qp_oracle(H: np.ndarray, r: np.ndarray, C: np.ndarray, d: np.ndarray):
    """min ½(u-r)ᵀH(u-r) s.t. C u >= d by quadprog (Goldfarb-Idnani dual active set), its
    active set then solved as a KKT system and checked. None when quadprog finds the
    constraints inconsistent. Independent of the product (which uses clarabel)."""
    import quadprog

    H = 0.5 * (H + H.T)
    try:
        x, _, _, _, _, iact = quadprog.solve_qp(H, H @ r, C.T.copy(), d.copy())
    except ValueError:
        return None
    act = iact[iact > 0] - 1
    if len(act) == 0:
        return x
    return polish_active(H, r, C, d, act, x)


def feasibility_margin(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """max t such that some u in the box meets every unit-normal row with margin t
    (t < 0: infeasible by that distance). Rows with no gradient count as b <= 0."""
    from scipy.optimize import linprog

    m = A.shape[1]
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 1e-9
    flat = ~keep
    if flat.any() and (b[flat] > 0).any():
        return -float(b[flat].max())
    An, bn = A[keep] / norms[keep, None], b[keep] / norms[keep]
    if len(bn) == 0:
        return np.inf
    c = np.zeros(m + 1)
    c[-1] = -1.0  # maximise t
    A_ub = np.hstack([-An, np.ones((len(bn), 1))])  # t - An u <= -bn
    res = linprog(c, A_ub=A_ub, b_ub=-bn, bounds=[*zip(lo, hi, strict=True), (-1e3, 1e3)],
                  method="highs")
    return float(res.x[-1]) if res.status == 0 else -np.inf


def fallback_reference(H, r, A, b, lo, hi, rho=1e6):
    """The filter's documented fallback, solved independently: unit-normal rows with slacks
    s >= 0 at penalty ½ρ‖s‖², hard box; rows with no gradient left out."""
    import quadprog

    m = len(r)
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 1e-9
    An, bn = A[keep] / norms[keep, None], b[keep] / norms[keep]
    k = len(bn)
    n = m + k
    P = np.zeros((n, n))
    P[:m, :m] = 0.5 * (H + H.T)
    P[m:, m:] = rho * np.eye(k)
    q = np.concatenate([P[:m, :m] @ r, np.zeros(k)])
    C = np.zeros((2 * k + 2 * m, n))
    C[:k, :m], C[:k, m:] = An, np.eye(k)
    C[k:2 * k, m:] = np.eye(k)
    C[2 * k:2 * k + m, :m] = np.eye(m)
    C[2 * k + m:, :m] = -np.eye(m)
    d = np.concatenate([bn, np.zeros(k), lo, -hi])
    x = quadprog.solve_qp(P, q, C.T.copy(), d)[0]
    return x[:m]
