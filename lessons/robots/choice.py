"""The ``robot`` parameter of lessons 3-5 and what a lesson gets from its value.

A robot switch loads that robot's scene defaults (start posture, obstacle, target, gains:
``catalog.presets``) for every such parameter the same change does not set itself, so an arm
never starts from another arm's posture. ``RobotLesson`` does it where every face passes:
building a lesson and ``set``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ..core.lesson import Lesson
from ..core.params import Param, ParamError
from . import catalog
from .arm import Arm, RobotError
from .cobot import ur5_package_root
from .puma560 import URDF_PATH, Puma560
from .puma_team import ArmTeam, PumaTeam, stack

JOINT_SIZES = (1, 12)  # lengths a per-joint vector may have (the robot decides which)


def robot_param(default: str) -> Param:
    return Param("robot", default, "the arm: a shipped one (PUMA 560 built from its published "
                 "parameters, the others from example-robot-data)", kind="choice",
                 choices=catalog.NAMES, local=catalog.LOCAL, resets=True)


def joint_count(name: str) -> int:
    return 6 if name == catalog.PUMA else catalog.loaded(name).nv


def make_arm(name: str, with_armature: bool) -> Puma560 | Arm:
    """Kinematics and dynamics at the robot's wrist (PUMA) or tool point (the others)."""
    if name == catalog.PUMA:
        return Puma560(with_armature=with_armature)
    return Arm(catalog.loaded(name))


@functools.cache
def _stacked(name: str, n: int) -> tuple[pin.Model, tuple[int, ...]]:
    loaded = catalog.loaded(name)
    return stack(loaded.model, loaded.tool_id, n)


def make_team(name: str, n: int) -> ArmTeam:
    """n copies of the robot as one model (lesson 4's solid arm and ghosts)."""
    return PumaTeam(n) if name == catalog.PUMA else ArmTeam(n, _stacked(name, n))


def render(name: str) -> tuple[Path, Path | None]:
    """The URDF the scene draws and the folder its ``package://`` meshes resolve in."""
    if name == catalog.PUMA:
        return URDF_PATH, None
    if name in catalog.SHIPPED:
        return catalog.loaded(name).urdf, ur5_package_root()
    return Path(name), Path(name).parent


def check_joints(values: dict[str, Any], names: tuple[str, ...], nv: int) -> None:
    """Every per-joint vector has one number per joint of the chosen robot."""
    for n in names:
        if len(values[n]) != nv:
            raise ParamError(n, f"needs {nv} numbers, one per joint of {values['robot']}; got "
                             f"{len(values[n])}")


class RobotLesson(Lesson):
    """A lesson with a ``robot`` parameter whose presets fill ``robot_presets``."""

    robot_presets: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **values: Any) -> None:
        super().__init__(**self._preset(values))

    def set(self, **changes: Any) -> bool:
        return super().set(**(self._preset(changes) if "robot" in changes else changes))

    @classmethod
    def _preset(cls, values: dict[str, Any]) -> dict[str, Any]:
        params = {p.name: p for p in cls.PARAMS}
        robot = values.get("robot", params["robot"].default)
        if robot == catalog.PUMA:
            fill = {n: params[n].default for n in cls.robot_presets}
        elif robot in catalog.SHIPPED or robot in catalog.LOCAL:
            fill = {n: v for n, v in catalog.presets(robot).items() if n in cls.robot_presets}
        else:  # not a robot: validation refuses it by name
            return values
        return {**fill, **values}


def robot_error(err: RobotError) -> ParamError:
    return ParamError("robot", str(err))


def box(arm: Puma560 | Arm, bound: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint-velocity box: ±bound, tightened to the model's velocity limits."""
    hi = np.minimum(bound, arm.qdot_max)
    return -hi, hi
