"""The CBF-QP safety filter, the one place where every lesson's QP is assembled and solved.

Problem, for an input u in R^m and k barrier rows:

    minimise   ½ (u - u_ref)ᵀ H (u - u_ref)
    subject to A u >= b            (one row per barrier: L_g h · u >= -α(h) - L_f h)
               u_min <= u <= u_max (hard input box)

H defaults to a fixed diagonal weight W, which makes u_ref the desired input u_des (eq. 3).
Lessons whose objective is a least-squares fit (lesson 5) pass their own H and u_ref. Inside,
the box is written as rows too, one data layout for everything: C = [A; I; -I], d = [b; lo; -hi],
C u >= d, filled in place each step.

Every answer called ``shortcut`` or ``solved`` is *certified*: it meets every row and the box,
and carries nonnegative multipliers on the constraints it holds with equality (the KKT
conditions, checked in ``qp_exact``), so it is the exact optimum up to the round-off of one small
linear solve (tested to 1e-8 against an exact active-set solver on every lesson's recorded QPs).

Solving order, every step:
1. Exact shortcut, stage 0: the box-only optimum (clip of u_ref when H is diagonal; u_ref itself,
   if inside the box, for a general H). If it meets every row, it is the optimum.
2. Exact shortcut, stage 1: the H-metric projection of u_ref onto each violated row in turn. Each
   is the optimum of a relaxation, so one that meets the box and every row is the optimum.
3. Exact shortcut, stage 2: the constraints active at the last answer that needed stage 2 or
   clarabel, solved as equalities (one KKT solve) and kept only if certified.
4. clarabel. Rows that hold everywhere in the box are dropped (exact); a row that no input in
   the box can meet proves the step infeasible at once (go to 5). clarabel then solves the dual
   of the QP restricted to a working set of constraints (those u_ref violates plus those active
   last time): min ½λᵀGλ - cᵀλ over λ >= 0, G = C_W H⁻¹ C_Wᵀ, a problem with |W| variables and
   no coupling rows, far cheaper per iteration than the primal with the whole box. The
   constraints clarabel reports active are polished exactly (one KKT solve) and certified; a
   constraint outside the working set that the answer violates joins it, and clarabel runs
   again. If certification fails, clarabel solves the full primal at tight tolerance (1e-10) and
   its active set is polished; an answer that still cannot be certified is applied with status
   ``uncertified`` (never ``solved``). If clarabel proves the working set infeasible (checked
   Farkas certificate), go to 5.
5. Infeasible: a documented fallback. Each row, scaled to a unit normal, gets a nonnegative
   slack s (a distance in input space) with penalty ½ρ‖s‖², ρ = 1e6, while the box stays hard;
   rows with no control authority (a ≈ 0) and rows that hold everywhere in the box are left out
   (neither can change u). That QP is always feasible. clarabel solves it (slacks scaled by √ρ so
   that every variable has unit weight; s >= 0 is implied), its answer is polished exactly on the
   rows it leaves violated and the box sides it holds; the previous step's fallback pattern is
   tried first when the last step was infeasible too. The answer is applied and the step is
   reported as ``infeasible``, with each row's remaining violation in ``slack``. (A violation
   below 1e-7 relative is round-off, and the step counts as solved.)

The filter never raises on numbers and never returns NaN: non-finite inputs give the fallback
``u = clip(0)`` with status ``invalid``.

The clarabel wrapper (``ClarabelQP``) takes any list of cone blocks over a fixed sparsity
pattern, so a second-order-cone row can join the nonnegative rows without changing the rest.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import clarabel
import numpy as np
from scipy import sparse

from .qp_exact import DUAL_TOL, FEAS_TOL, fallback_on_set

SHORTCUT = "shortcut"
SOLVED = "solved"
INFEASIBLE = "infeasible"
INVALID = "invalid"
UNCERTIFIED = "uncertified"  # clarabel's answer, applied, but its optimality could not be checked
STATUSES = (SHORTCUT, SOLVED, INFEASIBLE, INVALID, UNCERTIFIED)

_FEAS_TOL = FEAS_TOL
_SLACK_WEIGHT = 1e6
_ROUNDOFF_VIOLATION = 1e-7
_MAX_ROUNDS = 6  # working-set rounds before clarabel gets every constraint at once
_OK_STATUSES = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
_DUAL_INF = (clarabel.SolverStatus.DualInfeasible, clarabel.SolverStatus.AlmostDualInfeasible)
_PRIMAL_INF = (clarabel.SolverStatus.PrimalInfeasible,
               clarabel.SolverStatus.AlmostPrimalInfeasible)


@dataclass
class FilterResult:
    """What one filter step decided, and what it cost.

    ``active`` and ``slack`` are derived from the row margins A u - b only when read, so the
    1 kHz hot path does not pay for them."""

    u: np.ndarray
    status: str
    margin: np.ndarray  # A u - b per barrier row: >= 0 where the row holds
    b: np.ndarray
    time_us: float
    iterations: int = 0  # clarabel interior-point iterations spent on this step

    @property
    def active(self) -> np.ndarray:
        """Bool per row: the row holds with equality, so it shapes u."""
        return self.margin <= 1e-6 * (1.0 + np.abs(self.b))

    @property
    def slack(self) -> np.ndarray:
        """Per row, how much it is violated (nonzero only for infeasible steps)."""
        return np.maximum(-self.margin, 0.0)

    @property
    def ok(self) -> bool:
        return self.status in (SHORTCUT, SOLVED)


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


def _dual_qp(w: int) -> ClarabelQP:
    """min ½λᵀGλ - cᵀλ over λ >= 0 (as -λ + s = 0, s >= 0): only G and c change."""
    eye = np.eye(w, dtype=bool)
    return ClarabelQP(np.ones((w, w), bool), eye, [clarabel.NonnegativeConeT(w)],
                      P0=np.eye(w), A0=-np.eye(w), b0=np.zeros(w))


class SafetyFilter:
    """Minimally invasive CBF-QP filter for m inputs and k barrier rows."""

    def __init__(self, m: int, k: int, u_min, u_max, weights=None) -> None:
        self.m, self.k = m, k
        n_con = k + 2 * m
        self._C = np.zeros((n_con, m))  # [A; I; -I], A refreshed in place per QP
        self._C[k:k + m] = np.eye(m)
        self._C[k + m:] = -np.eye(m)
        self._d = np.zeros(n_con)  # [b; lo; -hi]
        self._live = np.ones(n_con, bool)
        self._all_idx = np.arange(n_con)
        self.set_box(u_min, u_max)
        self.W = np.ones(m) if weights is None else np.asarray(weights, float).copy()
        if self.W.shape != (m,) or np.any(self.W <= 0):
            raise ValueError("weights must be m positive numbers")
        self._P_diag = np.diag(self.W)
        self._Winv_col = (1.0 / self.W)[:, None]
        self._Pinv: np.ndarray | None = None  # per solve, general H only
        self._warm = np.zeros(0, int)  # constraints active at the last stage-2/clarabel answer
        self._fb_warm: tuple | None = None  # (rows violated, lower, upper) of the last fallback
        self._duals: dict[int, ClarabelQP] = {}
        self._primals: dict[tuple[int, bool], ClarabelQP] = {}
        self._relaxed: dict[tuple[int, bool], ClarabelQP] = {}
        self._iters = 0
        self._gap = self._d

    def set_box(self, u_min, u_max) -> None:
        m = self.m
        lo = np.array(u_min, float)
        hi = np.array(u_max, float)
        if lo.shape != (m,):
            lo = np.broadcast_to(lo, (m,)).copy()
        if hi.shape != (m,):
            hi = np.broadcast_to(hi, (m,)).copy()
        if not (math.isfinite(float(lo.sum() + hi.sum())) and (lo <= hi).all()):
            raise ValueError("input box must be finite with u_min <= u_max")
        self.lo, self.hi = lo, hi
        self._lo_tol, self._hi_tol = lo - 1e-12, hi + 1e-12
        self._mid, self._rad = 0.5 * (lo + hi), 0.5 * (hi - lo)  # row ranges over the box
        k = self.k
        self._d[k:k + m] = lo
        self._d[k + m:] = -hi

    # -- public -----------------------------------------------------------------------------
    def solve(self, u_ref, A, b, H: np.ndarray | None = None,
              use_shortcut: bool = True) -> FilterResult:
        """Filter u_ref through rows A u >= b and the box. H (m×m, SPD) overrides W.
        ``use_shortcut=False`` sends every problem to clarabel (benchmarks, cross-checks)."""
        t0 = time.perf_counter()
        m, k = self.m, self.k
        u_ref = np.asarray(u_ref, float).reshape(m)
        A = np.asarray(A, float).reshape(k, m)
        b = np.asarray(b, float).reshape(k)
        u0 = u_ref.clip(self.lo, self.hi) if H is None else u_ref
        margin = A @ u0 - b
        # Any NaN/inf in u_ref, A or b reaches u_ref or the margins (inf·0 is NaN): one check.
        if not math.isfinite(float(margin.sum() + u_ref.sum())) or (
                H is not None and not math.isfinite(float(H.sum()))):
            u = np.clip(np.zeros(m), self.lo, self.hi)
            return FilterResult(u, INVALID, np.zeros(k), np.zeros(k), _us(t0))
        general = H is not None
        easy = use_shortcut and (not general or self._in_box(u_ref))
        if easy and self._holds(margin, b):
            return FilterResult(u0, SHORTCUT, margin, b, _us(t0))  # stage 0
        self._iters = 0
        if general:
            P = 0.5 * (H + H.T)
            self._Pinv = None
        else:
            P = None
        if easy:
            found = self._project(u_ref, u0, margin, A, b, P)  # stage 1
            if found is not None:
                return FilterResult(found[0], SHORTCUT, found[1], b, _us(t0))
        # One layout for everything below: C = [A; I; -I], d = [b; lo; -hi], gap = C u_ref - d.
        C, d = self._C, self._d
        C[:k] = A
        d[:k] = b
        tol = _FEAS_TOL * (1.0 + np.abs(d))
        gap = C @ u_ref - d
        if use_shortcut and self._warm.size:  # stage 2
            u = self._certify(self._warm, u_ref, P, tol, gap)
            if u is not None:
                return FilterResult(u, SHORTCUT, A @ u - b, b, _us(t0))
        u, status = self._solve_qp(u_ref, A, b, P, tol, gap)
        return FilterResult(u, status, A @ u - b, b, _us(t0), self._iters)

    # -- helpers ----------------------------------------------------------------------------
    def _hinv(self, M: np.ndarray, P: np.ndarray | None) -> np.ndarray:
        """P⁻¹ M for the step's P (W when P is None)."""
        if P is None:
            return M * self._Winv_col
        if self._Pinv is None:
            self._Pinv = np.linalg.inv(P)
        return self._Pinv @ M

    def _in_box(self, u: np.ndarray) -> bool:
        return bool((u >= self._lo_tol).all() and (u <= self._hi_tol).all())

    @staticmethod
    def _holds(margin: np.ndarray, b: np.ndarray) -> bool:
        """All rows hold up to a relative round-off tolerance (scale computed only if needed)."""
        if margin.size == 0 or float(margin.min()) >= 0.0:
            return True
        return bool((margin >= -_FEAS_TOL * (1.0 + np.abs(b))).all())

    def _certify(self, S, u_ref, P, tol, gap):
        """The KKT point with the constraints S held with equality, if certified, else None."""
        C = self._C
        C_S = C[S]
        X = self._hinv(C_S.T, P)
        lam = _small_solve(C_S @ X, -gap[S])
        if lam is None or float(lam.min()) < -DUAL_TOL * (1.0 + float(np.abs(lam).max())):
            return None
        u = u_ref + X @ lam
        if ((C @ u - self._d) >= -tol).all():
            return u.clip(self.lo, self.hi)
        return None

    # -- stages -----------------------------------------------------------------------------
    def _project(self, u_ref, u0, margin, A, b, P) -> tuple[np.ndarray, np.ndarray] | None:
        """Stage 1: (u, A u - b) for the projection of u_ref onto the most violated row, else
        onto any other violated row, when it meets the box and every row; else None."""
        viol = b - A @ u_ref if u0 is not u_ref else -margin
        i = int(viol.argmax())
        a = A[i]
        Xa = a / self.W if P is None else self._hinv(a, P)
        den = float(a @ Xa)
        if den > 1e-14:
            u1 = u_ref + Xa * (float(viol[i]) / den)
            if self._in_box(u1):
                m1 = A @ u1 - b
                if self._holds(m1, b):
                    return u1, m1
        rows = np.flatnonzero(viol > 0.0)
        if rows.size < 2:
            return None
        X = self._hinv(A[rows].T, P)  # m × |rows|, all at once
        denom = (A[rows] * X.T).sum(1)
        if not bool((denom > 1e-14).all()):
            return None
        U = u_ref[:, None] + X * (viol[rows] / denom)
        ok = ((U - self._lo_tol[:, None] >= 0.0) & (U - self._hi_tol[:, None] <= 0.0)).all(0)
        if not ok.any():
            return None
        U = U[:, ok]
        M = A @ U - b[:, None]
        fine = (M + _FEAS_TOL * (1.0 + np.abs(b))[:, None] >= 0.0).all(0)
        if not fine.any():
            return None
        j = int(fine.argmax())
        return U[:, j], M[:, j]

    def _solve_qp(self, u_ref, A, b, P, tol, gap) -> tuple[np.ndarray, str]:
        C, d = self._C, self._d
        # A row that no input in the box meets proves the step infeasible: no QP needed.
        a_max = A @ self._mid + np.abs(A) @ self._rad - b
        if float(a_max.min()) < 0.0 and (a_max < -tol[:self.k]).any():
            return self._fallback(u_ref, A, b, P)
        want = gap < -tol
        if self._warm.size:
            want[self._warm] = True
        W = np.flatnonzero(want)
        if W.size == 0:  # u_ref meets everything (only when asked to skip the shortcuts)
            W = self._all_idx
        for _ in range(_MAX_ROUNDS):
            C_W = C[W]
            X = self._hinv(C_W.T, P)
            G = C_W @ X
            gW = gap[W]  # = C_W u_ref - d_W, the dual's linear term
            dual = self._duals.get(W.size)
            if dual is None:
                dual = self._duals[W.size] = _dual_qp(W.size)
            sol = dual.solve(P=G, q=gW)
            self._iters += sol.iterations
            status = sol.status
            if status not in _OK_STATUSES:
                if status in _DUAL_INF and _farkas(np.array(sol.x), C_W, d[W], self.lo, self.hi):
                    return self._fallback(u_ref, A, b, P)
                break
            x, z = sol.x, sol.z
            act = [i for i in range(W.size) if x[i] > z[i]]
            u, used, gap_u = self._polish(act, x, G, gW, X, u_ref, tol)
            if u is not None:
                self._warm = W[used]
                return u.clip(self.lo, self.hi), SOLVED
            if gap_u is None:
                break
            # u violates constraints outside W: they join the working set.
            grow = gap_u < -tol
            grow[W] = True
            W_new = np.flatnonzero(grow)
            if W_new.size == W.size:
                break
            W = W_new
        return self._rescue(u_ref, A, b, P, tol)

    def _polish(self, act, lam, G, gW, X, u_ref, tol):
        """Certify the KKT point on the active set ``act`` (positions in the working set).
        Returns (u, act_used, gap) when certified; (None, None, gap) when u violates some
        constraint (``gap`` = C u - d, for the caller's working set); (None, None, None) when
        no subset certifies. Degenerate vertices (dependent active rows, |act| > m) shed their
        smallest multipliers until the system is regular."""
        C, d = self._C, self._d
        order = None
        n = len(act)
        while n >= 0:
            S = act if order is None else order[:n]
            if not S:
                u = u_ref
            elif len(S) == 1:  # the common case, in plain floats
                i = S[0]
                g = float(G[i, i])
                lam1 = -float(gW[i]) / g if g > 1e-300 else -1.0
                u = u_ref + X[:, i] * lam1 if lam1 >= -DUAL_TOL * (1.0 + abs(lam1)) else None
            else:
                lam_S = _small_solve(G[S][:, S], -gW[S])
                if lam_S is None or float(lam_S.min()) < -DUAL_TOL * (
                        1.0 + float(np.abs(lam_S).max())):
                    u = None
                else:
                    u = u_ref + X[:, S] @ lam_S
            if u is not None:
                gap_u = C @ u - d
                if (gap_u >= -tol).all():
                    return u, S, gap_u
                if len(S) == len(act):
                    return None, None, gap_u
            if order is None:
                order = sorted(act, key=lambda i: -lam[i])
            n -= 1
        return None, None, None

    def _rescue(self, u_ref, A, b, P, tol) -> tuple[np.ndarray, str]:
        """clarabel on the full primal (every row that can bind, and the box) at tight
        tolerance, its active set polished; status ``uncertified`` if even that cannot be
        checked."""
        C, d = self._C, self._d
        a_min = A @ self._mid - np.abs(A) @ self._rad
        live = np.ones(len(d), bool)
        live[:self.k] = a_min < b  # rows that hold on the whole box cannot bind
        L = np.flatnonzero(live)
        key = (L.size, P is not None)
        qp = self._primals.get(key)
        if qp is None:
            qp = self._primals[key] = ClarabelQP(
                np.ones((self.m, self.m), bool), np.ones((L.size, self.m), bool),
                [clarabel.NonnegativeConeT(L.size)], tol=1e-10, P0=self._P_diag)
        Pm = self._P_diag if P is None else P
        sol = qp.solve(P=P, q=-Pm @ u_ref, A=-C[L], b=-d[L])
        self._iters += sol.iterations
        if sol.status in _PRIMAL_INF:
            return self._fallback(u_ref, A, b, P)
        x = np.array(sol.x)
        if x.shape != (self.m,) or not np.isfinite(x).all():
            return np.clip(u_ref, self.lo, self.hi), UNCERTIFIED
        z = np.array(sol.z)
        act = np.flatnonzero(z > np.array(sol.s))
        S = L[act]
        C_S = C[S]
        X = self._hinv(C_S.T, P)
        gap = C @ u_ref - d
        u, used, _ = self._polish(list(range(S.size)), z[act], C_S @ X, gap[S], X, u_ref,
                                  tol)
        if u is not None:
            self._warm = S[used]
            return u.clip(self.lo, self.hi), SOLVED
        return np.minimum(np.maximum(x, self.lo), self.hi), UNCERTIFIED

    def _fallback(self, u_ref, A, b, P) -> tuple[np.ndarray, str]:
        """Rows relaxed by slacks measured in input units (each row scaled to a unit normal),
        so the penalty means the same for every row however small its gradient."""
        norms = np.sqrt(np.einsum("ij,ij->i", A, A))
        a_min = A @ self._mid - np.abs(A) @ self._rad
        R = np.flatnonzero((norms > 1e-9) & (a_min < b))
        An = A[R] / norms[R, None]
        bn = b[R] / norms[R]
        Pm = self._P_diag if P is None else P
        lo, hi = self.lo, self.hi
        u = None
        if self._fb_warm is not None and self._fb_warm[0].size <= R.size:
            Sw, low, up = self._fb_warm
            if Sw.size == 0 or Sw.max() < R.size:
                found = fallback_on_set(Sw, low, up, Pm, u_ref, An, bn, lo, hi, _SLACK_WEIGHT,
                                        rounds=2)
                if found is not None:
                    u, self._fb_warm = found[0], found[1:]
        if u is None:
            u = self._fallback_clarabel(u_ref, An, bn, Pm, P is not None)
        margin = A @ u - b
        # A violation at round-off level is not an infeasible problem: call it solved.
        if (margin >= -_ROUNDOFF_VIOLATION * (1.0 + np.abs(b))).all():
            self._fb_warm = None
            return u, SOLVED
        return u, INFEASIBLE

    def _fallback_clarabel(self, u_ref, An, bn, Pm, general: bool) -> np.ndarray:
        m, kr = self.m, len(bn)
        n = m + kr
        key = (kr, general)
        qp = self._relaxed.get(key)
        sq = math.sqrt(_SLACK_WEIGHT)
        if qp is None:
            P_mask = np.zeros((n, n), bool)
            P_mask[:m, :m] = True
            P_mask[m:, m:] = np.eye(kr, dtype=bool)
            A_mask = np.zeros((kr + 2 * m, n), bool)
            A_mask[:kr, :m] = True
            A_mask[:kr, m:] = np.eye(kr, dtype=bool)
            A_mask[kr:, :m] = np.vstack([np.eye(m), np.eye(m)]).astype(bool)
            P0 = np.eye(n)
            P0[:m, :m] = Pm
            qp = self._relaxed[key] = ClarabelQP(P_mask, A_mask,
                                                 [clarabel.NonnegativeConeT(kr + 2 * m)], P0=P0)
            fb_A = np.zeros((kr + 2 * m, n))
            fb_A[:kr, m:] = -np.eye(kr) / sq  # An u + t/√ρ >= bn, t = √ρ s
            fb_A[kr:kr + m, :m] = np.eye(m)
            fb_A[kr + m:, :m] = -np.eye(m)
            qp.fb = (fb_A, P0, np.zeros(n), np.zeros(kr + 2 * m))  # refreshed in place
        Af, Pf, qf, bf = qp.fb
        Af[:kr, :m] = -An
        Pf[:m, :m] = Pm
        qf[:m] = -Pm @ u_ref
        bf[:kr] = -bn
        bf[kr:kr + m] = self.hi
        bf[kr + m:] = -self.lo
        sol = qp.solve(P=Pf if general else None, q=qf, A=Af, b=bf)
        self._iters += sol.iterations
        x = np.asarray(sol.x)
        if x.shape != (n,) or not np.isfinite(x).all():
            # cannot happen for a non-empty box; keep the promise of a finite u anyway
            self._fb_warm = None
            return np.clip(u_ref, self.lo, self.hi)
        uc = np.minimum(np.maximum(x[:m], self.lo), self.hi)
        z, s = np.asarray(sol.z), np.asarray(sol.s)
        S = np.flatnonzero(bn - An @ uc > 0.0)
        lower = z[kr + m:] > s[kr + m:]
        upper = z[kr:kr + m] > s[kr:kr + m]
        found = fallback_on_set(S, lower, upper, Pm, u_ref, An, bn, self.lo, self.hi,
                                _SLACK_WEIGHT)
        if found is None:
            self._fb_warm = None
            return uc
        self._fb_warm = found[1:]
        return found[0]


def _farkas(delta: np.ndarray, C_W: np.ndarray, d_W: np.ndarray, lo: np.ndarray,
            hi: np.ndarray) -> bool:
    """δ >= 0 proves that no u in the box meets C_W u >= d_W when d_Wᵀδ exceeds the largest
    value of δᵀC_W u over the box (a Farkas certificate, checked exactly here)."""
    if delta.shape != d_W.shape or not np.isfinite(delta).all():
        return False
    delta = np.maximum(delta, 0.0)
    c = C_W.T @ delta
    best = float(np.maximum(c * lo, c * hi).sum())
    gain = float(d_W @ delta)
    return gain - best > _FEAS_TOL * float(delta @ (1.0 + np.abs(d_W)))


def _small_solve(G: np.ndarray, c: np.ndarray) -> np.ndarray | None:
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


def _us(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e6


__all__ = ["DUAL_TOL", "STATUSES", "ClarabelQP", "FilterResult", "SafetyFilter"]
