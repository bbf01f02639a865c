"""The lesson-5 cobot: a UR5 from example-robot-data, with control points for the CBF.

The article's experiment models the robot by its second-order differential kinematics (eq. 16),
p̈ = J(q) q̈ + J̇(q, q̇) q̇, written for several control points along the links that the carried
box could hit. This module gives, for every control point and in one kinematics pass: p, the
translational Jacobian J, the drift J̇q̇ and the velocity ṗ = J q̇.

Pinocchio needs only the URDF's kinematics; the meshes matter only to the browser renderer.
The URDF refers to them as ``package://example-robot-data/robots/ur_description/meshes/...``;
``ur5_package_root()`` is the directory that ``package://example-robot-data/`` stands for, and
``load_ur5_urdf()`` returns a ``yourdfpy.URDF`` with them resolved, ready for viser's
``ViserUrdf``. Its actuated joint order equals Pinocchio's q order.
"""

from __future__ import annotations

import contextlib
import functools
import sysconfig
from dataclasses import dataclass
from functools import partial
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    import yourdfpy

PACKAGE = "example-robot-data"
_SHARE = Path("cmeel.prefix") / "share" / PACKAGE
_UR5_URDF = Path("robots") / "ur_description" / "urdf" / "ur5_robot.urdf"

EE_FRAME = "tool0"  # flange centre, z out of the flange; the lesson's "end effector"

# Home: tool0 at (0.5, 0, 0.4) m pointing straight down, elbow up; the middle of the lesson's
# working line x = 0.5, z = 0.4, y in [-0.3, 0.3], which stays well away from singularities
# (smallest singular value of the 6x6 tool Jacobian >= 0.2 along the whole line).
Q_HOME = np.array([-0.2201, -1.5653, 1.6466, -1.6521, -1.5708, -1.7909])


@dataclass(frozen=True)
class ControlPoint:
    """A sphere rigidly attached to a link: the CBF keeps the obstacle out of it.

    ``radius`` covers the link's cross-section around the point (measured on the collision
    meshes), with no safety margin; the lesson adds its own margin on top.
    """

    name: str
    frame: str
    offset: np.ndarray  # (3,), in ``frame``
    radius: float


def _point(name: str, frame: str, offset: tuple[float, float, float],
           radius: float) -> ControlPoint:
    return ControlPoint(name, frame, np.array(offset, dtype=float), radius)


# Spheres along each link axis, sized so their union contains the link's collision mesh
# (tests/test_cobot.py checks this on sampled mesh surfaces). The UR5 upper arm is a 0.05 m
# tube along its z with 0.06 m joint housings at both ends, the forearm a 0.038 m tube; for a
# tube of radius R and spheres spaced s apart, coverage needs r >= sqrt(R² + (s/2)²).
_UPPER_ARM = 0.425
_FOREARM = 0.39225
CONTROL_POINTS: tuple[ControlPoint, ...] = (
    _point("shoulder", "shoulder_link", (0.0, 0.0, 0.0), 0.1),
    _point("upper_arm_0", "upper_arm_link", (0.0, 0.0, 0.0), 0.09),
    *(_point(f"upper_arm_{i}", "upper_arm_link", (0.0, 0.0, i * _UPPER_ARM / 4), 0.075)
      for i in (1, 2, 3)),
    _point("upper_arm_4", "upper_arm_link", (0.0, 0.0, _UPPER_ARM), 0.09),  # elbow housing
    _point("forearm_0", "forearm_link", (0.0, 0.0, 0.0), 0.085),  # elbow housing
    *(_point(f"forearm_{i}", "forearm_link", (0.0, 0.0, i * _FOREARM / 4), 0.065)
      for i in (1, 2, 3)),
    _point("forearm_4", "forearm_link", (0.0, 0.0, _FOREARM), 0.07),
    _point("wrist_1", "wrist_1_link", (0.0, 0.093, 0.0), 0.07),
    _point("wrist_2", "wrist_2_link", (0.0, 0.0, 0.09465), 0.07),
    _point("tool", EE_FRAME, (0.0, 0.0, 0.0), 0.06),
)


@functools.cache
def ur5_package_root() -> Path:
    """The directory that ``package://example-robot-data/`` URIs in the URDF resolve to.

    Found through the installed distribution's file list first (wherever pip put it), then in
    the interpreter's site-packages; Pinocchio's ``package_dirs`` wants this path's parent.
    """
    candidates: list[Path] = []
    with contextlib.suppress(metadata.PackageNotFoundError):
        candidates.append(Path(str(metadata.distribution(PACKAGE).locate_file(_SHARE))))
    for key in ("purelib", "platlib"):
        candidates.append(Path(sysconfig.get_paths()[key]) / _SHARE)
    for root in candidates:
        if (root / _UR5_URDF).is_file():
            return root
    tried = ", ".join(str(c) for c in candidates)
    raise FileNotFoundError(f"UR5 URDF of {PACKAGE} not found; looked in: {tried}")


@functools.cache
def ur5_urdf_path() -> Path:
    """The UR5 URDF shipped by example-robot-data (kinematics and mesh references)."""
    return ur5_package_root() / _UR5_URDF


def resolve_package_uri(uri: str) -> str:
    """``package://example-robot-data/X`` to an absolute file path; other names unchanged."""
    prefix = f"package://{PACKAGE}/"
    return str(ur5_package_root() / uri[len(prefix):]) if uri.startswith(prefix) else uri


def load_ur5_urdf() -> yourdfpy.URDF:
    """The UR5 as a ``yourdfpy.URDF`` with its visual meshes found, for ``ViserUrdf``.

    yourdfpy's relative handler drops ``package://<name>/`` and joins the rest to ``dir``,
    which is exactly ``ur5_package_root()``. Imported lazily: only the renderer needs it.
    """
    import yourdfpy

    handler = partial(yourdfpy.filename_handler_relative, dir=str(ur5_package_root()))
    return yourdfpy.URDF.load(str(ur5_urdf_path()), filename_handler=handler)


def _add_frame(model: pin.Model, cp: ControlPoint) -> int:
    """An operational frame at the point, so Pinocchio applies the offset in J and J̇q̇."""
    parent = model.frames[model.getFrameId(cp.frame)]
    placement = parent.placement * pin.SE3(np.eye(3), cp.offset)
    return model.addFrame(pin.Frame(f"cp_{cp.name}", parent.parentJoint, placement,
                                    pin.FrameType.OP_FRAME))


@dataclass(frozen=True)
class CobotModel:
    """What a ``Cobot`` computes with: a model with one frame per control point (the last
    one the end effector), the points and the home posture."""

    model: pin.Model
    frame_ids: tuple[int, ...]
    points: tuple[ControlPoint, ...]
    q_home: np.ndarray


@functools.cache
def _model() -> CobotModel:
    """The UR5 with a frame per control point, built once per process; every ``Cobot``
    shares it (algorithms only read a model) and keeps its own ``pin.Data``. Other arms are
    built the same way by ``cobot_arms.cobot_model``."""
    model = pin.buildModelFromUrdf(str(ur5_urdf_path()))
    ids = tuple(_add_frame(model, c) for c in CONTROL_POINTS)
    return CobotModel(model, ids, CONTROL_POINTS, Q_HOME)


# Levi-Civita symbol: (a × b)_i = ε_ijk a_j b_k, and the skew matrix [p]× = Σ_k p_k ε_·k· as
# one product (p (k, 3) @ SKEW (3, 9) -> (k, 3, 3)): every cross product below is a matmul
# (np.cross spends ~30 µs moving axes, a three-operand einsum ~8 µs).
EPS = np.zeros((3, 3, 3))
EPS[0, 1, 2] = EPS[1, 2, 0] = EPS[2, 0, 1] = 1.0
EPS[0, 2, 1] = EPS[2, 1, 0] = EPS[1, 0, 2] = -1.0
SKEW = np.ascontiguousarray(-EPS.transpose(2, 0, 1).reshape(3, 9))  # [p]×_ij = -ε_ijk p_k


class Cobot:
    """UR5 kinematics for the CBF: every control point's position, Jacobian, drift and velocity
    from one Pinocchio pass (``computeJointJacobiansTimeVariation``: placements, the world-frame
    joint Jacobians J and their time derivative J̇), then numpy over all points at once.

    A point P on joint j moves with v_P = v_O + ω × P, (v_O, ω) = J_{1..j} q̇ the joint's spatial
    velocity at the world origin, so its Jacobian is J_v + J_ω × P over the joints that carry it,
    and at q̈ = 0 its acceleration is J̇_v q̇ + (J̇_ω q̇) × P + ω × v_P. Results are cached for the
    last (q, v).
    """

    def __init__(self, built: CobotModel | None = None) -> None:
        built = built or _model()
        self.model, self._frame_ids = built.model, list(built.frame_ids)
        self.nq = self.model.nq
        self.joint_names = [str(n) for n in self.model.names[1:]]
        self.q_home = built.q_home.copy()
        self.control_points = list(built.points)
        self.data = self.model.createData()
        frames = [self.model.frames[f] for f in self._frame_ids]
        # The chain is serial and joint j's velocity index is j - 1: a point on joint j is
        # moved by the first j columns.
        self._col = np.array([f.parentJoint - 1 for f in frames])
        nv = self.model.nv
        carried = (np.arange(nv)[None, :] <= self._col[:, None]).astype(float)  # (k, nv)
        self._mask = np.tile(carried, 2)[:, None, :]  # (k, 1, 2 nv): over [J | J̇] columns
        self._carried = carried
        self._v2 = np.zeros((2 * nv, 2))  # [[q̇, 0], [0, q̇]]: X @ it gives J q̇ and J̇ q̇
        self._frame_xyz = [self.data.oMf[f].translation for f in self._frame_ids]  # live views
        self._state: bytes | None = None
        self._terms: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def radii(self) -> np.ndarray:
        """(k,) control-point radii, in the order of ``control_points``."""
        return np.array([c.radius for c in self.control_points])

    def points(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                            np.ndarray]:
        """All control points: P (k,3), J (k,3,6), J̇q̇ (k,3), velocities (k,3).

        World-frame positions; J is the translational LOCAL_WORLD_ALIGNED Jacobian, J̇q̇ the
        classical (not spatial) acceleration of each point at q̈ = 0, as eq. 16 needs. Every
        pass makes new arrays (a caller may keep them); the same (q, v) returns the same ones,
        so do not change them in place.
        """
        self._update(q, v)
        assert self._terms is not None
        return self._terms

    def ee(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End effector (tool0 origin, the last control point): p (3,), J (3,6), J̇q̇ (3,)."""
        P, J, drift, _ = self.points(q, v)
        return P[-1], J[-1], drift[-1]

    def _update(self, q: np.ndarray, v: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.model.nv,):
            raise ValueError(f"q and v must have shape ({self.nq},), got {q.shape}, {v.shape}")
        key = q.tobytes() + v.tobytes()  # bit-equal state: the last pass still holds
        if key == self._state:
            return
        m, d = self.model, self.data
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        pin.updateFramePlacements(m, d)
        P = np.array(self._frame_xyz)
        nv, k = m.nv, len(P)
        Jw = np.concatenate((d.J, d.dJ), axis=1)  # (6, 2 nv): [J | J̇], linear rows first
        # [J_P | J̇_P] = [J_v | J̇_v] - [P]× [J_ω | J̇_ω] over the joints that carry the point:
        # one (3k, 3) @ (3, 2 nv) product for every point.
        X = (Jw[:3] - ((P @ SKEW).reshape(-1, 3) @ Jw[3:]).reshape(k, 3, 2 * nv)) * self._mask
        self._v2[:nv, 0] = v
        self._v2[nv:, 1] = v
        Y = X.reshape(-1, 2 * nv) @ self._v2  # (3k, 2): v_P and (J̇_v + J̇_ω × P) q̇
        vel = Y[:, 0].reshape(k, 3)
        omega = (self._carried * v) @ Jw[3:, :nv].T  # (k, 3): each point's link ω
        # ω × v_P as [ω]× v_P, batched
        spin = ((omega @ SKEW).reshape(k, 3, 3) @ vel[:, :, None])[:, :, 0]
        drift = Y[:, 1].reshape(k, 3) + spin
        self._terms = (P, X[:, :, :nv], drift, vel)
        self._state = key
