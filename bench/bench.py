"""Per-step filter cost and real-time factor of every lesson.

    python bench/bench.py [LESSON ...] [--set NAME=VALUE]

For each lesson: headless runs with its defaults give the whole-step cost and the real-time
factor (simulated seconds per second: model, filter, integration, recording), the best of
``--repeat`` runs, both in wall time and in this process's CPU time (on a shared machine the
CPU figure is the steadier one; the project asks for a real-time factor of at least 20
through ``cbf-lab run``, whose cost is the run plus its CSV: the line ``cbf-lab run (steps +
CSV)`` and the closing summary table quote it). The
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

from app.runs import run_csv  # noqa: E402
from lessons import REGISTRY  # noqa: E402
from lessons.core.barriers import stack  # noqa: E402
from lessons.core.params import ParamSet  # noqa: E402
from lessons.core.safety_filter import SafetyFilter  # noqa: E402

RTF_TARGET = 20.0  # simulated seconds per CPU second, every lesson with its defaults


class Recorder:
    """Wraps a filter's ``solve`` to keep each problem it was asked."""

    def __init__(self) -> None:
        self.calls: list[tuple[SafetyFilter, tuple, dict, tuple]] = []
        self._orig = SafetyFilter.solve
        self._orig_enforce = SafetyFilter.enforce
        self._inside = False  # in an enforce call: its solve (if any) is the same QP

    def __enter__(self) -> Recorder:
        rec = self

        def keep(filt, args, kw):
            rec.calls.append((filt, tuple(np.array(a, copy=True) for a in args), kw,
                              (filt.lo.copy(), filt.hi.copy())))

        def solve(filt, *args, **kw):
            if not rec._inside:
                keep(filt, args, kw)
            return rec._orig(filt, *args, **kw)

        def enforce(filt, u_ref, rows, H=None, cone=None):
            # enforce may settle an m = 1 step without solve: record the QP it stands for
            A, b = stack(rows) if len(rows) else filt._no_rows
            keep(filt, (u_ref, A, b), {"H": H, "cone": cone})
            rec._inside = True
            try:
                return rec._orig_enforce(filt, u_ref, rows, H=H, cone=cone)
            finally:
                rec._inside = False

        SafetyFilter.solve = solve
        SafetyFilter.enforce = enforce
        return self

    def __exit__(self, *exc) -> None:
        SafetyFilter.solve = self._orig
        SafetyFilter.enforce = self._orig_enforce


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


def _timed_run(cls, values) -> tuple[object, float, float, float]:
    """(lesson, wall s, CPU s, CPU s of its CSV) of one whole headless run: ``cbf-lab run``
    does the same two things (``app.runs``), so run + CSV is that command's cost."""
    lesson = cls(**values)
    w0, c0 = time.perf_counter(), time.process_time()
    lesson.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    c1 = time.process_time()
    run_csv(lesson)
    return lesson, wall, cpu, time.process_time() - c1


SUMMARY: list[tuple[str, int, float, float, float]] = []  # label, steps, µs/step, RTF, RTF+CSV


def bench_lesson(lesson_id: str, assignments: list[str], repeat: int = 3) -> None:
    cls = REGISTRY[lesson_id]
    values = ParamSet(cls.PARAMS).parse_assignments(assignments)
    runs = [_timed_run(cls, values) for _ in range(repeat)]
    lesson = runs[0][0]
    wall, cpu = min(r[1] for r in runs), min(r[2] for r in runs)
    with_csv = min(r[2] + r[3] for r in runs)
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
    print(f"  cbf-lab run (steps + CSV)  cpu real-time factor {sim / with_csv:6.1f}"
          f"{'' if sim / with_csv >= RTF_TARGET else f'   below the target of {RTF_TARGET:g}'}")
    SUMMARY.append((label, n, cpu / n * 1e6, sim / cpu, sim / with_csv))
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
                           ["ghosts=false", "condition=discrete", "gamma=1000"],
                           ["ghosts=false", "robot=panda"],
                           ["ghosts=false", "robot=panda", "condition=continuous"],
                           ["robot=panda"], ["ghosts=false", "robot=ur5"]],
            "phase-plane": [["condition=discrete"]],
            # Other arms (lessons/robots/catalog.py): a 7-DoF arm's step, one arm, no ghosts
            "puma-wrist": [["robot=panda"], ["robot=xarm7"], ["robot=ur5"]],
            "sampled-data": [["condition=discrete"]],
            "human-replay": [["condition=continuous"], ["robot=panda"]],
            "many-obstacles": [["count=5"], ["count=5", "system=double"],
                               ["count=5", "system=double", "gamma=4"], ["count=5", "dt=0.001"]],
            "disk-2d": [["filter=apf"]]}


def print_summary() -> None:
    """One line per run: the real-time factors side by side (CPU time, best of the repeats)."""
    print(f"\nreal-time factor (CPU), target >= {RTF_TARGET:g} through cbf-lab run")
    print(f"  {'run':44s} {'steps':>6s} {'µs/step':>8s} {'steps':>7s} {'+CSV':>7s}")
    for label, n, us, rtf, rtf_csv in SUMMARY:
        flag = "" if rtf_csv >= RTF_TARGET else "  <"
        print(f"  {label[:44]:44s} {n:6d} {us:8.1f} {rtf:7.1f} {rtf_csv:7.1f}{flag}")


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
    print_summary()
    if not args.no_table:
        from qp_record import RUNS, record
        from qp_table import print_table

        runs = [(lid, ass + args.set) for lid, ass in RUNS if lid in args.lessons]
        print_table([record(lid, ass) for lid, ass in runs])


if __name__ == "__main__":
    main()
