"""Any serial arm from a URDF: a Pinocchio model of its joints, a tool point, and spheres that
cover its collision geometry.

Lessons 3-5 need the same few things of every arm: the joints from base to tool as one chain
(a gripper's fingers are locked, a continuous joint becomes a revolute one with a ±2π range, so
that q and q̇ have the same length and q + dt·q̇ is the next pose), the joint and velocity
limits the model states, a point to protect (the flange or wrist), its inertias for lesson 4,
and control spheres for lesson 5 taken from the collision geometry, so a new arm needs no
hand-made table. A URDF that is not a serial arm, or that Pinocchio cannot read, is refused
with ``RobotError`` saying why.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

TOOL_FRAME = "cbf_tool"  # the operational frame added at the protected point
SPHERE_SPACING = 0.08  # m between control-sphere centres along a link
SPHERE_PAD = 0.005  # m added to each sphere beyond the farthest geometry point it covers
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotError(ValueError):
    """A robot file that cannot serve as a serial arm, with the reason in words."""


def _revolute_text(text: str, source: str) -> str:
    """The URDF with continuous joints made revolute over ±2π (their limits kept otherwise)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise RobotError(f"{source} is not valid XML: {err}") from None
    if root.tag != "robot":
        raise RobotError(f"{source} is not a URDF (its root element is <{root.tag}>)")
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="100", velocity="3.14")
            limit.set("lower", repr(-2 * math.pi))
            limit.set("upper", repr(2 * math.pi))
    return ET.tostring(root, encoding="unicode")


def _check_serial(model: pin.Model, source: str) -> None:
    """Every joint a 1-DoF revolute or prismatic one hanging from the one before it."""
    if model.njoints < 2:
        raise RobotError(f"{source} has no moving joint")
    for j in range(1, model.njoints):
        name, short = model.names[j], model.joints[j].shortname()
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotError(f"{source}: joint {name} ({short}) is not a 1-DoF revolute or "
                             "prismatic joint; a serial arm needs those only")
        if model.parents[j] != j - 1:
            other = model.names[j - 1]
            raise RobotError(f"{source} is not a serial arm: joints {name} and {other} do not "
                             "follow each other in one chain (a gripper's fingers? make them "
                             "fixed joints in the URDF)")


def _tool_frame(model: pin.Model, tool: str | None, source: str) -> int:
    """The frame to protect: the named one, or the last joint's farthest link frame."""
    if tool is not None:
        ids = [i for i, f in enumerate(model.frames) if f.name == tool]
        if not ids:
            raise RobotError(f"{source} has no frame {tool!r}")
        return ids[0]
    last = model.njoints - 1
    ids = [i for i, f in enumerate(model.frames) if f.parentJoint == last
           and f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)]
    return max(ids, key=lambda i: float(np.linalg.norm(model.frames[i].placement.translation)))


@dataclass
class LoadedArm:
    """A serial arm ready for the lessons: its model (one joint per velocity), the id of the
    tool frame, the URDF text Pinocchio read and where its meshes are found."""

    name: str
    model: pin.Model
    tool_id: int
    urdf: Path
    xml: str
    package_dirs: tuple[str, ...]

    @property
    def nv(self) -> int:
        return self.model.nv


def load_arm(name: str, urdf: Path, package_dirs: tuple[str, ...] = (),
             locked: tuple[str, ...] = (), tool: str | None = None) -> LoadedArm:
    """Read ``urdf`` as a serial arm (``locked`` joints held at zero); see the module doc."""
    source = str(urdf)
    try:
        text = Path(urdf).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RobotError(f"cannot read {source}: {err}") from None
    xml = _revolute_text(text, source)
    try:
        full = pin.buildModelFromXML(xml)
    except Exception as err:  # Pinocchio raises plain RuntimeErrors and ValueErrors
        raise RobotError(f"Pinocchio could not load {source}: {err}") from None
    ids = []
    for joint in locked:
        if not full.existJointName(joint):
            raise RobotError(f"{source} has no joint {joint!r} to lock")
        ids.append(full.getJointId(joint))
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    _check_serial(model, source)
    frame = model.frames[_tool_frame(model, tool, source)]
    tool_id = model.addFrame(pin.Frame(TOOL_FRAME, frame.parentJoint, frame.placement,
                                       pin.FrameType.OP_FRAME))
    return LoadedArm(name, model, tool_id, Path(urdf), xml, package_dirs)


class Arm:
    """Kinematics and dynamics of one arm at its tool point, with the methods lessons 3 and 4
    call on the PUMA (``Puma560``): one ``pin.Data``, reused; returned arrays are copies."""

    def __init__(self, loaded: LoadedArm) -> None:
        self.loaded = loaded
        self.model = loaded.model
        self._data = self.model.createData()
        self.wrist_frame_id = loaded.tool_id
        self._xyz = self._data.oMf[loaded.tool_id].translation  # a live view
        self.q_min = self.model.lowerPositionLimit.copy()
        self.q_max = self.model.upperPositionLimit.copy()
        self.qdot_max = self.model.velocityLimit.copy()

    @property
    def data(self) -> pin.Data:
        return self._data

    def wrist_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool point position (3,) and its translational Jacobian (3, nv) from one pass."""
        jac = pin.computeFrameJacobian(self.model, self._data, np.asarray(q, dtype=float),
                                       self.wrist_frame_id, _LWA)
        return self._xyz.copy(), jac[:3]

    def wrist_position(self, q: np.ndarray) -> np.ndarray:
        return self.wrist_kinematics(q)[0]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric (crba fills the upper triangle), armature on the diagonal."""
        mass = pin.crba(self.model, self._data, np.asarray(q, dtype=float))
        return np.triu(mass) + np.triu(mass, 1).T

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self._data, np.asarray(q, float)).copy()

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(pin.computeKineticEnergy(self.model, self._data, np.asarray(q, float),
                                              np.asarray(v, float)))

    def potential_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self._data, np.asarray(q, float)))

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self._data, np.asarray(q, float), np.asarray(v, float),
                       np.asarray(tau, float)).copy()


# -- control spheres from collision geometry ------------------------------------------------------
def _points(geom) -> np.ndarray:
    """Points of one collision shape in its own frame whose cover covers the shape: a mesh's
    vertices, a box's corners, rims of a cylinder or capsule, a sphere's extreme points."""
    kind = type(geom).__name__
    if hasattr(geom, "vertices") and kind.startswith("BVH"):
        return np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
    if kind == "Box":
        h = np.asarray(geom.halfSide, dtype=float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    if kind in ("Cylinder", "Capsule"):
        r, half = float(geom.radius), float(geom.halfLength)
        ring = np.column_stack([r * np.cos(angles), r * np.sin(angles), np.zeros_like(angles)])
        ends = [ring + (0, 0, z) for z in (-half, half)]
        if kind == "Capsule":
            ends += [np.array([[0, 0, half + r], [0, 0, -half - r]])]
        return np.concatenate(ends)
    if kind == "Sphere":
        r = float(geom.radius)
        return np.concatenate([np.eye(3) * r, -np.eye(3) * r])
    return np.zeros((0, 3))


@dataclass(frozen=True)
class Sphere:
    """A control sphere fixed to joint ``joint`` (its frame), centre ``offset`` there."""

    name: str
    joint: int
    offset: np.ndarray
    radius: float


def collision_points(loaded: LoadedArm) -> dict[int, np.ndarray]:
    """Per moving joint, the points of every collision shape it carries, in the joint frame
    (shapes of locked links count for the joint they are fixed to; the base is left out)."""
    try:
        geoms = pin.buildGeomFromUrdfString(loaded.model, loaded.xml, pin.COLLISION,
                                            package_dirs=list(loaded.package_dirs))
    except Exception as err:
        raise RobotError(f"collision geometry of {loaded.urdf} could not be loaded: {err}"
                         ) from None
    out: dict[int, list[np.ndarray]] = {}
    for obj in geoms.geometryObjects:
        if obj.parentJoint == 0:
            continue
        pts = _points(obj.geometry) * np.asarray(obj.meshScale, float)
        if len(pts):
            M = obj.placement
            out.setdefault(obj.parentJoint, []).append(pts @ M.rotation.T + M.translation)
    return {j: np.concatenate(p) for j, p in out.items()}


def cover(points: np.ndarray, spacing: float = SPHERE_SPACING) -> list[tuple[np.ndarray, float]]:
    """Spheres along the principal axis of ``points`` whose union contains every point: the
    centres spaced at most ``spacing`` apart, each sphere as large as its farthest point."""
    mid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mid, full_matrices=False)
    axis = vt[0]
    s = (points - mid) @ axis
    n = max(1, math.ceil((s.max() - s.min()) / spacing))
    centres = mid + np.outer(np.linspace(s.min(), s.max(), n + 1)[:-1]
                             + (s.max() - s.min()) / (2 * n), axis)
    dist = np.linalg.norm(points[:, None, :] - centres[None], axis=2)
    nearest = dist.argmin(axis=1)
    spheres = []
    for k, c in enumerate(centres):
        mine = dist[nearest == k, k]
        if len(mine):
            spheres.append((c, float(mine.max()) + SPHERE_PAD))
    return spheres


def control_spheres(loaded: LoadedArm) -> list[Sphere]:
    """Spheres covering each moving link's collision geometry, base to tool."""
    spheres = []
    for joint, pts in sorted(collision_points(loaded).items()):
        name = loaded.model.names[joint]
        for k, (c, r) in enumerate(cover(pts)):
            spheres.append(Sphere(f"{name}_{k}", joint, c, r))
    return spheres
