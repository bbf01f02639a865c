"""Several copies of one arm as one Pinocchio model, so one pass computes every arm at once.

Lesson 4 simulates the solid robot and two ghosts side by side, each with its own filter. Three
separate models cost three rounds of Python around every kinematics and dynamics call; stacked
as independent subtrees of one n·nv-joint model (the same joints, placements, inertias and rotor
inertias, names prefixed per arm) they cost one: the mass matrix is block diagonal, gravity and
Coriolis terms are per block, and each arm's wrist centre (or tool point) is a frame of its own.
Any serial arm stacks the same way (``ArmTeam``); ``PumaTeam`` is the PUMA 560's.

``update(Q, V)`` runs ``computeAllTerms`` (kinematics, joint Jacobians, M, nonlinear effects,
gravity) and places the wrist frames; the other methods read that pass.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from .puma560 import WRIST_FRAME, _model

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def stack(one: pin.Model, point: int, n: int) -> tuple[pin.Model, tuple[int, ...]]:
    """n copies of ``one``, each hanging from the universe, and the ids of their copies of
    frame ``point``."""
    team = pin.Model()
    team.gravity = one.gravity
    wrist = one.frames[point]
    frames = []
    for arm in range(n):
        offset = team.njoints - 1
        for j in range(1, one.njoints):
            parent = one.parents[j]
            jid = team.addJoint(0 if parent == 0 else parent + offset, one.joints[j],
                                one.jointPlacements[j], f"arm{arm}_{one.names[j]}")
            team.appendBodyToJoint(jid, one.inertias[j], pin.SE3.Identity())
            team.addJointFrame(jid)
        frames.append(team.addFrame(pin.Frame(f"arm{arm}_{wrist.name}",
                                              wrist.parentJoint + offset, wrist.placement,
                                              pin.FrameType.OP_FRAME)))
    team.armature = np.tile(np.asarray(one.armature, float), n)
    return team, tuple(frames)


@functools.cache
def _team_model(n: int, with_armature: bool) -> tuple[pin.Model, tuple[int, ...]]:
    """n copies of the PUMA and their wrist frame ids."""
    one = _model(with_armature)
    return stack(one, one.getFrameId(WRIST_FRAME), n)


class ArmTeam:
    """n copies of one arm in one Pinocchio model (``stack``); states are (n, nv) arrays, one
    row per arm."""

    def __init__(self, n: int, stacked: tuple[pin.Model, tuple[int, ...]]) -> None:
        self.n = n
        self.model, self._wrists = stacked
        self.nv = nv = self.model.nv // n
        self.data = self.model.createData()
        self._blocks = [slice(nv * i, nv * i + nv) for i in range(n)]
        self._xyz = [self.data.oMf[f].translation for f in self._wrists]  # live views
        lower = np.tril_indices(nv, -1)
        self._lower = np.ravel_multi_index(lower, (nv, nv))
        self._upper = np.ravel_multi_index(lower[::-1], (nv, nv))
        self._D: list[np.ndarray | None] = [None] * n
        # Live views of the pass's results (Pinocchio writes into the same memory every pass):
        # reading ``data.nle`` and reshaping it again costs more than the arithmetic on it.
        d = self.data
        self._nle_flat, self._nle, self._g = d.nle, d.nle.reshape(n, nv), d.g.reshape(n, nv)
        self._M, self._U, self._Dd = d.M, d.U, d.D

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """One pass at joint positions q and velocities v, flat (n·nv,) or (n, nv)."""
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, q.reshape(-1), v.reshape(-1))
        if self.n == 1:
            pin.updateFramePlacement(m, d, self._wrists[0])
        else:  # one call for every frame: cheaper than a Python round per wrist
            pin.updateFramePlacements(m, d)
        self._D = [None] * self.n

    def wrists(self) -> np.ndarray:
        """(n, 3) wrist-centre positions."""
        return np.array(self._xyz)

    def jacobians(self) -> np.ndarray:
        """(n, 3, nv) translational wrist Jacobians, LOCAL_WORLD_ALIGNED: ṗ = J q̇."""
        m, d = self.model, self.data
        if self.n == 1:
            return pin.getFrameJacobian(m, d, self._wrists[0], _LWA)[None, :3]
        return np.array([pin.getFrameJacobian(m, d, f, _LWA)[:3, b]
                         for f, b in zip(self._wrists, self._blocks, strict=True)])

    def mass_block(self, i: int) -> np.ndarray:
        """Arm i's joint-space inertia D(q) (nv, nv), symmetric, rotor inertia included, built
        on first use from the block's upper triangle (all Pinocchio fills), valid until the
        next ``update``."""
        D = self._D[i]
        if D is None:
            b = self._blocks[i]
            D = self._M[b, b].copy()
            flat = D.reshape(-1)
            flat[self._lower] = flat[self._upper]
            self._D[i] = D
        return D

    def nonlinear(self) -> np.ndarray:
        """(n, nv) C(q, q̇)q̇ + G(q) per arm (a view into the pass's data)."""
        return self._nle

    def gravity(self) -> np.ndarray:
        """(n, nv) G(q) per arm (a view into the pass's data)."""
        return self._g

    def factor(self) -> None:
        """Factor the pass's M = U diag(D) Uᵀ in ``data`` (for ``accelerations``, D⁻¹, U, D)."""
        pin.cholesky.decompose(self.model, self.data)

    def inverse_mass(self) -> np.ndarray:
        """M⁻¹ (n·nv, n·nv, block diagonal), after ``factor``."""
        return pin.cholesky.computeMinv(self.model, self.data)

    def factor_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """(U, d) of the pass's M = U diag(d) Uᵀ after ``factor`` (live views)."""
        return self._U, self._Dd

    def accelerations(self, tau: np.ndarray, factored: bool = False,
                      overwrite: bool = False) -> np.ndarray:
        """(n, nv) q̈ = D⁻¹(τ - C q̇ - G) per arm from the pass's M and nonlinear effects (the
        articulated-body algorithm gives the same numbers). ``overwrite``: τ (C-contiguous)
        may be used as scratch."""
        if not factored:
            self.factor()
        flat = tau.reshape(-1)
        if overwrite:
            flat -= self._nle_flat
        else:
            flat = flat - self._nle_flat
        return pin.cholesky.solve(self.model, self.data, flat).reshape(self.n, self.nv)


class PumaTeam(ArmTeam):
    """n PUMA 560 arms in one Pinocchio model."""

    def __init__(self, n: int, with_armature: bool = True) -> None:
        super().__init__(n, _team_model(n, with_armature))
