"""Stage 5 of the safety filter (``safety_filter.py``): the infeasible step's documented
fallback, each row relaxed by a slack in input units with penalty ½ρ‖s‖² and the box hard.

With s = λ/ρ eliminated the fallback is the QP's own dual with ρ⁻¹ added on the row
multipliers, so it is certified as the feasible QP is: from guessed active sets (the last
fallback's, the box vertex where the least-met row comes closest to holding), corrected all at
once, then the working-set path with clarabel, then a semismooth Newton polish of the primal.
Its own module because it is a stage of its own; ``FallbackStage`` is a part of
``SafetyFilter`` (it reads the filter's layouts and calls its certification stages).
"""

from __future__ import annotations

import math

import clarabel
import numpy as np

from .clarabel_qp import ClarabelQP
from .filter_result import INFEASIBLE, ROUNDOFF_VIOLATION, SLACK_WEIGHT, SOLVED, tolerance, within
from .kkt import farkas, penalised_newton, symmetric

FALLBACK_ROUNDS = 32  # active-set guesses of the fallback (its active sets are larger than a
# feasible step's, and its exchanges turn single when they stop making progress)


class FallbackStage:
    """The fallback's part of ``SafetyFilter``: it uses the filter's unit-normal layout
    (``_Cr``, ``_dr``, ``_reg``), box, warm sets and its ``_certify_batch`` and
    ``_working_set`` stages."""

    def _fallback_status(self, u, A, b) -> tuple[str, np.ndarray, np.ndarray]:
        """(status, margin, b) for a fallback answer."""
        margin = A @ u - b
        self._fb_margin = (u, margin)  # the step's result reports it (``_margin``)
        # A violation at round-off level is not an infeasible problem: call it solved.
        if within(margin.tolist(), b, ROUNDOFF_VIOLATION):
            return SOLVED, margin, b
        self._was_infeasible = True
        return INFEASIBLE, margin, b

    def _fallback(self, u_ref, A, b, P) -> tuple[np.ndarray, str]:
        """Rows relaxed by slacks measured in input units (each row scaled to a unit normal),
        so the penalty means the same for every row however small its gradient, and so do
        the certificate's tolerances. With s = λ/ρ eliminated, this is the QP's own dual plus
        ρ⁻¹ on the row multipliers, solved by the same certificate: from guessed active sets,
        then the working-set path (rows with no gradient become 0 >= -1)."""
        k = self.k
        C, d, reg = self._Cr, self._dr, self._reg
        # 1/‖a_i‖, or 0 for a row no u changes: it is left out, as 0 >= -1
        inv_l = [1.0 / x if x > 1e-9 else 0.0 for x in np.sqrt((A * A).sum(1)).tolist()]
        inv = np.array(inv_l)
        np.multiply(A, inv[:, None], out=C[:k])
        np.multiply(b, inv, out=d[:k])
        for i, x in enumerate(inv_l):
            if not x:
                d[i] = -1.0
        tol = tolerance(d)
        gap = np.dot(C, u_ref)
        gap -= d
        lay = (C, d, tol, gap, reg)
        self._hint = None
        u = None
        fresh = lambda: self._fallback_guess(u_ref, A, b, inv_l)  # noqa: E731
        # After an infeasible step its active set is the better bet; else a fresh guess.
        for guess in ((lambda: self._fb_warm), fresh) if self._prev_infeasible else (fresh,):
            S = guess()
            if len(S):
                u = self._certify_batch(S, u_ref, P, lay, FALLBACK_ROUNDS)
                if u is not None:
                    break
        if u is not None:
            self._fb_warm = self._active
        elif min(np.add(gap, tol).tolist()) >= 0.0:  # only rows no u can change were violated
            self._fb_warm = []
            u = np.minimum(np.maximum(u_ref, self.lo), self.hi)
        else:
            found = self._working_set(u_ref, P, lay, self._fb_warm, A, b)
            if found is not None:
                u, fb = found
                self._fb_warm = fb.tolist()
            else:  # the primal, Newton-polished: from the clipped u_ref first, then clarabel's
                keep = inv > 0.0
                An, bn = C[:k][keep], d[:k][keep]
                Pm = self._P_diag if P is None else symmetric(P)
                u0 = u_ref.clip(self.lo, self.hi)
                u = penalised_newton(np.flatnonzero(bn - An @ u0 > 0.0), u_ref < self.lo,
                                      u_ref > self.hi, Pm, u_ref, An, bn, self.lo, self.hi,
                                      SLACK_WEIGHT)
                if u is None:
                    u = self._fallback_clarabel(u_ref, An, bn, Pm, P is not None)
        return u, self._fallback_status(u, A, b)[0]

    def _fallback_if_proven(self, u_ref, A, b, P) -> tuple[np.ndarray, str] | None:
        """The fallback's answer, when its slacks prove the step infeasible: with the unit-normal
        rows' violations s at that answer as multipliers, sᵀd̂ exceeds the most sᵀĈu can be over
        the box (a Farkas certificate, checked exactly in ``farkas``). As ρ grows the fallback's
        slacks tend to the least violation itself, so on an infeasible step the certificate
        nearly always holds; it proves what otherwise takes clarabel (rows that each can hold,
        but not all at once). None, with nothing of it kept, when it does not."""
        u, status = self._fallback(u_ref, A, b, P)
        k = self.k
        C, d = self._Cr[:k], self._dr[:k]
        if status == INFEASIBLE and farkas(np.maximum(d - np.dot(C, u), 0.0), C, d, self.lo,
                                           self.hi):
            return u, status
        self._was_infeasible, self._fb_margin = False, None
        return None

    def _fallback_guess(self, u_ref, A, b, inv: list[float]) -> list[int]:
        """A first active set for the fallback: at the box vertex where the row least met
        over the box comes closest to holding (in input units), the box sides that vertex
        holds (where the row has a gradient) and the rows it violates (they keep a slack, so
        a positive multiplier). The fallback answer tends to sit there, and the corrections
        find the rest. (Each row's best over the box comes from the infeasibility proof, when
        it ran this step.)"""
        k, m = self.k, self.m
        C, d = self._Cr[:k], self._dr[:k]  # unit-normal rows
        reach = self._reach  # of the rows as given
        if reach is None:
            reach = np.dot(A, self.box.mid) + np.dot(np.abs(A), self.box.rad) - b
        _, i = min(((r * iv, i) for i, (r, iv) in enumerate(zip(reach.tolist(), inv, strict=True))
                    if iv), default=(0.0, -1))
        if i < 0:
            return []  # no row has a gradient: the working-set path settles the box alone
        a = C[i].tolist()
        lo, hi = self.lo.tolist(), self.hi.tolist()
        v = [h if aj > 1e-9 else (lo_j if aj < -1e-9 else min(max(r, lo_j), h))
             for aj, lo_j, h, r in zip(a, lo, hi, u_ref.tolist(), strict=True)]
        rows = [j for j, x in enumerate((np.dot(C, np.array(v)) - d).tolist()) if x < 0.0]
        return (rows + [k + j for j, aj in enumerate(a) if aj < -1e-9]
                + [k + m + j for j, aj in enumerate(a) if aj > 1e-9])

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
            fb_A[:kr, m:] = -np.eye(kr) / math.sqrt(SLACK_WEIGHT)  # An u + t/√ρ >= bn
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
        u = penalised_newton(np.flatnonzero(bn - An @ uc > 0.0), z[kr + m:] > s[kr + m:],
                              z[kr:kr + m] > s[kr:kr + m], Pm, u_ref, An, bn, self.lo,
                              self.hi, SLACK_WEIGHT)
        return uc if u is None else u
