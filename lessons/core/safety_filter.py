"""The CBF-QP safety filter, the one place where every lesson's QP is assembled and solved.

Problem, for an input u in R^m and k barrier rows:

    minimise   ½ (u - u_ref)ᵀ H (u - u_ref)
    subject to A u >= b            (one row per barrier: L_g h · u >= -α(h) - L_f h)
               u_min <= u <= u_max (hard input box)

H defaults to a fixed diagonal weight W, which makes u_ref the desired input u_des (eq. 3).
Lessons whose objective is a least-squares fit (lesson 5) pass their own H and u_ref; only its
upper triangle is read, as LAPACK's Cholesky reads it. Inside, the box is written as rows too,
one data layout for everything: C = [A; I; -I], d = [b; lo; -hi], C u >= d, filled in place
each step (for a general H from the start: C u_ref - d decides stage 0 in one product).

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
   this stage), solved as equalities (Cholesky solves) and kept only if certified; a failed
   guess is corrected up to three times, one constraint at a time (the most negative
   multiplier leaves, else the most violated constraint joins), then from the warm set again
   all at once on the Gram matrix of every constraint (negative multipliers leave, violated
   constraints join: a primal-dual active-set iteration; once the count of wrong
   constraints stops falling, only the lowest-numbered one changes side, the Júdice–Pires
   safeguard against cycling; a constraint that has lost its gradient leaves, and dependent
   constraints, whose Gram matrix is singular, get nearly least-norm multipliers from a
   1e-12 shift of its diagonal; up to 16 guesses), each final guess certified in full from u
   itself; then the H-projection of u_ref onto each other violated row, kept if it lands in
   the box and meets every row.
4. clarabel, on the dual of the QP restricted to a working set W of constraints (those u_ref
   violates, those active last time, those that stage 2's candidate violated):
   min ½λᵀGλ + (C_W u_ref - d_W)ᵀλ over λ >= 0, G = C_W H⁻¹ C_Wᵀ, Jacobi-scaled. It has |W|
   variables and no coupling rows, far cheaper per iteration than the primal with the whole
   box. clarabel only has to tell the active constraints apart (tolerance 1e-6): they are
   polished and certified as in stage 2 (dependent active rows at a degenerate vertex shed
   their smallest multipliers). A constraint outside W that the answer violates joins W and
   clarabel runs again. A row that no input in the box meets proves the step infeasible (go
   to 5) for a few µs: checked where stage 2's warm guess first fails (after an infeasible
   step, before stage 1; without the shortcuts, before clarabel runs a second time). A Farkas
   certificate, checked from clarabel's unbounded dual, also proves the step infeasible (go to
   5); after an infeasible step, once stage 2 has failed, so does one built from the
   fallback's own answer (its slacks as the multipliers), so that inside a run of infeasible
   steps clarabel is not needed for rows that each can hold but not all at once. If
   certification fails, clarabel solves the full primal at tolerance 1e-10 and its active set
   is polished; an answer that still cannot be certified is applied with status
   ``uncertified``, never ``solved`` (unless the least violation of the rows over the box,
   an LP, is beyond round-off: then the step is infeasible, go to 5).
5. Infeasible: a documented fallback. Each row, scaled to a unit normal, gets a nonnegative
   slack s (a distance in input space) with penalty ½ρ‖s‖², ρ = 1e6, while the box stays hard;
   rows with no control authority (a ≈ 0) are left out (no u changes them). That QP is always
   feasible; with s = λ/ρ eliminated (s >= 0 is implied) it is step 4's dual with ρ⁻¹ added on
   the row multipliers, so it is certified the same way: first from guessed active sets (the
   box vertex where the row least met over the box comes closest to holding: the sides it
   holds and the rows it violates; and the last fallback's, tried first when the last step was
   infeasible too), each corrected as in stage 2 (up to 32 guesses, as the safeguard's single
   changes take more of them; the box
   sides held are set exactly, and the certificate allows the round-off of u's large terms,
   λ being ρ times a slack), then by the working-set path with clarabel. Should that fail, a
   semismooth Newton iteration on the primal (violated rows and held box sides, from the
   clipped u_ref, then from clarabel's answer to the primal in (u, √ρ s)) finds and certifies
   it. The answer is applied and the step is reported as ``infeasible``, with each row's
   remaining violation in ``slack``. (A violation below 1e-7 relative is round-off, and the
   step counts as solved.)

The filter never raises on numbers and never returns NaN: non-finite inputs give the fallback
``u = clip(0)`` with status ``invalid``.

Where each part lives: ``filter_result`` (statuses, tolerances, the result), ``shortcuts``
(stage 1 and the m = 1 closed forms, in plain floats for m = 1), ``kkt`` (certifying an active
set, infeasibility proofs, the fallback's Newton polish), ``clarabel_qp`` (the solver over a
fixed sparsity pattern; it takes any list of cone blocks, so a second-order-cone row can join
the nonnegative rows; the working-set duals, one per size, are built once per thread and
shared by its filters), ``cone`` (a quadratic cone beside the rows: lesson 4's discrete energy
condition, its exact projection and its clarabel second-order-cone block), ``fallback``
(stage 5, the infeasible step's relaxed QP), and here the ``SafetyFilter`` that runs the
stages in order, keeps what carries over between steps (warm active sets, the last step's
infeasibility) and assembles the rows barrier objects give (``enforce``).
"""

from __future__ import annotations

import math
import time

import clarabel
import numpy as np
from scipy.linalg.lapack import dposv

from .barriers import Row, stack
from .clarabel_qp import (
    DUAL_INFEASIBLE,
    OK,
    PRIMAL_INFEASIBLE,
    ClarabelQP,
    least_violation,
    shared_dual_qp,
)
from .cone import ConeQP
from .fallback import FallbackStage
from .filter_result import (
    BAD,
    DUAL_TOL,
    FEAS_TOL,
    INFEASIBLE,
    INVALID,
    ROUNDOFF_VIOLATION,
    SHORTCUT,
    SLACK_WEIGHT,
    SOLVED,
    STATUSES,
    UNCERTIFIED,
    FilterResult,
    elapsed_us,
    holds,
)
from .filter_result import tolerance as _tolerance
from .filter_result import within as _within
from .kkt import farkas, polish
from .kkt import symmetric as _symmetric
from .shortcuts import (
    Box,
    interval,
    interval_fallback,
    project_box,
    project_one,
    project_rest,
    scalar,
    scalar_floats,
)

_MAX_ROUNDS = 6  # working-set rounds before giving up on the dual path
_INFEASIBLE = object()  # marker: infeasibility proven
_STAGE2_ROUNDS = 4  # active-set guesses (the warm one, then corrections) before clarabel
_BATCH_ROUNDS = 16  # then all-at-once corrections (``_certify_batch``) before clarabel
_PATIENCE = 2  # block exchanges without progress before single ones (``_certify_batch``)


def _with_gradient(S: list[int], G_SS: np.ndarray) -> list[int]:
    """The constraints of S whose gradient is not (numerically) zero, read from the diagonal
    of their Gram matrix: one that has lost it (lesson 5's continuous CBF row near ḋ = 0, held
    at the last step) makes the system singular and can carry no multiplier."""
    diag = G_SS.diagonal().tolist()
    floor = 1e-14 * max(diag)
    return [i for i, g in zip(S, diag, strict=True) if g > floor]


def _violated(loose: np.ndarray, G: np.ndarray) -> list[int]:
    """The constraints u_ref violates (``loose`` = C u_ref - d + tol < 0) that have a gradient:
    where an active-set correction starts again when it has nothing left to hold."""
    return [j for j, (x, g) in enumerate(zip(loose.tolist(), G.diagonal().tolist(), strict=True))
            if x < 0.0 and g > 0.0]


def _floats(x, shape: tuple[int, ...]) -> np.ndarray:
    """x as a float array of this shape; a lesson's own arrays pass through unchanged."""
    if type(x) is np.ndarray and x.dtype == _F64 and x.shape == shape:
        return x
    return np.asarray(x, float).reshape(shape)


_F64 = np.dtype(float)


def _total(a: np.ndarray) -> float:
    """The sum of a 1-D array, for the one finiteness check of a step: as plain floats for the
    few numbers a step usually has (numpy's sum costs more than the adding)."""
    return sum(a.tolist()) if a.size <= 16 else float(a.sum())


_EYES: dict[int, np.ndarray] = {}


def _eye(m: int) -> np.ndarray:
    """The m×m identity, built once (dposv does not write into its right-hand side)."""
    eye = _EYES.get(m)
    if eye is None:
        eye = _EYES[m] = np.eye(m)
        eye.flags.writeable = False
    return eye


def _spd_inverse(P: np.ndarray) -> np.ndarray:
    """P⁻¹ of an SPD P by one LAPACK Cholesky solve against the identity (about a fifth of
    ``np.linalg.inv``'s cost for m = 6); numpy's LU when P is not numerically SPD."""
    _, inv, info = dposv(P, _eye(len(P)))
    return inv if info == 0 else np.linalg.inv(_symmetric(P))


class SafetyFilter(FallbackStage):
    """Minimally invasive CBF-QP filter for m inputs and k barrier rows."""

    def __init__(self, m: int, k: int, u_min, u_max, weights=None) -> None:
        self.m, self.k = m, k
        n_con = k + 2 * m
        self._C = np.zeros((n_con, m))  # [A; I; -I], A refreshed in place per QP
        self._C[k:k + m] = np.eye(m)
        self._C[k + m:] = -np.eye(m)
        self._d = np.zeros(n_con)  # [b; lo; -hi]
        self._Cr = self._C.copy()  # the fallback's layout: unit-normal rows, then the box
        self._dr = np.zeros(n_con)  # (set_box writes its box part)
        self._fb_margin: tuple[np.ndarray, np.ndarray] | None = None
        self.set_box(u_min, u_max)
        self.W = np.ones(m) if weights is None else np.asarray(weights, float).copy()
        if self.W.shape != (m,) or np.any(self.W <= 0):
            raise ValueError("weights must be m positive numbers")
        self._P_diag = np.diag(self.W)
        self._Winv_col = (1.0 / self.W)[:, None]
        self._Pinv: np.ndarray | None = None  # per solve, general H only
        self._warm: list[int] = []  # constraints active at the last stage-2/clarabel answer
        self._hint: np.ndarray | None = None
        self._active: list[int] = []  # the set the last certified _certify held
        self._at: np.ndarray | None = None  # and C u - d there, when u needed no clip
        self._rows_checked = False  # this step's single-row infeasibility proof has run
        self._reach: np.ndarray | None = None
        self._warm_first = False  # the last hard step needed stage 2 or clarabel
        self._was_infeasible = self._prev_infeasible = False
        self._fb_warm: list[int] = []  # constraints active at the last fallback answer
        self._reg = np.zeros(n_con)  # the fallback's ρ⁻¹ on the row multipliers
        self._reg[:k] = 1.0 / SLACK_WEIGHT
        self._reg_diag = np.diag(self._reg)
        self._primals: dict[tuple[int, bool], ClarabelQP] = {}
        self._relaxed: dict[tuple[int, bool], ClarabelQP] = {}
        self._iters = 0
        self._cone_qps: dict[int, ConeQP] = {}
        # A step without rows (a cone alone) shares these empty arrays: nothing to write into.
        self._no_rows = (np.zeros((0, m)), np.zeros(0))

    def set_box(self, u_min, u_max) -> None:
        """The input box from now on. A lesson may set it every step (lesson 5): the same box
        again costs one comparison."""
        if (type(u_min) is np.ndarray and type(u_max) is np.ndarray and hasattr(self, "box")
                and (u_min.tolist(), u_max.tolist()) == self.box.ends):
            return
        box = self.box = Box.of(u_min, u_max, self.m)
        k, m = self.k, self.m
        self._d[k:k + m] = box.lo
        np.negative(box.hi, out=self._d[k + m:])
        self._dr[k:] = self._d[k:]

    @property
    def lo(self) -> np.ndarray:
        return self.box.lo

    @property
    def hi(self) -> np.ndarray:
        return self.box.hi

    # -- public -----------------------------------------------------------------------------
    def enforce(self, u_ref, rows, H: np.ndarray | None = None, cone=None) -> FilterResult:
        """Filter u_ref through what the barrier objects gave: ``rows`` (``Row`` and
        ``RowBlock`` objects, stacked in order into A u >= b) and an optional ``cone``
        (a ``QuadraticCone``). The one place where a lesson's QP is assembled."""
        if (self.m == 1 and H is None and cone is None and len(rows) == self.k
                and type(u_ref) is np.ndarray and u_ref.dtype == _F64 and u_ref.shape == (1,)):
            found = self._enforce_scalar(u_ref, rows)
            if found is not None:
                return found
        A, b = stack(rows) if len(rows) else self._no_rows
        return self.solve(u_ref, A, b, H=H, cone=cone)

    def _enforce_scalar(self, u_ref: np.ndarray, rows) -> FilterResult | None:
        """m = 1: stages 0 and 1 straight from the rows' plain floats (no A and b built); None
        when they do not settle the step (then ``solve`` runs every stage, these too)."""
        t0 = time.perf_counter()
        a_l, b_l = [], []
        for r in rows:
            if type(r) is not Row or len(r.lg) != 1:
                return None
            a_l.append(r.lg[0])
            b_l.append(-r.alpha_h - r.lf_h)
        found = scalar_floats(u_ref.item(), a_l, b_l, self.box)
        if found is None:
            return None
        self._prev_infeasible, self._was_infeasible = self._was_infeasible, False
        return FilterResult(np.array([found[0]]), SHORTCUT, np.array(found[1]), np.array(b_l),
                            elapsed_us(t0))

    def solve(self, u_ref, A, b, H: np.ndarray | None = None,
              use_shortcut: bool = True, cone=None) -> FilterResult:
        """Filter u_ref through rows A u >= b and the box. H (m×m, SPD) overrides W.
        ``use_shortcut=False`` sends every problem to clarabel (benchmarks, cross-checks).
        Only H's upper triangle is read (as LAPACK's Cholesky reads it), so an H that is
        symmetric to round-off is taken as the symmetric matrix of its upper triangle.
        ``cone``: a ``QuadraticCone`` that u must also meet (``cone.py``; diagonal W only)."""
        t0 = time.perf_counter()
        if cone is not None:
            return self._solve_cone(u_ref, A, b, H, cone, use_shortcut, t0)
        m, k = self.m, self.k
        u_ref, A, b = _floats(u_ref, (m,)), _floats(A, (k, m)), _floats(b, (k,))
        if m == 1 and H is None and use_shortcut:  # stages 0 and 1 in plain floats
            found = scalar(u_ref, A, b, self.box)
            if found is not None:
                self._prev_infeasible, self._was_infeasible = self._was_infeasible, False
                return FilterResult(found[0], SHORTCUT, found[1], b, elapsed_us(t0))
        general = H is not None
        P = _floats(H, (m, m)) if general else None  # its upper triangle is what is read
        C, d = self._C, self._d
        self._prev_infeasible, self._was_infeasible = self._was_infeasible, False
        if use_shortcut and not general:
            u0 = np.minimum(np.maximum(u_ref, self.lo), self.hi)
            margin = A @ u0 - b
            finite = math.isfinite(_total(margin) + _total(u_ref))
        else:  # the one layout from the start: C = [A; I; -I], d = [b; lo; -hi]
            C[:k] = A
            d[:k] = b
            gap = np.dot(C, u_ref)  # the rows' margins at u_ref, then its distances to the box
            gap -= d
            gap_l = gap.tolist()
            finite = math.isfinite(sum(gap_l) + (sum(P.ravel().tolist()) if general else 0.0))
        # Any NaN/inf in u_ref, A, b (or H) reaches the sum (inf·0 is NaN): one check.
        if not finite:
            u = np.clip(np.zeros(m), self.lo, self.hi)
            return FilterResult(u, INVALID, np.zeros(k), np.zeros(k), elapsed_us(t0))
        self._iters = 0
        self._Pinv = None  # P⁻¹, computed when first needed (general H only)
        self._reach = None  # each row's best over the box, once _row_impossible has run
        if use_shortcut:
            if general:  # u_ref itself is the box-only optimum, if it lies in the box
                u0, margin = u_ref, gap[:k]
                if min(gap_l) >= 0.0:
                    return FilterResult(u0, SHORTCUT, margin, b, elapsed_us(t0))  # stage 0
                easy = min(gap_l[k:]) >= -1e-12
                if easy and _within(gap_l[:k], b):
                    return FilterResult(u0, SHORTCUT, margin, b, elapsed_us(t0))  # stage 0
            elif holds(margin, b):
                return FilterResult(u0, SHORTCUT, margin, b, elapsed_us(t0))  # stage 0
            easy = not general or easy
        if use_shortcut:
            if m == 1:  # the feasible set is an interval: its clip is the optimum
                u = interval(u_ref, A, b, self.box)
                if u is None:
                    w = float(self.W[0] if P is None else P[0, 0])
                    u = interval_fallback(u_ref, A, b, w, self.box)
                    return FilterResult(u, *self._fallback_status(u, A, b), elapsed_us(t0))
                margin = A @ u - b
                if holds(margin, b):
                    return FilterResult(u, SHORTCUT, margin, b, elapsed_us(t0))
            if self._prev_infeasible and self._row_impossible(A, b):
                # infeasible steps come in runs: a row that nothing in the box meets proves
                # this one infeasible too, before any shortcut or QP is tried
                u, status = self._fallback(u_ref, A, b, P)
                return FilterResult(u, status, self._margin(u, A, b), b, elapsed_us(t0),
                                    self._iters)
            # Stage 1 first, unless the last step that got past it needed stage 2 or clarabel:
            # active sets persist from step to step, so then stage 2 is tried first.
            if easy and not self._warm_first:
                found = (project_one(u_ref, u0, margin, A, b, self.box, self._hinv_of(P)) if general
                         else project_box(u_ref, u0, margin, A, b, self.box, self.W))  # stage 1
                if found is not None:
                    return FilterResult(found[0], SHORTCUT, found[1], b, elapsed_us(t0))
            if not general:  # one layout from here on, as a general H has from the start
                C[:k] = A
                d[:k] = b
                gap = C @ u_ref - d
        tol = None  # FEAS_TOL (1 + |d|), once a stage after the warm guess needs it
        self._hint = None
        u = None
        if use_shortcut:
            # The few-µs proof of infeasibility runs once per step: where the warm guess
            # first fails (or right after stage 2), before any costlier stage. After an
            # infeasible step it ran before stage 1.
            self._rows_checked = self._prev_infeasible
            if self._warm:  # stage 2
                lay = (C, d, tol, gap, None)
                u = self._certify(self._warm, u_ref, P, lay, _STAGE2_ROUNDS,
                                  proof=lambda: self._proven_infeasible(A, b))
                if u is None:  # corrected all at once, from the warm set again
                    tol = _tolerance(d)
                    lay = (C, d, tol, gap, None)
                    u = self._certify_batch(self._warm, u_ref, P, lay, _BATCH_ROUNDS)
                if u is not None and u is not _INFEASIBLE:
                    self._warm, self._warm_first = self._active, True
                    margin = self._at[:k] if self._at is not None else A @ u - b
                    return FilterResult(u, SHORTCUT, margin, b, elapsed_us(t0))
            found = None  # the fallback's (u, status), once the step is proven infeasible
            if u is _INFEASIBLE or self._proven_infeasible(A, b):
                found = self._fallback(u_ref, A, b, P)
            elif self._prev_infeasible:
                # still in a run of infeasible steps, and stage 2 failed: the fallback, if its
                # slacks prove the step infeasible (else the stages below settle it)
                found = self._fallback_if_proven(u_ref, A, b, P)
            if found is not None:
                u, status = found
                return FilterResult(u, status, self._margin(u, A, b), b, elapsed_us(t0),
                                    self._iters)
            if tol is None:
                tol = _tolerance(d)
            if easy and self._warm_first:
                found = (project_one(u_ref, u0, margin, A, b, self.box, self._hinv_of(P)) if general
                         else project_box(u_ref, u0, margin, A, b, self.box, self.W))  # stage 1
                if found is not None:
                    self._warm_first = False
                    return FilterResult(found[0], SHORTCUT, found[1], b, elapsed_us(t0))
            if easy:
                # stage 1 on the other violated rows
                found = project_rest(u_ref, gap, A, b, tol, self.box, self._hinv_of(P))
                if found is not None:
                    self._warm_first = False
                    return FilterResult(found[0], SHORTCUT, found[1], b, elapsed_us(t0))
            self._warm_first = True
        if tol is None:
            tol = _tolerance(d)
        u, status = self._solve_qp(u_ref, A, b, P, tol, gap, use_shortcut)
        return FilterResult(u, status, self._margin(u, A, b), b, elapsed_us(t0), self._iters)

    def _solve_cone(self, u_ref, A, b, H, cone, use_shortcut, t0) -> FilterResult:
        """Rows, box and one quadratic cone: ``cone.ConeQP`` (its exact shortcuts, then clarabel
        with a second-order cone block beside the nonnegative rows, polished)."""
        if H is not None:
            raise ValueError("a cone constraint needs the filter's diagonal weight, not H")
        m, k = self.m, self.k
        u_ref = np.asarray(u_ref, float).reshape(m)
        data = _total(u_ref) + cone.s0 + float(cone.M.sum()) + float(cone.y0 @ cone.g)
        if k:
            A = np.asarray(A, float).reshape(k, m)
            b = np.asarray(b, float).reshape(k)
            data += float(A.sum() + b.sum())
        else:  # no rows: the margins are the shared empty arrays, no arithmetic on them
            A, b = self._no_rows
        if not math.isfinite(data):
            u = np.clip(np.zeros(m), self.lo, self.hi)
            return FilterResult(u, INVALID, np.zeros(k), np.zeros(k), elapsed_us(t0))
        p = cone.M.shape[0]
        qp = self._cone_qps.get(p)
        if qp is None:
            qp = self._cone_qps[p] = ConeQP(m, k, p)
        u, status = qp.solve(u_ref, self.W, A, b, self.lo, self.hi, cone, shortcut=use_shortcut)
        self._prev_infeasible, self._was_infeasible = self._was_infeasible, status == INFEASIBLE
        return FilterResult(u, status, A @ u - b if k else b, b, elapsed_us(t0))

    # -- stages 2 to 5 -----------------------------------------------------------------------
    def _margin(self, u: np.ndarray, A, b) -> np.ndarray:
        """A u - b for the step's answer: the fallback's status computed it already."""
        last = self._fb_margin
        self._fb_margin = None
        return last[1] if last is not None and last[0] is u else A @ u - b

    def _hinv_of(self, P: np.ndarray | None):
        """M -> P⁻¹ M for the step's P, for vectors and matrices (the shortcuts' view)."""
        if P is None:
            return lambda M: M / self.W if M.ndim == 1 else M * self._Winv_col
        return lambda M: self._hinv(M, P)

    def _hinv_rows(self, C_S: np.ndarray, P: np.ndarray | None) -> np.ndarray:
        """P⁻¹ C_Sᵀ: by W⁻¹, by P⁻¹ if a stage has formed it, else by one Cholesky solve
        (cheaper than forming P⁻¹ when no other stage needs it)."""
        if P is None:
            return C_S.T * self._Winv_col
        if self._Pinv is None:
            _, X, info = dposv(P, C_S.T)
            if info == 0:
                return X
            self._Pinv = _spd_inverse(P)
        return np.dot(self._Pinv, C_S.T)

    def _hinv(self, M: np.ndarray, P: np.ndarray | None) -> np.ndarray:
        """P⁻¹ M for the step's P (W when P is None)."""
        if P is None:
            return M * self._Winv_col
        if self._Pinv is None:
            self._Pinv = _spd_inverse(P)
        return self._Pinv @ M

    def _certify(self, S, u_ref, P, lay, rounds: int = 1, proof=None):
        """The KKT point with the constraints S held with equality, if certified, else None.
        ``lay`` = (C, d, tol, gap, None): the QP's constraint layout, its tolerances and
        C u_ref - d (the fallback's guesses go to ``_certify_batch``). With ``rounds`` > 1
        a failed guess is corrected, as a primal-dual active-set step would: the most negative
        multiplier leaves S, else the most violated constraint joins it (each new guess is
        certified in full, so this only finds optima sooner, never different ones). When the
        point is computed but violates constraints, they are kept in ``self._hint`` for
        clarabel; ``self._active`` is the set that certified. ``proof``, if given, runs once
        when the first guess fails; when it returns True (the step is infeasible) so does this,
        with ``_INFEASIBLE``."""
        C, d, tol, gap, _ = lay
        S = S.tolist() if isinstance(S, np.ndarray) else list(S)
        for _ in range(rounds):
            if not S:
                return None
            C_S = C.take(S, 0)  # take: a third of fancy indexing's cost on these sizes
            X = self._hinv_rows(C_S, P)
            G = np.dot(C_S, X)
            gap_S = gap.take(S)
            _, neg, info = dposv(G, gap_S)  # -λ, by Cholesky (G is SPD unless S is dependent)
            if info:
                live = _with_gradient(S, G)
                if len(live) == len(S):
                    return None
                S = live  # a constraint that lost its gradient since it was active leaves
                continue
            vals = neg.tolist()  # -λ: λ >= 0 up to round-off, in plain floats
            top = max(vals)
            if not math.isfinite(top + sum(vals)):
                return None
            if top > DUAL_TOL * (1.0 + max(map(abs, vals))):
                if proof is not None and proof():
                    return _INFEASIBLE
                proof = None
                S.pop(vals.index(top))
                continue
            u, g = self._kkt_point(S, u_ref - np.dot(X, neg), neg, gap_S, lay, True)
            if u is not None:
                return u
            if g is None:
                return None  # G nearly singular: λ does not solve its system
            if proof is not None and proof():
                return _INFEASIBLE
            proof = None
            if tol is None:
                tol = _tolerance(d)
            bad = g + tol < 0.0
            self._hint = bad if self._hint is None else self._hint | bad
            worst = g / tol
            worst[S] = np.inf  # held ones stay (round-off could rank one first)
            j = int(worst.argmin())
            if not bad[j]:
                return None
            S.append(j)
        return None

    def _kkt_point(self, S, u, neg, gap_S, lay, dual_ok: bool, extra: float = 0.0):
        """The certificate of the point u = u_ref + P⁻¹C_Sᵀλ (``neg`` = -λ): C_S u = d_S to
        round-off (else the solve was not accurate: returns (None, None, None)) and, when the
        multipliers are nonnegative (``dual_ok``), every constraint met. ``extra``: a
        round-off allowance beyond the tolerances (the fallback's). Returns
        (the answer, clipped only if it needs it, or None; and C u - d). The QP's own
        tolerances (``tol`` None in ``lay``) are checked in plain floats, only where C u < d."""
        C, d, tol, _, reg = lay
        g = np.dot(C, u)
        g -= d
        if reg is not None:
            g[S] -= reg.take(S) * neg
        g_l = g.tolist()
        eq = 1e-9 * (1.0 + max(map(abs, gap_S.tolist())))
        if max(map(abs, map(g_l.__getitem__, S))) > eq + extra:
            return None, None
        if not dual_ok:
            return None, g
        if tol is None:
            feasible = _within(g_l, d)
        else:
            short = g + tol
            feasible = min(short.tolist()) >= -extra
        if not feasible:
            return None, g
        self._active = S
        if min(g_l[self.k:]) >= 0.0:  # inside the box already: C u - d is the answer's
            self._at = g
            return u, g
        self._at = None
        return np.minimum(np.maximum(u, self.lo), self.hi), g

    def _snap(self, u: np.ndarray, S) -> None:
        """The box sides in S, set exactly in u (their round-off goes)."""
        k, m = self.k, self.m
        lo, hi = self.lo, self.hi
        for i in S:
            if i >= k + m:
                u[i - k - m] = hi[i - k - m]
            elif i >= k:
                u[i - k] = lo[i - k]

    @staticmethod
    def _roundoff(X_S: np.ndarray, neg: np.ndarray, u_ref: np.ndarray) -> float:
        """The fallback's multipliers are ρ times a slack, so u = u_ref + P⁻¹C_Sᵀλ is a sum of
        terms far larger than itself: their round-off, ~5 ulp of Σ_j (|u_ref| + |P⁻¹C_Sᵀ||λ|)_j,
        bounds each constraint's there (unit-normal rows and the box); the certificate allows
        it when it cannot do without."""
        terms = float(np.dot(np.abs(X_S), np.abs(neg)).sum())
        return 1e-15 * (terms + sum(map(abs, u_ref.tolist())))

    def _certify_batch(self, S, u_ref, P, lay, rounds: int):
        """``_certify`` for guesses that need several corrections (the fallback's): the Gram
        matrix of every constraint is formed once, each round solves on S and reads every
        constraint's margin from it, and S is corrected all at once (negative multipliers
        leave, violated constraints join: a primal-dual active-set iteration, i.e. block
        principal pivoting on the dual's complementarity problem). Only the final candidate
        is formed in u and certified in full (``_kkt_point``). Every constraint's margin at
        u(λ) plus its tolerance is gap + tol - G_S(-λ); on S it is zero by construction (ρ⁻¹λ
        included), so only the others are read.

        Block exchanges can cycle (the fallback's multipliers span ρ = 1e6 in scale, and
        they did on one isolated infeasible step in six). As in Júdice and Pires' safeguard,
        when the count of wrong constraints has not fallen below its best for
        ``_PATIENCE`` rounds, only the first wrong one changes side (Murty's least-index
        rule, finite for the positive definite G of rows and one side per input) until the
        count beats its best again."""
        C, d, tol, gap, reg = lay
        XT = self._hinv_rows(C, P)  # P⁻¹Cᵀ, m × n
        G = np.dot(C, XT)
        if reg is not None:
            G += self._reg_diag
        loose = gap + tol
        S = list(S)
        best, strikes = len(loose), 0
        for _ in range(rounds):
            if not S:
                return None  # u_ref meets every constraint: not the fallback's case
            G_S = G.take(S, 1)
            G_SS = G_S.take(S, 0)
            _, neg, info = dposv(G_SS, gap.take(S))  # -λ
            if info:
                live = _with_gradient(S, G_SS)
                if len(live) < len(S):  # constraints without a gradient cannot be held
                    S = live or _violated(loose, G)
                    continue
                # dependent constraints (a degenerate vertex): the least-norm λ, nearly
                G_SS.flat[::len(S) + 1] += 1e-12 * G_SS.trace()  # (u is certified anyway)
                _, neg, info = dposv(G_SS, gap.take(S))
                if info:
                    return None
            vals = neg.tolist()
            if not math.isfinite(sum(vals)):
                return None
            thr = DUAL_TOL * (1.0 + max(map(abs, vals)))
            held = [i for i, v in zip(S, vals, strict=True) if v <= thr]
            margins = (loose - np.dot(G_S, neg)).tolist()
            bad = ([] if min(margins) >= 0.0 else
                   [j for j, x in enumerate(margins) if x < 0.0 and j not in S])
            wrong = len(S) - len(held) + len(bad)
            if not wrong:  # certified in full, from u itself
                return self._batch_point(S, XT, neg, u_ref, lay)
            if wrong < best:
                best, strikes = wrong, 0
            else:
                strikes += 1
            if strikes <= _PATIENCE:
                S = held + bad or _violated(loose, G)
            else:  # one change: the lowest-numbered wrong constraint changes side
                j = min(min(set(S) - set(held), default=len(loose)), min(bad, default=len(loose)))
                S = [i for i in S if i != j] if j in S else S + [j]
        return None

    def _batch_point(self, S, XT, neg, u_ref, lay):
        """The final candidate of ``_certify_batch``, formed in u and certified in full; for the
        fallback, with its box sides set exactly and, only if it needs it, the round-off of
        u's large terms allowed."""
        reg = lay[4]
        X_S = XT.take(S, 1)
        u = u_ref - np.dot(X_S, neg)
        gap_S = lay[3].take(S)
        if reg is None:
            return self._kkt_point(S, u, neg, gap_S, lay, True)[0]
        self._snap(u, S)
        found = self._kkt_point(S, u, neg, gap_S, lay, True)[0]
        if found is None:
            extra = self._roundoff(X_S, neg, u_ref)
            found = self._kkt_point(S, u, neg, gap_S, lay, True, extra)[0]
        return found

    def _solve_qp(self, u_ref, A, b, P, tol, gap, use_shortcut) -> tuple[np.ndarray, str]:
        lay = (self._C, self._d, tol, gap, None)
        # With the shortcuts on, solve has run the few-µs proof of infeasibility already.
        self._rows_checked = use_shortcut or self._prev_infeasible
        if self._prev_infeasible and not use_shortcut and self._row_impossible(A, b):
            return self._fallback(u_ref, A, b, P)
        found = self._working_set(u_ref, P, lay, self._warm, A, b)
        if found is _INFEASIBLE:
            return self._fallback(u_ref, A, b, P)
        if found is not None:
            self._warm = found[1].tolist()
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
        if len(warm):
            want[warm] = True
        W = want.nonzero()[0]
        if W.size == 0:  # u_ref meets everything (only when asked to skip the shortcuts):
            W = np.array([int(gap.argmin())])  # clarabel still decides, on the tightest one
        checked = reg is not None or self._prev_infeasible or self._rows_checked
        for _ in range(_MAX_ROUNDS):
            w = W.size
            C_W = C[W]
            X = self._hinv(C_W.T, P)
            G = C_W @ X
            if reg is not None:
                G.flat[::w + 1] += reg[W]
            Gl, gl = G.tolist(), gap[W].tolist()  # gap[W] = C_W u_ref - d_W: the linear term
            dual = shared_dual_qp(w)
            # Jacobi scaling (each constraint to unit P⁻¹-norm) saves ~2 iterations; a row with
            # no gradient keeps scale 1 (it is infeasible or irrelevant, and clarabel says so).
            # The few numbers go to clarabel as plain floats, upper triangle in CSC order.
            sc = [1.0 / math.sqrt(Gl[i][i]) if Gl[i][i] > 1e-300 else 1.0 for i in range(w)]
            sol = dual.solve_lists(
                [Gl[i][j] * sc[i] * sc[j] for j in range(w) for i in range(j + 1)],
                [gl[i] * sc[i] for i in range(w)])
            self._iters += sol.iterations
            status = sol.status
            if status not in OK:
                if status in DUAL_INFEASIBLE and reg is None and farkas(
                        np.array(sol.x) * sc, C_W, d[W], self.lo, self.hi):
                    return _INFEASIBLE
                return None
            x, z = sol.x, sol.z
            act = [i for i in range(W.size) if x[i] > z[i]]
            u, used, gap_u = polish(act, x, G, Gl, gl, X, u_ref, lay, W)
            if u is not None:
                return u.clip(self.lo, self.hi), W[used]
            if gap_u is None:
                return None
            if not checked:  # before clarabel runs again, the few-µs proof of infeasibility
                checked = True
                if self._row_impossible(A, b):
                    return _INFEASIBLE
            # u violates constraints outside W: they join the working set.
            grow = gap_u < -tol
            grow[W] = True
            W_new = grow.nonzero()[0]
            if W_new.size == W.size:
                return None
            W = W_new
        return None

    def _proven_infeasible(self, A, b) -> bool:
        """``_row_impossible``, at most once per step (``_rows_checked``)."""
        if self._rows_checked:
            return False
        self._rows_checked = True
        return self._row_impossible(A, b)

    def _row_impossible(self, A, b) -> bool:
        """Some row that no input in the box meets (by more than FEAS_TOL relative): the step
        is infeasible, no QP needed. Each row's best over the box is kept for the fallback's
        first guess."""
        reach = np.dot(A, self.box.mid) + np.dot(np.abs(A), self.box.rad) - b
        self._reach = reach
        return not _within(reach.tolist(), b)

    def _rescue(self, u_ref, A, b, P, tol) -> tuple[np.ndarray, str]:
        """clarabel on the full primal (every row that can bind, and the box) at tight
        tolerance, its active set polished; status ``uncertified`` if even that cannot be
        checked, unless the rows provably cannot all hold (``_rows_cannot_hold``)."""
        C, d = self._C, self._d
        a_min = A @ self.box.mid - np.abs(A) @ self.box.rad
        live = np.ones(len(d), bool)
        live[:self.k] = a_min < b  # rows that hold on the whole box cannot bind
        L = np.flatnonzero(live)
        key = (L.size, P is not None)
        qp = self._primals.get(key)
        if qp is None:
            qp = self._primals[key] = ClarabelQP(
                np.ones((self.m, self.m), bool), np.ones((L.size, self.m), bool),
                [clarabel.NonnegativeConeT(L.size)], tol=1e-10, P0=self._P_diag)
        Pm = self._P_diag if P is None else _symmetric(P)
        sol = qp.solve(P=None if P is None else Pm, q=-Pm @ u_ref, A=-C[L], b=-d[L])
        self._iters += sol.iterations
        if sol.status in PRIMAL_INFEASIBLE:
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
        u, used, _ = polish(list(range(S.size)), z[act], G, G.tolist(), gap[S].tolist(),
                                  X, u_ref, (C, d, tol, gap, None), S)
        if u is not None:
            self._warm = S[used].tolist()
            return u.clip(self.lo, self.hi), SOLVED
        if self._rows_cannot_hold(A, b):
            return self._fallback(u_ref, A, b, P)
        return np.minimum(np.maximum(x, self.lo), self.hi), UNCERTIFIED

    def _rows_cannot_hold(self, A, b) -> bool:
        """A last proof of infeasibility, for a QP that nothing could certify: even the least
        violation of the unit-normal rows over the box (an LP) is beyond round-off, so the step
        is the fallback's (rows no u changes count only if violated themselves)."""
        norms = np.sqrt((A * A).sum(1))
        keep = norms > 1e-9
        if (b[~keep] > FEAS_TOL * (1.0 + np.abs(b[~keep]))).any():
            return True
        An, bn = A[keep] / norms[keep, None], b[keep] / norms[keep]
        t = least_violation(An, bn, self.lo, self.hi) if len(bn) else 0.0
        return t is not None and t > ROUNDOFF_VIOLATION * (1.0 + float(np.abs(bn).max(initial=0.0)))


__all__ = ["BAD", "DUAL_TOL", "INFEASIBLE", "INVALID", "SHORTCUT", "SOLVED", "STATUSES",
           "UNCERTIFIED", "ClarabelQP", "FilterResult", "SafetyFilter"]
