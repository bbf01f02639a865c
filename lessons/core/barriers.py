"""Barrier objects: each maps a state to its rows of the safety-filter QP for a condition.

A barrier knows h and its gradient; ``row(system, x, condition)`` turns them into one row
a·u >= b of the QP (as pink's barriers and mink's limits do), so lessons never assemble rows by
hand and the filter stacks whatever the barriers give it (``SafetyFilter.enforce``).

* continuous (eq. 2-3): ḣ = L_f h + L_g h·u >= -α(h), i.e. a = ∂h/∂x g(x), b = -α(h) - ∂h/∂x f(x).
* discrete (ref. [10]): h(x_{k+1}) >= h(x_k) - δ over one period T, x_{k+1} = Φx + Γu the
  exact zero-order hold of a linear system. Exact for an affine h; for a convex h the tangent at
  x_k is below h, so imposing it is sufficient (conservative); a concave h (the braking barriers
  of eq. 5) has a convex superlevel set in u, which the barrier computes exactly.

Arms and moving obstacles have barriers of their own in ``energy_barrier.py`` (eq. 14) and
``distance_barrier.py`` (eq. 17); the conditions are in ``conditions.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .conditions import ALPHA_LATEX, ALPHAS, CONDITIONS, Condition, class_k
from .systems import ControlAffine, LinearSystem


class Row:
    """One barrier's row at one state, kept for the live equation panel: the row is
    lf_h + lg_h·u >= -alpha_h, with ḣ (continuous) or (h_{k+1} - h_k)/T (discrete) on the left.

    Built on the 1 kHz path, so it is a plain slotted object (a frozen dataclass's
    ``__init__`` alone cost more than the arithmetic of a row) and its row ``a`` may be given
    as plain floats: ``lg`` reads them, ``lg_h`` is the array, made when first asked for.
    Treat it as read-only."""

    __slots__ = ("name", "h", "lf_h", "alpha_h", "_lg", "_a")

    def __init__(self, name: str, h: float, lf_h: float, lg_h: np.ndarray | Sequence[float],
                 alpha_h: float) -> None:
        self.name, self.h, self.lf_h, self.alpha_h = name, h, lf_h, alpha_h
        if type(lg_h) is np.ndarray:
            self._a, self._lg = lg_h, None
        else:
            self._a, self._lg = None, lg_h

    @property
    def lg_h(self) -> np.ndarray:
        """The row a (∂h/∂x g(x) in eq. 2), as an array."""
        if self._a is None:
            self._a = np.array(self._lg, dtype=float)
        return self._a

    @property
    def lg(self) -> list[float]:
        """The row a as plain floats (what ``stack`` and the scalar checks read)."""
        if self._lg is None:
            self._lg = self._a.reshape(-1).tolist()
        return self._lg

    @property
    def b(self) -> float:
        return -self.alpha_h - self.lf_h

    def hdot(self, u: np.ndarray) -> float:
        return self.lf_h + float(self.lg_h @ u)

    def with_alpha(self, alpha_h: float) -> Row:
        """The same row with another right-hand side (a robust margin added to it)."""
        return Row(self.name, self.h, self.lf_h, self._a if self._lg is None else self._lg,
                   alpha_h)

    def __repr__(self) -> str:
        return (f"Row({self.name!r}, h={self.h!r}, lf_h={self.lf_h!r}, lg_h={self.lg!r}, "
                f"alpha_h={self.alpha_h!r})")


@dataclass(frozen=True)
class RowBlock:
    """Many rows as arrays (lesson 5's control points): the same meaning as ``Row``, without a
    Python object per row on every step; ``rows()`` builds those only when a face reads them."""

    names: tuple[str, ...]
    h: np.ndarray
    lf_h: np.ndarray
    A: np.ndarray  # (k, m)
    alpha_h: np.ndarray
    # Rows with no control authority that the filter is asked only not to make worse than
    # 0 >= min(b, 0): no input changes them (see distance_barrier.py). None: every row as is.
    relax: np.ndarray | None = None

    @property
    def b(self) -> np.ndarray:
        b = -self.alpha_h - self.lf_h
        return b if self.relax is None else np.where(self.relax, np.minimum(b, 0.0), b)

    def rows(self) -> list[Row]:
        return [Row(n, float(self.h[i]), float(self.lf_h[i]), self.A[i],
                    float(self.alpha_h[i])) for i, n in enumerate(self.names)]


def stack(rows: Sequence[Row | RowBlock]) -> tuple[np.ndarray, np.ndarray]:
    """The QP's A and b from rows and row blocks, in order: one array per matrix built from
    the rows' plain floats."""
    if len(rows) == 1:  # the 1 kHz common case: no list building
        r = rows[0]
        if isinstance(r, RowBlock):
            return r.A, r.b
        return np.array([r.lg], dtype=float), np.array([-r.alpha_h - r.lf_h])
    if all(type(r) is Row for r in rows):
        return (np.array([r.lg for r in rows], dtype=float).reshape(len(rows), -1),
                np.array([-r.alpha_h - r.lf_h for r in rows]))
    parts = [(np.atleast_2d(r.lg_h), np.array([r.b])) if isinstance(r, Row) else (r.A, r.b)
             for r in rows]
    return np.vstack([a for a, _ in parts]), np.concatenate([b for _, b in parts])


def row_list(rows: Sequence[Row | RowBlock]) -> list[Row]:
    """Every row as a ``Row``, for the equation panel."""
    out: list[Row] = []
    for r in rows:
        out.extend([r] if isinstance(r, Row) else r.rows())
    return out


class Barrier:
    """h(x) >= 0 on the safe set. ``curvature`` says how h bends in x ("affine", "convex" or
    "concave"), which decides how the discrete condition can be imposed."""

    name: str = "h"
    curvature: str = "convex"

    def value(self, x: np.ndarray) -> float:
        raise NotImplementedError

    def gradient(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        """h and ∂h/∂x at x as plain floats, for the 1 kHz continuous row; barriers override
        it with scalar arithmetic, this default goes through ``value`` and ``gradient``."""
        xa = np.array(x, dtype=float)
        return float(self.value(xa)), self.gradient(xa).tolist()

    def row(self, system: ControlAffine, x: np.ndarray, cond: Condition) -> Row:
        """This barrier's QP row at state x under ``cond``."""
        if cond.discrete:
            return self.discrete_row(system, x, cond)
        lie = getattr(system, "lie", None)
        if lie is not None:  # a linear system: the whole row in plain floats
            xs = x.tolist()
            h, dh = self.value_gradient(xs)
            lf, lg = lie(xs, dh)
            return Row(self.name, h, lf, lg, cond.allowance(h))
        h = self.value(x)
        dh = self.gradient(x)
        return Row(self.name, h, float(dh @ system.f(x)), dh @ system.g(x), cond.allowance(h))

    def discrete_row(self, system: ControlAffine, x: np.ndarray, cond: Condition) -> Row:
        """h(Φx + Γu) >= floor through the tangent of h at x: exact when h is affine, a
        sufficient condition when h is convex (h lies above its tangents)."""
        if self.curvature == "concave" or not isinstance(system, LinearSystem):
            raise NotImplementedError(f"{type(self).__name__}: no discrete row for a "
                                      f"{self.curvature} barrier on {type(system).__name__}")
        T = cond.period
        phi, gamma = system.zoh_lists(T)
        xs = x.tolist()
        h, dh = self.value_gradient(xs)
        # ∂h/∂x (Φx - x) and ∂h/∂x Γ, in plain floats (a handful of products)
        lf = sum([di * (sum([p * xj for p, xj in zip(row, xs, strict=True)]) - xi)
                  for di, row, xi in zip(dh, phi, xs, strict=True)])
        lg = [sum([di * g[j] for di, g in zip(dh, gamma, strict=True)]) / T
              for j in range(len(gamma[0]))]
        return Row(self.name, h, lf / T, lg, cond.allowance(h))


# -- the double integrator's four barriers, eq. (5) --------------------------------------------
SPAN_MIN = 1e-12  # m: the room to the floor asked for when the cart cannot be stopped at all


def braking_bound(room: float, v: float, brake: float, T: float, floor: float
                  ) -> tuple[float, float]:
    """The largest input u, held for T, that keeps h = room - v₊²/(2·brake) >= floor at every
    instant of the period, for a cart ``room`` short of its wall at speed v (toward the wall
    when v > 0) that can brake at ``brake`` > 0; with the slope of that instant's h in u there.

    h(s) is concave in u for every s (h is concave in the state, the state affine in u), so the
    set of good inputs is an interval (-inf, U]. Along the period h falls while the cart moves
    toward the wall (unless it brakes harder than ``brake``) and rises once it moves away, so the
    lowest h is at the end of the period, or where the cart stops, if it stops inside it."""
    rest = room - 0.5 * v * T - floor  # h(T) - floor for the input that stops it exactly at T
    if rest >= 0.0:  # at the bound the cart still moves toward the wall at T: h(T) = floor
        w = 2.0 * rest / (0.5 * T + math.sqrt(0.25 * T * T + 2.0 * rest / brake))  # v(T)
        return (w - v) / T, -0.5 * T * T - T * w / brake
    if v > 0.0:  # it stops inside the period: the stop point room - v²/(2|u|) must stay >= floor
        span = max(room - floor, 1e-300)
        u = -v * v / (2.0 * span)
        if abs(u) < 1e150:  # else u² overflows and the slope below underflows to 0
            return u, -v * v / (2.0 * u * u)
        # No braking stops it by the floor (a state already past it, e.g. pushed there by a
        # disturbance): ask for more braking than any box allows, along the end-of-period slope,
        # so the row keeps its direction (its tangent slope would underflow to 0 and the
        # infeasible fallback drop it as a row without authority).
        return -v * v / (2.0 * SPAN_MIN), -0.5 * T * T
    # moving away or at rest: h(T) = room - vT - uT²/2 (it is still moving away at T)
    return 2.0 * (room - v * T - floor) / (T * T), -0.5 * T * T


def _bound_row(name: str, h: float, cond: Condition, u_bound: float, slope: float,
               sign: float) -> Row:
    """A row that means u <= u_bound (sign +1) or u >= u_bound (sign -1), written with the
    tangent of h_{k+1}(u) at the bound so the panel's difference quotient reads true there."""
    T = cond.period
    floor = cond.floor(h)
    lg = sign * slope / T
    return Row(name, h, (floor - h) / T - lg * u_bound, [lg], (h - floor) / T)


@dataclass(frozen=True)
class UpperPositionBraking(Barrier):
    """h1 = p_M - p - v₊²/(2|u_m|): room to brake before p_max at full deceleration u_min < 0.
    Written as in eq. (5): v²/(2u_m) is added only while v > 0, and h1 = p_M - p otherwise.
    Concave in (p, v), continuously differentiable."""

    p_max: float
    u_min: float
    name: str = "h1"
    curvature: str = "concave"

    def value(self, x: np.ndarray) -> float:
        p, v = x
        return self.p_max - p + (v * v / (2 * self.u_min) if v > 0 else 0.0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        v = x[1]
        return np.array([-1.0, v / self.u_min if v > 0 else 0.0])

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        p, v = x
        if v > 0:
            return self.p_max - p + v * v / (2 * self.u_min), [-1.0, v / self.u_min]
        return self.p_max - p + 0.0, [-1.0, 0.0]

    def discrete_row(self, system: ControlAffine, x: np.ndarray, cond: Condition) -> Row:
        """Exact for the held input: h >= floor at every instant of the next period."""
        p, v = x.tolist()
        h = self.value_gradient([p, v])[0]
        u, slope = braking_bound(self.p_max - p, v, -self.u_min, cond.period, cond.floor(h))
        return _bound_row(self.name, h, cond, u, slope, 1.0)


@dataclass(frozen=True)
class LowerPositionBraking(Barrier):
    """h2 = p - p_m - v₋²/(2u_M): room to brake before p_min at full acceleration u_max > 0
    (the mirror image of h1: v²/(2u_M) is subtracted only while v <= 0)."""

    p_min: float
    u_max: float
    name: str = "h2"
    curvature: str = "concave"

    def value(self, x: np.ndarray) -> float:
        p, v = x
        return p - self.p_min - (v * v / (2 * self.u_max) if v <= 0 else 0.0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        v = x[1]
        return np.array([1.0, -v / self.u_max if v <= 0 else 0.0])

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        p, v = x
        if v <= 0:
            return p - self.p_min - v * v / (2 * self.u_max), [1.0, -v / self.u_max]
        return p - self.p_min - 0.0, [1.0, 0.0]

    def discrete_row(self, system: ControlAffine, x: np.ndarray, cond: Condition) -> Row:
        """h1's bound for the mirrored cart (p -> -p, v -> -v, u -> -u)."""
        p, v = x.tolist()
        h = self.value_gradient([p, v])[0]
        u, slope = braking_bound(p - self.p_min, -v, self.u_max, cond.period, cond.floor(h))
        return _bound_row(self.name, h, cond, -u, slope, -1.0)


@dataclass(frozen=True)
class AxisUpper(Barrier):
    """h = bound - x[i]: a plain upper bound on one state (h3 = v_max - v)."""

    index: int
    bound: float
    name: str = "h"
    curvature: str = "affine"

    def value(self, x: np.ndarray) -> float:
        return self.bound - x[self.index]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        e = np.zeros(len(x))
        e[self.index] = -1.0
        return e

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        e = [0.0] * len(x)
        e[self.index] = -1.0
        return self.bound - x[self.index], e


@dataclass(frozen=True)
class AxisLower(Barrier):
    """h = x[i] - bound: a plain lower bound on one state (h4 = v - v_min)."""

    index: int
    bound: float
    name: str = "h"
    curvature: str = "affine"

    def value(self, x: np.ndarray) -> float:
        return x[self.index] - self.bound

    def gradient(self, x: np.ndarray) -> np.ndarray:
        e = np.zeros(len(x))
        e[self.index] = 1.0
        return e

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        e = [0.0] * len(x)
        e[self.index] = 1.0
        return x[self.index] - self.bound, e


# -- obstacles ------------------------------------------------------------------------------------
class PointBarrier(Barrier):
    """A barrier on a point p. ``through(p, J, cond)`` is its row for a point that a joint
    velocity u moves as ṗ = J u (eqs. 10-11: J_h = ∇h(p) J), the kinematic arm of lesson 3."""

    def through(self, p: np.ndarray, J: np.ndarray, cond: Condition) -> Row:
        """Continuous: J_h u >= -α(h). Discrete: the tangent h(p) + T J_h u >= floor, which
        is the same row with the clipped decrement (the one-step linearisation of p(q))."""
        return self.row_at(self.value(p), self.gradient(p) @ J, cond)

    def row_at(self, h: float, J_h: np.ndarray, cond: Condition) -> Row:
        """The row for a value h and joint-space gradient J_h already computed."""
        return Row(self.name, h, 0.0, J_h, cond.allowance(h))


@dataclass(frozen=True)
class SquaredDistance(PointBarrier):
    """h = ‖x - c‖² - R², eq. (6) and (9): smooth everywhere, cheap gradient 2(x - c)."""

    center: np.ndarray
    radius: float
    name: str = "h"

    def value(self, x: np.ndarray) -> float:
        d = x - self.center
        return float(d @ d) - self.radius**2

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return 2.0 * (x - self.center)

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        d = [a - c for a, c in zip(x, self.center.tolist(), strict=True)]
        return sum([e * e for e in d]) - self.radius**2, [2.0 * e for e in d]

    def gap(self, h: float) -> float:
        """The surface gap ‖x - c‖ - R that this h stands for (negative: overlap)."""
        return math.sqrt(max(h + self.radius**2, 0.0)) - self.radius

    def through_many(self, P: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h and J_h = 2(p - c)ᵀJ for n points at once: P (n, 3), J (n, 3, m)."""
        d = P - self.center
        # a stacked matmul: einsum's parsing alone costs more than the arithmetic here
        return np.add.reduce(d * d, 1) - self.radius**2, 2.0 * (d[:, None, :] @ J)[:, 0]


@dataclass(frozen=True)
class Distance(PointBarrier):
    """h = ‖x - c‖ - R: the geometric clearance, the article's alternative to eq. (6)."""

    center: np.ndarray
    radius: float
    name: str = "h"

    def value(self, x: np.ndarray) -> float:
        return float(np.linalg.norm(x - self.center)) - self.radius

    def gradient(self, x: np.ndarray) -> np.ndarray:
        d = x - self.center
        n = float(np.linalg.norm(d))
        return d / n if n > 1e-12 else np.zeros_like(d)

    def value_gradient(self, x: list[float]) -> tuple[float, list[float]]:
        d = [a - c for a, c in zip(x, self.center.tolist(), strict=True)]
        n = math.sqrt(sum([e * e for e in d]))
        return n - self.radius, [e / n for e in d] if n > 1e-12 else [0.0] * len(d)

    def gap(self, h: float) -> float:
        return h


__all__ = ["ALPHAS", "ALPHA_LATEX", "CONDITIONS", "AxisLower", "AxisUpper", "Barrier",
           "Condition", "Distance", "LowerPositionBraking", "PointBarrier", "Row", "RowBlock",
           "SquaredDistance", "UpperPositionBraking", "braking_bound", "class_k", "row_list",
           "stack"]
