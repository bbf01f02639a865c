"""Every claim a lesson states holds, with margin, on fresh runs; the sentences its text and
Study show are the ones those runs give; ``cbf-lab claims`` reports the same.

The runs are computed once for the whole module (on the shared job runner, cached on disk),
so every test here reads the same results."""

from __future__ import annotations

import json
import math

import pytest

from app.claims_cli import main as claims_main  # noqa: F401  (the command's module loads)
from app.claims_cli import run_claims, show
from app.cli import main
from lessons import REGISTRY
from lessons.claims import recorded
from lessons.core.claims import Claim, Finding, Result, Runs, check, markers, run
from lessons.core.verdict import Tolerance
from lessons.study import GUIDES


@pytest.fixture(scope="module")
def results() -> list[Result]:
    return run_claims()


def test_every_claim_holds_with_margin(results):
    weak = [show(r) for r in results if not (r.holds and r.clear)]
    assert not weak, "\n\n".join(weak)


def test_every_lesson_has_four_claims_and_each_figure_it_reproduces(results):
    for lesson_id, cls in REGISTRY.items():
        assert len(cls.claims) >= 4, lesson_id
        assert len({c.id for c in cls.claims}) == len(cls.claims)
    figures = {(r.claim.lesson, r.claim.figure) for r in results}
    for fig in [("phase-plane", "Fig. 2"), ("phase-plane", "Fig. 3"), ("disk-2d", "Fig. 4"),
                ("disk-2d", "Fig. 5"), ("puma-wrist", "Fig. 6"), ("puma-wrist", "Fig. 7"),
                ("energy-cbf", "Fig. 8"), ("energy-cbf", "Fig. 9"),
                ("human-replay", "Fig. 13"), ("human-replay", "Fig. 14")]:
        assert fig in figures, fig


def test_recorded_sentences_are_what_fresh_runs_give(results):
    """The lesson texts quote the recorded numbers: they must fill each sentence exactly as
    this machine's runs do (else: ``cbf-lab claims --write``)."""
    stale = [f"{r.claim.id}:\n  recorded: {r.claim.sentence(recorded.NUMBERS[r.claim.id])}\n"
             f"  fresh:    {r.sentence}" for r in results
             if r.claim.id not in recorded.NUMBERS
             or r.claim.sentence(recorded.NUMBERS[r.claim.id]) != r.sentence]
    assert not stale, "\n".join(stale)


def test_lesson_texts_quote_their_claims_and_nothing_unmeasured():
    quoted = 0
    for cls in REGISTRY.values():
        assert "{{claim:" not in cls.text and "not measured" not in cls.text, cls.id
        ids = {c.id for c in cls.claims}
        quoted += sum(1 for c in cls.claims
                      if c.sentence(recorded.NUMBERS[c.id]) in cls.text)
        assert ids  # every lesson holds claims
    assert quoted >= 18  # most claims are quoted in their lesson's text


def test_study_notices_quote_claims_where_they_state_outcomes():
    for lesson_id, guide in GUIDES.items():
        sentences = {c.sentence(recorded.NUMBERS[c.id]) for c in REGISTRY[lesson_id].claims}
        assert any(s in n.text for n in guide.notices for s in sentences), lesson_id


def test_a_false_or_hairline_claim_is_reported_as_such():
    """The check can fail: a claim whose sentence is false, and one true by a hair."""
    tol = Tolerance("h_min", 1e-3, "m", "test")
    r = run("sampled-data", duration=0.5)
    false = Claim("x-false", "sampled-data", "h is {h:.3g}", (r,),
                  lambda ms: {"h": ms[0]["h_min"]},
                  lambda n, t: (Finding(n["h"] < 0, tol.margin(n["h"], "h")),))
    hair = Claim("x-hair", "sampled-data", "h is {h:.3g}", (r,),
                 lambda ms: {"h": -0.9e-3},
                 lambda n, t: (Finding(not tol.violated(n["h"]), tol.margin(n["h"], "h")),))
    bad, weak = check([false, hair], Runs())
    assert not bad.holds and weak.holds and not weak.clear
    assert weak.margin < 1.0 and math.isfinite(weak.margin)


def test_runs_are_shared_between_claims():
    counted: list[int] = []

    def compute(runs):
        counted.append(len(runs))
        return [{"h_min": 1.0} for _ in runs]

    r = run("sampled-data", duration=0.5)
    c = Claim("x", "sampled-data", "{h}", (r, r), lambda ms: {"h": ms[0]["h_min"]},
              lambda n, t: ())
    check([c, c], Runs(compute))
    assert counted == [1]


def test_markers_name_claims_in_order():
    assert markers("a {{claim:pp-fig3}} b {{claim:pp-leak}}") == ["pp-fig3", "pp-leak"]


def test_cli_claims_json_for_one_lesson(capsys):
    assert main(["claims", "sampled-data", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {d["lesson"] for d in doc} == {"sampled-data"} and len(doc) >= 4
    for d in doc:
        assert d["holds"] is True and d["text"] and d["margin"] is None or d["margin"] >= 1
        assert {"lesson", "text", "holds", "margin", "numbers", "findings"} <= set(d)


def test_cli_claims_text_and_unknown_lesson(capsys):
    assert main(["claims", "puma-wrist"]) == 0
    out = capsys.readouterr()
    assert "pw-fig7" in out.out and "3.2 mm" in out.out and "hold with margin" in out.err
    assert main(["claims", "no-such"]) == 2
