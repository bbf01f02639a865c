"""The exact shortcuts in front of clarabel: optima that a few floating-point operations find.

Each is the exact optimum of a relaxation (one row and the box, or an interval for m = 1), so
when it meets every row it is the optimum of the whole QP; otherwise it returns None and the
filter goes on to the next stage. ``Box`` is the input box with the tolerances and ranges the
stages share.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .filter_result import FEAS_TOL, SLACK_WEIGHT, holds, holds_floats

Found = tuple[np.ndarray, np.ndarray] | None  # (u, A u - b), or None: not settled here
Hinv = Callable[[np.ndarray], np.ndarray]  # M -> H⁻¹ M for the step's weight


class Box:
    """u_min <= u <= u_max, finite, with a 1e-12 tolerance and each input's mid and half range
    (so the range of a row a·u over the box is a·mid ± |a|·rad). Built every step by lessons
    whose box moves (lesson 5), so the check is in plain floats and the derived vectors are
    computed only when a stage asks for them."""

    __slots__ = ("lo", "hi", "ends", "_tols", "_span")

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = lo, hi
        self.ends = (lo.tolist(), hi.tolist())  # to tell cheaply whether a new box is this one
        self._tols: tuple[np.ndarray, np.ndarray] | None = None
        self._span: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(cls, u_min, u_max, m: int) -> Box:
        lo = np.array(u_min, float)
        hi = np.array(u_max, float)
        if lo.shape != (m,):
            lo = np.broadcast_to(lo, (m,)).copy()
        if hi.shape != (m,):
            hi = np.broadcast_to(hi, (m,)).copy()
        span = (hi - lo).tolist()  # finite only if both ends are (inf - inf, NaN: not finite)
        if not (math.isfinite(sum(span)) and min(span) >= 0.0):
            raise ValueError("input box must be finite with u_min <= u_max")
        return cls(lo, hi)

    @property
    def lo_tol(self) -> np.ndarray:
        return self._tolerances()[0]

    @property
    def hi_tol(self) -> np.ndarray:
        return self._tolerances()[1]

    @property
    def mid(self) -> np.ndarray:
        return self._mid_rad()[0]

    @property
    def rad(self) -> np.ndarray:
        return self._mid_rad()[1]

    def _tolerances(self) -> tuple[np.ndarray, np.ndarray]:
        if self._tols is None:
            self._tols = (self.lo - 1e-12, self.hi + 1e-12)
        return self._tols

    def _mid_rad(self) -> tuple[np.ndarray, np.ndarray]:
        if self._span is None:
            self._span = (0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo))
        return self._span

    def contains(self, u: np.ndarray) -> bool:
        lo_tol, hi_tol = self._tolerances()
        return bool((u >= lo_tol).all() and (u <= hi_tol).all())


def interval(u_ref, A, b, box: Box) -> np.ndarray | None:
    """m = 1: every row bounds u from one side. The clip of u_ref to the intersection, or
    None when the interval is empty (the step is infeasible)."""
    u = _interval(float(u_ref[0]), A[:, 0].tolist(), b.tolist(), box.ends[0][0], box.ends[1][0])
    return None if u is None else np.array([u])


def _interval(r: float, a_l: list[float], b_l: list[float], lo: float, hi: float
              ) -> float | None:
    """``interval`` in plain floats."""
    for a, bi in zip(a_l, b_l, strict=True):
        if a > 0.0:
            lo = max(lo, bi / a)
        elif a < 0.0:
            hi = min(hi, bi / a)
        elif bi > FEAS_TOL * (1.0 + abs(bi)):
            return None
    if lo > hi + FEAS_TOL * (1.0 + abs(hi)):
        return None
    return min(max(r, lo), hi) if lo <= hi else hi


def scalar(u_ref: np.ndarray, A: np.ndarray, b: np.ndarray, box: Box
           ) -> tuple[np.ndarray, np.ndarray] | None:
    """m = 1 with the diagonal weight, stages 0 and 1 in plain floats (the same numbers as
    the array path: every product is a single one): (u, A u - b) when the clip of u_ref, or
    its clip to the rows' interval, meets every row; None leaves the step to the full path
    (non-finite data, an empty interval, a row beyond round-off)."""
    found = scalar_floats(u_ref.item(), A.ravel().tolist(), b.tolist(), box)
    return None if found is None else (np.array([found[0]]), np.array(found[1]))


def scalar_floats(r: float, a_l: list[float], b_l: list[float], box: Box
                  ) -> tuple[float, list[float]] | None:
    """``scalar`` on plain floats: the rows a_i u >= b_i (a barrier row's own numbers, no
    array built for them) and the box; (u, margins) or None."""
    lo, hi = box.ends[0][0], box.ends[1][0]
    u = min(max(r, lo), hi)
    ms = [a * u - bi for a, bi in zip(a_l, b_l, strict=True)]
    if not math.isfinite(sum(ms) + r):
        return None
    if not holds_floats(ms, b_l):
        u = _interval(r, a_l, b_l, lo, hi)
        if u is None:
            return None
        ms = [a * u - bi for a, bi in zip(a_l, b_l, strict=True)]
        if not holds_floats(ms, b_l):
            return None
    return u, ms


def interval_fallback(u_ref, A, b, w: float, box: Box) -> np.ndarray:
    """m = 1: the fallback in closed form. Unit-normal rows are bounds u >= L_i or
    u <= U_i; the penalised objective's derivative w(u - r) - ρΣ(L_i - u)₊ + ρΣ(u - U_i)₊
    is piecewise linear and increasing, so its zero is found between breakpoints, and the
    clip of that to the box is the optimum; ``w`` is the input's weight."""
    r, rho = float(u_ref[0]), SLACK_WEIGHT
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
    return np.array([min(max(u, float(box.lo[0])), float(box.hi[0]))])


def project_one(u_ref, u0, margin, A, b, box: Box, hinv: Hinv) -> Found:
    """Stage 1: (u, A u - b) for the projection of u_ref onto the most violated row, when
    it meets the box and every row; else None."""
    viol = b - A @ u_ref if u0 is not u_ref else -margin
    i = int(viol.argmax())
    a = A[i]
    Xa = hinv(a)
    den = float(a @ Xa)
    if den > 1e-14:
        u1 = u_ref + Xa * (float(viol[i]) / den)
        if box.contains(u1):
            m1 = A @ u1 - b
            if holds(m1, b):
                return u1, m1
    return None


def project_box(u_ref, u0, margin, A, b, box: Box, W: np.ndarray) -> Found:
    """Stage 1 for a diagonal weight: the exact optimum over the box and the single row
    most violated at the clipped u_ref, in plain floats. With W diagonal it is
    u(ν) = clip(u_ref + ν W⁻¹a) for the ν >= 0 at which a·u(ν) = b; a·u(ν) is piecewise
    linear and nondecreasing, so ν comes from walking its breakpoints. It is the optimum
    of a relaxation, so when it meets every row it is the optimum."""
    i = int(margin.argmin())
    a = A[i].tolist()
    bi = float(b[i])
    r, lo, hi, w = u_ref.tolist(), box.lo.tolist(), box.hi.tolist(), W.tolist()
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
    return (u1, m1) if holds(m1, b) else None


def project_rest(u_ref, gap, A, b, tol, box: Box, hinv: Hinv) -> Found:
    """Stage 1 for the other violated rows, all at once."""
    k = len(b)
    rows = np.flatnonzero(gap[:k] < 0.0)
    if rows.size < 2:
        return None
    X = hinv(A[rows].T)  # m × |rows|
    denom = (A[rows] * X.T).sum(1)
    if not bool((denom > 1e-14).all()):
        return None
    U = u_ref[:, None] - X * (gap[rows] / denom)
    ok = ((U - box.lo_tol[:, None] >= 0.0) & (U - box.hi_tol[:, None] <= 0.0)).all(0)
    if not ok.any():
        return None
    U = U[:, ok]
    M = A @ U - b[:, None]
    fine = (M + tol[:k, None] >= 0.0).all(0)
    if not fine.any():
        return None
    j = int(fine.argmax())
    return U[:, j], M[:, j]
