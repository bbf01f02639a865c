"""Each lesson's claims: the sentences its text and Study state as facts, with their checks.

    planar.py   lessons 1 and 2    arms.py   lessons 3 and 4    replay.py   lesson 5
    sampled.py  lesson 6           iso.py   lesson 9              recorded.py   the numbers of the
                                   last full check

A lesson module imports its tuple of claims and renders its text with them
(``lessons.core.claims.render``); these modules name lessons by id only, so they import no
lesson and the two can refer to each other. ``recorded.py`` is written by
``cbf-lab claims --write``; the claims test fails when a fresh check would fill a sentence
differently, so what the text says is what the runs give.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..core.claims import Claim, Numbers, render
from .recorded import NUMBERS


def text(template: str, claims: Sequence[Claim]) -> str:
    """A lesson's text with its claims' sentences filled from the recorded numbers."""
    return render(template, claims, NUMBERS)


def sentence(claim: Claim) -> str:
    """One claim's sentence from the recorded numbers (for Study notices)."""
    numbers: Numbers | None = NUMBERS.get(claim.id)
    return claim.sentence(numbers) if numbers is not None else f"(claim {claim.id}: not measured)"


def by_id(claims: Sequence[Claim], claim_id: str) -> Claim:
    return next(c for c in claims if c.id == claim_id)
