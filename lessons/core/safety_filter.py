"""The CBF-QP safety filter, the one place where every lesson's QP is assembled and solved.

Problem, for an input u in R^m and k barrier rows:

    minimise   ½ (u - u_ref)ᵀ H (u - u_ref)
    subject to A u >= b            (one row per barrier: L_g h · u >= -α(h) - L_f h)
               u_min <= u <= u_max (hard input box)

H defaults to a fixed diagonal weight W, which makes u_ref the desired input u_des (eq. 3).
Lessons whose objective is a least-squares fit (lesson 5) pass their own H and u_ref. Inside,
the box is written as rows too, one data layout for everything: C = [A; I; -I], d = [b; lo; -hi],
C u >= d, filled in place each step.

Every answer called ``shortcut`` or ``solved`` is *certified*: it meets every row and the box
(to 1e-9 relative), and it is the exact optimum of a relaxation, or it carries nonnegative
multipliers on the constraints it holds with equality, solved as one small KKT system
(u = u_ref + H⁻¹C_Sᵀλ, (C_S H⁻¹ C_Sᵀ) λ = d_S - C_S u_ref). Either way it is the optimum up to
the round-off of that solve; tested to 1e-8 against quadprog and exhaustive enumeration on
random QPs and on every lesson's recorded QPs (``tests/test_filter_recorded.py``).

Solving order, every step:
1. Exact shortcut, stage 0: the box-only optimum (clip of u_ref when H is diagonal; u_ref itself,
   if inside the box, for a general H). If it meets every row, it is the optimum.
2. Exact shortcut, stage 1: the optimum of one row and the box. For m = 1 every row bounds u
   from one side, so the clip of u_ref to the intersection is the optimum outright (or the step
   is infeasible). For a diagonal H, the projection onto the row most violated at the clipped
   u_ref *within the box* (u(ν) = clip(u_ref + νW⁻¹a), ν found by walking the breakpoints of
   a·u(ν)). For a general H, the H-projection onto that row, if it lands in the box. A
   relaxation's optimum that meets every row is the optimum.
3. Exact shortcut, stage 2: the constraints active at the last answer that needed clarabel (or
   this stage), solved as equalities and kept only if certified; then the H-projection of
   u_ref onto each other violated row, kept if it lands in the box and meets every row.
4. clarabel, on the dual of the QP restricted to a working set W of constraints (those u_ref
   violates, those active last time, those that stage 2's candidate violated):
   min ½λᵀGλ + (C_W u_ref - d_W)ᵀλ over λ >= 0, G = C_W H⁻¹ C_Wᵀ, Jacobi-scaled. It has |W|
   variables and no coupling rows, far cheaper per iteration than the primal with the whole
   box. clarabel only has to tell the active constraints apart (tolerance 1e-6): they are
   polished and certified as in stage 2 (dependent active rows at a degenerate vertex shed
   their smallest multipliers). A constraint outside W that the answer violates joins W and
   clarabel runs again (but first, a row that no input in the box meets proves the step
   infeasible; after an infeasible step that is checked before any QP). A Farkas certificate,
   checked from clarabel's unbounded dual, also proves the step infeasible (go to 5). If
   certification fails, clarabel solves the full primal at tolerance 1e-10 and its active set
   is polished; an answer that still cannot be certified is applied with status
   ``uncertified``, never ``solved``.
5. Infeasible: a documented fallback. Each row, scaled to a unit normal, gets a nonnegative
   slack s (a distance in input space) with penalty ½ρ‖s‖², ρ = 1e6, while the box stays hard;
   rows with no control authority (a ≈ 0) are left out (no u changes them). That QP is always
   feasible; with s = λ/ρ eliminated (s >= 0 is implied) it is step 4's dual with ρ⁻¹ added on
   the row multipliers, so it is solved and certified the same way (warm-started from the last
   infeasible step's active set). Should that fail, a semismooth Newton iteration on the
   primal (violated rows and held box sides, from the clipped u_ref, then from clarabel's
   answer to the primal in (u, √ρ s)) finds and certifies it. The
   answer is applied and the step is reported as ``infeasible``, with each row's remaining
   violation in ``slack``. (A violation below 1e-7 relative is round-off, and the step counts
   as solved.)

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

SHORTCUT = "shortcut"
SOLVED = "solved"
INFEASIBLE = "infeasible"
INVALID = "invalid"
UNCERTIFIED = "uncertified"  # clarabel's answer, applied, but its optimality could not be checked
STATUSES = (SHORTCUT, SOLVED, INFEASIBLE, INVALID, UNCERTIFIED)

_FEAS_TOL = 1e-9  # relative primal tolerance: C u - d >= -_FEAS_TOL (1 + |d|) "holds"
DUAL_TOL = 1e-9  # relative multiplier tolerance: λ >= -DUAL_TOL (1 + max |λ|)
_SLACK_WEIGHT = 1e6
_ROUNDOFF_VIOLATION = 1e-7
_MAX_ROUNDS = 6
_DUAL_TOL_IPM = 1e-6  # working-set rounds before clarabel gets every constraint at once
_OK_STATUSES = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
_DUAL_INF = (clarabel.SolverStatus.DualInfeasible, clarabel.SolverStatus.AlmostDualInfeasible)
_PRIMAL_INF = (clarabel.SolverStatus.PrimalInfeasible,
               clarabel.SolverStatus.AlmostPrimalInfeasible)
_INFEASIBLE = object()  # marker: infeasibility proven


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


def _dual_qp(w: int) -> ClarabelQP:
    """min ½λᵀGλ - cᵀλ over λ >= 0 (as -λ + s = 0, s >= 0): only G and c change. clarabel
    only has to tell the active constraints apart (the polish makes the answer exact), so
    1e-6 is enough; a wrong call costs a polish that fails, never a wrong answer."""
    eye = np.eye(w, dtype=bool)
    return ClarabelQP(np.ones((w, w), bool), eye, [clarabel.NonnegativeConeT(w)],
                      tol=_DUAL_TOL_IPM, P0=np.eye(w), A0=-np.eye(w), b0=np.zeros(w))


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
        self._hint: np.ndarray | None = None
        self._warm_first = False  # the last hard step needed stage 2 or clarabel
        self._was_infeasible = self._prev_infeasible = False
        self._fb_warm = np.zeros(0, int)  # constraints active at the last fallback answer
        self._Cr = self._C.copy()  # the fallback's layout: unit-normal rows, then the box
        self._dr = np.zeros(n_con)
        self._reg = np.zeros(n_con)
        self._reg[:k] = 1.0 / _SLACK_WEIGHT
        self._duals: dict[int, ClarabelQP] = {}
        self._primals: dict[tuple[int, bool], ClarabelQP] = {}
        self._relaxed: dict[tuple[int, bool], ClarabelQP] = {}
        self._iters = 0
        self._gap = self._d
        self._cone_qps: dict[int, object] = {}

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
    def enforce(self, u_ref, rows, H: np.ndarray | None = None, cone=None) -> FilterResult:
        """Filter u_ref through what the barrier objects gave: ``rows`` (``Row`` and
        ``RowBlock`` objects, stacked in order into A u >= b) and an optional ``cone``
        (a ``QuadraticCone``). The one place where a lesson's QP is assembled."""
        from .barriers import stack  # barriers import nothing from here; kept lazy anyway

        A, b = stack(rows) if len(rows) else (np.zeros((0, self.m)), np.zeros(0))
        return self.solve(u_ref, A, b, H=H, cone=cone)

    def solve(self, u_ref, A, b, H: np.ndarray | None = None,
              use_shortcut: bool = True, cone=None) -> FilterResult:
        """Filter u_ref through rows A u >= b and the box. H (m×m, SPD) overrides W.
        ``use_shortcut=False`` sends every problem to clarabel (benchmarks, cross-checks).
        ``cone``: a ``QuadraticCone`` that u must also meet (``cone.py``; diagonal W only)."""
        t0 = time.perf_counter()
        if cone is not None:
            return self._solve_cone(u_ref, A, b, H, cone, use_shortcut, t0)
        m, k = self.m, self.k
        u_ref = np.asarray(u_ref, float).reshape(m)
        A = np.asarray(A, float).reshape(k, m)
        b = np.asarray(b, float).reshape(k)
        general = H is not None
        C, d = self._C, self._d
        self._prev_infeasible, self._was_infeasible = self._was_infeasible, False
        if use_shortcut:
            u0 = u_ref if general else u_ref.clip(self.lo, self.hi)
            margin = A @ u0 - b
            finite = math.isfinite(float(margin.sum() + u_ref.sum()))
        else:
            C[:k] = A
            d[:k] = b
            gap = C @ u_ref - d
            finite = math.isfinite(float(gap.sum()))
        # Any NaN/inf in u_ref, A or b reaches the sum (inf·0 is NaN): one check.
        if not finite or (general and not math.isfinite(float(H.sum()))):
            u = np.clip(np.zeros(m), self.lo, self.hi)
            return FilterResult(u, INVALID, np.zeros(k), np.zeros(k), _us(t0))
        self._iters = 0
        if general:
            P = 0.5 * (H + H.T)
            self._Pinv = None
        else:
            P = None
        if use_shortcut:
            easy = not general or self._in_box(u_ref)
            if easy and self._holds(margin, b):
                return FilterResult(u0, SHORTCUT, margin, b, _us(t0))  # stage 0
            if m == 1:  # the feasible set is an interval: its clip is the optimum
                u = self._interval(u_ref, A, b)
                if u is None:
                    u = self._interval_fallback(u_ref, A, b, P)
                    return FilterResult(u, *self._fallback_status(u, A, b), _us(t0))
                margin = A @ u - b
                if self._holds(margin, b):
                    return FilterResult(u, SHORTCUT, margin, b, _us(t0))
            if self._prev_infeasible and self._row_impossible(A, b, None):
                # infeasible steps come in runs: a row that nothing in the box meets proves
                # this one infeasible too, before any shortcut or QP is tried
                u, status = self._fallback(u_ref, A, b, P)
                return FilterResult(u, status, A @ u - b, b, _us(t0), self._iters)
            # Stage 1 first, unless the last step that got past it needed stage 2 or clarabel:
            # active sets persist from step to step, so then stage 2 is tried first.
            if easy and not self._warm_first:
                found = (self._project_one(u_ref, u0, margin, A, b, P) if general
                         else self._project_box(u_ref, u0, margin, A, b))  # stage 1
                if found is not None:
                    return FilterResult(found[0], SHORTCUT, found[1], b, _us(t0))
            # One layout from here on: C = [A; I; -I], d = [b; lo; -hi], gap = C u_ref - d.
            C[:k] = A
            d[:k] = b
            gap = C @ u_ref - d
        tol = _FEAS_TOL * (1.0 + np.abs(d))
        self._hint = None
        if use_shortcut:
            if self._warm.size:  # stage 2
                u = self._certify(self._warm, u_ref, P, (C, d, tol, gap, None))
                if u is not None:
                    self._warm_first = True
                    return FilterResult(u, SHORTCUT, A @ u - b, b, _us(t0))
            if easy and self._warm_first:
                found = (self._project_one(u_ref, u0, margin, A, b, P) if general
                         else self._project_box(u_ref, u0, margin, A, b))  # stage 1
                if found is not None:
                    self._warm_first = False
                    return FilterResult(found[0], SHORTCUT, found[1], b, _us(t0))
            if easy:
                found = self._project_rest(u_ref, gap, A, b, P, tol)  # stage 1, other rows
                if found is not None:
                    self._warm_first = False
                    return FilterResult(found[0], SHORTCUT, found[1], b, _us(t0))
            self._warm_first = True
        u, status = self._solve_qp(u_ref, A, b, P, tol, gap, use_shortcut)
        return FilterResult(u, status, A @ u - b, b, _us(t0), self._iters)

    def _solve_cone(self, u_ref, A, b, H, cone, use_shortcut, t0) -> FilterResult:
        """Rows, box and one quadratic cone: ``cone.ConeQP`` (its shortcuts, then clarabel
        with a second-order cone block beside the nonnegative rows)."""
        if H is not None:
            raise ValueError("a cone constraint needs the filter's diagonal weight, not H")
        m, k = self.m, self.k
        u_ref = np.asarray(u_ref, float).reshape(m)
        A = np.asarray(A, float).reshape(k, m)
        b = np.asarray(b, float).reshape(k)
        p = cone.M.shape[0]
        if not (math.isfinite(float(u_ref.sum() + A.sum() + b.sum() + cone.s0 + cone.g.sum()
                                    + cone.y0.sum() + cone.M.sum()))):
            u = np.clip(np.zeros(m), self.lo, self.hi)
            return FilterResult(u, INVALID, np.zeros(k), np.zeros(k), _us(t0))
        qp = self._cone_qps.get(p)
        if qp is None:
            from .cone import ConeQP  # cone.py builds on this module's ClarabelQP

            qp = self._cone_qps[p] = ConeQP(m, k, p)
        u, status = qp.solve(u_ref, self.W, A, b, self.lo, self.hi, cone,
                             shortcut=use_shortcut)
        self._prev_infeasible, self._was_infeasible = self._was_infeasible, status == INFEASIBLE
        return FilterResult(u, status, A @ u - b, b, _us(t0))

    def _interval(self, u_ref, A, b) -> np.ndarray | None:
        """m = 1: every row bounds u from one side. The clip of u_ref to the intersection, or
        None when the interval is empty (the step is infeasible)."""
        lo, hi = float(self.lo[0]), float(self.hi[0])
        for a, bi in zip(A[:, 0].tolist(), b.tolist(), strict=True):
            if a > 0.0:
                lo = max(lo, bi / a)
            elif a < 0.0:
                hi = min(hi, bi / a)
            elif bi > _FEAS_TOL * (1.0 + abs(bi)):
                return None
        if lo > hi + _FEAS_TOL * (1.0 + abs(hi)):
            return None
        r = float(u_ref[0])
        return np.array([min(max(r, lo), hi) if lo <= hi else hi])

    # -- helpers ----------------------------------------------------------------------------
    def _interval_fallback(self, u_ref, A, b, P) -> np.ndarray:
        """m = 1: the fallback in closed form. Unit-normal rows are bounds u >= L_i or
        u <= U_i; the penalised objective's derivative w(u - r) - ρΣ(L_i - u)₊ + ρΣ(u - U_i)₊
        is piecewise linear and increasing, so its zero is found between breakpoints, and the
        clip of that to the box is the optimum."""
        w = float(self.W[0]) if P is None else float(P[0, 0])
        r, rho = float(u_ref[0]), _SLACK_WEIGHT
        lower, upper = [], []
        for a, bi in zip(A[:, 0].tolist(), b.tolist(), strict=True):
            if a > 1e-9:
                lower.append(bi / a)
            elif a < -1e-9:
                upper.append(bi / a)

        def deriv(u):
            val = w * (u - r)
            for lb in lower:
                if u < lb:
                    val -= rho * (lb - u)
            for ub in upper:
                if u > ub:
                    val += rho * (u - ub)
            return val

        # The zero is where the derivative changes sign; it is linear between breakpoints
        # (and beyond the outermost ones), so two values fix it on each piece.
        points = sorted([r, *lower, *upper])
        vals = [deriv(x) for x in points]
        if vals[0] >= 0.0:
            x0, x1 = points[0] - 1.0, points[0]
        elif vals[-1] < 0.0:
            x0, x1 = points[-1], points[-1] + 1.0
        else:
            j = next(i for i, v in enumerate(vals) if v >= 0.0)
            x0, x1 = points[j - 1], points[j]
        v0, v1 = deriv(x0), deriv(x1)
        u = x0 if v1 == v0 else x0 - v0 * (x1 - x0) / (v1 - v0)
        return np.array([min(max(u, float(self.lo[0])), float(self.hi[0]))])

    def _fallback_status(self, u, A, b) -> tuple[str, np.ndarray, np.ndarray]:
        """(status, margin, b) for a fallback answer."""
        margin = A @ u - b
        # A violation at round-off level is not an infeasible problem: call it solved.
        if (margin >= -_ROUNDOFF_VIOLATION * (1.0 + np.abs(b))).all():
            return SOLVED, margin, b
        self._was_infeasible = True
        return INFEASIBLE, margin, b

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

    def _certify(self, S, u_ref, P, lay):
        """The KKT point with the constraints S held with equality, if certified, else None.
        ``lay`` = (C, d, tol, gap, reg): the constraint layout, its tolerances, C u_ref - d, and
        the fallback's ρ⁻¹ on the row multipliers (None for the QP itself). When the point is
        computed but violates constraints, they are kept in ``self._hint`` for clarabel."""
        C, d, tol, gap, reg = lay
        C_S = C[S]
        X = self._hinv(C_S.T, P)
        G = C_S @ X
        if reg is not None:
            G.flat[::len(S) + 1] += reg[S]
        lam = _small_solve(G, -gap[S])
        if lam is None or not _nonnegative(lam):
            return None
        u = u_ref + X @ lam
        g = C @ u - d
        if reg is not None:
            g[S] += reg[S] * lam
        bad = g < -tol
        if not bad.any():
            return u.clip(self.lo, self.hi)
        self._hint = bad
        return None

    # -- stages -----------------------------------------------------------------------------
    def _project_one(self, u_ref, u0, margin, A, b, P) -> tuple[np.ndarray, np.ndarray] | None:
        """Stage 1: (u, A u - b) for the projection of u_ref onto the most violated row, when
        it meets the box and every row; else None."""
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
        return None

    def _project_box(self, u_ref, u0, margin, A, b) -> tuple[np.ndarray, np.ndarray] | None:
        """Stage 1 for a diagonal weight: the exact optimum over the box and the single row
        most violated at the clipped u_ref, in plain floats. With W diagonal it is
        u(ν) = clip(u_ref + ν W⁻¹a) for the ν >= 0 at which a·u(ν) = b; a·u(ν) is piecewise
        linear and nondecreasing, so ν comes from walking its breakpoints. It is the optimum
        of a relaxation, so when it meets every row it is the optimum."""
        i = int(margin.argmin())
        a = A[i].tolist()
        bi = float(b[i])
        r, lo, hi, w = u_ref.tolist(), self.lo.tolist(), self.hi.tolist(), self.W.tolist()
        u = u0.tolist()
        phi = sum(aj * uj for aj, uj in zip(a, u, strict=True))
        slope = 0.0
        events = []
        for j, aj in enumerate(a):
            if aj == 0.0:
                continue
            dj = aj / w[j]
            t_in = ((lo[j] if dj > 0 else hi[j]) - r[j]) / dj  # enters the box
            t_out = ((hi[j] if dj > 0 else lo[j]) - r[j]) / dj  # reaches the far side
            if t_out <= 0.0:
                continue  # held at the far side from the start
            if t_in > 0.0:
                events.append((t_in, aj * dj))
            else:
                slope += aj * dj
            events.append((t_out, -aj * dj))
        events.sort()
        nu = 0.0
        target = None
        for t, dslope in events:
            reach = phi + slope * (t - nu)
            if reach >= bi and slope > 0.0:
                target = nu + (bi - phi) / slope
                break
            phi, nu = reach, t
            slope += dslope
        if target is None:
            if slope <= 0.0:
                return None  # the row cannot be met inside the box (found again later)
            target = nu + (bi - phi) / slope
        u1 = np.array([min(max(rj + target * aj / wj, lj), hj)
                       for rj, aj, wj, lj, hj in zip(r, a, w, lo, hi, strict=True)])
        m1 = A @ u1 - b
        return (u1, m1) if self._holds(m1, b) else None

    def _project_rest(self, u_ref, gap, A, b, P, tol) -> tuple[np.ndarray, np.ndarray] | None:
        """Stage 1 for the other violated rows, all at once."""
        rows = np.flatnonzero(gap[:self.k] < 0.0)
        if rows.size < 2:
            return None
        X = self._hinv(A[rows].T, P)  # m × |rows|
        denom = (A[rows] * X.T).sum(1)
        if not bool((denom > 1e-14).all()):
            return None
        U = u_ref[:, None] - X * (gap[rows] / denom)
        ok = ((U - self._lo_tol[:, None] >= 0.0) & (U - self._hi_tol[:, None] <= 0.0)).all(0)
        if not ok.any():
            return None
        U = U[:, ok]
        M = A @ U - b[:, None]
        fine = (M + tol[:self.k, None] >= 0.0).all(0)
        if not fine.any():
            return None
        j = int(fine.argmax())
        return U[:, j], M[:, j]

    def _solve_qp(self, u_ref, A, b, P, tol, gap, use_shortcut) -> tuple[np.ndarray, str]:
        lay = (self._C, self._d, tol, gap, None)
        if self._prev_infeasible and not use_shortcut and self._row_impossible(A, b, tol):
            return self._fallback(u_ref, A, b, P)  # infeasible steps come in runs
        found = self._working_set(u_ref, P, lay, self._warm, A, b)
        if found is _INFEASIBLE:
            return self._fallback(u_ref, A, b, P)
        if found is not None:
            self._warm = found[1]
            return found[0], SOLVED
        return self._rescue(u_ref, A, b, P, tol)

    def _working_set(self, u_ref, P, lay, warm, A, b):
        """clarabel on the dual of the problem restricted to a working set W, polished and
        certified; constraints the answer violates join W for another round. Returns (u, S)
        with S the certified active set, ``_INFEASIBLE`` when infeasibility is proven, or None
        when clarabel or the certificate fails."""
        C, d, tol, gap, reg = lay
        want = gap < -tol
        if self._hint is not None:  # what the warm active set's answer violated
            want |= self._hint
            self._hint = None
        if warm.size:
            want[warm] = True
        W = want.nonzero()[0]
        if W.size == 0:  # u_ref meets everything (only when asked to skip the shortcuts):
            W = np.array([int(gap.argmin())])  # clarabel still decides, on the tightest one
        checked = reg is not None or self._prev_infeasible
        for _ in range(_MAX_ROUNDS):
            w = W.size
            C_W = C[W]
            X = self._hinv(C_W.T, P)
            G = C_W @ X
            if reg is not None:
                G.flat[::w + 1] += reg[W]
            Gl, gl = G.tolist(), gap[W].tolist()  # gap[W] = C_W u_ref - d_W: the linear term
            dual = self._duals.get(w)
            if dual is None:
                dual = self._duals[w] = _dual_qp(w)
            # Jacobi scaling (each constraint to unit P⁻¹-norm) saves ~2 iterations; a row with
            # no gradient keeps scale 1 (it is infeasible or irrelevant, and clarabel says so).
            # The few numbers go to clarabel as plain floats, upper triangle in CSC order.
            sc = [1.0 / math.sqrt(Gl[i][i]) if Gl[i][i] > 1e-300 else 1.0 for i in range(w)]
            sol = dual.solve_lists(
                [Gl[i][j] * sc[i] * sc[j] for j in range(w) for i in range(j + 1)],
                [gl[i] * sc[i] for i in range(w)])
            self._iters += sol.iterations
            status = sol.status
            if status not in _OK_STATUSES:
                if status in _DUAL_INF and reg is None and _farkas(
                        np.array(sol.x) * sc, C_W, d[W], self.lo, self.hi):
                    return _INFEASIBLE
                return None
            x, z = sol.x, sol.z
            act = [i for i in range(W.size) if x[i] > z[i]]
            u, used, gap_u = self._polish(act, x, G, Gl, gl, X, u_ref, lay, W)
            if u is not None:
                return u.clip(self.lo, self.hi), W[used]
            if gap_u is None:
                return None
            if not checked:  # before clarabel runs again, the few-µs proof of infeasibility
                checked = True
                if self._row_impossible(A, b, tol):
                    return _INFEASIBLE
            # u violates constraints outside W: they join the working set.
            grow = gap_u < -tol
            grow[W] = True
            W_new = grow.nonzero()[0]
            if W_new.size == W.size:
                return None
            W = W_new
        return None

    def _row_impossible(self, A, b, tol) -> bool:
        """Some row that no input in the box meets: the step is infeasible, no QP needed."""
        t = _FEAS_TOL * (1.0 + np.abs(b)) if tol is None else tol[:self.k]
        return bool((A @ self._mid + np.abs(A) @ self._rad - b < -t).any())

    def _polish(self, act, lam, G, Gl, gl, X, u_ref, lay, W):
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
                lam_S = _small_solve(G[S][:, S], -np.array([gl[i] for i in S]))
                good = lam_S is not None and _nonnegative(lam_S)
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
        G = C_S @ X
        u, used, _ = self._polish(list(range(S.size)), z[act], G, G.tolist(), gap[S].tolist(),
                                  X, u_ref, (C, d, tol, gap, None), S)
        if u is not None:
            self._warm = S[used]
            return u.clip(self.lo, self.hi), SOLVED
        return np.minimum(np.maximum(x, self.lo), self.hi), UNCERTIFIED

    def _fallback(self, u_ref, A, b, P) -> tuple[np.ndarray, str]:
        """Rows relaxed by slacks measured in input units (each row scaled to a unit normal),
        so the penalty means the same for every row however small its gradient. With s = λ/ρ
        eliminated, this is the QP's own dual plus ρ⁻¹ on the row multipliers, solved by the
        same working-set path and certificate (rows with no gradient become 0 >= -1)."""
        k = self.k
        norms = np.sqrt(np.einsum("ij,ij->i", A, A))
        keep = norms > 1e-9
        inv = np.divide(1.0, norms, out=np.zeros(k), where=keep)
        Cr, dr = self._Cr, self._dr
        Cr[:k] = A * inv[:, None]
        dr[:k] = np.where(keep, b * inv, -1.0)
        dr[k:] = self._d[k:]
        tol = _FEAS_TOL * (1.0 + np.abs(dr))
        gap = Cr @ u_ref - dr
        lay = (Cr, dr, tol, gap, self._reg)
        self._hint = None
        u = self._certify(self._fb_warm, u_ref, P, lay) if self._fb_warm.size else None
        if u is None:
            found = self._working_set(u_ref, P, lay, self._fb_warm, A, b)
            if found is not None:
                u, self._fb_warm = found
            else:  # the primal, Newton-polished: from the clipped u_ref first, then clarabel's
                An, bn = Cr[:k][keep], dr[:k][keep]
                Pm = self._P_diag if P is None else P
                u0 = u_ref.clip(self.lo, self.hi)
                u = _penalised_newton(np.flatnonzero(bn - An @ u0 > 0.0), u_ref < self.lo,
                                      u_ref > self.hi, Pm, u_ref, An, bn, self.lo, self.hi,
                                      _SLACK_WEIGHT)
                if u is None:
                    u = self._fallback_clarabel(u_ref, An, bn, Pm, P is not None)
        return u, self._fallback_status(u, A, b)[0]

    def _fallback_clarabel(self, u_ref, An, bn, Pm, general: bool) -> np.ndarray:
        """The fallback as a primal QP in (u, t), t = √ρ s, for when the dual path fails
        (nearly dependent rows under an ill-conditioned H), polished in the primal."""
        m, kr = self.m, len(bn)
        n = m + kr
        key = (kr, general)
        qp = self._relaxed.get(key)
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
                                                 [clarabel.NonnegativeConeT(kr + 2 * m)],
                                                 P0=P0)
            fb_A = np.zeros((kr + 2 * m, n))
            fb_A[:kr, m:] = -np.eye(kr) / math.sqrt(_SLACK_WEIGHT)  # An u + t/√ρ >= bn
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
        x = np.array(sol.x)
        if x.shape != (n,) or not np.isfinite(x).all():
            # cannot happen for a non-empty box; keep the promise of a finite u anyway
            return np.clip(u_ref, self.lo, self.hi)
        uc = np.minimum(np.maximum(x[:m], self.lo), self.hi)
        z, s = np.array(sol.z), np.array(sol.s)
        u = _penalised_newton(np.flatnonzero(bn - An @ uc > 0.0), z[kr + m:] > s[kr + m:],
                              z[kr:kr + m] > s[kr:kr + m], Pm, u_ref, An, bn, self.lo,
                              self.hi, _SLACK_WEIGHT)
        return uc if u is None else u


def _penalised_newton(S: np.ndarray, lower: np.ndarray, upper: np.ndarray, P: np.ndarray,
                      r: np.ndarray, An: np.ndarray, bn: np.ndarray, lo: np.ndarray,
                      hi: np.ndarray, rho: float, rounds: int = 8):
    """The fallback's optimum  min ½(u-r)ᵀP(u-r) + ½ρ Σ max(0, bn_i - An_i u)²  over the box,
    in the primal, from a guess of the rows S left violated and the box sides held (bool masks
    ``lower``, ``upper``). The objective is C¹ and piecewise quadratic, so a guess fixes one
    linear system; the answer is certified when every row in S is violated (or just met), every
    other row holds, free inputs lie in the box and the gradient pushes each held input
    outwards. A failed guess is corrected from its own answer (a semismooth Newton step) for a
    few ``rounds``. Returns u, or None when nothing certifies."""
    scale = _FEAS_TOL * (1.0 + np.abs(bn))
    lo_t, hi_t = lo - _FEAS_TOL * (1 + np.abs(lo)), hi + _FEAS_TOL * (1 + np.abs(hi))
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


def _nonnegative(lam: np.ndarray) -> bool:
    """Multipliers >= 0 up to round-off relative to the largest."""
    vals = lam.tolist()
    return min(vals) >= -DUAL_TOL * (1.0 + max(abs(v) for v in vals))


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
