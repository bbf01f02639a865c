"""Every offered arm, checked against its maker's numbers and against finite differences; a
URDF from the command line that is no serial arm is refused with the reason."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lessons.robots import catalog
from lessons.robots.arm import Arm, RobotError, collision_points, control_spheres, load_arm
from lessons.robots.choice import make_team

ARMS = tuple(catalog.SHIPPED)
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _pose(name: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q0 = np.array(catalog.start_posture(name))
    return q0 + rng.uniform(-0.3, 0.3, q0.size), rng.uniform(-1.0, 1.0, q0.size)


@pytest.mark.parametrize("name", ARMS)
def test_link_lengths_are_the_makers(name):
    """The UR3 is a UR3 (an older loader's 'ur3' gave a UR5): the data sheet's upper arm and
    forearm lengths are joint offsets of the model, along one axis."""
    model = catalog.loaded(name).model
    offsets = np.array([np.abs(model.jointPlacements[j].translation).max()
                        for j in range(1, model.njoints)])
    for length in catalog.SHIPPED[name].links:
        assert np.abs(offsets - length).min() < 1e-3, (name, length, offsets)


@pytest.mark.parametrize("name", ARMS)
def test_tool_jacobian_and_drift_match_finite_differences(name):
    arm = Arm(catalog.loaded(name))
    q, v = _pose(name)
    p, J = arm.wrist_kinematics(q)
    eps = 1e-6
    fd = np.column_stack([(arm.wrist_position(q + eps * e) - arm.wrist_position(q - eps * e))
                          / (2 * eps) for e in np.eye(q.size)])
    np.testing.assert_allclose(J, fd, atol=1e-7)
    # J̇q̇ (the point's acceleration at q̈ = 0) against the change of J q̇ along q̇
    m, d = arm.model, arm.data
    pin.forwardKinematics(m, d, q, v, np.zeros_like(v))
    drift = pin.getFrameClassicalAcceleration(m, d, arm.wrist_frame_id, LWA).linear
    jv = [arm.wrist_kinematics(q + s * eps * v)[1] @ v for s in (1, -1)]
    np.testing.assert_allclose(drift, (jv[0] - jv[1]) / (2 * eps), atol=1e-6)
    assert np.linalg.norm(p) > 0.1


@pytest.mark.parametrize("name", ARMS)
def test_team_conserves_energy_without_torque(name):
    """Lesson 4's stacked model, unforced: kinetic plus potential energy stays put (semi-
    implicit Euler at 0.1 ms for 0.3 s), so its inertia, Coriolis and gravity agree."""
    arm, team = Arm(catalog.loaded(name)), make_team(name, 1)
    q, v = _pose(name, 1)
    energy = arm.kinetic_energy(q, v) + arm.potential_energy(q)
    swing, dt = 0.0, 1e-4
    for _ in range(3000):
        team.update(q, v)
        v = v + dt * team.accelerations(np.zeros(q.size))[0]
        q = q + dt * v
        swing = max(swing, abs(arm.potential_energy(q) - energy))
    drift = arm.kinetic_energy(q, v) + arm.potential_energy(q) - energy
    assert swing > 0.05  # the arm did move
    assert abs(drift) < 2e-3 * swing


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_is_symmetric_positive_definite(name):
    arm = Arm(catalog.loaded(name))
    q, _ = _pose(name, 2)
    M = arm.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ("ur5", "panda", "kinova"))
def test_control_spheres_cover_the_collision_geometry(name):
    loaded = catalog.loaded(name)
    spheres = control_spheres(loaded)
    for joint, pts in collision_points(loaded).items():
        mine = [s for s in spheres if s.joint == joint]
        dist = np.min([np.linalg.norm(pts - s.offset, axis=1) - s.radius for s in mine], axis=0)
        assert dist.max() <= 1e-9
    assert all(0.01 < s.radius < 0.2 for s in spheres)


URDF_HEAD = '<?xml version="1.0"?><robot name="x"><link name="base"/>'


def _link(name: str) -> str:
    return (f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
            'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, parent: str, child: str, kind: str = "revolute") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child '
            f'link="{child}"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2" '
            'upper="2" effort="10" velocity="2"/></joint>')


@pytest.mark.parametrize("body, reason", [
    ("not xml at all", "not valid XML"),
    ('<?xml version="1.0"?><sdf/>', "not a URDF"),
    (URDF_HEAD + "</robot>", "no moving joint"),
    (URDF_HEAD + _link("a") + _link("b") + _joint("j1", "base", "a") + _joint("j2", "base", "b")
     + "</robot>", "not a serial arm"),
    (URDF_HEAD + _link("a") + _joint("j1", "base", "a", "floating") + "</robot>",
     "not a 1-DoF"),
])
def test_a_urdf_that_is_no_serial_arm_is_refused_with_the_reason(tmp_path, body, reason):
    path = tmp_path / "arm.urdf"
    path.write_text(body)
    with pytest.raises(RobotError, match=reason):
        catalog.LOCAL.register(str(path))
    assert str(path) not in catalog.LOCAL


def test_a_local_serial_arm_loads_with_its_continuous_joint_as_revolute(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF_HEAD + _link("a") + _link("b") + _joint("j1", "base", "a", "continuous")
                    + _joint("j2", "a", "b") + "</robot>")
    arm = load_arm("x", path)
    assert (arm.model.nq, arm.model.nv) == (2, 2)
    assert arm.model.upperPositionLimit[0] == pytest.approx(2 * np.pi)
    assert catalog.LOCAL.register(str(path)) == str(path.resolve())


@pytest.mark.parametrize("name", ("panda", "z1"))
def test_lesson_5_control_points_jacobians_and_drift_match_finite_differences(name):
    """Every control sphere of another arm (lesson 5): J of its centre and J̇q̇ against the
    change of its position and of J q̇ along q̇."""
    from lessons.robots.cobot_arms import make_cobot

    cobot = make_cobot(name)
    q, v = _pose(name, 3)
    P, J, drift, vel = cobot.points(q, v)
    eps = 1e-6
    fd = np.stack([(cobot.points(q + eps * e, v)[0] - cobot.points(q - eps * e, v)[0])
                   / (2 * eps) for e in np.eye(q.size)], axis=2)
    np.testing.assert_allclose(J, fd, atol=1e-7)
    np.testing.assert_allclose(vel, np.einsum("kij,j->ki", J, v), atol=1e-12)
    jv = [np.einsum("kij,j->ki", cobot.points(q + s * eps * v, v)[1], v) for s in (1, -1)]
    np.testing.assert_allclose(drift, (jv[0] - jv[1]) / (2 * eps), atol=1e-6)
    assert cobot.control_points[-1].name == "tool" and len(P) == len(cobot.control_points)
