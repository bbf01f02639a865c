"""Write the recorded-QP fixture for the tests: ``tests/data/lesson_qps.npz``.

    python bench/record_qps.py [--out PATH]

Every run in ``qp_record.RUNS`` is recorded; the fixture keeps, per run, its hard cases (the
steps the original shortcut cannot settle, infeasible ones included; at most ``--max-hard``,
infeasible steps first) and an evenly spaced sample of the easy ones, in their original order.
``meta_hard`` marks which kept QPs are hard. Rerun after a lesson changes what it asks;
``--only-new`` keeps the sets the fixture has and records just the runs it lacks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from qp_record import RUNS, load, record_all, save, simple_shortcut_settles  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _infeasible(qs, i) -> bool:
    import quadprog  # test/bench extra

    u_ref, A, b, H, lo, hi = qs.qp(i)
    P = np.diag(qs.W) if H is None else 0.5 * (H + H.T)
    C = np.vstack([A, np.eye(qs.m), -np.eye(qs.m)]).T.copy()
    try:
        quadprog.solve_qp(P, P @ u_ref, C, np.concatenate([b, lo, -hi]))
    except ValueError:
        return True
    return False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "lesson_qps.npz")
    ap.add_argument("--max-hard", type=int, default=300)
    ap.add_argument("--easy", type=int, default=60)
    ap.add_argument("--only-new", action="store_true")
    args = ap.parse_args()
    kept = load(args.out) if args.only_new and args.out.exists() else []
    have = {qs.label for qs in kept}
    runs = [(lid, ass) for lid, ass in RUNS if " ".join([lid, *ass]) not in have]
    for qs in record_all(runs) if runs else []:
        n = len(qs)
        hard = np.array([not simple_shortcut_settles(qs, i) for i in range(n)])
        hard_idx = np.flatnonzero(hard)
        inf = np.array([_infeasible(qs, i) for i in hard_idx], bool)
        rng = np.random.default_rng(15)
        rest = hard_idx[~inf]
        budget = max(args.max_hard - int(inf.sum()), 0)
        if len(rest) > budget:
            rest = np.sort(rng.choice(rest, budget, replace=False))
        easy_idx = np.flatnonzero(~hard)
        easy_idx = easy_idx[np.linspace(0, len(easy_idx) - 1, min(args.easy, len(easy_idx)))
                            .astype(int)] if len(easy_idx) else easy_idx
        idx = np.unique(np.concatenate([hard_idx[inf], rest, easy_idx]))
        sub = qs.subset(idx)
        sub.meta["hard"] = hard[idx]
        sub.meta["of_steps"] = n
        kept.append(sub)
        print(f"{qs.label:28s} {n:6d} QPs, {hard.sum():5d} hard ({inf.sum()} infeasible) "
              f"-> kept {len(idx)}")
    save(kept, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    assert len(load(args.out)) == len(kept)


if __name__ == "__main__":
    main()
