"""clarabel, as the filter uses it: one solver per problem shape over a fixed sparsity
pattern, refreshed with ``update`` each step, with settings measured on these small problems."""

from __future__ import annotations

import threading

import clarabel
import numpy as np
from scipy import sparse

DUAL_TOL_IPM = 1e-6  # the working-set dual only has to tell the active constraints apart
OK = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
DUAL_INFEASIBLE = (clarabel.SolverStatus.DualInfeasible,
                   clarabel.SolverStatus.AlmostDualInfeasible)
PRIMAL_INFEASIBLE = (clarabel.SolverStatus.PrimalInfeasible,
                     clarabel.SolverStatus.AlmostPrimalInfeasible)


def _settings(tol: float) -> clarabel.DefaultSettings:
    """Small dense problems: equilibration and iterative refinement cost more than they give
    (measured 10-35%). Every answer is polished and certified afterwards, so the interior point
    only has to identify the active set: 1e-8 gap/feasibility (the tight rescue uses 1e-10)."""
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False  # presolve forbids update(); all bounds are finite anyway
    s.equilibrate_enable = False
    s.iterative_refinement_enable = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = tol
    s.max_step_fraction = 0.999  # ~0.7 fewer iterations on these problems, same answers
    return s


def _csc_order(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a mask's nonzeros in CSC order: by column, then row."""
    cols, rows = np.nonzero(mask.T)
    return rows, cols


class ClarabelQP:
    """One clarabel solver over a fixed sparsity pattern: min ½xᵀPx + qᵀx s.t. A x + s = b,
    s in the product of ``cones`` (clarabel cone objects whose dimensions add up to A's rows,
    e.g. ``[NonnegativeConeT(k), SecondOrderConeT(3)]``).

    ``P_mask`` (upper triangle) and ``A_mask`` fix the pattern once; ``solve`` takes dense
    matrices and sends only the pattern's entries, so an entry that happens to be zero this step
    stays an explicit zero and ``update`` stays legal. Values go to clarabel as Python lists:
    measured faster through ``update`` than numpy arrays (0.4 vs 0.9 µs for q, 1.0 vs 2.5 µs for
    a 16-entry A), conversion included."""

    def __init__(self, P_mask: np.ndarray, A_mask: np.ndarray, cones: list, tol: float = 1e-8,
                 P0: np.ndarray | None = None, A0: np.ndarray | None = None,
                 b0: np.ndarray | None = None) -> None:
        n, nrows = P_mask.shape[0], A_mask.shape[0]
        self._pi, self._pj = _csc_order(np.triu(P_mask))
        self._ai, self._aj = _csc_order(A_mask)
        pv = np.ones(len(self._pi)) if P0 is None else P0[self._pi, self._pj]
        av = np.ones(len(self._ai)) if A0 is None else A0[self._ai, self._aj]
        P = sparse.csc_matrix((pv, (self._pi, self._pj)), shape=(n, n))
        A = sparse.csc_matrix((av, (self._ai, self._aj)), shape=(nrows, n))
        P.data[:], A.data[:] = pv, av  # constructor may not drop or merge: pattern is exact
        b = np.ones(nrows) if b0 is None else b0
        self.solver = clarabel.DefaultSolver(P, np.zeros(n), A, b, cones, _settings(tol))

    def solve(self, P: np.ndarray | None = None, q: np.ndarray | None = None,
              A: np.ndarray | None = None, b: np.ndarray | None = None):
        kw = {}
        if P is not None:
            kw["P"] = P[self._pi, self._pj].tolist()
        if q is not None:
            kw["q"] = q.tolist()
        if A is not None:
            kw["A"] = A[self._ai, self._aj].tolist()
        if b is not None:
            kw["b"] = b.tolist()
        self.solver.update(**kw)
        return self.solver.solve()

    def solve_lists(self, P: list[float], q: list[float]):
        """``solve`` with P's pattern entries and q already as plain floats."""
        self.solver.update(P=P, q=q)
        return self.solver.solve()


def least_violation(A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float | None:
    """The least t >= 0 with A u + t >= b for some u in the box: an LP, solved once by clarabel
    (rare: only when a QP could not be certified). 0 when the rows can all hold; None when
    clarabel does not finish."""
    k, m = A.shape
    n = m + 1
    G = np.zeros((k + 2 * m + 1, n))  # as G x + s = h, s >= 0, x = (u, t)
    G[:k, :m], G[:k, m] = -A, -1.0
    G[k:k + m, :m], G[k + m:k + 2 * m, :m] = np.eye(m), -np.eye(m)
    G[-1, m] = -1.0
    h = np.concatenate([-b, hi, -lo, [0.0]])
    solver = clarabel.DefaultSolver(sparse.csc_matrix((n, n)), np.r_[np.zeros(m), 1.0],
                                    sparse.csc_matrix(G), h, [clarabel.NonnegativeConeT(len(h))],
                                    _settings(1e-10))
    sol = solver.solve()
    return max(float(sol.x[m]), 0.0) if sol.status in OK else None


def dual_qp(w: int) -> ClarabelQP:
    """min ½λᵀGλ - cᵀλ over λ >= 0 (as -λ + s = 0, s >= 0): only G and c change. clarabel
    only has to tell the active constraints apart (the polish makes the answer exact), so
    1e-6 is enough; a wrong call costs a polish that fails, never a wrong answer."""
    eye = np.eye(w, dtype=bool)
    return ClarabelQP(np.ones((w, w), bool), eye, [clarabel.NonnegativeConeT(w)],
                      tol=DUAL_TOL_IPM, P0=np.eye(w), A0=-np.eye(w), b0=np.zeros(w))


_local = threading.local()


def shared_dual_qp(w: int) -> ClarabelQP:
    """``dual_qp(w)``, built once per thread and size and shared by every filter of that thread:
    it depends on w alone (each solve sends all of G and c), and building one costs ~150 µs,
    which a lesson rebuilt on reset or a parameter change would otherwise pay again for each
    working-set size. Per thread, because a clarabel solver is not safe to share across them."""
    cache = getattr(_local, "duals", None)
    if cache is None:
        cache = _local.duals = {}
    qp = cache.get(w)
    if qp is None:
        qp = cache[w] = dual_qp(w)
    return qp
