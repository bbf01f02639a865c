"""The robots lessons 3-5 offer, and the one a user names on the command line.

``SHIPPED`` lists the serial arms of example-robot-data that load as one chain and whose link
lengths match their makers' data sheets (checked in tests/test_robots.py), plus the PUMA 560
built from parameters (``puma560.py``). The UI and the API offer exactly these names: a client
can never name a file. ``--set robot=path/to/arm.urdf`` on the command line (a trusted, local
user) registers that file in ``LOCAL`` for this process only, and only then does the robot
parameter accept its path.

Per robot, the lessons' start posture; their obstacle, target and velocity-loop gains follow
from it (``presets``), so each arm gets a scene it can reach.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arm import Arm, LoadedArm, RobotError, load_arm
from .cobot import ur5_package_root

PUMA = "puma560"


@dataclass(frozen=True)
class Shipped:
    """One offered arm: its URDF under example-robot-data's robots/, the joints to lock (a
    gripper), the frame to protect, a start posture with the tool in front of the base, and
    the maker's link lengths (m) that its joint placements must show."""

    title: str
    urdf: str
    tool: str
    q0: tuple[float, ...]
    locked: tuple[str, ...] = ()
    links: tuple[float, ...] = ()


_UR_Q0 = (0.0, -1.2, 1.6, -1.97, -1.57, 0.0)
SHIPPED: dict[str, Shipped] = {
    "ur5": Shipped("Universal Robots UR5", "ur_description/urdf/ur5_robot.urdf", "tool0",
                   _UR_Q0, links=(0.425, 0.39225)),
    "ur3": Shipped("Universal Robots UR3", "ur_description/urdf/ur3_robot.urdf", "tool0",
                   _UR_Q0, links=(0.24365, 0.21325)),
    "ur10": Shipped("Universal Robots UR10", "ur_description/urdf/ur10_robot.urdf", "tool0",
                    _UR_Q0, links=(0.612, 0.5723)),
    "panda": Shipped("Franka Emika Panda", "panda_description/urdf/panda.urdf", "panda_hand",
                     (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785),
                     locked=("panda_finger_joint1", "panda_finger_joint2"),
                     links=(0.316, 0.384)),
    "kinova": Shipped("Kinova Jaco 2 (6 DoF)", "kinova_description/robots/kinova.urdf",
                      "j2s6s200_end_effector", (math.pi, 2.9, 1.3, 4.2, 1.4, 0.0),
                      links=(0.41, 0.2073)),
    "z1": Shipped("Unitree Z1", "z1_description/urdf/z1.urdf", "gripperStator",
                  (0.0, 1.0, -1.2, 0.2, 0.0, 0.0), locked=("jointGripper",),
                  links=(0.35, 0.218)),
    "xarm7": Shipped("UFactory xArm 7", "xarm_description/urdf/xarm7.urdf", "link7",
                     (0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0), links=(0.293, 0.3425)),
}
NAMES: tuple[str, ...] = (PUMA, *SHIPPED)


class LocalFiles:
    """URDF files the command line named, by absolute path; a robot parameter accepts them in
    this process only (``Param.local``). Nothing else ever registers a path."""

    def __init__(self) -> None:
        self._paths: set[str] = set()

    def register(self, text: str) -> str:
        """Load and check ``text`` as a serial-arm URDF; its absolute path, now accepted."""
        path = str(Path(text).expanduser().resolve())
        if not Path(path).is_file():
            raise RobotError(f"{text}: no such file (a robot is one of {', '.join(NAMES)} or, "
                             "on the command line, a URDF file)")
        arm = loaded(path)
        lessons_check(arm)
        self._paths.add(path)
        return path

    def __contains__(self, value: object) -> bool:
        return isinstance(value, str) and value in self._paths


LOCAL = LocalFiles()


def lessons_check(arm: LoadedArm) -> None:
    """What lessons 3-5 need beyond a chain: a tool that moves, and mass (lesson 4)."""
    if sum(i.mass for i in arm.model.inertias) <= 0.0:
        raise RobotError(f"{arm.urdf}: the links carry no mass (<inertial>), which lesson 4's "
                         "dynamics need")


def erd_robots() -> Path:
    return ur5_package_root() / "robots"


@functools.cache
def loaded(name: str) -> LoadedArm:
    """A shipped arm by name, or a registered local URDF by path; parsed once per process."""
    if name in SHIPPED:
        s = SHIPPED[name]
        return load_arm(name, erd_robots() / s.urdf, (str(ur5_package_root().parent),),
                        s.locked, s.tool)
    # package://NAME/... meshes resolve in any folder above the file that holds NAME/
    return load_arm(Path(name).stem, Path(name), tuple(str(p) for p in Path(name).parents))


def title(name: str) -> str:
    return SHIPPED[name].title if name in SHIPPED else Path(name).name


def start_posture(name: str) -> tuple[float, ...]:
    """The lessons' q0: a shipped arm's table entry, or a local arm's joints at mid-range
    (zero where the range holds zero)."""
    if name in SHIPPED:
        return SHIPPED[name].q0
    m = loaded(name).model
    lo, hi = m.lowerPositionLimit, m.upperPositionLimit
    mid = np.where((lo <= 0) & (hi >= 0), 0.0, 0.5 * (lo + hi))
    return tuple(round(float(x), 4) for x in mid)


def _rounded(p: np.ndarray) -> tuple[float, ...]:
    return tuple(round(float(x), 3) for x in p)


@functools.cache
def presets(name: str) -> dict[str, tuple[float, ...] | str]:
    """Scene defaults that suit arm ``name`` (a non-PUMA arm; the PUMA's are the article's):
    the tool starts at p0; turning the base (q̇_des = (1, 0, ...)) carries it on a circle, and
    the obstacle sits a quarter turn on, 0.1 m outward and 0.1 m up, so the unfiltered tool
    sphere hits it (as in the article's scene); the target sits on the far side of it; the
    velocity-loop gains K = 10/s · diag D(q0) give each joint a 0.1 s time constant at q0.
    Lesson 4 starts these arms under the discrete condition: without rotor inertia their
    light wrists make the held 1 ms step lose millimetres under the continuous one (at
    γ = 20 up to 3 mm), while the discrete cone holds every γ tried."""
    arm = Arm(loaded(name))
    q0 = np.array(start_posture(name), dtype=float)
    turned = arm.wrist_position(q0 + np.eye(len(q0))[0] * math.pi / 2)  # a quarter turn on
    out_dir = np.array([turned[0], turned[1], 0.0]) / max(math.hypot(*turned[:2]), 1e-9)
    obstacle = turned + 0.1 * out_dir + np.array([0.0, 0.0, 0.1])
    target = (arm.wrist_position(q0 + np.eye(len(q0))[0] * math.pi * 0.8)
              - np.array([0.0, 0.0, 0.1]))
    gains = np.maximum(10.0 * np.diag(arm.mass_matrix(q0)), 0.001)
    nv = len(q0)
    return {"q0": tuple(q0.tolist()), "qdot_des": (1.0,) + (0.0,) * (nv - 1),
            "obstacle": _rounded(obstacle), "target": _rounded(target),
            "k_vel": tuple(float(f"{g:.3g}") for g in gains), "condition": "discrete"}


def with_presets(values: dict, names: set[str], default: str) -> dict:
    """``values`` with the robot's scene defaults for every parameter in ``names`` the caller
    did not give (none for the PUMA: its defaults are the Params' own)."""
    robot = values.get("robot", default)
    if robot == PUMA or not isinstance(robot, str) or (robot not in SHIPPED
                                                        and robot not in LOCAL):
        return values
    return {**{k: v for k, v in presets(robot).items() if k in names}, **values}
