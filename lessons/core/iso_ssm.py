"""Speed and separation monitoring (SSM) after ISO/TS 15066 (2016), clause 5.5.4.

Why a module of its own: the protective separation distance is a plain formula that the lesson,
its tests, its Study guide and its figure all evaluate, and it must be the same formula in each.

    S_p = S_h + S_r + S_s + C + Z_d + Z_r

    S_h = v_h (T_r + T_s)   the person's travel while the robot reacts and stops
    S_r = v_r T_r           the robot's travel during its reaction time
    S_s = v_r T_s / 2       its stopping distance, braking at a constant rate to rest in T_s
    C                        intrusion distance (how far a body part may reach past the sensed
                             point before it is detected, ISO 13855)
    Z_d, Z_r                 position uncertainty of the person (sensing) and of the robot

v_h and v_r are *directed* speeds: the person's toward the robot and the robot's toward the
person (never negative). The standard allows a constant v_h (ISO 13855's 1.6 m/s for walking)
when the person's speed is not monitored. When S_p holds at the instant a stop is triggered and
neither party is faster than assumed, the robot is at rest before the separation falls below
C + Z_d + Z_r: ``allowance`` is what the formula guarantees is left, the lesson's rule for SSM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Separation:
    """The parameters of S_p: speeds in m/s, times in s, distances in m."""

    v_h: float
    T_r: float
    T_s: float
    C: float = 0.0
    Z_d: float = 0.0
    Z_r: float = 0.0

    def __post_init__(self) -> None:
        if min(self.v_h, self.T_r, self.T_s, self.C, self.Z_d, self.Z_r) < 0:
            raise ValueError("every term of S_p is a speed, time or distance >= 0")

    @property
    def allowance(self) -> float:
        """C + Z_d + Z_r: the separation left when the robot has come to rest."""
        return self.C + self.Z_d + self.Z_r

    @property
    def human(self) -> float:
        """S_h = v_h (T_r + T_s)."""
        return self.v_h * (self.T_r + self.T_s)

    @property
    def at_rest(self) -> float:
        """S_p of a robot standing still (v_r = 0): S_h + C + Z_d + Z_r."""
        return self.human + self.allowance

    def parts(self, v_r: float) -> dict[str, float]:
        """Each term of S_p for a directed robot speed v_r, by its symbol (a face lists them)."""
        v_r = max(float(v_r), 0.0)
        return {"S_h": self.human, "S_r": v_r * self.T_r, "S_s": 0.5 * v_r * self.T_s,
                "C": self.C, "Z_d": self.Z_d, "Z_r": self.Z_r}

    def protective(self, v_r: np.ndarray | float) -> np.ndarray | float:
        """S_p for directed robot speeds v_r (negative ones, moving away, count as 0)."""
        v = np.maximum(v_r, 0.0)
        return self.at_rest + v * (self.T_r + 0.5 * self.T_s)

    def matched_distance(self, v_r: float, a_max: float) -> float:
        """The safety distance d_s of eq. (17) that demands exactly S_p at the design point:
        the robot closing at v_r and the person at v_h, so ḋ = -(v_r + v_h) and
        d_s + ḋ²/(2 a_max) = S_p(v_r). Never below C + Z_d + Z_r, what SSM leaves at rest."""
        closing = max(v_r, 0.0) + self.v_h
        return max(float(self.protective(v_r)) - closing**2 / (2.0 * a_max), self.allowance)


def directed_speed(n: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Per point, the speed along the unit vectors n (rows), never negative: the robot's
    speed toward the person for n pointing from robot to person."""
    return np.maximum(np.einsum("ij,ij->i", n, vel), 0.0)
