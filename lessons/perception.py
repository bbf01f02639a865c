"""Causal estimation of an obstacle's position, velocity and acceleration from tracker samples.

The second-order CBF of eq. 17 needs the obstacle's velocity and acceleration, but a tracker
streams positions only; the experiment in the article differentiates them with a
Savitzky-Golay filter. Here the filter is *causal*: it fits a polynomial of degree ``order`` to
the last ``window`` samples by least squares and evaluates it, and its derivatives, at the
newest sample. Nothing from the future is used, so the estimate lags a little but can run live.

Two ways to compute the same fit:
* uniform spacing at the nominal rate (the usual case): a dot product with coefficients from
  ``scipy.signal.savgol_coeffs(pos=window-1)``, precomputed once;
* anything else (dropouts, jitter, a stream at another rate): an ordinary least-squares fit on
  the actual time stamps. On a uniform grid that fit *is* Savitzky-Golay, so the two paths
  agree where they overlap, and a gap never distorts the derivatives the way pretending the
  samples were evenly spaced would.

``method="fd"`` gives backward finite differences instead, to show in the lesson why nobody
differentiates raw marker data twice: with 1 mm noise at 100 Hz the acceleration noise is
about 25 m/s².
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

METHODS = ("savgol", "fd")
_UNIFORM_RTOL = 1e-3  # spacing within 0.1 % of 1/rate_hz counts as uniform (CSV rounding)

Estimate = tuple[np.ndarray, np.ndarray, np.ndarray]


class ObstacleEstimator:
    """Streaming estimator: ``push`` samples as they arrive, ``estimate``/``predict`` any time.

    Until ``window`` samples have arrived, a short exact-ish quadratic would turn 1 mm of noise
    into metres per second squared, so the start-up is deliberately modest: one sample gives
    v = a = 0, then a straight-line fit gives v with a = 0, and the full fit starts with a full
    buffer (``ready``). ``window`` only matters for savgol; fd uses the last three samples.
    """

    def __init__(self, method: str = "savgol", window: int = 11, order: int = 2,
                 rate_hz: float = 100.0) -> None:
        _validate(method, window, order, rate_hz)
        self.method = method
        self.window = window
        self.order = order
        self.rate_hz = float(rate_hz)
        self._dt = 1.0 / self.rate_hz
        size = window if method == "savgol" else 3
        self._t = np.zeros(size)
        self._p = np.zeros((size, 3))
        self._coeffs = _savgol_matrix(window, order, self._dt)
        self.reset()

    def reset(self) -> None:
        """Forget all samples (a new run, or a tracker that lost the object for good)."""
        self._count = 0
        self._cache: np.ndarray | None = None

    @property
    def count(self) -> int:
        """Samples in the buffer (at most ``window`` for savgol, 3 for fd)."""
        return self._count

    @property
    def ready(self) -> bool:
        """True once the buffer is full, i.e. the estimate has its nominal noise and lag."""
        return self._count == self._t.size

    @property
    def last_time(self) -> float | None:
        """Time stamp of the newest sample, or None before the first one."""
        return float(self._t[self._count - 1]) if self._count else None

    def push(self, t: float, p: np.ndarray) -> None:
        """Add one measurement; time stamps must increase strictly."""
        p = np.asarray(p, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or not math.isfinite(t):
            raise ValueError(f"push needs a finite time and a finite 3-vector, got {t}, {p}")
        last = self.last_time
        if last is not None and t <= last:
            raise ValueError(f"time must increase: got t = {t} after t = {last}")
        if self._count == self._t.size:
            self._t[:-1] = self._t[1:]
            self._p[:-1] = self._p[1:]
            self._count -= 1
        self._t[self._count] = t
        self._p[self._count] = p
        self._count += 1
        self._cache = None

    def estimate(self) -> Estimate:
        """(p, v, a) at the time of the newest sample, as new arrays."""
        p, v, a = self._pva().copy()
        return p, v, a

    def predict(self, t: float) -> Estimate:
        """Constant-acceleration extrapolation of the estimate from the newest sample to ``t``.

        Compensates a known latency, or bridges a dropout; the error grows with the horizon
        squared, so the caller should cap how far ahead it trusts this. One 3×3 product: a
        lesson asks for it every control step, several times per tracker sample.
        """
        pva = self._pva()
        h = float(t - self._t[self._count - 1])
        p, v, a = np.array(((1.0, h, 0.5 * h * h), (0.0, 1.0, h), (0.0, 0.0, 1.0))) @ pva
        return p, v, a

    def _pva(self) -> np.ndarray:
        """The (3, 3) rows p, v, a of the newest sample's estimate, fitted once per sample."""
        if self._count == 0:
            raise RuntimeError("no measurement yet: push a sample before estimating")
        if self._cache is None:
            t, p = self._t[: self._count], self._p[: self._count]
            self._cache = (np.array(_finite_differences(t, p)) if self.method == "fd"
                           else self._fit(t, p))
        return self._cache

    def _fit(self, t: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(3, 3) rows p, v, a."""
        if self.ready and _uniform(t, self._dt):
            return self._coeffs @ p
        degree = self.order if self.ready else min(self._count - 1, 1)
        return np.array(_polyfit(t, p, degree))


def _validate(method: str, window: int, order: int, rate_hz: float) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not isinstance(order, Integral) or not 1 <= order <= 5:
        raise ValueError(f"order must be an integer from 1 to 5, got {order!r}")
    if not isinstance(window, Integral) or window % 2 == 0:
        raise ValueError(f"window must be an odd integer, got {window!r}")
    if window <= order:
        raise ValueError(f"window ({window}) must be larger than order ({order})")
    if not (isinstance(rate_hz, Real) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be a positive number, got {rate_hz!r}")


def _savgol_matrix(window: int, order: int, dt: float) -> np.ndarray:
    """(3, window) rows giving p, v, a at the last sample of a uniform window. scipy.signal
    is imported here, once per estimator: at the top it cost every command ~0.7 s."""
    from scipy.signal import savgol_coeffs

    return np.stack([
        savgol_coeffs(window, order, deriv=k, delta=dt, pos=window - 1, use="dot")
        for k in range(3)
    ])


def _uniform(t: np.ndarray, dt: float) -> bool:
    return bool(np.abs(np.diff(t) - dt).max() <= _UNIFORM_RTOL * dt)


def _polyfit(t: np.ndarray, p: np.ndarray, degree: int) -> Estimate:
    """Least-squares polynomial on the actual times, centred on the newest sample.

    Centring makes the coefficients the derivatives at that sample directly; scaling by the
    window span keeps the Vandermonde matrix well conditioned for any rate.
    """
    zero = np.zeros(3)
    if degree == 0:
        return p[-1].copy(), zero, zero.copy()
    span = max(float(t[-1] - t[0]), 1e-12)
    s = (t - t[-1]) / span
    vander = s[:, None] ** np.arange(degree + 1)
    c = np.linalg.lstsq(vander, p, rcond=None)[0]
    acc = 2.0 * c[2] / span**2 if degree >= 2 else zero
    return c[0], c[1] / span, acc


def _finite_differences(t: np.ndarray, p: np.ndarray) -> Estimate:
    """Backward differences on the last three samples, valid for uneven spacing too."""
    zero = np.zeros(3)
    if t.size == 1:
        return p[-1].copy(), zero, zero.copy()
    h1 = t[-1] - t[-2]
    v1 = (p[-1] - p[-2]) / h1
    if t.size == 2:
        return p[-1].copy(), v1, zero
    h2 = t[-2] - t[-3]
    v2 = (p[-2] - p[-3]) / h2
    return p[-1].copy(), v1, 2.0 * (v1 - v2) / (h1 + h2)
