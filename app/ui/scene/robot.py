"""A robot from a scene ``Robot`` element: its URDF's nodes (``urdf.py``), posed per frame.

Moving a robot is the most expensive thing a frame does: recomputing every joint transform
through yourdfpy's scene graph and converting each rotation matrix to a quaternion costs
~2 ms per robot. ``JointPoser`` does the same job from each joint's fixed origin and axis,
touching only the joints whose angle changed (~0.3 ms). A URDF with a joint type it does not
handle is posed by ``GraphPoser`` through yourdfpy instead. Translucent robots (ghosts) are
tinted with the element's colour and may be refreshed at a lower rate.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import viser
from viser.transforms import SO3

from lessons.core.scene import Robot

from .poses import set_pose
from .urdf import Tint, add_urdf, load_urdf

if TYPE_CHECKING:
    import yourdfpy

GHOST_PERIOD_S = 1.0 / 15.0  # translucent robots move at most this often while a run plays
GHOST_INFLATE = 0.006  # the k-th ghost is drawn (1 + k·this) times its size: no z-fighting
_MOVING = ("revolute", "continuous", "prismatic")


class Poser(Protocol):
    def pose(self, q: np.ndarray) -> int: ...


def quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product of two (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def axis_quat(axis: np.ndarray, angle: float) -> tuple[float, float, float, float]:
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), s * float(axis[0]), s * float(axis[1]), s * float(axis[2]))


class JointPoser:
    """Sets a robot's joint frames from a configuration vector (actuated joints, in the
    URDF's order), sending only what changed. ``None`` from ``build`` when the URDF has a
    joint type this does not handle."""

    def __init__(self, joints: list[yourdfpy.Joint], frames: list[viser.FrameHandle],
                 actuated: list[str]) -> None:
        self.frames = frames
        self.joints = joints
        self.index = {name: i for i, name in enumerate(actuated)}
        self.rot0: list[tuple[float, ...]] = []
        self.pos0: list[np.ndarray] = []
        self.R0: list[np.ndarray] = []
        for j in joints:
            T = np.eye(4) if j.origin is None else np.asarray(j.origin, float)
            self.R0.append(T[:3, :3])
            self.rot0.append(tuple(float(v) for v in SO3.from_matrix(T[:3, :3]).wxyz))
            self.pos0.append(T[:3, 3].copy())
        self._last: list[float | None] = [None] * len(joints)

    @classmethod
    def build(cls, urdf: yourdfpy.URDF, frames: list[viser.FrameHandle]) -> JointPoser | None:
        joints = list(urdf.joint_map.values())
        if len(frames) != len(joints):
            return None
        if any(j.type not in (*_MOVING, "fixed") for j in joints):
            return None
        return cls(joints, frames, list(urdf.actuated_joint_names))

    def angle(self, j: yourdfpy.Joint, q: np.ndarray) -> float:
        if j.mimic is not None:
            src = float(q[self.index[j.mimic.joint]]) if j.mimic.joint in self.index else 0.0
            return float(j.mimic.multiplier or 1.0) * src + float(j.mimic.offset or 0.0)
        i = self.index.get(j.name)
        return 0.0 if i is None else float(q[i])

    def pose(self, q: np.ndarray) -> int:
        """Move the frames to configuration q; returns how many frames were updated."""
        sent = 0
        for k, (j, frame) in enumerate(zip(self.joints, self.frames, strict=True)):
            a = self.angle(j, q) if j.type in _MOVING else 0.0
            if self._last[k] is not None and (a == self._last[k] or j.type == "fixed"):
                continue
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), float)
            # the angle changed, so the pose did: queued without viser's allclose (poses.py)
            if j.type == "prismatic":
                set_pose(frame, "wxyz", self.rot0[k])
                set_pose(frame, "position", self.pos0[k] + self.R0[k] @ (axis * a))
            else:
                set_pose(frame, "wxyz", quat_mul(self.rot0[k], axis_quat(axis, a)))
                if self._last[k] is None:
                    set_pose(frame, "position", self.pos0[k])
            self._last[k] = a
            sent += 1
        return sent


class GraphPoser:
    """Any URDF, posed through yourdfpy's scene graph (every frame, every time)."""

    def __init__(self, urdf: yourdfpy.URDF, frames: list[viser.FrameHandle]) -> None:
        self.urdf = urdf
        self.pairs = list(zip(urdf.joint_map.values(), frames, strict=True))

    def pose(self, q: np.ndarray) -> int:
        self.urdf.update_cfg(q)
        for joint, frame in self.pairs:
            T = self.urdf.get_transform(joint.child, joint.parent)
            frame.wxyz = SO3.from_matrix(T[:3, :3]).wxyz
            frame.position = T[:3, 3]
        return len(self.pairs)


def tint_of(el: Robot) -> Tint | None:
    """The override colour of a robot: translucent robots (ghosts) become one flat tint of
    their element colour, so several of them stay apart; opaque ones keep the URDF's own
    materials."""
    if el.opacity >= 1.0:
        return None
    r, g, b = (int(c) for c in el.color)
    return (r, g, b, float(el.opacity))


class RobotView:
    """One robot under ``path``: a base frame holding the URDF's joint frames and meshes."""

    def __init__(self, api: viser.SceneApi, path: str, el: Robot, ghost: int = 0) -> None:
        """``ghost``: this is the k-th translucent robot of the scene (0: not a ghost)."""
        self.urdf_path = Path(el.urdf)
        self.package_root = el.package_root
        self.tint = tint_of(el)
        self.ghost = ghost if self.tint is not None else 0
        self._base = np.asarray(el.base, float).copy()
        self.base = api.add_frame(path, show_axes=False, position=self._base)
        self.urdf = load_urdf(self.urdf_path, el.package_root)
        nodes = add_urdf(api, self.urdf, path, self.tint, 1.0 + GHOST_INFLATE * self.ghost)
        self.frames, self.meshes = nodes.frames, nodes.meshes
        self.n_joints = len(self.urdf.actuated_joint_names)
        self.poser: Poser = (JointPoser.build(self.urdf, self.frames)
                             or GraphPoser(self.urdf, self.frames))
        scene = self.urdf.scene
        self.lowest_z = float(scene.bounds[0][2]) if scene is not None else 0.0
        self._q: np.ndarray | None = None
        self._posed_at = -math.inf

    def matches(self, el: Robot, ghost: int = 0) -> bool:
        return (Path(el.urdf) == self.urdf_path and el.package_root == self.package_root
                and tint_of(el) == self.tint and (self.tint is None or ghost == self.ghost))

    @property
    def floor_z(self) -> float:
        """Height of the robot's lowest point at the zero configuration (its pedestal)."""
        return self.lowest_z + float(np.asarray(self.base.position, float)[2])

    def update(self, el: Robot, throttle: bool = False) -> bool:
        """Pose the robot; with ``throttle`` a ghost moves at most every GHOST_PERIOD_S.
        True if its joints were sent."""
        base = np.asarray(el.base, float)
        if not np.array_equal(base, self._base):  # viser would compare it with allclose
            self.base.position = base
            self._base = base.copy()
        q = np.zeros(self.n_joints)
        given = np.asarray(el.q, float).ravel()[: self.n_joints]
        q[: len(given)] = given
        if self._q is not None and np.array_equal(q, self._q):
            return False
        now = time.monotonic()
        if throttle and self.tint is not None and now - self._posed_at < GHOST_PERIOD_S:
            return False
        self.poser.pose(q)
        self._q, self._posed_at = q, now
        return True

    def remove(self) -> None:
        self.base.remove()  # viser removes the URDF's frames and meshes with their parent
