"""Lesson 5's cobot as any serial arm: control spheres from its collision geometry, the tool
as the last control point, and a home posture with the tool at the middle of the lesson's line.

The UR5 keeps its hand-measured spheres and home (``cobot.py``); another arm gets spheres that
cover each link's collision shapes (``arm.control_spheres``) and a home found by damped
least squares from its start posture toward ``LINE_CENTER`` (position only: the lesson's task
is a point on a line). An arm too short to get there traces its line where it got closest.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from . import catalog
from .arm import TOOL_FRAME, Arm, RobotError, control_spheres
from .cobot import Cobot, CobotModel, ControlPoint, _model

LINE_CENTER = np.array([0.5, 0.0, 0.4])  # the UR5's home tool position (cobot.Q_HOME)
TOOL_RADIUS = 0.05  # m, the tool point's own sphere (a flange, no gripper fingers)


def home(name: str, steps: int = 300) -> np.ndarray:
    """Joint angles that bring the tool to LINE_CENTER (or as near as the arm reaches),
    starting from the lessons' start posture and staying inside the joint limits."""
    arm = Arm(catalog.loaded(name))
    q = np.array(catalog.start_posture(name), dtype=float)
    for _ in range(steps):
        p, J = arm.wrist_kinematics(q)
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-3 * np.eye(3), LINE_CENTER - p)
        q = np.clip(q + 0.5 * dq, arm.q_min, arm.q_max)
    return np.round(q, 4)


@functools.cache
def cobot_model(name: str) -> CobotModel:
    """The ``CobotModel`` of arm ``name`` (the UR5's own for "ur5")."""
    if name == "ur5":
        return _model()
    loaded = catalog.loaded(name)
    spheres = control_spheres(loaded)
    if not spheres:
        raise RobotError(f"{loaded.urdf} has no collision geometry on its moving links: "
                         "lesson 5's control spheres are taken from it")
    model = pin.Model(loaded.model)
    points, ids = [], []
    for s in spheres:
        frame = pin.Frame(f"cp_{s.name}", s.joint, pin.SE3(np.eye(3), s.offset),
                          pin.FrameType.OP_FRAME)
        ids.append(model.addFrame(frame))
        points.append(ControlPoint(s.name, model.names[s.joint], s.offset, s.radius))
    tool = model.frames[model.getFrameId(TOOL_FRAME)]
    ids.append(model.addFrame(pin.Frame("cp_tool", tool.parentJoint, tool.placement,
                                        pin.FrameType.OP_FRAME)))
    points.append(ControlPoint("tool", TOOL_FRAME, np.zeros(3), TOOL_RADIUS))
    return CobotModel(model, tuple(ids), tuple(points), home(name))


def make_cobot(name: str) -> Cobot:
    return Cobot(cobot_model(name))
