"""Claims: the sentences a lesson states as facts, bound to the lesson's own runs.

Why: a lesson's text, its Study notices and its sweep verdicts used to be prose written next to
the code; nothing stopped a sentence from saying "runs past the wall" while the run stayed
clear. A ``Claim`` is one such sentence as data: a template whose numbers are filled from
named headless runs of the lesson (``runs``), and a check over those numbers that says whether
the sentence is true and by how much (``Finding``: a verdict plus the ``Margin`` it stands by,
from ``verdict.py``). A claim must hold *with margin*: a statement true only by a hair would
flip on another machine's round-off, so the tests refuse it.

The sentences shown in a lesson's text are rendered from ``numbers.json`` beside the claims
(``lessons/claims/``), a record of the last full check (``cbf-lab claims --write``); the
claims test runs every claim afresh and fails when a rendered sentence differs from the one
the fresh numbers give, so the text cannot drift from its runs. Runs are plain metrics dicts,
keyed by lesson and parameters and computed once per check (``Runs``), so claims that read
the same run share it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .verdict import Margin, Tolerance, against, banded, compared

Metrics = Mapping[str, float]
SCIENTIFIC = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)e([+-]\d+)\b")
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _power_of_ten(m: re.Match[str]) -> str:
    exponent = str(int(m.group(2))).translate(_SUPERSCRIPT)
    return f"{m.group(1)}·10{exponent}"
Numbers = dict[str, float]


@dataclass(frozen=True)
class Run:
    """One headless run a claim reads: a lesson id and the parameters that differ from its
    defaults (sorted, so equal runs are one key)."""

    lesson: str
    values: tuple[tuple[str, Any], ...] = ()

    def params(self) -> dict[str, Any]:
        return dict(self.values)

    def __str__(self) -> str:
        shown = ", ".join(f"{k}={v}" for k, v in self.values)
        return f"{self.lesson}({shown})"


def run(lesson: str, **values: Any) -> Run:
    return Run(lesson, tuple(sorted(values.items())))


@dataclass(frozen=True)
class Finding:
    """One checked part of a claim: whether it is true, and its margin."""

    holds: bool
    margin: Margin

    @property
    def clear(self) -> bool:
        return self.margin.clear


# -- the checks claims are made of --------------------------------------------------------------
def holds(tol: Tolerance, x: float, what: str) -> Finding:
    """"The run stays within the lesson's tolerance" (judged by the lesson's own judge)."""
    return Finding(tol.verdict(x) == "holds", tol.margin(x, what))


def violated(tol: Tolerance, x: float, what: str) -> Finding:
    """"The run breaks the lesson's tolerance"."""
    return Finding(tol.verdict(x) == "violated", tol.margin(x, what))


def larger(a: float, b: float, what: str) -> Finding:
    """"a is larger than b", by a fifth of the larger at least to count as clear."""
    return Finding(a > b, compared(a, b, what))


def above(x: float, edge: float, what: str) -> Finding:
    """"|x| is above a positive edge", by a factor of 3 to count as clear."""
    return Finding(abs(x) > edge, against(x, edge, what))


def below(x: float, edge: float, what: str) -> Finding:
    """"|x| is below a positive edge", by a factor of 3 to count as clear."""
    return Finding(abs(x) < edge, against(x, edge, what))


def between(x: float, lo: float, hi: float, what: str) -> Finding:
    """"x lies in [lo, hi]", 20 % from each edge to count as clear."""
    return Finding(lo <= x <= hi, banded(x, (lo, hi), what))


Measure = Callable[[Sequence[Metrics]], Numbers]
Check = Callable[[Numbers, Tolerance], Sequence[Finding]]


@dataclass(frozen=True)
class Claim:
    """A sentence of a lesson, its runs, the numbers it quotes and the check that binds them.

    ``text`` is a ``str.format`` template over ``numbers`` (``{gap:.2f}``); ``measure`` turns
    the runs' metrics (in the order of ``runs``) into those numbers; ``check`` says which
    parts are true and with what margin. ``figure`` names what of the article it reproduces
    ("Fig. 3", "eq. (5)") or is "" for the lesson's own statements."""

    id: str
    lesson: str
    text: str
    runs: tuple[Run, ...]
    measure: Measure
    check: Check
    figure: str = ""

    def sentence(self, numbers: Mapping[str, float]) -> str:
        """The sentence with its numbers; 2.4e-10 reads 2.4·10⁻¹⁰ (a lesson text is prose)."""
        return SCIENTIFIC.sub(_power_of_ten, self.text.format(**numbers))


@dataclass(frozen=True)
class Result:
    """A claim checked: its numbers, findings, and whether it holds with margin."""

    claim: Claim
    numbers: Numbers
    findings: tuple[Finding, ...]

    @property
    def holds(self) -> bool:
        return bool(self.findings) and all(f.holds for f in self.findings)

    @property
    def clear(self) -> bool:
        return bool(self.findings) and all(f.clear for f in self.findings)

    @property
    def margin(self) -> float:
        """The weakest finding's margin over what it needs (>= 1: clear)."""
        return min((f.margin.ratio / f.margin.need for f in self.findings), default=0.0)

    @property
    def sentence(self) -> str:
        return self.claim.sentence(self.numbers)

    def as_dict(self) -> dict[str, Any]:
        return {"lesson": self.claim.lesson, "id": self.claim.id, "figure": self.claim.figure,
                "text": self.sentence, "holds": self.holds, "clear": self.clear,
                "margin": _finite(self.margin), "numbers": {k: _finite(v) for k, v in
                                                            self.numbers.items()},
                "findings": [{"what": f.margin.what, "holds": f.holds,
                              "value": _finite(f.margin.value),
                              "verdict": f.margin.verdict, "ratio": _finite(f.margin.ratio),
                              "need": f.margin.need} for f in self.findings],
                "runs": [str(r) for r in self.claim.runs]}


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


Compute = Callable[[Sequence[Run]], Sequence[dict[str, float]]]


def serial(runs_: Sequence[Run]) -> list[dict[str, float]]:
    """Run each in this process (the default; a face may pass a pool instead)."""
    from lessons import get_lesson

    out = []
    for r in runs_:
        lesson = get_lesson(r.lesson)(**r.params())
        lesson.run()
        out.append(lesson.metrics())
    return out


@dataclass
class Runs:
    """The metrics of every run asked for, each computed once; ``compute`` does a batch (in
    a pool of processes, with a disk cache, from a face that has them)."""

    compute: Compute = serial
    done: dict[Run, dict[str, float]] = field(default_factory=dict)

    def fetch(self, wanted: Iterable[Run]) -> None:
        missing = list(dict.fromkeys(r for r in wanted if r not in self.done))
        if missing:
            self.done.update(zip(missing, self.compute(missing), strict=True))

    def metrics(self, r: Run) -> dict[str, float]:
        self.fetch([r])
        return self.done[r]


def check(claims: Sequence[Claim], runs_: Runs | None = None) -> list[Result]:
    """Every claim against its runs (all runs fetched in one batch first)."""
    from lessons import get_lesson

    runs_ = runs_ or Runs()
    runs_.fetch(r for c in claims for r in c.runs)
    out = []
    for c in claims:
        numbers = c.measure([runs_.metrics(r) for r in c.runs])
        tol = get_lesson(c.lesson).tolerance
        assert tol is not None, f"{c.lesson} states no tolerance"
        out.append(Result(c, numbers, tuple(c.check(numbers, tol))))
    return out


# -- the lesson text ----------------------------------------------------------------------------
MARKER = re.compile(r"\{\{claim:([a-z0-9-]+)\}\}")


def render(template: str, claims: Sequence[Claim], recorded: Mapping[str, Numbers]) -> str:
    """The lesson text with every ``{{claim:ID}}`` replaced by that claim's sentence, its
    numbers those of the last recorded check. A claim not yet recorded shows as such (the
    claims test fails until it is)."""
    by_id = {c.id: c for c in claims}

    def fill(m: re.Match[str]) -> str:
        c = by_id[m.group(1)]  # a marker without its claim is a bug: KeyError at import
        numbers = recorded.get(c.id)
        return c.sentence(numbers) if numbers is not None else f"(claim {c.id}: not measured)"

    return MARKER.sub(fill, template)


def markers(template: str) -> list[str]:
    """The claim ids a text quotes, in order."""
    return MARKER.findall(template)
