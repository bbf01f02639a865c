"""Lesson 9: the protective separation distance and the permitted contact speed against hand
computations, each mode's rule, the SSM stop, the matched CBF distance, the progress claim, and
the lesson through the command line and the API."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.cli import main
from lessons.core.iso_pfl import (
    BODY_REGIONS,
    braking_room,
    contact_energy,
    moving_mass,
    permitted_speed,
    reduced_mass,
)
from lessons.core.iso_ssm import Separation, directed_speed
from lessons.core.verdict import compared
from lessons.iso_15066 import Iso15066

SEP = Separation(v_h=1.6, T_r=0.15, T_s=0.1, C=0.05, Z_d=0.02, Z_r=0.01)


def test_protective_distance_by_hand():
    # S_h = 1.6·0.25 = 0.4, S_r = 0.5·0.15 = 0.075, S_s = 0.5·0.5·0.1 = 0.025, C+Z = 0.08
    assert SEP.protective(0.5) == pytest.approx(0.58, abs=1e-12)
    assert sum(SEP.parts(0.5).values()) == pytest.approx(0.58, abs=1e-12)
    assert SEP.at_rest == pytest.approx(0.48) and SEP.allowance == pytest.approx(0.08)
    assert SEP.protective(-1.0) == SEP.at_rest  # moving away counts as standing still
    assert np.allclose(SEP.protective(np.array([0.0, 1.0])), [0.48, 0.48 + 0.2])
    with pytest.raises(ValueError):
        Separation(v_h=-1.0, T_r=0.1, T_s=0.1)


def test_the_moving_mass_is_the_models_less_its_base():
    lesson = Iso15066(duration=0.1)
    masses = [i.mass for i in lesson.robot.model.inertias]
    assert moving_mass(lesson.robot.model) == pytest.approx(sum(masses) - masses[0])
    assert lesson.m_r == pytest.approx(16.994 / 2, abs=1e-3)  # the UR5 URDF's six links
    lesson.set(robot_mass=20.0)  # a live parameter: v_max follows at once
    assert lesson.m_r == 20.0 and lesson.v_permitted == permitted_speed("hand", 20.0)


def test_matched_cbf_distance_by_hand():
    # S_p(0.3) = 0.4 + 0.045 + 0.015 + 0.08 = 0.54; (0.3 + 1.6)² / (2·4) = 0.45125
    assert SEP.matched_distance(0.3, 4.0) == pytest.approx(0.54 - 0.45125)
    d_s = SEP.matched_distance(0.3, 4.0)
    assert d_s + 1.9**2 / 8.0 == pytest.approx(SEP.protective(0.3))  # eq. (17) asks for S_p
    assert SEP.matched_distance(0.3, 1.0) == SEP.allowance  # never below what SSM leaves


def test_directed_speed_counts_only_the_approach():
    n = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    vel = np.array([[0.3, 5.0, 0.0], [0.0, -0.2, 0.0]])
    assert np.allclose(directed_speed(n, vel), [0.3, 0.0])


def test_permitted_speed_by_hand():
    mu = 0.6 * 8.5 / 9.1  # hands: 0.6 kg; the UR5 model's m_R = 8.5 kg
    assert reduced_mass(0.6, 8.5) == pytest.approx(mu)
    assert permitted_speed("hand", 8.5) == pytest.approx(280.0 / math.sqrt(mu * 75e3))
    assert permitted_speed("hand", 8.5) == pytest.approx(1.3657, abs=1e-4)
    for region in BODY_REGIONS:  # the energy balance the annex starts from
        r = BODY_REGIONS[region]
        v = permitted_speed(region, 8.5)
        assert 0.5 * reduced_mass(r.mass, 8.5) * v * v == pytest.approx(contact_energy(region))
    assert permitted_speed("chest", 8.5) < permitted_speed("hand", 8.5)
    assert braking_room(1.0, 4.0) == 0.125


def test_each_mode_derives_its_distance():
    cbf, pfl = Iso15066(duration=0.1), Iso15066(mode="pfl", duration=0.1)
    v_task = 0.3 * 2 * math.pi / 6.0
    assert cbf.d_s == pytest.approx(cbf.sep.matched_distance(v_task, 4.0))
    assert np.allclose(cbf.barrier.radii - cbf.robot.radii, cbf.d_s)
    room = braking_room(pfl.v_permitted, 4.0)
    assert np.allclose(pfl.barrier.radii - pfl.robot.radii, 0.03 - room)


def test_each_modes_rule():
    ssm, cbf, pfl = (Iso15066(mode=m, duration=0.1) for m in ("ssm", "cbf", "pfl"))
    assert ssm._rule(0.05, 1.0, 0.0, moving=True) == pytest.approx(0.05 - 0.08)
    assert math.isnan(ssm._rule(-0.05, 1.0, 0.0, moving=False))  # a standing arm may be met
    assert cbf._rule(0.3, -0.01, 0.0, moving=True) == -0.01  # the barrier itself
    v = pfl.v_permitted
    pfl._prev_sep = 0.01  # the onset of a contact: judged by its closing speed
    assert pfl._rule(0.0, 1.0, v + 0.1, moving=True) < 0 < pfl._rule(0.0, 1.0, v - 0.1, True)
    pfl._prev_sep = -0.01  # already in contact: not a new onset
    assert math.isnan(pfl._rule(-0.02, 1.0, 5.0, moving=True))


def test_the_protective_stop_brakes_to_rest_in_T_s_and_holds_the_task():
    lesson = Iso15066(mode="ssm", duration=12.0)
    while lesson.stopping is None and lesson.step():
        pass
    assert lesson.stopping is not None and np.abs(lesson.v_cmd).max() > 0.05
    live = lesson.live.extra  # the terms of S_p at the point that triggered, as the panel shows
    assert live["separation [m]"] < live["S_p [m]"]
    terms = ("S_h", "S_r", "S_s", "C", "Z_d", "Z_r")
    assert sum(live[f"{k} [m]"] for k in terms) == pytest.approx(live["S_p [m]"])
    phase = lesson.phase
    for _ in range(round(lesson.p["T_s"] / lesson.p["dt"]) + 1):
        lesson.step()
    assert not lesson.v_cmd.any() and lesson.phase == phase


def test_ssm_breaks_its_rule_when_it_assumes_a_still_person():
    lesson = Iso15066(mode="ssm", v_h=0.0, duration=8.0)
    lesson.run()
    tol = Iso15066.tolerance
    assert tol.margin(lesson.metrics()["rule_margin"], "v_h = 0").verdict == "violated"
    assert tol.margin(lesson.metrics()["rule_margin"], "v_h = 0").clear


def test_the_cbf_gets_more_done_than_ssm_both_within_their_rules():
    ms = {}
    for mode in ("ssm", "cbf"):
        lesson = Iso15066(mode=mode)
        lesson.run()
        ms[mode] = lesson.metrics()
        assert ms[mode]["within_tolerance"] == 1.0, mode
    m = compared(ms["cbf"]["progress"], ms["ssm"]["progress"], "cycles, CBF vs SSM")
    assert m.verdict == "larger" and m.clear
    assert ms["ssm"]["time_stopped"] > ms["cbf"]["time_stopped"]


def test_a_run_with_nothing_to_judge_reports_finite_numbers(tmp_path):
    out = tmp_path / "run.json"  # one step: the arm has not moved, nothing touched
    for mode in ("ssm", "pfl"):
        assert main(["run", "iso-15066", "--set", f"mode={mode}", "--set", "duration=0.01",
                     "--out", str(out)]) == 0
        metrics = json.loads(out.read_text())["meta"]["metrics"]
        assert all(math.isfinite(v) for v in metrics.values())
        assert metrics["rule_margin"] >= 0 and metrics["within_tolerance"] == 1.0


def test_cli_runs_the_lesson(capsys):
    assert main(["run", "iso-15066", "--set", "mode=ssm", "--set", "duration=0.5"]) == 0
    text = capsys.readouterr().out
    assert "# mode = ssm" in text
    rows = list(csv.DictReader(io.StringIO("\n".join(
        ln for ln in text.splitlines() if not ln.startswith("#")))))
    assert len(rows) == 50 and {"sep", "s_p", "rule", "progress"} <= set(rows[0])
    assert main(["run", "iso-15066", "--set", "body_region=head"]) == 2


def test_api_runs_the_lesson():
    with TestClient(create_app()) as client:
        r = client.post("/api/lessons/iso-15066/runs",
                        json={"params": {"mode": "pfl", "duration": 0.5}})
        assert r.status_code == 200, r.text
        body = r.json()
        metrics = body["summary"]
        assert metrics["robot_mass"] == pytest.approx(8.5, abs=0.01)  # half the UR5's 17 kg
        assert metrics["v_permitted"] == pytest.approx(permitted_speed("hand",
                                                                       metrics["robot_mass"]))
        assert {"progress", "time_stopped", "d_min", "within_tolerance"} <= set(metrics)
        bad = client.post("/api/lessons/iso-15066/runs", json={"params": {"T_s": 0.0}})
        assert bad.status_code == 422 and "T_s" in bad.text


@pytest.mark.parametrize("mode", ("ssm", "cbf", "pfl"))
def test_every_mode_runs_on_a_seven_joint_arm(mode):
    lesson = Iso15066(robot="panda", mode=mode, duration=1.0)
    lesson.run()
    assert "q7" in lesson.history.index and lesson.metrics()["within_tolerance"] == 1.0
    assert lesson.m_r == pytest.approx(moving_mass(lesson.robot.model) / 2)
