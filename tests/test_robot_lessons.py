"""Lessons 3 and 4 on every offered arm: the defaults hold within the lesson's tolerance, an
obstacle the presets never placed is avoided too (and hit without the filter, so the check
can fail), a robot switch loads that arm's scene, and no client can name a robot file."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.cli import main
from lessons.core.params import ParamError
from lessons.energy_cbf import EnergyCBF
from lessons.puma_wrist import PumaWrist
from lessons.robots import catalog
from lessons.robots.arm import Arm

ARMS = tuple(catalog.SHIPPED)
SECRET = "hunter2-robot-file"


def held_out(name: str) -> tuple[float, ...]:
    """On the tool's path a third of a turn on, 5 cm up: never a preset (the presets' is a
    quarter turn on, 14 cm away from the path)."""
    q0 = np.array(catalog.start_posture(name))
    p = Arm(catalog.loaded(name)).wrist_position(q0 + np.eye(q0.size)[0] * 2 * math.pi / 3)
    return tuple((p + (0.0, 0.0, 0.05)).tolist())


def gap(lesson) -> float:
    lesson.run()
    return lesson.metrics()["gap_min_mm"]


@pytest.mark.parametrize("name", ARMS)
def test_lesson_3_holds_on_every_arm_and_a_held_out_obstacle(name):
    tol = PumaWrist.tolerance
    assert not tol.violated(gap(PumaWrist(robot=name)))
    obstacle = {"obstacle": held_out(name)}
    assert not tol.violated(gap(PumaWrist(robot=name, **obstacle)))
    assert tol.violated(gap(PumaWrist(robot=name, filter_on=False, **obstacle)))


@pytest.mark.parametrize("name", ARMS)
def test_lesson_4_energy_filter_holds_on_every_arm(name):
    tol = EnergyCBF.tolerance
    assert not tol.violated(gap(EnergyCBF(robot=name, ghosts=False, duration=2.0)))
    lesson = EnergyCBF(robot=name, obstacle=held_out(name))
    lesson.run()
    m = lesson.metrics()
    assert not tol.violated(m["gap_min_mm_energy"])
    assert tol.violated(m["gap_min_mm_none"])


def test_lesson_3_keeps_a_joint_inside_its_model_limit():
    lesson = PumaWrist(robot="panda", filter_on=False, qdot_des=(0, 0, 0, 1.0, 0, 0, 0),
                       duration=2.5)
    lesson.run()
    q4 = lesson.history["q4"]
    upper = Arm(catalog.loaded("panda")).q_max[3]
    assert q4.max() <= upper + 1e-12 and q4.max() > upper - 1e-3  # it reached the limit


def test_a_robot_switch_loads_its_scene_and_the_puma_gets_the_articles_back():
    lesson = PumaWrist(gamma=7.0)
    lesson.set(robot="panda")
    assert len(lesson.p["q0"]) == 7 and lesson.p["gamma"] == 7.0
    assert lesson.p["obstacle"] == catalog.presets("panda")["obstacle"]
    lesson.set(robot="puma560")
    assert lesson.p["q0"] == (0.0,) * 6 and lesson.p["obstacle"] == (0.0, 0.55, 0.55)
    assert EnergyCBF(robot="ur5").p["condition"] == "discrete"
    assert EnergyCBF().p["condition"] == "continuous"


def test_a_posture_for_another_arm_is_refused_by_name():
    with pytest.raises(ParamError, match="q0: needs 7 numbers, one per joint of panda"):
        PumaWrist(robot="panda", q0=(0.0,) * 6)
    with pytest.raises(ParamError, match="not allowed"):
        PumaWrist(robot="/etc/passwd")
    for lesson, name in ((PumaWrist(), "qdot_des"), (EnergyCBF(), "k_vel")):
        before = lesson.p[name]
        with pytest.raises(ParamError, match=f"{name}: needs 6 numbers"):
            lesson.set(**{name: (1.0, 2.0)})  # a live edit: refused, the run goes on
        assert lesson.p[name] == before
        lesson.step()


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


@pytest.mark.parametrize("lesson", ["puma-wrist", "energy-cbf"])
def test_the_api_offers_the_shipped_robots_only(client, lesson, tmp_path):
    secret = tmp_path / "x.urdf"
    secret.write_text(f"<robot name='{SECRET}'/>")
    for value in ("/etc/passwd", "../x.urdf", str(secret), "file:///etc/passwd", ["ur5"]):
        r = client.post(f"/api/lessons/{lesson}/runs", json={"params": {"robot": value}})
        assert r.status_code == 422, r.text[:300]
        assert SECRET not in r.text and "root:" not in r.text
    r = client.post(f"/api/lessons/{lesson}/runs",
                    json={"params": {"robot": "panda", "duration": 0.05}})
    assert r.status_code == 200, r.text[:300]
    assert "q7" in r.json()["columns"]
    schema = client.get("/openapi.json").text
    assert "/etc" not in schema


def test_the_command_line_runs_a_local_urdf_and_explains_a_bad_one(tmp_path, capsys):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        '<?xml version="1.0"?><robot name="two"><link name="base"/>'
        + "".join(f'<link name="l{i}"><inertial><mass value="1"/><origin xyz="0 0 0.15"/>'
                  '<inertia ixx="0.01" iyy="0.01" izz="0.001" ixy="0" ixz="0" iyz="0"/>'
                  '</inertial><collision><origin xyz="0 0 0.15"/><geometry><cylinder '
                  'radius="0.04" length="0.3"/></geometry></collision></link>' for i in (1, 2))
        + '<joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>'
          '<axis xyz="0 0 1"/></joint><joint name="j2" type="revolute"><parent link="l1"/>'
          '<child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2" '
          'upper="2" effort="50" velocity="2"/></joint></robot>')
    args = ["run", "puma-wrist", "--set", f"robot={urdf}", "--set", "duration=0.1",
            "--set", "q0=0,0.5", "--set", "obstacle=1,1,1"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "u2" in out and "u3" not in out
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='b'><link name='a'/></robot>")
    assert main(args[:3] + [f"robot={bad}"]) == 2
    err = capsys.readouterr().err
    assert "bad parameter robot:" in err and "no moving joint" in err


@pytest.mark.parametrize("name, duration", [("kinova", 0.0), ("panda", 12.0)])
def test_lesson_5_keeps_the_person_clear_with_another_arm(name, duration):
    """Spheres from the collision geometry, a home at the line's middle: the filter keeps
    the whole replay within the lesson's tolerance, and the scene draws every sphere."""
    from lessons.human_replay import HumanReplay

    lesson = HumanReplay(robot=name, duration=duration)  # 0: the whole replay
    lesson.run()
    m = lesson.metrics()
    assert not lesson.tolerance.violated(m["gap_min_mm"])
    assert m["time_near_s"] > 1.0  # the person did come close
    scene = lesson.scene().by_name()
    assert len(scene["control_points"].points) == len(lesson.robot.control_points) > 15
    assert str(scene["cobot"].urdf).endswith(".urdf") and "ur5" not in str(scene["cobot"].urdf)
