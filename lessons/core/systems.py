"""Control-affine systems x' = f(x) + g(x) u (eq. 1) and their exact sampled-data models.

Barriers only need f and g to turn h into a continuous-time QP row, so a system is those two
maps. The linear lessons' systems (x' = A x + B u) also give their exact zero-order-hold
discretization x_{k+1} = Φ x_k + Γ u_k: a digital controller holds u for one period, and for a
linear plant that is solved exactly, so a lesson that integrates with it adds no integration
error of its own, and a discrete-time barrier condition predicts the very next state the
simulation will produce.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.linalg import expm


class ControlAffine:
    """x' = f(x) + g(x) u with n states and m inputs."""

    n: int
    m: int

    def f(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def g(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def euler(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Forward Euler, the companion code's integrator."""
        return x + dt * (self.f(x) + self.g(x) @ u)


class LinearSystem(ControlAffine):
    """x' = A x + B u: f(x) = A x, g(x) = B, and the exact zero-order hold."""

    def __init__(self, A: np.ndarray, B: np.ndarray) -> None:
        self.A = np.array(A, dtype=float)
        self.B = np.array(B, dtype=float).reshape(len(self.A), -1)
        self.n, self.m = self.B.shape
        self._zoh: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._zoh_lists: dict[float, tuple[list[list[float]], list[list[float]]]] = {}
        # the nonzeros of A (i, j, a_ij) and of each column of B (i, b_ij), for ``lie``
        self._A_nz = [(i, j, a) for (i, j), a in np.ndenumerate(self.A) if a != 0.0]
        self._B_nz = [[(i, b) for i, b in enumerate(col) if b != 0.0] for col in self.B.T.tolist()]

    def f(self, x: np.ndarray) -> np.ndarray:
        return self.A @ x

    def g(self, x: np.ndarray) -> np.ndarray:
        return self.B

    def lie(self, x: list[float], dh: list[float]) -> tuple[float, list[float]]:
        """(∂h/∂x f(x), ∂h/∂x g(x)) in plain floats for a gradient dh at x: a barrier's
        continuous row without a numpy call (``Barrier.row``)."""
        lf = 0.0
        for i, j, a in self._A_nz:
            lf += dh[i] * (a * x[j])
        return lf, [sum([dh[i] * b for i, b in col]) for col in self._B_nz]

    def zoh(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Φ, Γ) with x(t + dt) = Φ x(t) + Γ u for u held constant over the step:
        Φ = e^{A dt}, Γ = ∫₀^dt e^{A s} ds B, both from one exponential of [[A, B], [0, 0]]."""
        found = self._zoh.get(dt)
        if found is None:
            found = self._zoh[dt] = _zoh(self.A.tobytes(), self.B.tobytes(), self.n, self.m,
                                         float(dt))
        return found

    def zoh_lists(self, dt: float) -> tuple[list[list[float]], list[list[float]]]:
        """``zoh`` as nested lists of plain floats (the discrete rows' arithmetic)."""
        found = self._zoh_lists.get(dt)
        if found is None:
            phi, gamma = self.zoh(dt)
            found = self._zoh_lists[dt] = (phi.tolist(), gamma.tolist())
        return found

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The exact state after holding u for dt."""
        phi, gamma = self.zoh(dt)
        return phi @ x + gamma @ np.asarray(u, float).reshape(self.m)


@functools.lru_cache(maxsize=64)
def _zoh(a: bytes, b: bytes, n: int, m: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    big = np.zeros((n + m, n + m))
    big[:n, :n] = np.frombuffer(a).reshape(n, n)
    big[:n, n:] = np.frombuffer(b).reshape(n, m)
    e = expm(big * dt)
    phi, gamma = e[:n, :n].copy(), e[:n, n:].copy()
    phi.flags.writeable = gamma.flags.writeable = False  # cached: shared by every caller
    return phi, gamma


class DoubleIntegrator(LinearSystem):
    """p'' = u with x = (p, v): f = (v, 0), g = (0, 1)ᵀ (the article's 1-D mass with M = 1).

    Its zero-order hold is p' = p + v dt + u dt²/2, v' = v + u dt, written out in ``step``
    (the same numbers as ``zoh``, without the matrix products on the 1 kHz path)."""

    def __init__(self) -> None:
        super().__init__([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        p, v = float(x[0]), float(x[1])
        a = float(u[0])
        return np.array([p + dt * v + 0.5 * dt * dt * a, v + dt * a])

    def lie(self, x: list[float], dh: list[float]) -> tuple[float, list[float]]:
        """f = (v, 0), g = (0, 1): L_f h = ∂h/∂p·v, L_g h = ∂h/∂v."""
        return dh[0] * x[1], [dh[1]]


class SingleIntegrator(LinearSystem):
    """x' = u in R^n: f = 0, g = I (the 2-D disk example and the kinematic PUMA). Holding u
    for dt moves x by dt·u exactly, so forward Euler already is its zero-order hold."""

    def __init__(self, n: int = 2) -> None:
        super().__init__(np.zeros((n, n)), np.eye(n))

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        return x + dt * np.asarray(u, float)

    def lie(self, x: list[float], dh: list[float]) -> tuple[float, list[float]]:
        """f = 0, g = I: L_f h = 0, L_g h = ∂h/∂x."""
        return 0.0, dh
