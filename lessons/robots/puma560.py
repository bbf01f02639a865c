"""The PUMA 560: Craig's modified-DH kinematics with Corke & Armstrong-Hélouvry (1994) dynamics.

The kinematic and energy-based CBF lessons need a real six-joint arm whose numbers a reader can
check against the literature. Everything comes from the parameter tables in this file. They
generate ``assets/puma560/puma560.urdf`` (run ``python -m lessons.robots.puma560``), which
Pinocchio loads for the maths and viser/yourdfpy load for drawing, so the two always show the same
robot. ``assets/puma560/README.md`` gives the source of every number.

Frames: the base frame sits on the shoulder (axes 1 and 2 intersect at its origin, z up), and link
``i``'s frame is Craig's modified-DH frame ``{i}``: its origin lies on joint axis ``i`` and its z
axis is that axis. The toolbox's inertial data is given in *standard* DH frames, so it is carried
into these frames by ``link_inertials`` (see ``TOOLBOX_BASE_YAW`` and ``TOOLBOX_Q_OFFSET``).
"""

from __future__ import annotations

import functools
import importlib.resources
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

URDF_PATH = Path(str(importlib.resources.files("lessons.assets") / "puma560" / "puma560.urdf"))
JOINT_NAMES: tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
LINK_NAMES: tuple[str, ...] = ("base_link", "link1", "link2", "link3", "link4", "link5", "link6")
WRIST_FRAME = "wrist_center"

PI = math.pi
DEG = PI / 180.0

# --- Kinematics: Craig, Introduction to Robotics, 3rd ed., section 3.7 (metres) -------------------
A2, A3, D3, D4 = 0.4318, 0.0203, 0.15, 0.4318

#: Modified DH rows (alpha_{i-1}, a_{i-1}, d_i, theta offset); the joint angle is q_i + offset.
#: The -pi on joint 3 is the Unimation convention of the RAM 2022 tutorial's companion code.
MDH: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, 0.0),
    (-PI / 2, 0.0, 0.0, 0.0),
    (0.0, A2, D3, -PI),
    (-PI / 2, A3, D4, 0.0),
    (PI / 2, 0.0, 0.0, 0.0),
    (-PI / 2, 0.0, 0.0, 0.0),
)

#: Height of the shoulder axis above the mounting surface (the pedestal is drawn below the base).
PEDESTAL_HEIGHT = 0.672


# --- Dynamics: Corke & Armstrong-Hélouvry 1994, as in the Robotics Toolbox's mdl_puma560 --------
@dataclass(frozen=True)
class ToolboxLink:
    """One row of the toolbox model, in the toolbox's standard DH frame of that link."""

    d: float
    a: float
    alpha: float
    mass: float  # kg
    com: tuple[float, float, float]  # m, in the standard DH frame of the link
    inertia: tuple[float, float, float]  # Ixx, Iyy, Izz about the COM (products are zero), kg m^2
    motor_inertia: float  # Jm, kg m^2 at the motor
    gear_ratio: float  # G, motor turns per joint turn (sign = motor direction)


#: d3 is 0.15005 in the toolbox; 0.15 here so that both chains describe one and the same arm.
TOOLBOX_LINKS: tuple[ToolboxLink, ...] = (
    ToolboxLink(0.0, 0.0, PI / 2, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0), 200e-6, -62.6111),
    ToolboxLink(
        0.0, A2, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539), 200e-6, 107.815
    ),
    ToolboxLink(
        D3, A3, -PI / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125), 200e-6, -53.7063
    ),
    ToolboxLink(D4, 0.0, PI / 2, 0.82, (0.0, 0.019, 0.0), (1.8e-3, 1.3e-3, 1.8e-3), 33e-6, 76.0364),
    ToolboxLink(0.0, 0.0, -PI / 2, 0.34, (0.0, 0.0, 0.0), (0.3e-3, 0.4e-3, 0.3e-3), 33e-6, 71.923),
    ToolboxLink(0.0, 0.0, 0.0, 0.09, (0.0, 0.0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), 33e-6, 76.686),
)

#: The toolbox's base frame is ours turned by pi about z, and q_toolbox = q + TOOLBOX_Q_OFFSET puts
#: every toolbox link frame at a constant pose in our link frame (all joint axes agree in sense).
#: Our q = 0 (upper arm along +x, forearm up, wrist offset d3 on +y) is the toolbox pose
#: (0, pi, -pi, 0, 0, 0): the same L shape, reached from the other side of the shoulder.
TOOLBOX_BASE_YAW = PI
TOOLBOX_Q_OFFSET: tuple[float, ...] = (0.0, PI, -PI, 0.0, 0.0, 0.0)

#: Reflected rotor inertia Jm * G^2 per joint (kg m^2); URDF cannot hold it, so it is set on load.
ARMATURE: tuple[float, ...] = tuple(
    link.motor_inertia * link.gear_ratio**2 for link in TOOLBOX_LINKS
)
PEDESTAL_MASS = 0.0  # the fixed base carries no inertia (it never moves)
TOTAL_MASS = PEDESTAL_MASS + sum(link.mass for link in TOOLBOX_LINKS)

# --- Limits (see README for the choice) --------------------------------------------------------
Q_MIN: tuple[float, ...] = tuple(v * DEG for v in (-160.0, -225.0, -45.0, -170.0, -100.0, -266.0))
Q_MAX: tuple[float, ...] = tuple(v * DEG for v in (160.0, 45.0, 225.0, 170.0, 100.0, 266.0))
QDOT_MAX: tuple[float, ...] = (2.0, 2.0, 2.0, 4.0, 4.0, 4.0)  # rad/s, a tutorial choice
EFFORT_MAX: tuple[float, ...] = (100.0, 200.0, 100.0, 25.0, 25.0, 25.0)  # N m, URDF needs one


# --- Homogeneous transforms ----------------------------------------------------------------------
def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1]])


def _translate(x: float, y: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def mdh_transform(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """Craig's link transform ``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` from frame i-1 to frame i."""
    return _rot_x(alpha) @ _translate(a, 0.0, 0.0) @ _rot_z(theta) @ _translate(0.0, 0.0, d)


def link_frames(q: Sequence[float]) -> list[np.ndarray]:
    """Poses (4x4, base frame) of link frames 1..6 of this model; a plain-numpy reference chain."""
    pose = np.eye(4)
    frames = []
    for (alpha, a, d, offset), angle in zip(MDH, q, strict=True):
        pose = pose @ mdh_transform(alpha, a, d, angle + offset)
        frames.append(pose)
    return frames


def toolbox_link_frames(q_toolbox: Sequence[float]) -> list[np.ndarray]:
    """Poses of the toolbox's standard-DH link frames 1..6 in *our* base frame."""
    pose = _rot_z(TOOLBOX_BASE_YAW)
    frames = []
    for link, angle in zip(TOOLBOX_LINKS, q_toolbox, strict=True):
        # Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha); the two translations commute.
        pose = pose @ _rot_z(angle) @ _translate(link.a, 0.0, link.d) @ _rot_x(link.alpha)
        frames.append(pose)
    return frames


@dataclass(frozen=True)
class LinkInertial:
    """Mass, COM and COM inertia of one link, expressed in this model's link frame."""

    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) about the COM


def link_inertials() -> list[LinkInertial]:
    """Carry the toolbox inertias from standard-DH link frames into our modified-DH link frames.

    At matching poses (q and q + TOOLBOX_Q_OFFSET) the toolbox frame of link i sits at a constant
    pose X_i in our frame i, so com_ours = X_i com_toolbox and I_ours = R_i I_toolbox R_i^T.
    """
    ours = link_frames(np.zeros(6))
    theirs = toolbox_link_frames(np.array(TOOLBOX_Q_OFFSET))
    result = []
    for our, their, link in zip(ours, theirs, TOOLBOX_LINKS, strict=True):
        pose = np.linalg.solve(our, their)
        rot = pose[:3, :3]
        com = rot @ np.array(link.com) + pose[:3, 3]
        inertia = rot @ np.diag(link.inertia) @ rot.T
        result.append(LinkInertial(link.mass, com, inertia))
    return result


def wrist_position_closed_form(q: Sequence[float]) -> np.ndarray:
    """Craig's closed-form wrist centre (Unimation convention); independent of Pinocchio."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    reach = A2 * c2 - A3 * c23 + D4 * s23
    return np.array([c1 * reach - D3 * s1, s1 * reach + D3 * c1, A3 * s23 - A2 * s2 + D4 * c23])


# --- The Pinocchio model -------------------------------------------------------------------------
@functools.cache
def _model(with_armature: bool) -> pin.Model:
    """The URDF parsed once per process; instances share it (algorithms only read a model)
    and each keeps its own ``pin.Data``."""
    model = pin.buildModelFromUrdf(str(URDF_PATH))
    if with_armature:
        model.armature = np.array(ARMATURE)
    return model


class Puma560:
    """Pinocchio model + data of the PUMA 560 with rotor inertia.

    One instance owns one ``pin.Data`` and reuses it on every call (cheap, not thread-safe). Every
    returned array is a fresh copy, never a view into ``data`` that the next call would overwrite.
    Gravity is Pinocchio's default, (0, 0, -9.81) m/s^2 in the base frame.
    """

    def __init__(self, with_armature: bool = True) -> None:
        self.model = _model(with_armature)
        self._data = self.model.createData()
        self.q_min = np.array(Q_MIN)
        self.q_max = np.array(Q_MAX)
        self.qdot_max = np.array(QDOT_MAX)
        self.wrist_frame_id = self.model.getFrameId(WRIST_FRAME)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # Live numpy views into data.oMf / data.oMi: reading them costs a copy, not a binding call.
        self._wrist_xyz = self._data.oMf[self.wrist_frame_id].translation
        joint_ids = [self.model.getJointId(name) for name in JOINT_NAMES]
        self._joint_xyz = [self._data.oMi[j].translation for j in joint_ids]
        # Flat indices of the strict lower triangle and of its mirror, for a cheap symmetric fill.
        lower = np.tril_indices(self.model.nv, -1)
        shape = (self.model.nv, self.model.nv)
        self._lower_flat = np.ravel_multi_index(lower, shape)
        self._upper_flat = np.ravel_multi_index(lower[::-1], shape)

    @property
    def data(self) -> pin.Data:
        """The one ``pin.Data`` this instance works in (read-only: cached views point into it)."""
        return self._data

    def wrist_position(self, q: np.ndarray) -> np.ndarray:
        """Wrist centre in the base frame (3,); runs forward kinematics."""
        pin.forwardKinematics(self.model, self._data, np.asarray(q, dtype=float))
        pin.updateFramePlacement(self.model, self._data, self.wrist_frame_id)
        return self._wrist_xyz.copy()

    def wrist_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Translational Jacobian (3, 6) of the wrist centre, LOCAL_WORLD_ALIGNED: pdot = J qdot."""
        q = np.asarray(q, dtype=float)
        jac = pin.computeFrameJacobian(self.model, self._data, q, self.wrist_frame_id, self._lwa)
        return jac[:3]

    def wrist_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Wrist position and Jacobian from one pass: the Jacobian call also places the frame."""
        q = np.asarray(q, dtype=float)
        jac = pin.computeFrameJacobian(self.model, self._data, q, self.wrist_frame_id, self._lwa)
        return self._wrist_xyz.copy(), jac[:3]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) (6, 6), full and symmetric, rotor inertia on the diagonal."""
        mass = pin.crba(self.model, self._data, np.asarray(q, dtype=float))
        flat = mass.reshape(-1)  # a view: crba returns a fresh C-contiguous matrix
        flat[self._lower_flat] = flat[self._upper_flat]  # crba only guarantees the upper triangle
        return mass

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity G(q) = dV/dq, the torque that holds the arm still."""
        return pin.computeGeneralizedGravity(self.model, self._data, np.asarray(q, dtype=float))

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations of M qddot + C qdot + G = tau (articulated-body algorithm)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        return pin.aba(self.model, self._data, q, v, np.asarray(tau, dtype=float))

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """0.5 v^T M(q) v, rotor inertia included (so it matches forward_dynamics)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        return float(pin.computeKineticEnergy(self.model, self._data, q, v))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational energy sum m_i g z_i, zero when all COMs are at shoulder height."""
        return float(pin.computePotentialEnergy(self.model, self._data, np.asarray(q, dtype=float)))

    def link_positions(self, q: np.ndarray) -> list[np.ndarray]:
        """Origins of joints 1..6 and the wrist centre (7 points) for stick figures and tests.

        Joints 1 and 2 share the shoulder origin; joint 3 sits on the elbow axis in the forearm
        plane; joints 4..6 and the wrist centre coincide (spherical wrist).
        """
        pin.forwardKinematics(self.model, self._data, np.asarray(q, dtype=float))
        pin.updateFramePlacement(self.model, self._data, self.wrist_frame_id)
        return [xyz.copy() for xyz in self._joint_xyz] + [self._wrist_xyz.copy()]


# --- Visual geometry (simple primitives, given in the base frame at q = 0) ----------------------
MATERIALS: dict[str, tuple[float, float, float, float]] = {
    "pedestal_grey": (0.24, 0.25, 0.28, 1.0),
    "puma_ivory": (0.91, 0.89, 0.81, 1.0),
    "motor_brown": (0.36, 0.29, 0.22, 1.0),
    "wrist_steel": (0.62, 0.64, 0.67, 1.0),
    "tool_orange": (0.93, 0.46, 0.12, 1.0),
}

Kind = Literal["cylinder", "box", "sphere"]


@dataclass(frozen=True)
class Shape:
    """A visual primitive placed in base coordinates at q = 0, where it is easiest to check.

    cylinder: ``a``, ``b`` are the axis end points and ``size`` = (radius,); box: ``a`` is the
    centre and ``size`` the edge lengths along base x, y, z; sphere: ``a`` centre, (radius,).
    """

    link: str
    kind: Kind
    a: tuple[float, float, float]
    size: tuple[float, ...]
    material: str
    b: tuple[float, float, float] = (0.0, 0.0, 0.0)


Point = tuple[float, float, float]


def _cyl(link: str, a: Point, b: Point, radius: float, material: str) -> Shape:
    return Shape(link, "cylinder", a, (radius,), material, b)


_WX, _WY, _WZ = A2 - A3, D3, D4  # wrist centre at q = 0
_ARM_Y = 0.2435  # upper-arm plane (Armstrong et al. 1986 d2); the forearm plane is y = D3

SHAPES: tuple[Shape, ...] = (
    # Pedestal: foot plate and column, from the floor up to the rotating trunk.
    _cyl("base_link", (0, 0, -PEDESTAL_HEIGHT), (0, 0, -0.642), 0.20, "pedestal_grey"),
    _cyl("base_link", (0, 0, -0.642), (0, 0, -0.30), 0.11, "pedestal_grey"),
    # Trunk (link 1): top of the column and the shoulder housing along joint axis 2 (y).
    _cyl("link1", (0, 0, -0.30), (0, 0, -0.08), 0.105, "puma_ivory"),
    _cyl("link1", (0, -0.13, 0), (0, 0.19, 0), 0.12, "puma_ivory"),
    _cyl("link1", (0, -0.17, 0), (0, -0.13, 0), 0.09, "motor_brown"),
    # Upper arm (link 2): shoulder disc, beam, elbow disc and the rear motor housing.
    _cyl("link2", (0, 0.19, 0), (0, 0.29, 0), 0.125, "puma_ivory"),
    Shape("link2", "box", (A2 / 2, _ARM_Y, 0), (A2, 0.09, 0.17), "puma_ivory"),
    _cyl("link2", (A2, 0.19, 0), (A2, 0.29, 0), 0.085, "puma_ivory"),
    Shape("link2", "box", (-0.12, _ARM_Y, 0), (0.12, 0.08, 0.16), "motor_brown"),
    # Forearm (link 3): elbow hub, the wide elbow end holding the wrist motors, the tube.
    _cyl("link3", (A2, 0.105, 0), (A2, 0.19, 0), 0.075, "puma_ivory"),
    Shape("link3", "box", (_WX, _WY, -0.01), (0.11, 0.085, 0.18), "puma_ivory"),
    _cyl("link3", (_WX, _WY, 0.08), (_WX, _WY, _WZ - 0.06), 0.045, "puma_ivory"),
    # Wrist roll (link 4): collar and the yoke that carries joint 5.
    _cyl("link4", (_WX, _WY, _WZ - 0.06), (_WX, _WY, _WZ - 0.035), 0.047, "wrist_steel"),
    Shape("link4", "box", (_WX, _WY + 0.041, _WZ - 0.01), (0.05, 0.012, 0.05), "wrist_steel"),
    Shape("link4", "box", (_WX, _WY - 0.041, _WZ - 0.01), (0.05, 0.012, 0.05), "wrist_steel"),
    # Wrist bend (link 5): the hub on joint axis 5 and the neck towards the flange.
    _cyl("link5", (_WX, _WY - 0.034, _WZ), (_WX, _WY + 0.034, _WZ), 0.032, "puma_ivory"),
    _cyl("link5", (_WX, _WY, _WZ), (_WX, _WY, _WZ + 0.042), 0.026, "puma_ivory"),
    # Flange (link 6): disc, a tool stub and a tab that shows the roll of joint 6.
    _cyl("link6", (_WX, _WY, _WZ + 0.042), (_WX, _WY, _WZ + 0.056), 0.031, "motor_brown"),
    _cyl("link6", (_WX, _WY, _WZ + 0.056), (_WX, _WY, _WZ + 0.09), 0.009, "tool_orange"),
    Shape("link6", "box", (_WX - 0.024, _WY, _WZ + 0.062), (0.016, 0.008, 0.012), "tool_orange"),
)


# --- URDF writing --------------------------------------------------------------------------------
def _exact(x: float) -> str:
    """Shortest text that reads back as the same double, so kinematics survive the URDF exactly."""
    return repr(0.0 if abs(x) < 1e-12 else float(x))


def _fixed(x: float, digits: int) -> str:
    """Rounded, exponent-free text for drawn and inertial numbers (keeps the file readable)."""
    text = f"{x:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _numbers(values: Sequence[float], digits: int | None = None) -> str:
    """Space-separated URDF numbers: exact when ``digits`` is None, else rounded to ``digits``."""
    return " ".join(_exact(v) if digits is None else _fixed(v, digits) for v in values)


def _rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    cos_pitch = math.hypot(rot[0, 0], rot[1, 0])
    pitch = math.atan2(-rot[2, 0], cos_pitch)
    if cos_pitch < 1e-9:  # gimbal lock: roll and yaw turn about one axis, put it all in roll
        return math.atan2(-rot[1, 2], rot[1, 1]), pitch, 0.0
    return math.atan2(rot[2, 1], rot[2, 2]), pitch, math.atan2(rot[1, 0], rot[0, 0])


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +z onto ``direction`` (URDF cylinders lie along their local z)."""
    u = direction / np.linalg.norm(direction)
    cos_angle = float(u[2])
    if cos_angle > 1.0 - 1e-12:
        return np.eye(3)
    if cos_angle < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    axis = np.cross([0.0, 0.0, 1.0], u)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = math.acos(cos_angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _geometry(shape: Shape) -> tuple[np.ndarray, np.ndarray, str]:
    """Orientation and centre (base frame, q = 0) and the <geometry> content of a shape."""
    centre = np.array(shape.a, dtype=float)
    if shape.kind == "cylinder":
        axis = np.array(shape.b, dtype=float) - centre
        length = _fixed(float(np.linalg.norm(axis)), 6)
        xml = f'<cylinder radius="{_fixed(shape.size[0], 6)}" length="{length}"/>'
        return _z_to(axis), centre + axis / 2.0, xml
    if shape.kind == "box":
        return np.eye(3), centre, f'<box size="{_numbers(shape.size, 6)}"/>'
    return np.eye(3), centre, f'<sphere radius="{_fixed(shape.size[0], 6)}"/>'


def _shape_xml(shape: Shape, link_pose: np.ndarray) -> list[str]:
    """One <visual>, the shape moved from base coordinates into its link's frame."""
    rot_base, centre, geometry = _geometry(shape)
    rot_link = link_pose[:3, :3].T @ rot_base
    xyz = link_pose[:3, :3].T @ (centre - link_pose[:3, 3])
    rgba = _numbers(MATERIALS[shape.material], 3)
    return [
        "    <visual>",
        f'      <origin xyz="{_numbers(xyz, 6)}" rpy="{_numbers(_rpy(rot_link), 6)}"/>',
        f"      <geometry>{geometry}</geometry>",
        f'      <material name="{shape.material}"><color rgba="{rgba}"/></material>',
        "    </visual>",
    ]


def _inertial_xml(inertial: LinkInertial) -> list[str]:
    i = inertial.inertia
    terms = (("ixx", i[0, 0]), ("ixy", i[0, 1]), ("ixz", i[0, 2]))
    terms += (("iyy", i[1, 1]), ("iyz", i[1, 2]), ("izz", i[2, 2]))
    tensor = " ".join(f'{name}="{_fixed(value, 10)}"' for name, value in terms)
    return [
        "    <inertial>",
        f'      <origin xyz="{_numbers(inertial.com, 10)}" rpy="0 0 0"/>',
        f'      <mass value="{_fixed(inertial.mass, 10)}"/>',
        f"      <inertia {tensor}/>",
        "    </inertial>",
    ]


def _link_xml(name: str, pose: np.ndarray, inertial: LinkInertial | None) -> list[str]:
    lines = [f'  <link name="{name}">']
    if inertial is not None:
        lines += _inertial_xml(inertial)
    for shape in SHAPES:
        if shape.link == name:
            lines += _shape_xml(shape, pose)
    return lines + ["  </link>"]


def _joint_xml(index: int) -> list[str]:
    """Joint i+1: its origin is Craig's transform at q = 0 (alpha, a, d and the theta offset)."""
    alpha, a, d, offset = MDH[index]
    origin = mdh_transform(alpha, a, d, offset)
    return [
        f'  <joint name="{JOINT_NAMES[index]}" type="revolute">',
        f'    <parent link="{LINK_NAMES[index]}"/>',
        f'    <child link="{LINK_NAMES[index + 1]}"/>',
        f'    <origin xyz="{_numbers(origin[:3, 3])}" rpy="{_numbers(_rpy(origin[:3, :3]))}"/>',
        '    <axis xyz="0 0 1"/>',
        f'    <limit lower="{_exact(Q_MIN[index])}" upper="{_exact(Q_MAX[index])}" '
        f'effort="{_exact(EFFORT_MAX[index])}" velocity="{_exact(QDOT_MAX[index])}"/>',
        "  </joint>",
    ]


def urdf_text() -> str:
    """The whole URDF as text; deterministic, so the committed file can be checked against it."""
    poses = [np.eye(4), *link_frames(np.zeros(6))]
    inertials: list[LinkInertial | None] = [None, *link_inertials()]
    lines = [
        '<?xml version="1.0"?>',
        "<!-- PUMA 560. GENERATED by lessons/robots/puma560.py (write_urdf): do not edit. -->",
        "<!-- Kinematics: Craig 3rd ed. sec. 3.7, modified DH. Inertia: Corke & Armstrong-Helouvry",
        "     1994 (Robotics Toolbox mdl_puma560). Rotor inertia is set on load (model.armature).",
        "     Sources of every number: assets/puma560/README.md. Units: m, kg, rad. -->",
        '<robot name="puma560">',
    ]
    for index, name in enumerate(LINK_NAMES):
        lines += _link_xml(name, poses[index], inertials[index])
        if index < len(JOINT_NAMES):
            lines += _joint_xml(index)
    lines += [
        f'  <link name="{WRIST_FRAME}"/>',
        f'  <joint name="{WRIST_FRAME}_joint" type="fixed">',
        f'    <parent link="{LINK_NAMES[-1]}"/>',
        f'    <child link="{WRIST_FRAME}"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def write_urdf(path: Path | str = URDF_PATH) -> None:
    """Write the URDF generated from the tables above (byte-for-byte reproducible)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(urdf_text().encode("utf-8"))


def main() -> None:
    """Regenerate the committed asset: ``python -m lessons.robots.puma560``."""
    write_urdf(URDF_PATH)
    print(f"wrote {URDF_PATH}")


if __name__ == "__main__":
    main()
