"""Per-step filter cost and real-time factor of every lesson.

    python bench/bench.py [LESSON ...] [--set NAME=VALUE]

For each lesson: a headless run with its defaults gives the real-time factor (simulated seconds
per wall second, whole step: model, filter, integration, recording). The QPs that run posed are
captured and replayed twice: through ``SafetyFilter.solve`` (exact shortcut first, clarabel
when needed) and straight into the reused clarabel solver (every step a real QP). Medians and
p99 in µs. The article reports ~19 µs per QP (C++, i7-9700K). Machines here are noisy: compare
numbers within one run.

Then the comparison table (``qp_table.py``): the same lessons' QPs recorded and replayed through
the filter, its clarabel path, quadprog, daqp and OSQP, with errors against the exact optimum
and the ratios the filter is held to (skip with ``--no-table``; needs the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lessons import REGISTRY  # noqa: E402
from lessons.core.params import ParamSet  # noqa: E402
from lessons.core.safety_filter import SafetyFilter  # noqa: E402


class Recorder:
    """Wraps a filter's ``solve`` to keep each problem it was asked."""

    def __init__(self) -> None:
        self.calls: list[tuple[SafetyFilter, tuple, dict, tuple]] = []
        self._orig = SafetyFilter.solve

    def __enter__(self) -> Recorder:
        rec = self

        def solve(filt, *args, **kw):
            rec.calls.append((filt, tuple(np.array(a, copy=True) for a in args), kw,
                              (filt.lo.copy(), filt.hi.copy())))
            return rec._orig(filt, *args, **kw)

        SafetyFilter.solve = solve
        return self

    def __exit__(self, *exc) -> None:
        SafetyFilter.solve = self._orig


def _stats(times_us: list[float]) -> str:
    a = np.asarray(times_us)
    return f"median {np.median(a):7.2f} µs   p99 {np.percentile(a, 99):7.2f} µs"


def _replay(calls, force_qp: bool) -> list[float]:
    out = []
    for filt, args, kw, box in calls:
        u_ref, A, b = args[:3]
        H = kw.get("H", args[3] if len(args) > 3 else None)
        filt.set_box(*box)  # the box in force when the lesson asked (lesson 5 moves it)
        t0 = time.perf_counter()
        filt.solve(u_ref, A, b, H=H, use_shortcut=not force_qp)
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def bench_lesson(lesson_id: str, assignments: list[str]) -> None:
    cls = REGISTRY[lesson_id]
    values = ParamSet(cls.PARAMS).parse_assignments(assignments)
    lesson = cls(**values)
    t0 = time.perf_counter()
    lesson.run()
    wall = time.perf_counter() - t0
    sim = lesson.n_steps * lesson.p["dt"]
    with Recorder() as rec:
        cls(**values).run()
    calls = rec.calls[:: max(1, len(rec.calls) // 5000)]
    counts = {s: lesson.history.status.count(s) for s in set(lesson.history.status)}
    label = " ".join([lesson_id, *assignments])
    print(f"\n{label}  ({lesson.n_steps} steps of {lesson.p['dt'] * 1e3:g} ms; "
          f"statuses {counts})")
    print(f"  whole step         {wall / lesson.n_steps * 1e6:8.2f} µs   "
          f"real-time factor {sim / wall:8.1f}")
    if calls:
        print(f"  filter (shortcut)  {_stats(_replay(calls, force_qp=False))}")
        print(f"  filter (clarabel)  {_stats(_replay(calls, force_qp=True))}")


# Extra variants worth their own line: the energy lesson's single arm (no ghosts) is the
# figure to compare with the article's simulation.
VARIANTS = {"energy-cbf": [["ghosts=false"], ["ghosts=false", "mode=kinematic"]]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("lessons", nargs="*", default=list(REGISTRY))
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--no-table", action="store_true", help="skip the solver comparison")
    args = ap.parse_args()
    print(f"CBF Lab benchmark, python {sys.version.split()[0]}, article QP figure: ~19 µs")
    for lesson_id in args.lessons:
        bench_lesson(lesson_id, args.set)
        for extra in VARIANTS.get(lesson_id, []) if not args.set else []:
            bench_lesson(lesson_id, extra)
    if not args.no_table:
        from qp_record import RUNS, record
        from qp_table import print_table

        runs = [(lid, ass + args.set) for lid, ass in RUNS if lid in args.lessons]
        print_table([record(lid, ass) for lid, ass in runs])


if __name__ == "__main__":
    main()
