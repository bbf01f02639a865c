"""Per-step filter cost and real-time factor of every lesson.

    python bench/bench.py [LESSON ...] [--set NAME=VALUE]

For each lesson: headless runs with its defaults give the whole-step cost and the real-time
factor (simulated seconds per second: model, filter, integration, recording), the best of
``--repeat`` runs, both in wall time and in this process's CPU time (on a shared machine the
CPU figure is the steadier one; the project asks for a real-time factor of at least 20). The
QPs the run posed are captured and replayed twice: through ``SafetyFilter.solve`` (exact
shortcuts first, clarabel when needed) and straight into clarabel (every step a real QP);
a QP with a cone (lesson 4's discrete energy condition) is replayed the same way. Medians and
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
        filt.solve(u_ref, A, b, H=H, use_shortcut=not force_qp, cone=kw.get("cone"))
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def _timed_run(cls, values) -> tuple[object, float, float]:
    """(lesson, wall s, CPU s) of one whole headless run."""
    lesson = cls(**values)
    w0, c0 = time.perf_counter(), time.process_time()
    lesson.run()
    return lesson, time.perf_counter() - w0, time.process_time() - c0


def bench_lesson(lesson_id: str, assignments: list[str], repeat: int = 3) -> None:
    cls = REGISTRY[lesson_id]
    values = ParamSet(cls.PARAMS).parse_assignments(assignments)
    runs = [_timed_run(cls, values) for _ in range(repeat)]
    lesson = runs[0][0]
    wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
    n = lesson.n_steps
    sim = n * lesson.p["dt"]
    with Recorder() as rec:
        cls(**values).run()
    calls = rec.calls[:: max(1, len(rec.calls) // 5000)]
    counts = {s: lesson.history.status.count(s) for s in set(lesson.history.status)}
    label = " ".join([lesson_id, *assignments])
    print(f"\n{label}  ({n} steps of {lesson.p['dt'] * 1e3:g} ms; statuses {counts})")
    print(f"  whole step  cpu {cpu / n * 1e6:8.2f} µs  real-time factor {sim / cpu:6.1f}   "
          f"(wall {wall / n * 1e6:8.2f} µs, {sim / wall:6.1f})")
    if calls:
        coned = any(kw.get("cone") is not None for _, _, kw, _ in calls)
        kind = "with a cone" if coned else "shortcut"
        print(f"  filter ({kind:>11s}) {_stats(_replay(calls, force_qp=False))}")
        print(f"  filter (   clarabel) {_stats(_replay(calls, force_qp=True))}")


# Extra variants worth their own line: the energy lesson's single arm (no ghosts) is the
# figure to compare with the article's simulation; its discrete condition is the filter step
# with a cone (issue 10 asks for a median of at most the article's 19 µs); lesson 6's discrete
# condition.
VARIANTS = {"energy-cbf": [["ghosts=false"], ["ghosts=false", "mode=kinematic"],
                           ["ghosts=false", "condition=discrete"],
                           ["ghosts=false", "condition=discrete", "gamma=1000"]],
            "phase-plane": [["condition=discrete"]],
            "sampled-data": [["condition=discrete"]],
            "human-replay": [["condition=continuous"]],
            "many-obstacles": [["count=5"], ["count=5", "system=double"],
                               ["count=5", "system=double", "gamma=4"], ["count=5", "dt=0.001"]],
            "disk-2d": [["filter=apf"]]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("lessons", nargs="*", default=list(REGISTRY))
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--no-table", action="store_true", help="skip the solver comparison")
    ap.add_argument("--repeat", type=int, default=3, help="runs per lesson (best counts)")
    args = ap.parse_args()
    print(f"CBF Lab benchmark, python {sys.version.split()[0]}, article QP figure: ~19 µs")
    for lesson_id in args.lessons:
        bench_lesson(lesson_id, args.set, args.repeat)
        for extra in VARIANTS.get(lesson_id, []) if not args.set else []:
            bench_lesson(lesson_id, extra, args.repeat)
    if not args.no_table:
        from qp_record import RUNS, record
        from qp_table import print_table

        runs = [(lid, ass + args.set) for lid, ass in RUNS if lid in args.lessons]
        print_table([record(lid, ass) for lid, ass in runs])


if __name__ == "__main__":
    main()
