"""``cbf-lab claims [LESSON] [--json] [--write]``: run every claim of the lessons and say
whether each holds, with its numbers and its margin.

Why a command: a teacher can check on their own machine that what the lessons say is what
their runs give, and CI runs the same check. The runs go to the shared job runner (worker
processes, results cached on disk by ``app/cache.py``), each run once however many claims
read it. ``--write`` records the numbers in ``lessons/claims/recorded.py``, from which the
lesson texts are rendered. Exit status 1 when any claim fails or holds without margin.
"""

from __future__ import annotations

import argparse
import ast
import json
import pprint
import sys
from collections.abc import Sequence
from pathlib import Path

from lessons import REGISTRY, get_lesson
from lessons.core.claims import Claim, Result, Run, Runs, check

from . import jobs


def pooled(runs: Sequence[Run]) -> list[dict[str, float]]:
    """Metrics of every run on the job runner's processes (and its disk cache)."""
    runner = jobs.runner()
    futures = [runner.submit_lesson(jobs.lesson_metrics, get_lesson(r.lesson), r.params())
               for r in runs]
    return [f.result() for f in futures]


def claims_of(lesson_id: str | None) -> list[Claim]:
    """Every claim of one lesson, or of all lessons in their order."""
    classes = [get_lesson(lesson_id)] if lesson_id else list(REGISTRY.values())
    return [c for cls in classes for c in cls.claims]


def run_claims(lesson_id: str | None = None, runs: Runs | None = None) -> list[Result]:
    return check(claims_of(lesson_id), runs or Runs(pooled))


def status(result: Result) -> str:
    if not result.holds:
        return "FAILS"
    return "holds" if result.clear else "HOLDS BY A HAIR"


def show(result: Result) -> str:
    """A claim as the command prints it: verdict, sentence, its numbers and findings."""
    c = result.claim
    cite = f" [{c.figure}]" if c.figure else ""
    lines = [f"{status(result):>5}  {c.lesson} {c.id}{cite} (margin {result.margin:.3g}×)",
             f"       {result.sentence}"]
    for f in result.findings:
        mark = "ok" if f.holds and f.clear else ("weak" if f.holds else "false")
        lines.append(f"       - {mark}: {f.margin.describe()}")
    return "\n".join(lines)


def recorded_in(path: Path) -> dict[str, dict[str, float]]:
    """The numbers a recorded.py file holds now (read from disk, not the imported module:
    another check may have written it since this process started)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    return ast.literal_eval(text[text.index("= ", text.index("NUMBERS")) + 2:].strip())


def record(results: Sequence[Result], path: Path) -> None:
    """Write the numbers the lesson texts are rendered from: those of the claims checked
    now over what the file holds, so claims not checked this time keep theirs."""
    numbers = {**recorded_in(path), **{r.claim.id: {k: float(v) for k, v in r.numbers.items()}
                                       for r in results}}
    path.write_text(recorded_source(numbers), encoding="utf-8")


def recorded_source(numbers: dict[str, dict[str, float]]) -> str:
    """recorded.py's text: one claim per entry, lines within the project's 100 columns."""
    entries = []
    for claim_id, values in sorted(numbers.items()):
        body = pprint.pformat(values, width=90, sort_dicts=True).replace("\n", "\n    ")
        entries.append(f"    {claim_id!r}:\n    {body},")
    return ('"""The numbers of the last full claims check, written by ``cbf-lab claims '
            '--write``; do not\nedit by hand (the claims test compares them with a fresh '
            'check)."""\n\nNUMBERS: dict[str, dict[str, float]] = {\n'
            + "\n".join(entries) + "\n}\n")


def add_parser(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("claims", help="check every sentence the lessons state as fact "
                       "against fresh runs; exit 1 if one fails")
    s.add_argument("lesson", nargs="?", help="only this lesson's claims")
    s.add_argument("--json", action="store_true", help="a JSON list of the claims")
    s.add_argument("--write", action="store_true", help="record the numbers the lesson "
                   "texts quote (lessons/claims/recorded.py)")
    s.add_argument("--workers", type=int, default=None, help="parallel processes")


def main(args: argparse.Namespace) -> int:
    if args.lesson is not None and args.lesson not in REGISTRY:
        raise KeyError(f"unknown lesson {args.lesson!r}; known: {', '.join(REGISTRY)}")
    if args.workers is not None:
        jobs.configure(args.workers)
    results = run_claims(args.lesson)
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=2, allow_nan=False))
    else:
        for r in results:
            print(show(r) + "\n")
        good = sum(r.holds and r.clear for r in results)
        print(f"{good} of {len(results)} claims hold with margin", file=sys.stderr)
    if args.write:
        import lessons.claims

        path = Path(lessons.claims.__file__).with_name("recorded.py")
        record(results, path)
        print(f"recorded the numbers in {path}", file=sys.stderr)
    return 0 if all(r.holds and r.clear for r in results) else 1
