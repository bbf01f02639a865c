"""Record the QPs that lessons pose to ``SafetyFilter.solve``, and store/load them.

A recording is a ``QPSet`` per lesson run: the arguments of every ``solve`` call in order
(u_ref, A, b, H when given) plus the box in force at that call, and which filter object posed it
(``stream``: the energy lesson runs three filters side by side). Replaying a stream in order
through one filter reproduces what the lesson asked, warm state included.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lessons import REGISTRY  # noqa: E402
from lessons.core.barriers import stack  # noqa: E402
from lessons.core.params import ParamSet  # noqa: E402
from lessons.core.safety_filter import SafetyFilter  # noqa: E402

# Every lesson's default run, plus two runs whose infeasible steps come in runs: phase-plane
# at its walls, and lesson 5 at γ = 12 (its default run has three, isolated); and lesson 5 with
# its continuous CBF, whose rows lose their gradient near ḋ = 0.
RUNS: list[tuple[str, list[str]]] = [
    ("phase-plane", []), ("phase-plane", ["gamma=50"]), ("disk-2d", []), ("puma-wrist", []),
    ("energy-cbf", []), ("human-replay", []), ("human-replay", ["gamma=12"]),
    ("human-replay", ["condition=continuous"]),
]


@dataclass
class QPSet:
    label: str
    m: int
    k: int
    W: np.ndarray
    stream: np.ndarray  # (N,) which filter object posed the QP
    u_ref: np.ndarray  # (N, m)
    A: np.ndarray  # (N, k, m)
    b: np.ndarray  # (N, k)
    lo: np.ndarray  # (N, m)
    hi: np.ndarray  # (N, m)
    H: np.ndarray | None = None  # (N, m, m) when the lesson passes its own H
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.b)

    def qp(self, i: int) -> tuple:
        """(u_ref, A, b, H, lo, hi) of QP i."""
        H = None if self.H is None else self.H[i]
        return self.u_ref[i], self.A[i], self.b[i], H, self.lo[i], self.hi[i]

    def subset(self, idx: np.ndarray) -> QPSet:
        idx = np.asarray(idx)
        return QPSet(self.label, self.m, self.k, self.W, self.stream[idx], self.u_ref[idx],
                     self.A[idx], self.b[idx], self.lo[idx], self.hi[idx],
                     None if self.H is None else self.H[idx], dict(self.meta))

    def filters(self) -> dict[int, SafetyFilter]:
        """One fresh filter per stream, as the lesson built them."""
        out = {}
        for s in np.unique(self.stream):
            i = int(np.flatnonzero(self.stream == s)[0])
            out[int(s)] = SafetyFilter(self.m, self.k, self.lo[i], self.hi[i], weights=self.W)
        return out


def record(lesson_id: str, assignments: list[str] | None = None) -> QPSet:
    """Run a lesson with its defaults (plus ``assignments``) and keep every QP it posed."""
    assignments = assignments or []
    cls = REGISTRY[lesson_id]
    values = ParamSet(cls.PARAMS).parse_assignments(assignments)
    rows: list[tuple] = []
    ids: dict[int, int] = {}
    orig, orig_enforce = SafetyFilter.solve, SafetyFilter.enforce
    inside = [False]  # in an enforce call: its solve (if any) is the QP already recorded

    def keep(filt, u_ref, A, b, H):
        sid = ids.setdefault(id(filt), len(ids))
        rows.append((sid, filt.m, filt.k, filt.W.copy(), np.array(u_ref, float),
                     np.array(A, float), np.array(b, float),
                     None if H is None else np.array(H, float), filt.lo.copy(), filt.hi.copy()))

    def solve(filt, u_ref, A, b, H=None, use_shortcut=True, cone=None):
        if cone is not None:  # a cone step is no QP for quadprog: solved, not recorded
            return orig(filt, u_ref, A, b, H=H, use_shortcut=use_shortcut, cone=cone)
        if not inside[0]:
            keep(filt, u_ref, A, b, H)
        return orig(filt, u_ref, A, b, H=H, use_shortcut=use_shortcut)

    def enforce(filt, u_ref, qp_rows, H=None, cone=None):
        # enforce settles most m = 1 steps without solve: record the QP it stands for
        if cone is None:
            A, b = stack(qp_rows) if len(qp_rows) else filt._no_rows
            keep(filt, u_ref, A, b, H)
        inside[0] = cone is None
        try:
            return orig_enforce(filt, u_ref, qp_rows, H=H, cone=cone)
        finally:
            inside[0] = False

    SafetyFilter.solve, SafetyFilter.enforce = solve, enforce
    try:
        cls(**values).run()
    finally:
        SafetyFilter.solve, SafetyFilter.enforce = orig, orig_enforce
    m, k, W = rows[0][1], rows[0][2], rows[0][3]
    n = len(rows)
    has_H = rows[0][7] is not None
    return QPSet(
        " ".join([lesson_id, *assignments]), m, k, W,
        np.array([r[0] for r in rows]),
        np.array([r[4] for r in rows]).reshape(n, m),
        np.array([r[5] for r in rows]).reshape(n, k, m),
        np.array([r[6] for r in rows]).reshape(n, k),
        np.array([r[8] for r in rows]), np.array([r[9] for r in rows]),
        np.array([r[7] for r in rows]) if has_H else None,
    )


def record_all(runs=None) -> list[QPSet]:
    return [record(lid, ass) for lid, ass in (runs or RUNS)]


def simple_shortcut_settles(qs: QPSet, i: int, tol: float = 1e-9) -> bool:
    """Whether the filter's original shortcut (box-clipped u_ref, then the projection onto the
    single most violated row) settles QP i: the issue's definition of an easy step. The rest are
    the "hard cases"."""
    u_ref, A, b, H, lo, hi = qs.qp(i)
    scale = tol * (1 + np.abs(b))
    if H is None:
        u0 = np.clip(u_ref, lo, hi)
    else:
        if (u_ref < lo - 1e-12).any() or (u_ref > hi + 1e-12).any():
            return False
        u0 = u_ref
    if (A @ u0 - b >= -scale).all():
        return True
    viol = b - A @ u_ref
    j = int(viol.argmax())
    Hinv_a = A[j] / qs.W if H is None else np.linalg.solve(0.5 * (H + H.T), A[j])
    den = float(A[j] @ Hinv_a)
    if den <= 1e-14:
        return False
    u1 = u_ref + Hinv_a * (viol[j] / den)
    if (u1 < lo - 1e-12).any() or (u1 > hi + 1e-12).any():
        return False
    return bool((A @ u1 - b >= -scale).all())


def polish_active(P: np.ndarray, r: np.ndarray, C: np.ndarray, d: np.ndarray,
                  act: np.ndarray, x: np.ndarray) -> np.ndarray:
    """An active-set QP answer made exact: min ½(u - r)ᵀP(u - r) s.t. C u >= d with the rows
    ``act`` held as equalities, solved as one KKT system, kept when certified (multipliers
    >= 0, every constraint met), else the solver's own answer ``x``. Shared by the bench's
    reference and the tests' oracle."""
    m = len(r)
    Ca = C[act]
    K = np.block([[P, -Ca.T], [Ca, np.zeros((len(act), len(act)))]])
    try:
        sol = np.linalg.solve(K, np.concatenate([P @ r, d[act]]))
    except np.linalg.LinAlgError:
        return x
    u, lam = sol[:m], sol[m:]
    if (lam >= -1e-9).all() and (C @ u - d >= -1e-9 * (1 + np.abs(d))).all():
        return u
    return x


def save(sets: list[QPSet], path: Path) -> None:
    arrays = {}
    for j, qs in enumerate(sets):
        p = f"s{j}_"
        arrays[p + "label"] = np.array(qs.label)
        arrays[p + "W"] = qs.W
        for name in ("stream", "u_ref", "A", "b", "lo", "hi"):
            arrays[p + name] = getattr(qs, name)
        if qs.H is not None:
            arrays[p + "H"] = qs.H
        for key, val in qs.meta.items():
            arrays[p + "meta_" + key] = np.asarray(val)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def load(path: Path) -> list[QPSet]:
    z = np.load(path)
    out = []
    j = 0
    while f"s{j}_label" in z:
        p = f"s{j}_"
        A = z[p + "A"]
        meta = {key[len(p) + 5:]: z[key] for key in z.files if key.startswith(p + "meta_")}
        out.append(QPSet(str(z[p + "label"]), A.shape[2], A.shape[1], z[p + "W"],
                         z[p + "stream"], z[p + "u_ref"], A, z[p + "b"], z[p + "lo"],
                         z[p + "hi"], z[p + "H"] if (p + "H") in z.files else None, meta))
        j += 1
    return out
