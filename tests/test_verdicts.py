"""One judge: every face's verdict on a run is the lesson's ``Tolerance``.

The two contradictions these tests pin: lesson 6's sweep panel said "below zero from
control_period = 0.1 (lowest 0)" for the discrete condition at h_min = -4.8e-15 m (round-off,
inside the lesson's 1e-9 m), and lesson 4's said "energy CBF: below zero from γ = 100" for a
-0.009 mm dip the lesson forgives (0.02 mm) and Study counts clear."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.cli import main
from app.ui.jobs.sweep_runs import SweepPlan, SweepResult
from app.ui.widgets.sweep_panel import describe, summary, variant_list
from lessons import get_lesson


def _result(lesson_id: str, values: tuple[float, ...], variants: dict[str, dict],
            **base: object) -> SweepResult:
    """A sweep recorded from real runs, as the tab's sweep runner records them."""
    cls = get_lesson(lesson_id)
    plan = SweepPlan(cls, cls.compare_param, values, tuple(variants.items()),
                     cls.sweep_metric, {**cls().p, **base})
    result = SweepResult.empty(plan)
    for vi, xi, values_ in plan.jobs():
        lesson = cls(**values_)
        lesson.run()
        result.record(vi, xi, lesson.metrics())
    return result


def test_lesson6_round_off_below_zero_is_not_called_a_failure():
    result = _result("sampled-data", (0.05, 0.1, 0.2),
                     {"discrete condition": {"condition": "discrete"},
                      "continuous condition": {"condition": "continuous"}})
    dips = result.curves["discrete condition"]
    assert (dips < 0).any() and (dips > -1e-12).all()  # the case: a hair below zero
    text = summary(result, "control_period")
    assert "<b>discrete condition</b>: holds at every value" in text
    assert "<b>continuous condition</b>: violated from control_period = 0.05" in text
    assert "below zero" not in text


def test_lesson4_energy_dip_inside_tolerance_holds_in_sweep_and_study_alike():
    cls = get_lesson("energy-cbf")
    result = _result("energy-cbf", (100.0,), {"energy CBF": {"mode": "energy",
                                                             "condition": "continuous"}},
                     ghosts=False)
    gap = float(result.curves["energy CBF"][0])
    assert -cls.tolerance.value < gap < 0  # dips, inside the stated tolerance
    assert result.verdicts["energy CBF"] == ["holds"]
    assert "<b>energy CBF</b>: holds at every value" in summary(result, "γ")
    assert not cls.tolerance.violated(gap)  # what Study's exercises judge with


def test_sweep_blurb_names_each_variant_once_and_the_judge():
    assert variant_list(["kinematic CBF", "energy CBF", "energy CBF, discrete"]) == \
        "“kinematic CBF”, “energy CBF” and “energy CBF, discrete”"
    assert variant_list(["a", "b", "c"]) == "a, b and c"
    result = _result("sampled-data", (0.05,), {"x": {}}, duration=0.1)
    text = describe(result.plan, "T")
    assert "tolerance" in text and "below zero, the filter failed" not in text


def test_cli_sweep_prints_the_lessons_verdict(capsys, tmp_path):
    out = tmp_path / "sweep.json"
    assert main(["sweep", "sampled-data", "--vary", "control_period=0.02,0.1",
                 "--set", "condition=continuous", "--metric", "h_min", "--workers", "1",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[-1] == "verdict"
    assert [ln.split()[-1] for ln in lines[1:]] == ["holds", "violated"]
    assert json.loads(out.read_text())["verdicts"] == ["holds", "violated"]
    csv_out = tmp_path / "sweep.csv"
    assert main(["sweep", "sampled-data", "--vary", "control_period=0.1", "--set",
                 "condition=discrete", "--metric", "h_min", "--workers", "1", "--out",
                 str(csv_out)]) == 0
    head, row = csv_out.read_text().splitlines()
    assert head.endswith(",verdict") and row.endswith(",holds")  # -4.8e-15 m: round-off


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


def test_api_sweep_returns_the_lessons_verdict(client):
    body = {"vary": "control_period", "values": [0.02, 0.1],
            "params": {"condition": "discrete"}, "metrics": ["h_min"]}
    doc = client.post("/api/lessons/sampled-data/sweeps", json=body).json()
    assert doc["verdicts"] == ["holds", "holds"]
    body["params"] = {"condition": "continuous"}
    doc = client.post("/api/lessons/sampled-data/sweeps", json=body).json()
    assert doc["verdicts"] == ["holds", "violated"]
    r = client.post("/api/lessons/sampled-data/sweeps", json=body,
                    headers={"Accept": "text/csv"})
    assert r.text.splitlines()[0].endswith(",verdict")


@pytest.mark.parametrize("mode,gamma,red", [("energy", 200.0, False), ("kinematic", 20.0, True)])
def test_the_red_wrist_is_the_lessons_verdict(mode, gamma, red):
    """Lesson 4's wrist turns red when the lesson's Tolerance calls the gap a collision: the
    energy filter's 0.012 mm dip at γ = 200 (inside 0.02 mm) stays green, the kinematic
    filter's 12 mm at γ = 20 turns red."""
    cls = get_lesson("energy-cbf")
    values = {"mode": mode, "gamma": gamma, "ghosts": False}
    first = cls(**values)
    first.run()
    k = int(first.history["gap_mm"].argmin())
    assert first.history["gap_mm"][k] < 0  # the dip is real in both runs
    lesson = cls(**values)
    for _ in range(k + 1):
        lesson.step()
    wrist = next(e for e in lesson.scene().elements if e.name == f"wrist_{mode}")
    assert wrist.alarm is red


def test_lesson6_red_marks_are_the_steps_the_verdict_calls_violated():
    lesson = get_lesson("sampled-data")(condition="discrete", control_period=0.1)
    lesson.run()
    assert (lesson.history["h"] < 0).any()  # round-off below zero
    marks = next(e for e in lesson.scene().elements if e.name == "violations")
    assert len(marks.points) == 0
