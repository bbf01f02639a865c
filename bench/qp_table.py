"""The filter against the solvers a user would pick instead, on the lessons' own QPs.

    python bench/qp_table.py [--from tests/data/lesson_qps.npz]

Every QP a lesson run posed (``qp_record.RUNS``, recorded afresh unless ``--from`` names a
saved set) is replayed in order through: the filter (exact shortcuts, then clarabel), its
clarabel path alone (``use_shortcut=False``), and as references quadprog, daqp and OSQP
(warm-started, eps 1e-8). Each solver gets the lesson's arguments (u_ref, A, b, H, box), and
its time includes building its own input layout from them (for the filter: ``set_box``, as
lesson 5 calls it every step, then ``solve``). Each solver replays the whole sequence
three times (fresh state each pass; the solvers take turns every 100 QPs); a QP's time is its
fastest pass. Errors are max |u - u*|∞ against the exact optimum (quadprog's active set,
solved as a KKT system and checked). "hard" columns are over the steps that the filter's
original shortcut (clip, then one projection) cannot settle, infeasible ones excluded;
"infeas" is the median over infeasible steps, "found" how many of them the solver reported as
infeasible. The
references are bench extras: ``pip install -e '.[bench]'``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from qp_record import (  # noqa: E402
    QPSet,
    load,
    polish_active,
    record_all,
    simple_shortcut_settles,
)

from lessons.core.safety_filter import INFEASIBLE, INVALID  # noqa: E402

BAD = (INFEASIBLE, INVALID)


# -- references ------------------------------------------------------------------------------
class Quadprog:
    name = "quadprog"

    def __init__(self, qs: QPSet) -> None:
        import quadprog

        self._solve = quadprog.solve_qp
        m, k = qs.m, qs.k
        self.m, self.k = m, k
        self.C = np.zeros((m, k + 2 * m))  # quadprog wants C u >= d with C as columns
        self.C[:, k:k + m] = np.eye(m)
        self.C[:, k + m:] = -np.eye(m)
        self.d = np.zeros(k + 2 * m)
        self.Pd = np.diag(qs.W)

    def __call__(self, u_ref, A, b, H, lo, hi):
        k, m = self.k, self.m
        P = self.Pd if H is None else 0.5 * (H + H.T)
        self.C[:, :k] = A.T
        self.d[:k] = b
        self.d[k:k + m] = lo
        self.d[k + m:] = -hi
        try:
            x, _, _, _, _, iact = self._solve(P, P @ u_ref, self.C, self.d)
        except ValueError:  # "constraints are inconsistent, no solution"
            return None, True
        return x, False

    def active(self, u_ref, A, b, H, lo, hi):
        """The optimum with its active set (for the exact reference)."""
        P = self.Pd if H is None else 0.5 * (H + H.T)
        self(u_ref, A, b, H, lo, hi)
        try:
            x, _, _, _, lag, iact = self._solve(P, P @ u_ref, self.C, self.d)
        except ValueError:
            return None, None, P
        return x, iact[iact > 0] - 1, P


class Daqp:
    name = "daqp"

    def __init__(self, qs: QPSet) -> None:
        import daqp

        self._solve = daqp.solve
        m, k = qs.m, qs.k
        self.m, self.k = m, k
        self.up = np.empty(m + k)
        self.low = np.empty(m + k)
        self.up[m:] = 1e30
        self.sense = np.zeros(m + k, dtype=np.int32)
        self.Pd = np.diag(qs.W)

    def __call__(self, u_ref, A, b, H, lo, hi):
        m = self.m
        P = self.Pd if H is None else 0.5 * (H + H.T)
        self.up[:m] = hi
        self.low[:m] = lo
        self.low[m:] = b
        x, _, flag, _ = self._solve(P, -(P @ u_ref), A, self.up, self.low, self.sense)
        if flag == -1:
            return None, True
        return (np.asarray(x) if flag == 1 else None), False


class Osqp:
    name = "OSQP"

    def __init__(self, qs: QPSet) -> None:
        import osqp
        from scipy import sparse

        m, k = qs.m, qs.k
        self.m, self.k = m, k
        self.general = qs.H is not None
        Pm = np.triu(np.ones((m, m))) if self.general else np.diag(qs.W)
        self.P = sparse.csc_matrix(Pm)
        self.iu = np.nonzero(np.triu(np.ones((m, m))).T)  # CSC order of the upper triangle
        Am = np.vstack([np.ones((k, m)), np.eye(m)])
        self.Acsc = sparse.csc_matrix(Am)
        self.ai = np.nonzero(Am.T)
        self.Afull = np.zeros((k + m, m))
        self.Afull[k:] = np.eye(m)
        self.l = np.empty(k + m)
        self.u = np.empty(k + m)
        self.u[:k] = np.inf
        self.Pd = np.diag(qs.W)
        self.solver = osqp.OSQP()
        self.solver.setup(self.P, np.zeros(m), self.Acsc, -np.ones(k + m), np.ones(k + m),
                          verbose=False, eps_abs=1e-8, eps_rel=1e-8, warm_starting=True,
                          polishing=False, max_iter=20000)

    def __call__(self, u_ref, A, b, H, lo, hi):
        k = self.k
        P = self.Pd if H is None else 0.5 * (H + H.T)
        self.Afull[:k] = A
        self.l[:k] = b
        self.l[k:] = lo
        self.u[k:] = hi
        kw = {"q": -(P @ u_ref), "l": self.l, "u": self.u,
              "Ax": self.Afull.T[self.ai[0], self.ai[1]]}
        if self.general:
            kw["Px"] = P.T[self.iu[0], self.iu[1]]
        self.solver.update(**kw)
        res = self.solver.solve()
        status = res.info.status
        if "infeasible" in status and "dual" not in status:
            return None, True
        return (np.asarray(res.x) if status.startswith("solved") else None), False


def exact_reference(qs: QPSet, i: int, qp: Quadprog):
    """u* of QP i (None if infeasible): quadprog's active set solved as a KKT system, kept
    when certified (multipliers >= 0, every constraint met), else quadprog's own answer."""
    u_ref, A, b, H, lo, hi = qs.qp(i)
    x, act, P = qp.active(u_ref, A, b, H, lo, hi)
    if x is None:
        return None
    m = qs.m
    C = np.vstack([A, np.eye(m), -np.eye(m)])
    d = np.concatenate([b, lo, -hi])
    if len(act):
        return polish_active(P, u_ref, C, d, act, x)
    return u_ref.copy() if (C @ u_ref - d >= -1e-9 * (1 + np.abs(d))).all() else x


# -- replay -----------------------------------------------------------------------------------
class _FilterRun:
    """The filter over the recording, one QP at a time, with fresh filters per pass."""

    def __init__(self, qs: QPSet, use_shortcut: bool) -> None:
        self.qs, self.use_shortcut = qs, use_shortcut
        self.filters = qs.filters()

    def __call__(self, i: int):
        u_ref, A, b, H, lo, hi = self.qs.qp(i)
        f = self.filters[int(self.qs.stream[i])]
        t0 = time.perf_counter()
        f.set_box(lo, hi)  # timed: lesson 5 sets it every step, the references write theirs
        res = f.solve(u_ref, A, b, H=H, use_shortcut=self.use_shortcut)
        t = time.perf_counter() - t0
        return res.u, res.status in BAD, t * 1e6, res.status


class _RefRun:
    """A reference solver over the recording (fresh per pass: a warm start begins alike)."""

    def __init__(self, qs: QPSet, cls) -> None:
        self.qs, self.solver = qs, cls(qs)

    def __call__(self, i: int):
        args = self.qs.qp(i)
        t0 = time.perf_counter()
        x, infeasible = self.solver(*args)
        t = time.perf_counter() - t0
        return x, infeasible, t * 1e6, None


def measure(qs: QPSet, refs=("quadprog", "daqp", "OSQP"), passes: int = 3,
            block: int = 100) -> dict:
    """Per solver: times (µs, per QP the minimum over ``passes`` passes), errors vs the exact
    optimum, infeasibility flags. The solvers take turns every ``block`` QPs (each keeps its
    own state along the sequence): short enough that the machine's noise and drift hit all
    of them alike, long enough that each runs as it would alone (its code and data warm)."""
    n = len(qs)
    qp = Quadprog(qs)
    exact = [exact_reference(qs, i, qp) for i in range(n)]
    infeasible = np.array([e is None for e in exact])
    hard = (np.asarray(qs.meta["hard"], bool) if "hard" in qs.meta
            else np.array([not simple_shortcut_settles(qs, i) for i in range(n)]))
    makers = {"filter": lambda: _FilterRun(qs, True),
              "clarabel path": lambda: _FilterRun(qs, False)}
    classes = {"quadprog": Quadprog, "daqp": Daqp, "OSQP": Osqp}
    for name in refs:
        try:
            classes[name](qs)
        except ImportError:
            continue
        makers[name] = (lambda c: lambda: _RefRun(qs, c))(classes[name])
    out = {name: {"t": np.full(n, np.inf), "err": np.full(n, np.nan),
                  "inf": np.zeros(n, bool), "status": [None] * n} for name in makers}
    for _ in range(passes):
        runs = {name: make() for name, make in makers.items()}
        for start in range(0, n, block):
            for name, run in runs.items():
                rec = out[name]
                for i in range(start, min(start + block, n)):
                    x, inf, t, status = run(i)
                    rec["t"][i] = min(rec["t"][i], t)
                    rec["inf"][i] = inf
                    rec["status"][i] = status
                    if exact[i] is not None and x is not None:
                        rec["err"][i] = float(np.abs(np.asarray(x) - exact[i]).max())
    return {"solvers": out, "infeasible": infeasible, "hard": hard & ~infeasible, "n": n}


def _fmt(a: np.ndarray, q: float | None = None) -> str:
    if a.size == 0:
        return "—"
    return f"{(np.median(a) if q is None else np.percentile(a, q)):.1f}"


def print_table(sets: list[QPSet], refs=("quadprog", "daqp", "OSQP")) -> list[dict]:
    """Print the comparison for each recorded run and the issue's two ratios."""
    results = []
    print("\nQPs recorded from the lessons, replayed in order (µs per QP; err = max |u - u*|∞; "
          "hard = steps the original shortcut cannot settle)")
    for qs in sets:
        r = measure(qs, refs)
        results.append(r)
        inf, hard = r["infeasible"], r["hard"]
        print(f"\n{qs.label}: {r['n']} QPs, {int(hard.sum())} hard, {int(inf.sum())} infeasible "
              f"(m={qs.m}, k={qs.k}{', own H' if qs.H is not None else ''})")
        print(f"  {'solver':14s} {'median':>7s} {'p99':>7s} {'hard':>7s} {'hard p99':>8s} "
              f"{'infeas':>7s} {'found':>6s} {'max err':>9s}")
        for name, rec in r["solvers"].items():
            t, err = rec["t"], rec["err"]
            feas_err = err[~inf]
            missing = int(np.isnan(feas_err).sum())
            e = f"{np.nanmax(feas_err):.1e}" if np.isfinite(feas_err).any() else "—"
            if missing:
                e += f" ({missing} unsolved)"
            found = f"{int(rec['inf'][inf].sum())}/{int(inf.sum())}"
            print(f"  {name:14s} {_fmt(t):>7s} {_fmt(t, 99):>7s} {_fmt(t[hard]):>7s} "
                  f"{_fmt(t[hard], 99):>8s} {_fmt(t[inf]):>7s} {found:>6s} {e:>9s}")
        s = r["solvers"]
        if "quadprog" in s and hard.any():
            q = np.median(s["quadprog"]["t"][hard])
            cp = np.median(s["clarabel path"]["t"][hard])
            fl = np.median(s["filter"]["t"][hard])
            print(f"  hard cases / quadprog median: clarabel path {cp / q:.2f}×, "
                  f"filter {fl / q:.2f}×")
        if inf.any():
            fe = s["filter"]["t"]
            feas_hard = fe[hard] if hard.any() else fe[~inf]
            cost = np.median(fe[inf])
            line = (f"  infeasible median (filter) / its feasible hard median: "
                    f"{cost / np.median(feas_hard):.2f}×")
            if "clarabel path" in s:  # what solving a feasible QP with clarabel costs
                qp = np.median(s["clarabel path"]["t"][~inf])
                line += f"; / a feasible QP through clarabel: {cost / qp:.2f}×"
            print(line)
        stat = s["filter"]["status"]
        counts = {x: stat.count(x) for x in sorted(set(stat))}
        print(f"  filter statuses {counts}")
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from", dest="path", type=Path, default=None)
    args = ap.parse_args()
    sets = load(args.path) if args.path else record_all()
    print_table(sets)


if __name__ == "__main__":
    main()
